//! Low-level MAPPO skills on the simulator (`skill train --algo mappo`): the same observations,
//! actions and rewards as local-MADDPG (docs/simulator.md#observation-and-action, #adversarial-attacks-health-rewards, #the-scripted-red-team, #flocking-reward), one shared Gaussian actor for
//! the learning team, a centralised critic on `[o_i, mean_j o_j]` (the agent's observation and
//! the mean observation of its alive teammates), whole-episode rollouts, one PPO update per
//! round. The result is an ordinary skill file (deterministic actor = the tanh mean).

use std::path::Path;
use std::time::Instant;

use rand::RngCore;
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use skillgraph_sim::{BatchEnv, Family, Outcome, SimConfig};

use super::learner::{Head, Mappo, PpoBatch};
use super::math::gae;
use super::MappoConfig;
use crate::mlp::{Mlp, Workspace};
use crate::run::TrainingRun;
use crate::seed::stream;
use crate::skill::{Skill, SkillMeta};
use crate::train::RoundLog;
use crate::MarlError;

const STREAM_INIT: u64 = 10;
const STREAM_ENV: u64 = 11;
const STREAM_ACT: u64 = 12;
const STREAM_UPDATE: u64 = 13;

/// The critic's input for one agent: its observation and the mean observation of the rows.
pub fn share_obs(obs: &[f32], obs_dim: usize, out: &mut Vec<f32>) {
    let rows = obs.len() / obs_dim;
    let mut mean = vec![0.0f32; obs_dim];
    for row in obs.chunks_exact(obs_dim) {
        mean.iter_mut().zip(row).for_each(|(m, x)| *m += x);
    }
    mean.iter_mut().for_each(|m| *m /= rows.max(1) as f32);
    out.clear();
    for row in obs.chunks_exact(obs_dim) {
        out.extend_from_slice(row);
        out.extend_from_slice(&mean);
    }
}

/// One agent's steps in an episode.
#[derive(Debug, Default, Clone)]
struct Traj {
    obs: Vec<f32>,
    share: Vec<f32>,
    actions: Vec<f32>,
    logp: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    /// Ended by the agent's death (no bootstrap).
    terminal: bool,
}

/// A low-level MAPPO run in progress: `n_envs` episodes per round, then one PPO update.
pub struct MappoTrainer {
    sim: SimConfig,
    config: MappoConfig,
    n_envs: usize,
    envs: BatchEnv,
    learner: Mappo,
    env_rng: ChaCha8Rng,
    act_rng: ChaCha8Rng,
    update_rng: ChaCha8Rng,
    episodes_done: usize,
    ws: Workspace,
}

impl MappoTrainer {
    /// Fresh networks for `sim` (its `episode_len` is set from the config).
    pub fn new(mut sim: SimConfig, config: MappoConfig, n_envs: usize) -> Result<Self, MarlError> {
        config.validate()?;
        if n_envs == 0 {
            return Err(MarlError::Config("n_envs must be at least 1".into()));
        }
        sim.episode_len = config.episode_len;
        let obs_dim = sim.obs_dim();
        let learner = Mappo::new(
            config,
            Head::Gaussian {
                dim: skillgraph_sim::ACT_DIM,
            },
            obs_dim,
            2 * obs_dim,
            &mut stream(config.seed, STREAM_INIT),
        )?;
        Ok(Self {
            envs: BatchEnv::new(sim.clone(), n_envs)?,
            env_rng: stream(config.seed, STREAM_ENV),
            act_rng: stream(config.seed, STREAM_ACT),
            update_rng: stream(config.seed, STREAM_UPDATE),
            episodes_done: 0,
            ws: Workspace::default(),
            sim,
            config,
            n_envs,
            learner,
        })
    }

    pub fn sim(&self) -> &SimConfig {
        &self.sim
    }

    pub fn config(&self) -> &MappoConfig {
        &self.config
    }

    pub fn learner(&self) -> &Mappo {
        &self.learner
    }

    pub fn episodes_done(&self) -> usize {
        self.episodes_done
    }

    pub fn finished(&self) -> bool {
        self.episodes_done >= self.config.episodes
    }

