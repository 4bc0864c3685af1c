//! local-MADDPG for one homogeneous learning group (docs/training.md#local-maddpg): actor μ(o_i), local
//! critic Q(o_i, a_i), their targets and optimisers, and one update on a sampled minibatch.

use candle_core::Tensor;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skillgraph_nn::backprop::{self, Tape};
use skillgraph_nn::optim::{clip_grad_norm, Adam};

use crate::buffer::Batch;
use crate::mlp::{Mlp, MlpSpec, NetShape, OutputActivation, Workspace};
use crate::network::{matrix, scalar, with_ones, Network};
use crate::MarlError;

/// Discount γ (paper table, docs/training.md#local-maddpg; the reference's 0.95 is not used).
pub const PAPER_GAMMA: f64 = 0.99;
/// Soft target update rate τ (docs/training.md#local-maddpg).
pub const PAPER_TAU: f64 = 0.01;
/// Actor learning rate (docs/training.md#local-maddpg).
pub const PAPER_LR_ACTOR: f64 = 1e-4;
/// Critic learning rate (docs/training.md#local-maddpg).
pub const PAPER_LR_CRITIC: f64 = 1e-3;
/// Minibatch size (docs/training.md#local-maddpg).
pub const PAPER_BATCH: usize = 512;
/// Flocking networks: 64 × 3 hidden layers (docs/training.md#local-maddpg).
pub const FLOCKING_NET: NetShape = NetShape {
    hidden: 64,
    layers: 3,
};
/// Adversarial networks per the paper table: 128 × 2 (docs/training.md#local-maddpg).
pub const ADVERSARIAL_NET: NetShape = NetShape {
    hidden: 128,
    layers: 2,
};
/// Adversarial networks of the reference code: 256 × 3 (docs/training.md#local-maddpg).
pub const REFERENCE_ADVERSARIAL_NET: NetShape = NetShape {
    hidden: 256,
    layers: 3,
};

/// Learner hyper-parameters (defaults: the paper table, docs/training.md#local-maddpg).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MaddpgConfig {
    pub actor: NetShape,
    pub critic: NetShape,
    pub gamma: f64,
    pub tau: f64,
    pub lr_actor: f64,
    pub lr_critic: f64,
    pub batch_size: usize,
    pub max_grad_norm: Option<f64>,
    /// How gradients are computed (same mathematics; not part of a skill's training key).
    #[serde(skip)]
    pub gradient_engine: GradientEngine,
}

/// The gradient computation of an update: candle autograd or the hand-written backward pass of
/// [`skillgraph_nn::backprop`] on gemm. Measured side by side by `skillgraph bench marl`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GradientEngine {
    Candle,
    /// Default: faster (docs/library.md "Speed").
    #[default]
    Manual,
}

impl MaddpgConfig {
    /// Paper settings with the given network shape for both actor and critic.
    pub fn paper(net: NetShape) -> Self {
        Self {
            actor: net,
            critic: net,
            gamma: PAPER_GAMMA,
            tau: PAPER_TAU,
            lr_actor: PAPER_LR_ACTOR,
            lr_critic: PAPER_LR_CRITIC,
            batch_size: PAPER_BATCH,
            max_grad_norm: None,
            gradient_engine: GradientEngine::default(),
        }
    }

    pub fn actor_spec(&self, obs_dim: usize, act_dim: usize) -> MlpSpec {
        MlpSpec {
            input: obs_dim,
            shape: self.actor,
            output: act_dim,
            activation: OutputActivation::Tanh,
        }
    }

    pub fn critic_spec(&self, obs_dim: usize, act_dim: usize) -> MlpSpec {
        MlpSpec {
            input: obs_dim + act_dim,
            shape: self.critic,
            output: 1,
            activation: OutputActivation::Linear,
        }
    }
}

/// Losses of one update iteration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateStats {
    pub critic_loss: f32,
    pub actor_loss: f32,
}

/// Everything a trainer checkpoints: master networks, targets and both optimiser states.
#[derive(Debug, Clone)]
pub struct LearnerState {
    pub actor: Mlp,
    pub critic: Mlp,
    pub target_actor: Mlp,
    pub target_critic: Mlp,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
}

