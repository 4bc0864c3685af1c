//! The local-MADDPG training loop (docs/training.md#local-maddpg, #fine-tuning-refine): roll out E parallel episodes with
//! group exploration, store every learner transition, then run the update iterations.

use std::time::Instant;

use rand::RngCore;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skillgraph_nn::optim::Adam;
use skillgraph_sim::{BatchEnv, Family, SimConfig};

use crate::buffer::{Batch, ReplayBuffer, PAPER_CAPACITY};
use crate::exploration::Exploration;
use crate::maddpg::{
    LearnerState, LocalMaddpg, MaddpgConfig, UpdateStats, ADVERSARIAL_NET, FLOCKING_NET,
};
use crate::mlp::Mlp;
use crate::rollout::GroupActor;
use crate::seed::stream;
use crate::skill::{fit_simulator, Skill, SkillMeta};
use crate::MarlError;

/// Flocking training episodes (paper table, docs/training.md#local-maddpg).
pub const PAPER_EPISODES_FLOCKING: usize = 1800;
/// Adversarial training episodes (paper table, docs/training.md#local-maddpg).
pub const PAPER_EPISODES_ADVERSARIAL: usize = 1200;
/// Update iterations per 200-step episode (docs/training.md#local-maddpg cadence).
pub const UPDATES_PER_EPISODE: usize = 20;
/// Checkpoint interval in episodes (docs/training.md#evaluation).
pub const CHECKPOINT_EVERY: usize = 200;
/// Training seed (docs/training.md#local-maddpg, ref 226).
pub const PAPER_SEED: u64 = 226;
/// Learning rate of behaviour cloning ([`Imitation`]).
pub const IMITATION_LR: f64 = 1e-3;
/// Critic-only warm-up episodes when fine-tuning an actor-only skill (docs/training.md#fine-tuning-refine).
pub const CRITIC_WARMUP_EPISODES: usize = 5;
/// Default fine-tuning budget as a fraction of the from-scratch episodes (docs/training.md#fine-tuning-refine).
pub const REFINE_FRACTION: f64 = 0.25;

/// RNG streams derived from the seed, one per purpose (docs/simulator.md#state-and-constants determinism).
const STREAM_INIT: u64 = 0;
const STREAM_ENV: u64 = 1;
const STREAM_NOISE: u64 = 2;
const STREAM_BUFFER: u64 = 3;

/// Everything a training run needs besides the simulator configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub maddpg: MaddpgConfig,
    pub exploration: Exploration,
    /// Episodes in total (rounds × `n_envs`).
    pub episodes: usize,
    /// Update iterations per episode; a round of E episodes runs E times as many.
    pub updates_per_episode: usize,
    pub buffer_capacity: usize,
    /// Environments stepped in parallel per round (docs/training.md#local-maddpg E).
    pub n_envs: usize,
    pub seed: u64,
    pub checkpoint_every: usize,
    /// Critic-only iterations for this many episodes (fine-tuning without a critic, docs/training.md#fine-tuning-refine).
    pub critic_warmup_episodes: usize,
    /// Mark a dying agent's last transition terminal (docs/simulator.md#adversarial-attacks-health-rewards option; ref and default: never).
    pub terminal_on_death: bool,
    /// Adversarial curriculum: a weaker red first (default none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curriculum: Option<Curriculum>,
    /// Adversarial warm start: behaviour-clone red's own rule before training (default none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imitation: Option<Imitation>,
}

/// A warm start by behaviour cloning: `episodes` episodes of the scripted controller
/// ([`skillgraph_sim::policy::scripted`]: red's own rule, clipped like green's actuators) are
/// rolled out, their transitions enter the replay buffer, and the actor is fitted to the
/// demonstrated actions with `iterations` Adam steps (learning rate `lr`, batch = the training
/// batch). The critic then learns for [`TrainConfig::critic_warmup_episodes`] before the actor
/// moves again.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Imitation {
    pub episodes: usize,
    pub iterations: usize,
    pub lr: f64,
}