    /// The current deterministic policy as a skill (actor only: the MAPPO critic reads a wider
    /// state than a local-MADDPG critic, so it lives in the checkpoint instead).
    pub fn skill(&self, training: serde_json::Value) -> Skill {
        Skill {
            meta: SkillMeta::of_sim(&self.sim, training),
            actor: self.learner.actor.clone(),
            critic: None,
            trainer: None,
        }
    }

    /// One round: `n_envs` sampled episodes, GAE per agent trajectory, one PPO update.
    pub fn train_round(&mut self) -> Result<RoundLog, MarlError> {
        let started = Instant::now();
        let (batch, mut log) = self.rollout();
        let rollout_done = Instant::now();
        let stats = self.learner.update(&batch, &mut self.update_rng)?;
        self.episodes_done += self.n_envs;
        log.episode = self.episodes_done;
        log.critic_loss = stats.value_loss;
        log.actor_loss = stats.policy_loss;
        log.updates = stats.steps;
        log.rollout_s = (rollout_done - started).as_secs_f64();
        log.update_s = rollout_done.elapsed().as_secs_f64();
        Ok(log)
    }

    fn rollout(&mut self) -> (PpoBatch, RoundLog) {
        let seeds: Vec<u64> = (0..self.n_envs).map(|_| self.env_rng.next_u64()).collect();
        self.envs.reset(&seeds);
        let od = self.sim.obs_dim();
        let ad = skillgraph_sim::ACT_DIM;
        let n_rows = self.envs.env(0).n_agents();
        let mut trajs: Vec<Vec<Traj>> = vec![vec![Traj::default(); n_rows]; self.n_envs];
        let mut actions = vec![0.0f32; self.n_envs * n_rows * ad];
        let (mut reward, mut reward_std, mut reward_steps) = (0.0, 0.0, 0usize);
        let (mut env_steps, mut transitions) = (0, 0);
        let mut share_k = Vec::new();
        while self.envs.envs().iter().any(|e| !e.done()) {
            let mut rows: Vec<(usize, usize)> = Vec::new();
            let mut obs = Vec::new();
            let mut share = Vec::new();
            for (k, env) in self.envs.envs().iter().enumerate() {
                if env.done() {
                    continue;
                }
                let start = obs.len();
                for (i, _) in env.learner_mask().iter().enumerate().filter(|(_, &m)| m) {
                    rows.push((k, i));
                    obs.extend_from_slice(env.obs_row(i));
                }
                share_obs(&obs[start..], od, &mut share_k);
                share.extend_from_slice(&share_k);
            }
            let n = rows.len();
            let (acts, logp) = self
                .learner
                .act(&obs, n, &mut self.ws, Some(&mut self.act_rng));
            let values = self.learner.values(&share, n, &mut self.ws);
            actions.fill(0.0);
            for (r, &(k, i)) in rows.iter().enumerate() {
                for d in 0..ad {
                    actions[(k * n_rows + i) * ad + d] = acts[r * ad + d].clamp(-1.0, 1.0);
                }
            }
            env_steps += self.envs.envs().iter().filter(|e| !e.done()).count();
            self.envs.step(&actions);
            let mut per_env: Vec<(f64, f64, usize)> = vec![(0.0, 0.0, 0); self.n_envs];
            for (r, &(k, i)) in rows.iter().enumerate() {
                let env = self.envs.env(k);
                if !env.transition_mask()[i] {
                    continue;
                }
                let t = &mut trajs[k][i];
                t.obs.extend_from_slice(&obs[r * od..(r + 1) * od]);
                t.share
                    .extend_from_slice(&share[r * 2 * od..(r + 1) * 2 * od]);
                t.actions.extend_from_slice(&acts[r * ad..(r + 1) * ad]);
                t.logp.push(logp[r]);
                t.values.push(values[r]);
                let rw = env.rewards()[i];
                t.rewards.push(rw);
                if env.died()[i] {
                    t.terminal = true;
                }
                let e = &mut per_env[k];
                e.0 += f64::from(rw);
                e.1 += f64::from(rw) * f64::from(rw);
                e.2 += 1;
                transitions += 1;
            }
            for (sum, sq, count) in per_env {
                if count > 0 {
                    let mean = sum / count as f64;
                    reward += mean;
                    reward_std += (sq / count as f64 - mean * mean).max(0.0).sqrt();
                    reward_steps += 1;
                }
            }
        }
        // Bootstrap the agents cut by the step limit; an elimination ends everyone's episode.
        let mut batch = PpoBatch::default();
        let (gamma, lambda) = (self.config.gamma as f32, self.config.gae_lambda as f32);
        for (k, env) in self.envs.envs().iter().enumerate() {
            let eliminated = matches!(
                env.info().outcome,
                Some(Outcome::GreenWins | Outcome::RedWins | Outcome::BothEliminated)
            );
            let alive: Vec<usize> = (0..n_rows)
                .filter(|&i| env.learner_mask()[i] && !trajs[k][i].terminal)
                .collect();
            let obs: Vec<f32> = alive
                .iter()
                .flat_map(|&i| env.obs_row(i))
                .copied()
                .collect();
            share_obs(&obs, od, &mut share_k);
            let boot = self.learner.values(&share_k, alive.len(), &mut self.ws);
            for (i, t) in trajs[k].iter().enumerate() {
                if t.rewards.is_empty() {
                    continue;
                }
                let bootstrap = alive.iter().position(|&a| a == i).map_or(0.0, |p| boot[p]);
                let terminal = t.terminal || eliminated;
                let (adv, ret) = gae(&t.rewards, &t.values, bootstrap, terminal, gamma, lambda);
                batch.extend(&PpoBatch {
                    rows: t.rewards.len(),
                    obs: t.obs.clone(),
                    share: t.share.clone(),
                    actions: t.actions.clone(),
                    logp: t.logp.clone(),
                    adv,
                    returns: ret,
                });
            }
        }
        let flocking = self.sim.family() == Family::Flocking;
        let infos = self.envs.infos();
        let per_env = |f: &dyn Fn(&skillgraph_sim::StepInfo) -> f64| {
            infos.iter().map(f).sum::<f64>() / infos.len() as f64
        };
        let steps = reward_steps.max(1) as f64;
        let log = RoundLog {
            episode: self.episodes_done,
            reward: reward / steps,
            reward_std: reward_std / steps,
            critic_loss: f64::NAN,
            actor_loss: f64::NAN,
            updates: 0,
            env_steps,
            transitions,
            rollout_s: 0.0,
            update_s: 0.0,
            distance_error: flocking.then(|| per_env(&|i| i.green.distance_error.unwrap_or(0.0))),
            order: flocking.then(|| per_env(&|i| i.green.order)),
            green_alive: (!flocking).then(|| per_env(&|i| f64::from(i.green.alive))),
            red_alive: (!flocking).then(|| per_env(&|i| f64::from(i.red.alive))),
            wins: (!flocking).then(|| {
                infos
                    .iter()
                    .filter(|i| i.green.alive > 0 && i.red.alive == 0)
                    .count()
            }),
        };
        (batch, log)
    }
}

