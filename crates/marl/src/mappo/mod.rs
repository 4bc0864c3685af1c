//! MAPPO (docs/training.md#mappo, docs/training.md#mappo): a shared-parameter actor for every agent of a
//! team, a centralised value function V(s) on a wider state, the PPO clipped objective with
//! GAE(λ) advantages, value normalisation, a Huber value loss, an entropy bonus, gradient-norm
//! clipping and orthogonal initialisation; discrete (high-level skill choice) and Gaussian
//! (low-level force) action heads.
//!
//! - [`math`]: GAE, the clipped surrogate, Huber loss, value normalisation;
//! - [`nets`]: orthogonal initialisation (Adam with MAPPO's ε and norm clipping are
//!   `skillgraph_nn::optim`'s);
//! - [`learner`]: the networks, acting, the PPO update and checkpoints;
//! - [`buffer`]: an experience buffer across episodes and its draws (the high level's regime);
//! - [`train`]: low-level skill training on the simulator (`skill train --algo mappo`).
//!
//! The high-level policy of the HRL-MAPPO baseline lives in [`crate::hrl`].

pub mod batch;
pub mod buffer;
pub mod learner;
pub mod math;
pub mod nets;
pub mod train;

use serde::{Deserialize, Serialize};
use skillgraph_sim::Family;

use crate::mlp::NetShape;
use crate::MarlError;

pub use learner::{Head, Mappo, PpoBatch, UpdateStats};

/// Every MAPPO hyper-parameter in one place. [`MappoConfig::paper`] is the MAPPO column (docs/training.md#mappo);
/// [`MappoConfig::high_level`] the docs/training.md#mappo high-level settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MappoConfig {
    /// Training episodes.
    pub episodes: usize,
    /// Steps per episode (the low-level simulator's `episode_len`; docs/training.md#local-maddpg 200 flocking / 350
    /// adversarial; the high level runs whole scenarios instead).
    pub episode_len: u32,
    pub actor_lr: f64,
    pub critic_lr: f64,
    /// Adam ε (docs/training.md#mappo 1e-5).
    pub adam_eps: f64,
    pub gamma: f64,
    /// GAE λ (docs/training.md#local-maddpg "gae gamm" 0.95).
    pub gae_lambda: f64,
    /// PPO epochs per update (docs/training.md#local-maddpg: 20); from a buffer, the fresh batches
    /// drawn per update.
    pub ppo_epochs: usize,
    /// Minibatches per epoch (docs/training.md#mappo: 1).
    pub minibatches: usize,
    /// At most this many rows per minibatch, drawn without replacement from the rollout
    /// (docs/training.md#local-maddpg "batch" 2048; docs/training.md#mappo 1028).
    pub batch_size: usize,
    /// PPO clip ε (docs/training.md#local-maddpg: 0.1 adversarial / 0.2 flocking).
    pub clip: f64,
    /// Entropy bonus coefficient (docs/training.md#mappo: 0.01).
    pub entropy_coef: f64,
    /// Value-loss coefficient (docs/training.md#mappo: 1).
    pub value_loss_coef: f64,
    /// Global gradient-norm clip of each network (docs/training.md#mappo: 10).
    pub max_grad_norm: f64,
    /// Huber threshold of the value loss (docs/training.md#mappo: 10).
    pub huber_delta: f64,
    /// Normalise value targets with [`math::ValueNorm`] (docs/training.md#mappo: on).
    pub value_norm: bool,
    pub actor: NetShape,
    pub critic: NetShape,
    /// Orthogonal-init gain of the actor's output layer (docs/training.md#mappo high level 5/3 as configured;
    /// low level 0.01, the MAPPO code default).
    pub output_gain: f64,
    /// Initial standard deviation of the Gaussian head (a learned per-dimension log σ).
    pub init_std: f64,
    pub seed: u64,
    /// Checkpoint every this many episodes (and at the end).
    pub checkpoint_every: usize,
}

/// Training seed (as local-MADDPG, docs/training.md#local-maddpg).
pub const MAPPO_SEED: u64 = 226;

impl MappoConfig {
    /// The paper's MAPPO column for a low-level skill of `family` (docs/training.md#mappo), with the docs/training.md#mappo
    /// settings the table leaves open (entropy 0.01, value coef 1, grad norm 10, Huber 10,
    /// value normalisation, Adam ε 1e-5, one minibatch).
    pub fn paper(family: Family) -> Self {
        let base = Self {
            episodes: 2000,
            episode_len: 200,
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            adam_eps: 1e-5,
            gamma: 0.99,
            gae_lambda: 0.95,
            ppo_epochs: 20,
            minibatches: 1,
            batch_size: 2048,
            clip: 0.2,
            entropy_coef: 0.01,
            value_loss_coef: 1.0,
            max_grad_norm: 10.0,
            huber_delta: 10.0,
            value_norm: true,
            actor: NetShape {
                hidden: 128,
                layers: 3,
            },
            critic: NetShape {
                hidden: 128,
                layers: 3,
            },
            output_gain: 0.01,
            init_std: 0.5,
            seed: MAPPO_SEED,
            checkpoint_every: 200,
        };
        match family {
            Family::Flocking => base,
            Family::Adversarial => Self {
                episodes: 2400,
                episode_len: 350,
                actor_lr: 5e-4,
                critic_lr: 5e-4,
                clip: 0.1,
                actor: NetShape {
                    hidden: 256,
                    layers: 3,
                },
                critic: NetShape {
                    hidden: 256,
                    layers: 3,
                },
                ..base
            },
        }
    }

    /// The high-level policy of docs/training.md#mappo: the flocking column except 200 episodes; ref
    /// `comprehension_cfg.py`: batch 1028, hidden 64 × 3, lr 1e-3, 20 epochs, clip 0.2, one
    /// minibatch, entropy 0.01, output gain 5/3.
    pub fn high_level() -> Self {
        let net = NetShape {
            hidden: 64,
            layers: 3,
        };
        Self {
            episodes: 200,
            episode_len: 300,
            batch_size: 1028,
            actor: net,
            critic: net,
            output_gain: 5.0 / 3.0,
            checkpoint_every: 50,
            ..Self::paper(Family::Flocking)
        }
    }

    pub fn validate(&self) -> Result<(), MarlError> {
        let bad = |m: &str| Err(MarlError::Config(m.into()));
        if self.episodes == 0 || self.ppo_epochs == 0 || self.minibatches == 0 {
            return bad("episodes, ppo_epochs and minibatches must be at least 1");
        }
        if self.batch_size == 0 {
            return bad("batch_size must be at least 1");
        }
        if !(0.0..=1.0).contains(&self.gamma) || !(0.0..=1.0).contains(&self.gae_lambda) {
            return bad("gamma and gae_lambda must be in [0, 1]");
        }
        if !(self.clip > 0.0 && self.clip < 1.0) {
            return bad("clip must be in (0, 1)");
        }
        let positive = [
            self.actor_lr,
            self.critic_lr,
            self.adam_eps,
            self.max_grad_norm,
            self.huber_delta,
            self.init_std,
        ];
        if positive.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return bad(
                "learning rates, adam_eps, max_grad_norm, huber_delta and init_std must be > 0",
            );
        }
        if self.actor.hidden == 0 || self.critic.hidden == 0 {
            return bad("hidden widths must be at least 1");
        }
        Ok(())
    }
}