impl LearnerState {
    /// Fresh networks (PyTorch init from `rng`), hard-copied targets, zero Adam moments (docs/training.md#local-maddpg).
    pub fn init(
        obs_dim: usize,
        act_dim: usize,
        config: &MaddpgConfig,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let actor = Mlp::init(config.actor_spec(obs_dim, act_dim), rng);
        let critic = Mlp::init(config.critic_spec(obs_dim, act_dim), rng);
        Self::from_networks(actor, critic, config)
    }

    /// Starts from given networks: targets are copies, optimisers fresh (fine-tuning, docs/training.md#fine-tuning-refine).
    pub fn from_networks(actor: Mlp, critic: Mlp, config: &MaddpgConfig) -> Self {
        let lens = |net: &Mlp| net.tensors().map(<[f32]>::len).collect::<Vec<_>>();
        let actor_opt = Adam::new(lens(&actor), config.lr_actor as f32);
        let critic_opt = Adam::new(lens(&critic), config.lr_critic as f32);
        Self {
            target_actor: actor.clone(),
            target_critic: critic.clone(),
            actor,
            critic,
            actor_opt,
            critic_opt,
        }
    }
}

/// One Adam step on `net` by `grads` (in [`Mlp::tensors`] order), clipped first to a global norm
/// of `max_grad_norm` when set.
fn descend(opt: &mut Adam, net: &mut Mlp, grads: &mut [Vec<f32>], max_grad_norm: Option<f64>) {
    if let Some(max_norm) = max_grad_norm {
        clip_grad_norm(grads, max_norm);
    }
    opt.step_tensors(net.tensors_mut(), grads);
}

/// One learning group's local-MADDPG learner.
pub struct LocalMaddpg {
    config: MaddpgConfig,
    state: LearnerState,
    actor_net: Network,
    critic_net: Network,
    ws: Workspace,
    obs_act: Vec<f32>,
    next_act: Vec<f32>,
    next_q: Vec<f32>,
    tape_actor: Tape,
    tape_critic: Tape,
    actor_grads: Vec<Vec<f32>>,
    critic_grads: Vec<Vec<f32>>,
    d_out: Vec<f32>,
    d_in: Vec<f32>,
}

impl LocalMaddpg {
    pub fn new(config: MaddpgConfig, state: LearnerState) -> Result<Self, MarlError> {
        let actor_net = Network::from_mlp(&state.actor)?;
        let critic_net = Network::from_mlp(&state.critic)?;
        let grads = |net: &Mlp| vec![Vec::new(); 2 * net.layers().len()];
        let (actor_grads, critic_grads) = (grads(&state.actor), grads(&state.critic));
        Ok(Self {
            config,
            state,
            actor_net,
            critic_net,
            ws: Workspace::default(),
            obs_act: Vec::new(),
            next_act: Vec::new(),
            next_q: Vec::new(),
            tape_actor: Tape::default(),
            tape_critic: Tape::default(),
            actor_grads,
            critic_grads,
            d_out: Vec::new(),
            d_in: Vec::new(),
        })
    }

    /// Selects the gradient engine (tests and benchmarks compare them).
    pub fn set_gradient_engine(&mut self, engine: GradientEngine) -> Result<(), MarlError> {
        self.config.gradient_engine = engine;
        // The candle mirrors follow the master weights again.
        self.actor_net.load(&self.state.actor)?;
        self.critic_net.load(&self.state.critic)?;
        Ok(())
    }

    pub fn config(&self) -> &MaddpgConfig {
        &self.config
    }

    /// The current actor μ (master weights).
    pub fn actor(&self) -> &Mlp {
        &self.state.actor
    }

    pub fn critic(&self) -> &Mlp {
        &self.state.critic
    }

    pub fn state(&self) -> &LearnerState {
        &self.state
    }

    fn obs_dim(&self) -> usize {
        self.state.actor.input_dim()
    }

    fn act_dim(&self) -> usize {
        self.state.actor.output_dim()
    }

    /// y = r + γ·Q′(o′, μ′(o′))·(1 − d), computed without any gradient (docs/training.md#local-maddpg).
    pub fn td_targets(&mut self, batch: &Batch) -> Vec<f32> {
        let (n, od, ad) = (batch.size, self.obs_dim(), self.act_dim());
        self.next_act.resize(n * ad, 0.0);
        self.state
            .target_actor
            .forward_into(&batch.next_obs, n, &mut self.ws, &mut self.next_act);
        interleave(&batch.next_obs, od, &self.next_act, ad, &mut self.obs_act);
        self.next_q.resize(n, 0.0);
        self.state
            .target_critic
            .forward_into(&self.obs_act, n, &mut self.ws, &mut self.next_q);
        let gamma = self.config.gamma as f32;
        (0..n)
            .map(|i| batch.rew[i] + gamma * self.next_q[i] * (1.0 - batch.done[i]))
            .collect()
    }