/// A curriculum over red's strength: training starts against a red whose force is scaled by
/// `start` and ramps it linearly to full strength over the first `fraction` of the episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Curriculum {
    pub start: f64,
    pub fraction: f64,
}

impl Curriculum {
    /// Red's strength at training progress `progress` ∈ [0, 1].
    pub fn strength(&self, progress: f64) -> f64 {
        if self.fraction <= 0.0 || progress >= self.fraction {
            1.0
        } else {
            self.start + (1.0 - self.start) * progress / self.fraction
        }
    }
}

impl TrainConfig {
    /// The paper table's settings for `family` (docs/training.md#local-maddpg).
    pub fn paper(family: Family) -> Self {
        let (net, episodes) = match family {
            Family::Flocking => (FLOCKING_NET, PAPER_EPISODES_FLOCKING),
            Family::Adversarial => (ADVERSARIAL_NET, PAPER_EPISODES_ADVERSARIAL),
        };
        Self {
            maddpg: MaddpgConfig::paper(net),
            exploration: Exploration::default(),
            episodes,
            updates_per_episode: UPDATES_PER_EPISODE,
            buffer_capacity: PAPER_CAPACITY,
            n_envs: 1,
            seed: PAPER_SEED,
            checkpoint_every: CHECKPOINT_EVERY,
            critic_warmup_episodes: 0,
            terminal_on_death: false,
            curriculum: None,
            imitation: None,
        }
    }

    fn validate(&self) -> Result<(), MarlError> {
        let bad = |m: &str| Err(MarlError::Config(m.into()));
        if self.n_envs == 0 {
            return bad("n_envs must be at least 1");
        }
        if self.maddpg.batch_size == 0 || self.buffer_capacity < self.maddpg.batch_size {
            return bad("batch_size must be at least 1 and at most buffer_capacity");
        }
        if !(0.0..=1.0).contains(&self.exploration.eps)
            || !self.exploration.sigma.is_finite()
            || self.exploration.sigma < 0.0
        {
            return bad("exploration eps must be in [0, 1] and sigma ≥ 0");
        }
        if !(0.0..=1.0).contains(&self.maddpg.tau) || !(0.0..=1.0).contains(&self.maddpg.gamma) {
            return bad("tau and gamma must be in [0, 1]");
        }
        if let Some(c) = self.curriculum {
            if !(0.0..=1.0).contains(&c.start) || !(0.0..=1.0).contains(&c.fraction) {
                return bad("curriculum start and fraction must be in [0, 1]");
            }
        }
        Ok(())
    }
}

/// What one round (E episodes and their updates) did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RoundLog {
    /// Episodes completed after this round.
    pub episode: usize,
    /// Mean over steps (and environments) of the group's mean reward: the ref "episode reward".
    pub reward: f64,
    /// Mean over steps of the across-agent reward standard deviation.
    pub reward_std: f64,
    /// Mean critic / actor loss of the round's updates (NaN when none ran).
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub updates: usize,
    pub env_steps: usize,
    pub transitions: usize,
    pub rollout_s: f64,
    pub update_s: f64,
    /// Flocking: mean |d − d_ref| and order at the episodes' last step.
    pub distance_error: Option<f64>,
    pub order: Option<f64>,
    /// Adversarial: survivors at the episodes' end, and wins.
    pub green_alive: Option<f64>,
    pub red_alive: Option<f64>,
    pub wins: Option<usize>,
}

/// A training run in progress.
pub struct Trainer {
    config: TrainConfig,
    sim: SimConfig,
    envs: BatchEnv,
    learner: LocalMaddpg,
    buffer: ReplayBuffer,
    group: GroupActor,
    actions: Vec<f32>,
    batch: Batch,
    env_rng: ChaCha8Rng,
    /// The seeds of the last round's episodes.
    last_seeds: Vec<u64>,
    noise_rng: ChaCha8Rng,
    buffer_rng: ChaCha8Rng,
    episodes_done: usize,
}

