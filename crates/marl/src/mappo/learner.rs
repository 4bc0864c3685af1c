//! The MAPPO learner: a shared actor π(a | o) (discrete logits or a Gaussian with a tanh mean and
//! a learned log σ), a centralised critic V(s), acting, the PPO update (candle autograd through
//! [`Network`]) and checkpoints (safetensors with the full state).

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor, Var};
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use skillgraph_nn::optim::{clip_grad_norm, Adam};

pub use super::batch::PpoBatch;
use super::buffer::Buffer;
use super::math::{clipped_surrogate, huber, normalise_advantages, ValueNorm};
use super::nets::orthogonal_mlp;
use super::MappoConfig;
use crate::mlp::{Mlp, MlpSpec, OutputActivation, Workspace};
use crate::network::{matrix, scalar, with_ones, Network};
use crate::MarlError;

/// ½·ln(2π).
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;

/// `format` metadata of a MAPPO checkpoint.
pub const CHECKPOINT_FORMAT: &str = "skillgraph-mappo/1";

/// The actor's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Head {
    /// A categorical distribution over `actions` choices (logits).
    Discrete { actions: usize },
    /// A diagonal Gaussian over `dim` continuous actions: mean tanh(·) ∈ [−1, 1], state-free
    /// log σ. The environment clips samples to [−1, 1]; the deterministic action is the mean.
    Gaussian { dim: usize },
}

impl Head {
    /// Actor outputs.
    pub fn outputs(self) -> usize {
        match self {
            Head::Discrete { actions } => actions,
            Head::Gaussian { dim } => dim,
        }
    }

    /// Numbers stored per action (1 index for discrete).
    pub fn action_cols(self) -> usize {
        match self {
            Head::Discrete { .. } => 1,
            Head::Gaussian { dim } => dim,
        }
    }
}

/// Means over an update's minibatch steps.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UpdateStats {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    /// Approximate KL divergence of the new policy from the old, mean of (ρ − 1) − ln ρ over the
    /// rows before each step.
    #[serde(default)]
    pub approx_kl: f64,
    /// Share of rows whose ratio left [1 − ε, 1 + ε].
    pub clip_fraction: f64,
    pub actor_grad_norm: f64,
    pub critic_grad_norm: f64,
    pub steps: usize,
}

/// A MAPPO learner for one team.
#[derive(Debug, Clone, PartialEq)]
pub struct Mappo {
    pub config: MappoConfig,
    pub head: Head,
    pub actor: Mlp,
    pub critic: Mlp,
    /// Gaussian head: log σ per action dimension (empty for discrete).
    pub log_std: Vec<f32>,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    pub value_norm: ValueNorm,
    /// PPO updates done.
    pub updates: u64,
}

fn actor_params(actor: &Mlp, log_std: &[f32]) -> Vec<Vec<f32>> {
    let mut p: Vec<Vec<f32>> = actor.tensors().map(<[f32]>::to_vec).collect();
    if !log_std.is_empty() {
        p.push(log_std.to_vec());
    }
    p
}