impl TrainingRun for MappoTrainer {
    const ALGORITHM: &'static str = "mappo";

    fn train_round(&mut self) -> Result<RoundLog, MarlError> {
        MappoTrainer::train_round(self)
    }

    fn episodes_done(&self) -> usize {
        self.episodes_done
    }

    fn finished(&self) -> bool {
        MappoTrainer::finished(self)
    }

    fn checkpoint_every(&self) -> usize {
        self.config.checkpoint_every
    }

    fn sim(&self) -> &SimConfig {
        &self.sim
    }

    fn actor(&self) -> &Mlp {
        &self.learner.actor
    }

    fn skill(&self, training: serde_json::Value) -> Skill {
        MappoTrainer::skill(self, training)
    }

    /// The full learner ([`Mappo::save`]): its critic reads a wider state than a skill's.
    fn save_checkpoint(&self, path: &Path, training: &serde_json::Value) -> Result<(), MarlError> {
        self.learner.save(path, training)
    }

    fn settings(&self) -> serde_json::Map<String, serde_json::Value> {
        serde_json::Map::from_iter([
            ("config".to_string(), json!(self.config)),
            ("n_envs".to_string(), json!(self.n_envs)),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn share_obs_appends_the_mean_observation() {
        let mut out = Vec::new();
        share_obs(&[1.0, 2.0, 3.0, 6.0], 2, &mut out);
        assert_eq!(out, vec![1.0, 2.0, 2.0, 4.0, 3.0, 6.0, 2.0, 4.0]);
    }
}