impl Trainer {
    /// A run from freshly initialised networks (behaviour-cloned first if
    /// [`TrainConfig::imitation`] is set).
    pub fn new(sim: SimConfig, config: TrainConfig) -> Result<Self, MarlError> {
        let dims = (sim.obs_dim(), skillgraph_sim::ACT_DIM);
        let state = LearnerState::init(
            dims.0,
            dims.1,
            &config.maddpg,
            &mut stream(config.seed, STREAM_INIT),
        );
        let mut trainer = Self::with_state(sim, config, state)?;
        if let Some(imitation) = config.imitation {
            trainer.imitate(imitation)?;
        }
        Ok(trainer)
    }

    /// A fine-tuning run from `skill` (docs/training.md#fine-tuning-refine): its actor, critic and — for a trainer
    /// checkpoint — targets and Adam moments; network shapes come from the skill. Without a
    /// critic, a fresh one is warmed up critic-only for [`CRITIC_WARMUP_EPISODES`].
    pub fn from_skill(
        mut sim: SimConfig,
        mut config: TrainConfig,
        skill: Skill,
    ) -> Result<Self, MarlError> {
        fit_simulator(&mut sim, skill.obs_dim(), skill.act_dim())
            .map_err(|e| MarlError::Config(format!("the base skill {e}")))?;
        // The warm start belongs to training from scratch: a fine-tuned skill already acts, and
        // its critic (if any) already values its actions.
        if config.imitation.take().is_some() {
            config.critic_warmup_episodes = 0;
        }
        let (obs_dim, act_dim) = (sim.obs_dim(), skillgraph_sim::ACT_DIM);
        config.maddpg.actor = skill.actor.spec().shape;
        let state = match skill.critic {
            Some(critic) => {
                config.maddpg.critic = critic.spec().shape;
                let mut state = LearnerState::from_networks(skill.actor, critic, &config.maddpg);
                if let Some(t) = skill.trainer {
                    state.target_actor = t.target_actor;
                    state.target_critic = t.target_critic;
                    // The moments and counts resume; the learning rates are this run's.
                    for (opt, saved) in [
                        (&mut state.actor_opt, t.actor_opt),
                        (&mut state.critic_opt, t.critic_opt),
                    ] {
                        let lr = opt.lr;
                        *opt = saved;
                        opt.lr = lr;
                    }
                }
                state
            }
            None => {
                config.critic_warmup_episodes =
                    config.critic_warmup_episodes.max(CRITIC_WARMUP_EPISODES);
                let mut rng = stream(config.seed, STREAM_INIT);
                let critic = Mlp::init(config.maddpg.critic_spec(obs_dim, act_dim), &mut rng);
                LearnerState::from_networks(skill.actor, critic, &config.maddpg)
            }
        };
        Self::with_state(sim, config, state)
    }

    fn with_state(
        sim: SimConfig,
        config: TrainConfig,
        state: LearnerState,
    ) -> Result<Self, MarlError> {
        config.validate()?;
        let envs = BatchEnv::new(sim.clone(), config.n_envs)?;
        let block = envs.env(0).n_agents() * envs.env(0).act_dim();
        let buffer = ReplayBuffer::new(
            config.buffer_capacity,
            sim.obs_dim(),
            skillgraph_sim::ACT_DIM,
        );
        Ok(Self {
            learner: LocalMaddpg::new(config.maddpg, state)?,
            actions: vec![0.0; block * config.n_envs],
            env_rng: stream(config.seed, STREAM_ENV),
            last_seeds: Vec::new(),
            noise_rng: stream(config.seed, STREAM_NOISE),
            buffer_rng: stream(config.seed, STREAM_BUFFER),
            group: GroupActor::default(),
            batch: Batch::default(),
            episodes_done: 0,
            config,
            sim,
            envs,
            buffer,
        })
    }

    /// The seeds the last round's episodes were reset with.
    pub fn last_episode_seeds(&self) -> &[u64] {
        &self.last_seeds
    }

    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    pub fn sim(&self) -> &SimConfig {
        &self.sim
    }

    pub fn learner(&self) -> &LocalMaddpg {
        &self.learner
    }

    pub fn episodes_done(&self) -> usize {
        self.episodes_done
    }