impl Mappo {
    /// Fresh networks: actor `obs_dim → head`, critic `share_dim → 1`, orthogonal init.
    pub fn new(
        config: MappoConfig,
        head: Head,
        obs_dim: usize,
        share_dim: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, MarlError> {
        config.validate()?;
        if head.outputs() == 0 || obs_dim == 0 || share_dim == 0 {
            return Err(MarlError::Config(
                "observation, state and action sizes must be at least 1".into(),
            ));
        }
        let activation = match head {
            Head::Discrete { .. } => OutputActivation::Linear,
            Head::Gaussian { .. } => OutputActivation::Tanh,
        };
        let actor = orthogonal_mlp(
            MlpSpec {
                input: obs_dim,
                shape: config.actor,
                output: head.outputs(),
                activation,
            },
            config.output_gain,
            rng,
        );
        let critic = orthogonal_mlp(
            MlpSpec {
                input: share_dim,
                shape: config.critic,
                output: 1,
                activation: OutputActivation::Linear,
            },
            1.0,
            rng,
        );
        let log_std = match head {
            Head::Gaussian { dim } => vec![config.init_std.ln() as f32; dim],
            Head::Discrete { .. } => Vec::new(),
        };
        let actor_opt = Adam::new(
            actor_params(&actor, &log_std).iter().map(Vec::len),
            config.actor_lr as f32,
        )
        .with_eps(config.adam_eps as f32);
        let critic_opt = Adam::new(critic.tensors().map(<[f32]>::len), config.critic_lr as f32)
            .with_eps(config.adam_eps as f32);
        Ok(Self {
            config,
            head,
            actor,
            critic,
            log_std,
            actor_opt,
            critic_opt,
            value_norm: ValueNorm::default(),
            updates: 0,
        })
    }

    pub fn obs_dim(&self) -> usize {
        self.actor.input_dim()
    }

    pub fn share_dim(&self) -> usize {
        self.critic.input_dim()
    }

    /// Actions and their log-probabilities for `rows` observations: sampled with `rng`, or the
    /// deterministic action (argmax / the mean) without. Discrete actions come back as indices.
    pub fn act(
        &self,
        obs: &[f32],
        rows: usize,
        ws: &mut Workspace,
        rng: Option<&mut ChaCha8Rng>,
    ) -> (Vec<f32>, Vec<f32>) {
        let k = self.head.outputs();
        let mut out = vec![0.0f32; rows * k];
        self.actor.forward_into(obs, rows, ws, &mut out);
        let mut actions = Vec::with_capacity(rows * self.head.action_cols());
        let mut logp = Vec::with_capacity(rows);
        match self.head {
            Head::Discrete { .. } => {
                let mut rng = rng;
                for logits in out.chunks_exact(k) {
                    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    let sum: f32 = logits.iter().map(|l| (l - max).exp()).sum();
                    let lse = max + sum.ln();
                    let a = match rng.as_deref_mut() {
                        Some(rng) => {
                            let u: f32 = rng.random::<f32>() * sum;
                            let mut acc = 0.0;
                            let mut pick = k - 1;
                            for (i, l) in logits.iter().enumerate() {
                                acc += (l - max).exp();
                                if u < acc {
                                    pick = i;
                                    break;
                                }
                            }
                            pick
                        }
                        None => argmax(logits),
                    };
                    actions.push(a as f32);
                    logp.push(logits[a] - lse);
                }
            }
            Head::Gaussian { dim } => {
                let std: Vec<f32> = self.log_std.iter().map(|l| l.exp()).collect();
                let mut rng = rng;
                for mean in out.chunks_exact(dim) {
                    let mut lp = 0.0f32;
                    for d in 0..dim {
                        let z: f32 = match rng.as_deref_mut() {
                            Some(rng) => StandardNormal.sample(rng),
                            None => 0.0,
                        };
                        actions.push(mean[d] + std[d] * z);
                        lp += -0.5 * z * z - self.log_std[d] - HALF_LN_2PI as f32;
                    }
                    logp.push(lp);
                }
            }
        }
        (actions, logp)
    }

    /// V(s) for `rows` centralised states, in return units (denormalised).
    pub fn values(&self, share: &[f32], rows: usize, ws: &mut Workspace) -> Vec<f32> {
        let mut v = vec![0.0f32; rows];
        self.critic.forward_into(share, rows, ws, &mut v);
        if self.config.value_norm {
            v.iter_mut()
                .for_each(|x| *x = self.value_norm.denormalise(*x));
        }
        v
    }

    /// One PPO update on `batch`: value-normaliser update, advantage normalisation, then
    /// `ppo_epochs` × `minibatches` actor and critic steps on rows drawn without replacement.
    pub fn update(
        &mut self,
        batch: &PpoBatch,
        rng: &mut ChaCha8Rng,
    ) -> Result<UpdateStats, MarlError> {
        if batch.rows == 0 {
            return Ok(UpdateStats::default());
        }
        let mut stats = UpdateStats::default();
        self.steps_on(batch, self.config.ppo_epochs, &mut stats, rng)?;
        Ok(self.finish(stats))
    }

    /// One update from an experience buffer (docs/hrl.md): `ppo_epochs` fresh batches of
    /// `batch_size` rows, each drawn without replacement from every stored row and taken in one
    /// actor and one critic step, with its advantages normalised over the batch and the value
    /// normaliser updated with its returns.
    pub fn update_from(
        &mut self,
        buffer: &Buffer,
        rng: &mut ChaCha8Rng,
    ) -> Result<UpdateStats, MarlError> {
        let mut stats = UpdateStats::default();
        for _ in 0..self.config.ppo_epochs {
            let batch = buffer.gather(&buffer.draw(self.config.batch_size, rng));
            self.steps_on(&batch, 1, &mut stats, rng)?;
        }
        Ok(self.finish(stats))
    }

    /// Means of the summed `stats`; counts the update.
    fn finish(&mut self, mut stats: UpdateStats) -> UpdateStats {
        let k = stats.steps.max(1) as f64;
        stats.policy_loss /= k;
        stats.value_loss /= k;
        stats.entropy /= k;
        stats.approx_kl /= k;
        stats.clip_fraction /= k;
        stats.actor_grad_norm /= k;
        stats.critic_grad_norm /= k;
        self.updates += 1;
        stats
    }

    /// Value-normaliser update and advantage normalisation over `batch`, then `epochs` ×
    /// `minibatches` actor and critic steps on rows drawn without replacement, summed into `stats`.
    fn steps_on(
        &mut self,
        batch: &PpoBatch,
        epochs: usize,
        stats: &mut UpdateStats,
        rng: &mut ChaCha8Rng,
    ) -> Result<(), MarlError> {
        let n = batch.rows;
        if n == 0 {
            return Ok(());
        }
        let (od, sd, ac) = (self.obs_dim(), self.share_dim(), self.head.action_cols());
        assert_eq!(batch.obs.len(), n * od, "obs is rows × obs_dim");
        assert_eq!(batch.share.len(), n * sd, "share is rows × share_dim");
        assert_eq!(
            batch.actions.len(),
            n * ac,
            "actions are rows × action_cols"
        );
        if self.config.value_norm {
            self.value_norm.update(&batch.returns);
        }
        let mut adv = batch.adv.clone();
        normalise_advantages(&mut adv);
        let targets: Vec<f32> = if self.config.value_norm {
            batch
                .returns
                .iter()
                .map(|&r| self.value_norm.normalise(r))
                .collect()
        } else {
            batch.returns.clone()
        };
        let actor_net = Network::from_mlp(&self.actor)?;
        let critic_net = Network::from_mlp(&self.critic)?;
        let log_std = Var::from_slice(
            if self.log_std.is_empty() {
                &[0.0f32][..]
            } else {
                &self.log_std
            },
            (1, self.log_std.len().max(1)),
            &Device::Cpu,
        )?;
        let mut order: Vec<usize> = (0..n).collect();
        let chunk = n.div_ceil(self.config.minibatches);
        for _ in 0..epochs {
            order.shuffle(rng);
            for part in order.chunks(chunk) {
                let idx = &part[..part.len().min(self.config.batch_size)];
                let gather = |src: &[f32], w: usize| -> Vec<f32> {
                    idx.iter()
                        .flat_map(|&i| src[i * w..(i + 1) * w].iter().copied())
                        .collect()
                };
                let m = idx.len();
                let obs = with_ones(&gather(&batch.obs, od), m, od)?;
                let share = with_ones(&gather(&batch.share, sd), m, sd)?;
                let actions = gather(&batch.actions, ac);
                let logp_old = Tensor::from_vec(gather(&batch.logp, 1), m, &Device::Cpu)?;
                let adv_t = Tensor::from_vec(gather(&adv, 1), m, &Device::Cpu)?;
                let target = Tensor::from_vec(gather(&targets, 1), m, &Device::Cpu)?;

                // Actor.
                let out = actor_net.forward(&obs)?;
                let (logp, entropy) = self.log_prob(&out, &actions, m, &log_std)?;
                let policy_loss = clipped_surrogate(&logp, &logp_old, &adv_t, self.config.clip)?;
                let loss = (&policy_loss - (&entropy * self.config.entropy_coef)?)?;
                let grads = loss.backward()?;
                let mut g = actor_net.gradients(&grads)?;
                if let Head::Gaussian { .. } = self.head {
                    let gl = grads
                        .get(log_std.as_tensor())
                        .map(|t| t.flatten_all().and_then(|t| t.to_vec1::<f32>()))
                        .transpose()?
                        .unwrap_or_else(|| vec![0.0; self.log_std.len()]);
                    g.push(gl);
                }
                stats.actor_grad_norm += clip_grad_norm(&mut g, self.config.max_grad_norm);
                {
                    let Self {
                        actor,
                        log_std: ls,
                        actor_opt,
                        ..
                    } = self;
                    let params = actor
                        .tensors_mut()
                        .chain((!ls.is_empty()).then_some(ls.as_mut_slice()));
                    actor_opt.step_tensors(params, &g);
                }
                actor_net.load(&self.actor)?;
                if !self.log_std.is_empty() {
                    log_std.set(&Tensor::from_slice(
                        &self.log_std,
                        (1, self.log_std.len()),
                        &Device::Cpu,
                    )?)?;
                }
                let ratio = (&logp.detach() - &logp_old)?.exp()?.to_vec1::<f32>()?;
                stats.approx_kl += ratio
                    .iter()
                    .map(|&r| f64::from(r - 1.0 - r.ln()))
                    .sum::<f64>()
                    / m as f64;
                stats.clip_fraction += ratio
                    .iter()
                    .filter(|r| (**r - 1.0).abs() > self.config.clip as f32)
                    .count() as f64
                    / m as f64;

                // Critic.
                let v = critic_net.forward(&share)?.squeeze(1)?;
                let value_loss = (huber(&(&target - &v)?, self.config.huber_delta)?
                    * self.config.value_loss_coef)?;
                let grads = value_loss.backward()?;
                let mut g = critic_net.gradients(&grads)?;
                stats.critic_grad_norm += clip_grad_norm(&mut g, self.config.max_grad_norm);
                self.critic_opt.step_tensors(self.critic.tensors_mut(), &g);
                critic_net.load(&self.critic)?;

                stats.policy_loss += f64::from(scalar(&policy_loss)?);
                stats.value_loss += f64::from(scalar(&value_loss)?);
                stats.entropy += f64::from(scalar(&entropy)?);
                stats.steps += 1;
            }
        }
        Ok(())
    }

    /// Differentiable log π(a | o) per row and the mean entropy, from the actor's outputs.
    fn log_prob(
        &self,
        out: &Tensor,
        actions: &[f32],
        m: usize,
        log_std: &Var,
    ) -> Result<(Tensor, Tensor), MarlError> {
        match self.head {
            Head::Discrete { actions: k } => {
                let max = out.max_keepdim(1)?.detach();
                let shifted = out.broadcast_sub(&max)?;
                let lse = shifted.exp()?.sum_keepdim(1)?.log()?;
                let logp_all = shifted.broadcast_sub(&lse)?;
                let idx: Vec<u32> = actions
                    .iter()
                    .map(|&a| (a as usize).min(k - 1) as u32)
                    .collect();
                let idx = Tensor::from_vec(idx, (m, 1), &Device::Cpu)?;
                let logp = logp_all.gather(&idx, 1)?.squeeze(1)?;
                let entropy = (logp_all.exp()? * &logp_all)?.sum(1)?.neg()?.mean_all()?;
                Ok((logp, entropy))
            }
            Head::Gaussian { dim } => {
                let a = matrix(actions, m, dim)?;
                let ls = log_std.as_tensor();
                let z = a.broadcast_sub(out)?.broadcast_div(&ls.exp()?)?;
                let logp = z
                    .sqr()?
                    .affine(-0.5, -HALF_LN_2PI)?
                    .broadcast_sub(ls)?
                    .sum(1)?;
                let entropy = ls.affine(1.0, 0.5 + HALF_LN_2PI)?.sum_all()?;
                Ok((logp, entropy))
            }
        }
    }

    /// The deterministic actor as a plain network (Gaussian: the tanh mean, a skill's actor).
    pub fn deterministic_actor(&self) -> &Mlp {
        &self.actor
    }

    /// Serialises the whole learner (networks, log σ, Adam moments, value normaliser, config)
    /// with `meta` (free-form JSON) to safetensors bytes.
    pub fn to_bytes(&self, meta: &serde_json::Value) -> Result<Vec<u8>, MarlError> {
        let mut tensors: Vec<(String, Vec<u8>, usize)> = Vec::new();
        let mut push = |name: String, v: &[f32]| {
            tensors.push((
                name,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                v.len(),
            ));
        };
        for (net, mlp) in [("actor", &self.actor), ("critic", &self.critic)] {
            for (i, t) in mlp.tensors().enumerate() {
                push(format!("{net}.{i}"), t);
            }
        }
        push("log_std".into(), &self.log_std);
        for (name, opt) in [
            ("actor_opt", &self.actor_opt),
            ("critic_opt", &self.critic_opt),
        ] {
            for (i, t) in opt.m.iter().enumerate() {
                push(format!("{name}.m.{i}"), t);
            }
            for (i, t) in opt.v.iter().enumerate() {
                push(format!("{name}.v.{i}"), t);
            }
        }
        let state = CheckpointMeta {
            config: self.config,
            head: self.head,
            obs_dim: self.obs_dim(),
            share_dim: self.share_dim(),
            value_norm: self.value_norm,
            updates: self.updates,
            actor_opt_step: self.actor_opt.steps(),
            critic_opt_step: self.critic_opt.steps(),
        };
        let metadata = HashMap::from([
            ("format".to_string(), CHECKPOINT_FORMAT.to_string()),
            (
                "state".to_string(),
                serde_json::to_string(&state).expect("serialises"),
            ),
            ("meta".to_string(), meta.to_string()),
        ]);
        let views = tensors
            .iter()
            .map(|(name, data, len)| {
                Ok((name.clone(), TensorView::new(Dtype::F32, vec![*len], data)?))
            })
            .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()?;
        Ok(safetensors::serialize(views, Some(metadata))?)
    }

    /// Parses [`Mappo::to_bytes`] output; returns the learner and its `meta`.
    pub fn from_bytes(bytes: &[u8]) -> Result<(Self, serde_json::Value), MarlError> {
        let bad = |m: String| MarlError::Format(m);
        let st = SafeTensors::deserialize(bytes)?;
        let (_, header) = SafeTensors::read_metadata(bytes)?;
        let md = header.metadata().clone().unwrap_or_default();
        if md.get("format").map(String::as_str) != Some(CHECKPOINT_FORMAT) {
            return Err(bad(format!("not a {CHECKPOINT_FORMAT} checkpoint")));
        }
        let state: CheckpointMeta = serde_json::from_str(md.get("state").map_or("", |s| s))
            .map_err(|e| bad(format!("checkpoint state: {e}")))?;
        let meta = md
            .get("meta")
            .and_then(|m| serde_json::from_str(m).ok())
            .unwrap_or(serde_json::Value::Null);
        let read = |name: &str, len: usize| -> Result<Vec<f32>, MarlError> {
            let view = st
                .tensor(name)
                .map_err(|_| bad(format!("missing tensor `{name}`")))?;
            if view.dtype() != Dtype::F32 || view.shape() != [len] {
                return Err(bad(format!("tensor `{name}` is not F32 [{len}]")));
            }
            let v: Vec<f32> = view
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            if v.iter().any(|x| !x.is_finite()) {
                return Err(bad(format!("tensor `{name}` has a non-finite value")));
            }
            Ok(v)
        };
        let mut fresh = Mappo::new(
            state.config,
            state.head,
            state.obs_dim,
            state.share_dim,
            &mut rand::SeedableRng::seed_from_u64(0),
        )?;
        for (net, mlp) in [("actor", &mut fresh.actor), ("critic", &mut fresh.critic)] {
            for (i, t) in mlp.tensors_mut().enumerate() {
                t.copy_from_slice(&read(&format!("{net}.{i}"), t.len())?);
            }
        }
        fresh.log_std = read("log_std", fresh.log_std.len())?;
        for (name, opt, step) in [
            ("actor_opt", &mut fresh.actor_opt, state.actor_opt_step),
            ("critic_opt", &mut fresh.critic_opt, state.critic_opt_step),
        ] {
            for (i, t) in opt.m.iter_mut().enumerate() {
                *t = read(&format!("{name}.m.{i}"), t.len())?;
            }
            for (i, t) in opt.v.iter_mut().enumerate() {
                *t = read(&format!("{name}.v.{i}"), t.len())?;
            }
            opt.set_steps(step);
        }
        fresh.value_norm = state.value_norm;
        fresh.updates = state.updates;
        Ok((fresh, meta))
    }

    pub fn save(&self, path: &Path, meta: &serde_json::Value) -> Result<(), MarlError> {
        std::fs::write(path, self.to_bytes(meta)?).map_err(|e| MarlError::io(path, e))
    }

    pub fn load(path: &Path) -> Result<(Self, serde_json::Value), MarlError> {
        Self::from_bytes(&std::fs::read(path).map_err(|e| MarlError::io(path, e))?)
    }
}

#[derive(Serialize, Deserialize)]
struct CheckpointMeta {
    config: MappoConfig,
    head: Head,
    obs_dim: usize,
    share_dim: usize,
    value_norm: ValueNorm,
    updates: u64,
    actor_opt_step: u64,
    critic_opt_step: u64,
}

/// Index of the largest value (the first on ties).
pub fn argmax(values: &[f32]) -> usize {
    values
        .iter()
        .enumerate()
        .fold((0, f32::NEG_INFINITY), |(bi, bv), (i, &v)| {
            if v > bv {
                (i, v)
            } else {
                (bi, bv)
            }
        })
        .0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::NetShape;
    use rand::SeedableRng;

    fn small(head: Head) -> Mappo {
        let mut cfg = MappoConfig::high_level();
        cfg.actor = NetShape {
            hidden: 16,
            layers: 2,
        };
        cfg.critic = cfg.actor;
        cfg.output_gain = 0.01;
        Mappo::new(cfg, head, 3, 4, &mut ChaCha8Rng::seed_from_u64(2)).unwrap()
    }

    #[test]
    fn log_probs_of_acting_match_the_differentiable_ones() {
        for head in [Head::Discrete { actions: 4 }, Head::Gaussian { dim: 2 }] {
            let m = small(head);
            let obs: Vec<f32> = (0..5 * 3).map(|i| (i as f32 * 0.3).sin()).collect();
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let (a, lp) = m.act(&obs, 5, &mut Workspace::default(), Some(&mut rng));
            let net = Network::from_mlp(&m.actor).unwrap();
            let out = net.forward(&with_ones(&obs, 5, 3).unwrap()).unwrap();
            let ls = Var::from_slice(
                if m.log_std.is_empty() {
                    &[0.0f32][..]
                } else {
                    &m.log_std
                },
                (1, m.log_std.len().max(1)),
                &Device::Cpu,
            )
            .unwrap();
            let (logp, _) = m.log_prob(&out, &a, 5, &ls).unwrap();
            for (x, y) in logp.to_vec1::<f32>().unwrap().iter().zip(&lp) {
                assert!((x - y).abs() < 1e-4, "{head:?}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn gaussian_entropy_and_uniform_discrete_entropy() {
        // Near-zero output gain: logits ≈ 0, so the discrete entropy is ≈ ln 4; the Gaussian
        // entropy is Σ (log σ + ½ + ½ ln 2π) with σ = 0.5 per dimension.
        let d = small(Head::Discrete { actions: 4 });
        let g = small(Head::Gaussian { dim: 2 });
        let obs = [0.1f32, -0.2, 0.3];
        for (m, want) in [
            (&d, 4.0f64.ln()),
            (&g, 2.0 * (0.5f64.ln() + 0.5 + HALF_LN_2PI)),
        ] {
            let net = Network::from_mlp(&m.actor).unwrap();
            let out = net.forward(&with_ones(&obs, 1, 3).unwrap()).unwrap();
            let ls = Var::from_slice(
                if m.log_std.is_empty() {
                    &[0.0f32][..]
                } else {
                    &m.log_std
                },
                (1, m.log_std.len().max(1)),
                &Device::Cpu,
            )
            .unwrap();
            let acts = vec![0.0f32; m.head.action_cols()];
            let (_, h) = m.log_prob(&out, &acts, 1, &ls).unwrap();
            let h = f64::from(h.to_scalar::<f32>().unwrap());
            assert!((h - want).abs() < 1e-3, "{h} vs {want}");
        }
    }

    #[test]
    fn checkpoint_round_trips_bit_exactly() {
        let mut m = small(Head::Gaussian { dim: 2 });
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let batch = PpoBatch {
            rows: 4,
            obs: (0..12).map(|i| i as f32 * 0.1).collect(),
            share: (0..16).map(|i| i as f32 * -0.05).collect(),
            actions: vec![0.1, -0.2, 0.3, 0.0, -0.5, 0.5, 0.9, -0.9],
            logp: vec![-1.0; 4],
            adv: vec![1.0, -1.0, 0.5, 0.0],
            returns: vec![1.0, 2.0, 3.0, 4.0],
        };
        m.update(&batch, &mut rng).unwrap();
        let meta = serde_json::json!({"episodes": 3});
        let (back, meta_back) = Mappo::from_bytes(&m.to_bytes(&meta).unwrap()).unwrap();
        assert_eq!(back, m);
        assert_eq!(meta_back, meta);
        assert!(Mappo::from_bytes(b"nonsense").is_err());
    }
}