    /// Mean squared TD error of the critic on `batch`, L_Q without a step.
    pub fn td_error(&mut self, batch: &Batch) -> f32 {
        let y = self.td_targets(batch);
        let (n, od, ad) = (batch.size, self.obs_dim(), self.act_dim());
        interleave(&batch.obs, od, &batch.act, ad, &mut self.obs_act);
        let q = self.state.critic.forward(&self.obs_act, n);
        q.iter()
            .zip(&y)
            .map(|(q, y)| (q - y) * (q - y))
            .sum::<f32>()
            / n as f32
    }

    /// One Adam step on L_Q = mean (Q(o, a) − y)²; returns the loss before the step.
    pub fn critic_step(&mut self, batch: &Batch) -> Result<f32, MarlError> {
        if self.config.gradient_engine == GradientEngine::Manual {
            return Ok(self.critic_step_manual(batch));
        }
        let y = self.td_targets(batch);
        let (n, od, ad) = (batch.size, self.obs_dim(), self.act_dim());
        interleave(&batch.obs, od, &batch.act, ad, &mut self.obs_act);
        let q = self
            .critic_net
            .forward(&with_ones(&self.obs_act, n, od + ad)?)?;
        let y = matrix(&y, n, 1)?;
        let loss = q.sub(&y)?.sqr()?.mean_all()?;
        let mut grads = self.critic_net.gradients(&loss.backward()?)?;
        descend(
            &mut self.state.critic_opt,
            &mut self.state.critic,
            &mut grads,
            self.config.max_grad_norm,
        );
        self.critic_net.load(&self.state.critic)?;
        scalar(&loss)
    }

    fn critic_step_manual(&mut self, batch: &Batch) -> f32 {
        let y = self.td_targets(batch);
        let (n, od, ad) = (batch.size, self.obs_dim(), self.act_dim());
        interleave(&batch.obs, od, &batch.act, ad, &mut self.obs_act);
        let critic = self.state.critic.network();
        let q = backprop::forward(critic, &self.obs_act, n, &mut self.tape_critic);
        let scale = 2.0 / n as f32;
        self.d_out.clear();
        let mut loss = 0.0f32;
        for (q, y) in q.iter().zip(&y) {
            loss += (q - y) * (q - y);
            self.d_out.push(scale * (q - y));
        }
        backprop::backward(
            critic,
            &mut self.tape_critic,
            &self.d_out,
            Some(self.critic_grads.as_mut_slice()),
            None,
        );
        descend(
            &mut self.state.critic_opt,
            &mut self.state.critic,
            &mut self.critic_grads,
            self.config.max_grad_norm,
        );
        loss / n as f32
    }

    fn actor_step_manual(&mut self, batch: &Batch) -> f32 {
        let (n, od, ad) = (batch.size, self.obs_dim(), self.act_dim());
        let (actor, critic) = (self.state.actor.network(), self.state.critic.network());
        let mu = backprop::forward(actor, &batch.obs, n, &mut self.tape_actor);
        interleave(&batch.obs, od, mu, ad, &mut self.obs_act);
        let q = backprop::forward(critic, &self.obs_act, n, &mut self.tape_critic);
        let loss = -q.iter().sum::<f32>() / n as f32;
        self.d_out.clear();
        self.d_out.resize(n, -1.0 / n as f32);
        backprop::backward::<[Vec<f32>]>(
            critic,
            &mut self.tape_critic,
            &self.d_out,
            None,
            Some(&mut self.d_in),
        );
        // dL/dμ: the action columns of dL/d[o, a].
        self.d_out.clear();
        for row in self.d_in.chunks_exact(od + ad) {
            self.d_out.extend_from_slice(&row[od..]);
        }
        backprop::backward(
            actor,
            &mut self.tape_actor,
            &self.d_out,
            Some(self.actor_grads.as_mut_slice()),
            None,
        );
        descend(
            &mut self.state.actor_opt,
            &mut self.state.actor,
            &mut self.actor_grads,
            self.config.max_grad_norm,
        );
        loss
    }