    /// Behaviour cloning of the scripted controller ([`Imitation`]); returns the last loss.
    /// Called once, before the first round, by [`Trainer::new`] when configured.
    fn imitate(&mut self, imitation: Imitation) -> Result<f32, MarlError> {
        let mut demo = skillgraph_sim::policy::scripted(&self.sim);
        let (od, ad) = (self.sim.obs_dim(), skillgraph_sim::ACT_DIM);
        let (mut obs, mut act) = (Vec::new(), Vec::new());
        let block = self.envs.env(0).n_agents() * ad;
        let rounds = imitation.episodes.div_ceil(self.config.n_envs);
        for _ in 0..rounds {
            let seeds: Vec<u64> = (0..self.config.n_envs)
                .map(|_| self.env_rng.next_u64())
                .collect();
            self.envs.reset(&seeds);
            while self.envs.envs().iter().any(|e| !e.done()) {
                for (k, env) in self.envs.envs().iter().enumerate() {
                    demo(env.obs(), &mut self.actions[k * block..(k + 1) * block]);
                    for (i, _) in env.learner_mask().iter().enumerate().filter(|(_, &m)| m) {
                        obs.extend_from_slice(env.obs_row(i));
                        act.extend_from_slice(
                            &self.actions[k * block + i * ad..k * block + (i + 1) * ad],
                        );
                    }
                }
                self.envs.step(&self.actions);
                for (k, env) in self.envs.envs().iter().enumerate() {
                    for (i, _) in env.transition_mask().iter().enumerate().filter(|(_, &m)| m) {
                        let a = &self.actions[k * block + i * ad..k * block + (i + 1) * ad];
                        let done = self.config.terminal_on_death && env.died()[i];
                        self.buffer.push(
                            &env.prev_obs()[i * od..(i + 1) * od],
                            a,
                            env.rewards()[i],
                            env.obs_row(i),
                            done,
                        );
                    }
                }
            }
        }
        let rows = obs.len() / od;
        if rows == 0 {
            return Err(MarlError::Config(
                "imitation: the demonstrations are empty".into(),
            ));
        }
        let mut opt = Adam::new(
            self.learner.actor().tensors().map(<[f32]>::len),
            imitation.lr as f32,
        );
        let batch = self.config.maddpg.batch_size.min(rows);
        let (mut bo, mut ba) = (
            Vec::with_capacity(batch * od),
            Vec::with_capacity(batch * ad),
        );
        let mut loss = f32::NAN;
        for _ in 0..imitation.iterations {
            bo.clear();
            ba.clear();
            for _ in 0..batch {
                let r = (self.buffer_rng.next_u64() % rows as u64) as usize;
                bo.extend_from_slice(&obs[r * od..(r + 1) * od]);
                ba.extend_from_slice(&act[r * ad..(r + 1) * ad]);
            }
            loss = self.learner.imitation_step(&bo, &ba, batch, &mut opt)?;
        }
        self.learner.sync_target_actor();
        Ok(loss)
    }

    pub fn finished(&self) -> bool {
        self.episodes_done >= self.config.episodes
    }

    /// Transitions stored so far (at most the buffer capacity).
    pub fn buffered(&self) -> usize {
        self.buffer.len()
    }

    /// The current policy as a skill; `with_trainer` adds targets and Adam (a checkpoint).
    pub fn skill(&self, training: serde_json::Value, with_trainer: bool) -> Skill {
        let meta = SkillMeta::of_sim(&self.sim, training);
        Skill::from_learner(meta, self.learner.state(), with_trainer)
    }

