//! One episode's figures (docs/training.md#evaluation): the flocking metrics averaged over its steps, the
//! adversarial outcome, and a runner that plays an episode with any action function — a
//! [`crate::policy::Controller`] or a trained actor.

use crate::config::Task;
use crate::env::{Env, Outcome};

/// Averages per-step flocking figures over an episode (docs/training.md#evaluation: over agents and steps).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct FlockingEpisode {
    pub steps: u32,
    /// Mean distance metric.
    pub distance: f64,
    /// Mean |d − d_ref|.
    pub distance_error: f64,
    /// Mean order metric.
    pub order: f64,
    /// Mean per-step reward over the learning agents.
    pub mean_reward: f64,
}

impl FlockingEpisode {
    /// Adds the env's current step.
    pub fn record(&mut self, env: &Env) {
        let g = &env.info().green;
        let k = f64::from(self.steps);
        let mix = |old: f64, new: f64| (old * k + new) / (k + 1.0);
        self.distance = mix(self.distance, g.distance_metric.unwrap_or(0.0));
        self.distance_error = mix(self.distance_error, g.distance_error.unwrap_or(0.0));
        self.order = mix(self.order, g.order);
        self.mean_reward = mix(self.mean_reward, learner_mean_reward(env));
        self.steps += 1;
    }
}

/// Mean reward of the last step over its transition rows (the learning agents).
pub fn learner_mean_reward(env: &Env) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for (r, &m) in env.rewards().iter().zip(env.transition_mask()) {
        if m {
            sum += f64::from(*r);
            count += 1;
        }
    }
    if count > 0 {
        sum / count as f64
    } else {
        0.0
    }
}

/// The result of one adversarial episode (docs/training.md#evaluation).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AdversarialEpisode {
    /// Green alive > 0 and red alive = 0.
    pub win: bool,
    pub outcome: Option<Outcome>,
    pub green_alive: u32,
    pub red_alive: u32,
    /// Red agents killed by green.
    pub kills: u32,
    /// Green agents lost.
    pub losses: u32,
    /// (N_green − green alive) / N_green.
    pub self_damage: f64,
    /// Simulated time at the end (at elimination if it ended early), s.
    pub time: f64,
    pub steps: u32,
    /// Health lost to attacks by each team over the episode.
    pub green_damage: f64,
    pub red_damage: f64,
}

impl AdversarialEpisode {
    /// Red health lost / green health lost (`None` if green lost none).
    pub fn exchange_ratio(&self) -> Option<f64> {
        (self.green_damage > 0.0).then(|| self.red_damage / self.green_damage)
    }

    /// Reads the outcome from an env (normally once it is done).
    pub fn from_env(env: &Env) -> Self {
        let info = env.info();
        let n_green = env.n_green() as u32;
        Self {
            win: info.green.alive > 0 && info.red.alive == 0,
            outcome: info.outcome,
            green_alive: info.green.alive,
            red_alive: info.red.alive,
            kills: info.green.kills,
            losses: n_green - info.green.alive,
            self_damage: f64::from(n_green - info.green.alive) / f64::from(n_green),
            time: info.time,
            steps: info.step,
            green_damage: info.green.damage_taken,
            red_damage: info.red.damage_taken,
        }
    }
}

/// The figures of one finished episode.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "family", rename_all = "lowercase")]
pub enum Episode {
    Flocking(FlockingEpisode),
    Adversarial(AdversarialEpisode),
}

/// Runs one episode from `reset(seed)` until done, calling `on_step` after every step (for
/// recording frames), and returns its metrics.
pub fn run_episode(
    env: &mut Env,
    seed: u64,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    mut on_step: impl FnMut(&Env),
) -> Episode {
    env.reset(seed);
    let mut actions = vec![0.0f32; env.n_agents() * env.act_dim()];
    let mut flocking = FlockingEpisode::default();
    while !env.done() {
        policy(env.obs(), &mut actions);
        env.step(&actions);
        flocking.record(env);
        on_step(env);
    }
    match env.config().task {
        Task::Flocking(_) => Episode::Flocking(flocking),
        Task::Adversarial(_) => Episode::Adversarial(AdversarialEpisode::from_env(env)),
    }
}