    /// One Adam step on L_μ = −mean Q(o, μ(o)) through the just-updated critic (docs/training.md#local-maddpg).
    pub fn actor_step(&mut self, batch: &Batch) -> Result<f32, MarlError> {
        if self.config.gradient_engine == GradientEngine::Manual {
            return Ok(self.actor_step_manual(batch));
        }
        let (n, od) = (batch.size, self.obs_dim());
        let obs_ones = with_ones(&batch.obs, n, od)?;
        let mu = self.actor_net.forward(&obs_ones)?;
        let ones = obs_ones.narrow(1, od, 1)?;
        let critic_in = Tensor::cat(&[&obs_ones.narrow(1, 0, od)?, &mu, &ones], 1)?;
        let q = self.critic_net.forward_frozen(&critic_in)?;
        let loss = q.mean_all()?.neg()?;
        let mut grads = self.actor_net.gradients(&loss.backward()?)?;
        descend(
            &mut self.state.actor_opt,
            &mut self.state.actor,
            &mut grads,
            self.config.max_grad_norm,
        );
        self.actor_net.load(&self.state.actor)?;
        scalar(&loss)
    }

    /// One behaviour-cloning step with optimiser `opt`: L = mean over the `n` rows of
    /// ‖μ(o) − a*‖² towards demonstrated actions `target` (n × act_dim); returns the loss
    /// before the step. The target actor is left alone ([`LocalMaddpg::sync_target_actor`]).
    pub fn imitation_step(
        &mut self,
        obs: &[f32],
        target: &[f32],
        n: usize,
        opt: &mut Adam,
    ) -> Result<f32, MarlError> {
        let (od, ad) = (self.obs_dim(), self.act_dim());
        if obs.len() != n * od || target.len() != n * ad {
            return Err(MarlError::Config(format!(
                "imitation batch: {n} rows need {} observations and {} actions, got {} and {}",
                n * od,
                n * ad,
                obs.len(),
                target.len()
            )));
        }
        self.actor_net.load(&self.state.actor)?;
        let mu = self.actor_net.forward(&with_ones(obs, n, od)?)?;
        let loss = mu.sub(&matrix(target, n, ad)?)?.sqr()?.mean_all()?;
        let mut grads = self.actor_net.gradients(&loss.backward()?)?;
        descend(opt, &mut self.state.actor, &mut grads, None);
        self.actor_net.load(&self.state.actor)?;
        scalar(&loss)
    }

    /// θ′_μ ← θ_μ (after behaviour cloning).
    pub fn sync_target_actor(&mut self) {
        self.state.target_actor = self.state.actor.clone();
    }

    /// θ′ ← (1 − τ)·θ′ + τ·θ for both targets.
    pub fn soft_update_targets(&mut self) {
        let tau = self.config.tau as f32;
        self.state
            .target_actor
            .soft_update_from(&self.state.actor, tau);
        self.state
            .target_critic
            .soft_update_from(&self.state.critic, tau);
    }

    /// One update iteration: critic step, actor step, soft update (docs/training.md#local-maddpg cadence).
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats, MarlError> {
        let critic_loss = self.critic_step(batch)?;
        let actor_loss = self.actor_step(batch)?;
        self.soft_update_targets();
        Ok(UpdateStats {
            critic_loss,
            actor_loss,
        })
    }

    /// Critic warm-up iteration for an actor-only base skill (docs/training.md#fine-tuning-refine): critic step, soft update.
    pub fn update_critic_only(&mut self, batch: &Batch) -> Result<UpdateStats, MarlError> {
        let critic_loss = self.critic_step(batch)?;
        self.soft_update_targets();
        Ok(UpdateStats {
            critic_loss,
            actor_loss: 0.0,
        })
    }
}