    /// One round: E exploratory episodes into the buffer, then E × `updates_per_episode`
    /// update iterations once the buffer holds a batch (docs/training.md#local-maddpg cadence).
    pub fn train_round(&mut self) -> Result<RoundLog, MarlError> {
        let started = Instant::now();
        let mut log = self.rollout();
        let rollout_done = Instant::now();
        let warmup = self.episodes_done < self.config.critic_warmup_episodes;
        let iterations = self.config.updates_per_episode * self.config.n_envs;
        let (mut critic, mut actor, mut updates) = (0.0, 0.0, 0usize);
        if self.buffer.len() >= self.config.maddpg.batch_size {
            for _ in 0..iterations {
                self.buffer.sample_into(
                    self.config.maddpg.batch_size,
                    &mut self.buffer_rng,
                    &mut self.batch,
                );
                let UpdateStats {
                    critic_loss,
                    actor_loss,
                } = if warmup {
                    self.learner.update_critic_only(&self.batch)?
                } else {
                    self.learner.update(&self.batch)?
                };
                critic += f64::from(critic_loss);
                actor += f64::from(actor_loss);
                updates += 1;
            }
        }
        self.episodes_done += self.config.n_envs;
        let mean = |x: f64| {
            if updates > 0 {
                x / updates as f64
            } else {
                f64::NAN
            }
        };
        log.episode = self.episodes_done;
        log.critic_loss = mean(critic);
        log.actor_loss = mean(actor);
        log.updates = updates;
        log.rollout_s = (rollout_done - started).as_secs_f64();
        log.update_s = rollout_done.elapsed().as_secs_f64();
        Ok(log)
    }

    fn rollout(&mut self) -> RoundLog {
        let seeds: Vec<u64> = (0..self.config.n_envs)
            .map(|_| self.env_rng.next_u64())
            .collect();
        if let Some(c) = self.config.curriculum {
            let progress = self.episodes_done as f64 / self.config.episodes.max(1) as f64;
            for k in 0..self.envs.len() {
                self.envs.env_mut(k).set_red_strength(c.strength(progress));
            }
        }
        self.envs.reset(&seeds);
        self.last_seeds.clone_from(&seeds);
        let (mut reward, mut reward_std, mut reward_steps) = (0.0, 0.0, 0usize);
        let (mut env_steps, mut transitions) = (0, 0);
        let progress = self.episodes_done as f64 / self.config.episodes.max(1) as f64;
        let exploration = self.config.exploration.at(progress);
        let terminal_on_death = self.config.terminal_on_death;
        while self.envs.envs().iter().any(|e| !e.done()) {
            let actor = self.learner.actor();
            self.group.act(
                actor,
                self.envs.envs().iter(),
                &mut self.actions,
                Some((&exploration, &mut self.noise_rng)),
            );
            let running = self.envs.envs().iter().filter(|e| !e.done()).count();
            self.envs.step(&self.actions);
            env_steps += running;
            for (k, env) in self.envs.envs().iter().enumerate() {
                let block = env.n_agents() * env.act_dim();
                let (od, ad) = (env.obs_dim(), env.act_dim());
                let (mut sum, mut sq, mut count) = (0.0f64, 0.0f64, 0usize);
                for (i, _) in env.transition_mask().iter().enumerate().filter(|(_, &m)| m) {
                    let r = env.rewards()[i];
                    let a = &self.actions[k * block + i * ad..k * block + (i + 1) * ad];
                    let done = terminal_on_death && env.died()[i];
                    self.buffer.push(
                        &env.prev_obs()[i * od..(i + 1) * od],
                        a,
                        r,
                        env.obs_row(i),
                        done,
                    );
                    sum += f64::from(r);
                    sq += f64::from(r) * f64::from(r);
                    count += 1;
                }
                if count > 0 {
                    let mean = sum / count as f64;
                    reward += mean;
                    reward_std += (sq / count as f64 - mean * mean).max(0.0).sqrt();
                    reward_steps += 1;
                    transitions += count;
                }
            }
        }
        let per_env = |f: &dyn Fn(&skillgraph_sim::StepInfo) -> f64| {
            self.envs.infos().iter().map(f).sum::<f64>() / self.config.n_envs as f64
        };
        let flocking = self.sim.family() == Family::Flocking;
        let steps = reward_steps.max(1) as f64;
        RoundLog {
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
                self.envs
                    .infos()
                    .iter()
                    .filter(|i| i.green.alive > 0 && i.red.alive == 0)
                    .count()
            }),
        }
    }
}