/// Row-wise concatenation `[a_i, b_i]` of two row-major matrices into `out`.
fn interleave(a: &[f32], a_cols: usize, b: &[f32], b_cols: usize, out: &mut Vec<f32>) {
    out.clear();
    for (ra, rb) in a.chunks_exact(a_cols).zip(b.chunks_exact(b_cols)) {
        out.extend_from_slice(ra);
        out.extend_from_slice(rb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::buffer::ReplayBuffer;
    use rand::{Rng, SeedableRng};

    const OBS: usize = 4;
    const ACT: usize = 2;

    fn tiny_config() -> MaddpgConfig {
        MaddpgConfig {
            batch_size: 32,
            ..MaddpgConfig::paper(NetShape {
                hidden: 8,
                layers: 2,
            })
        }
    }

    fn learner(seed: u64) -> LocalMaddpg {
        let config = tiny_config();
        let state = LearnerState::init(OBS, ACT, &config, &mut ChaCha8Rng::seed_from_u64(seed));
        LocalMaddpg::new(config, state).unwrap()
    }

    /// Both gradient engines take the same steps (up to f32 rounding).
    #[test]
    fn manual_and_candle_updates_agree() {
        let batch = random_batch(&mut ChaCha8Rng::seed_from_u64(21), 32);
        let mut a = learner(20);
        let mut b = learner(20);
        a.set_gradient_engine(GradientEngine::Manual).unwrap();
        b.set_gradient_engine(GradientEngine::Candle).unwrap();
        for _ in 0..3 {
            let (sa, sb) = (a.update(&batch).unwrap(), b.update(&batch).unwrap());
            assert!((sa.critic_loss - sb.critic_loss).abs() < 1e-4 * (1.0 + sb.critic_loss.abs()));
            assert!((sa.actor_loss - sb.actor_loss).abs() < 1e-4 * (1.0 + sb.actor_loss.abs()));
        }
        for (x, y) in a
            .state
            .actor
            .tensors()
            .chain(a.state.critic.tensors())
            .zip(b.state.actor.tensors().chain(b.state.critic.tensors()))
        {
            for (x, y) in x.iter().zip(y) {
                assert!((x - y).abs() < 1e-4, "{x} vs {y}");
            }
        }
    }

    fn random_batch(rng: &mut ChaCha8Rng, size: usize) -> Batch {
        let mut buf = ReplayBuffer::new(size, OBS, ACT);
        for _ in 0..size {
            let o: Vec<f32> = (0..OBS).map(|_| rng.random_range(-1.0..1.0)).collect();
            let a: Vec<f32> = (0..ACT).map(|_| rng.random_range(-1.0..1.0)).collect();
            let o2: Vec<f32> = (0..OBS).map(|_| rng.random_range(-1.0..1.0)).collect();
            buf.push(&o, &a, o[0] - a[1], &o2, rng.random_bool(0.1));
        }
        buf.sample(size, rng)
    }

    #[test]
    fn targets_start_as_hard_copies() {
        let l = learner(1);
        assert_eq!(l.state.target_actor, l.state.actor);
        assert_eq!(l.state.target_critic, l.state.critic);
    }

    #[test]
    fn td_target_is_reward_plus_discounted_target_value_unless_done() {
        let mut l = learner(2);
        let batch = random_batch(&mut ChaCha8Rng::seed_from_u64(3), 16);
        let y = l.td_targets(&batch);
        for (i, (o2, y)) in batch.next_obs.chunks_exact(OBS).zip(&y).enumerate() {
            let a2 = l.state.target_actor.forward(o2, 1);
            let q2 = l.state.target_critic.forward(&[o2, &a2].concat(), 1)[0];
            let want = batch.rew[i] + 0.99 * q2 * (1.0 - batch.done[i]);
            assert!((y - want).abs() < 1e-5);
        }
    }

    #[test]
    fn update_soft_updates_targets_towards_new_weights() {
        let mut l = learner(4);
        let batch = random_batch(&mut ChaCha8Rng::seed_from_u64(5), 32);
        let old_target = l.state.target_critic.clone();
        l.update(&batch).unwrap();
        let new = &l.state.critic;
        for ((t, o), s) in l
            .state
            .target_critic
            .tensors()
            .zip(old_target.tensors())
            .zip(new.tensors())
        {
            for ((t, o), s) in t.iter().zip(o).zip(s) {
                assert!((t - (0.99 * o + 0.01 * s)).abs() < 1e-6);
            }
        }
        assert_ne!(
            l.state.target_actor, l.state.actor,
            "actor moved, its target only by τ"
        );
    }

    #[test]
    fn one_critic_step_lowers_td_error_on_a_fixed_batch() {
        let mut l = learner(6);
        let batch = random_batch(&mut ChaCha8Rng::seed_from_u64(7), 64);
        let before = l.td_error(&batch);
        let loss = l.critic_step(&batch).unwrap();
        assert!(
            (loss - before).abs() < 1e-4 * before.max(1.0),
            "step reports the pre-step loss"
        );
        let after = l.td_error(&batch);
        assert!(after < before, "{after} !< {before}");
    }

    #[test]
    fn actor_step_raises_critic_value_of_its_actions() {
        let mut l = learner(8);
        let batch = random_batch(&mut ChaCha8Rng::seed_from_u64(9), 64);
        let value = |l: &LocalMaddpg| {
            let a = l.state.actor.forward(&batch.obs, batch.size);
            let mut x = Vec::new();
            interleave(&batch.obs, OBS, &a, ACT, &mut x);
            l.state.critic.forward(&x, batch.size).iter().sum::<f32>()
        };
        let before = value(&l);
        for _ in 0..5 {
            l.actor_step(&batch).unwrap();
        }
        assert!(value(&l) > before);
    }

    /// Central finite difference of `loss` for every parameter of `net`, against `grads`.
    fn assert_matches_finite_differences(
        net: &Mlp,
        grads: &[Vec<f32>],
        loss: impl Fn(&Mlp) -> f64,
    ) {
        for (t, g) in grads.iter().enumerate() {
            for (j, &analytic) in g.iter().enumerate() {
                let shifted = |h: f32| {
                    let mut m = net.clone();
                    m.tensors_mut().nth(t).unwrap()[j] += h;
                    loss(&m)
                };
                let h = 2e-3;
                let numeric = (shifted(h) - shifted(-h)) / (2.0 * f64::from(h));
                let tol = 2e-3 + 2e-2 * numeric.abs();
                assert!(
                    (numeric - f64::from(analytic)).abs() < tol,
                    "tensor {t}[{j}]: {numeric} vs {analytic}"
                );
            }
        }
    }

    #[test]
    fn critic_and_actor_gradients_match_finite_differences() {
        let mut l = learner(10);
        let batch = random_batch(&mut ChaCha8Rng::seed_from_u64(11), 8);
        let y = l.td_targets(&batch);
        let mut sa = Vec::new();
        interleave(&batch.obs, OBS, &batch.act, ACT, &mut sa);
        let critic_loss = |critic: &Mlp| {
            let q = critic.forward(&sa, batch.size);
            q.iter()
                .zip(&y)
                .map(|(q, y)| f64::from(q - y).powi(2))
                .sum::<f64>()
                / batch.size as f64
        };
        let q = l
            .critic_net
            .forward(&with_ones(&sa, batch.size, OBS + ACT).unwrap())
            .unwrap();
        let loss = q
            .sub(&matrix(&y, batch.size, 1).unwrap())
            .unwrap()
            .sqr()
            .unwrap()
            .mean_all()
            .unwrap();
        let grads = l.critic_net.gradients(&loss.backward().unwrap()).unwrap();
        assert_matches_finite_differences(&l.state.critic, &grads, critic_loss);

        let critic = l.state.critic.clone();
        let actor_loss = |actor: &Mlp| {
            let a = actor.forward(&batch.obs, batch.size);
            let mut x = Vec::new();
            interleave(&batch.obs, OBS, &a, ACT, &mut x);
            -critic
                .forward(&x, batch.size)
                .iter()
                .map(|&v| f64::from(v))
                .sum::<f64>()
                / batch.size as f64
        };
        let before = l.state.actor.clone();
        let lr = l.state.actor_opt.lr;
        l.state.actor_opt.lr = 0.0;
        let obs_ones = with_ones(&batch.obs, batch.size, OBS).unwrap();
        let mu = l.actor_net.forward(&obs_ones).unwrap();
        let input = Tensor::cat(
            &[
                &obs_ones.narrow(1, 0, OBS).unwrap(),
                &mu,
                &obs_ones.narrow(1, OBS, 1).unwrap(),
            ],
            1,
        )
        .unwrap();
        let loss = l
            .critic_net
            .forward_frozen(&input)
            .unwrap()
            .mean_all()
            .unwrap()
            .neg()
            .unwrap();
        let grads = l.actor_net.gradients(&loss.backward().unwrap()).unwrap();
        l.state.actor_opt.lr = lr;
        assert_matches_finite_differences(&before, &grads, actor_loss);
    }
}
