//! Swarm simulator: flocking and adversarial environments (docs/simulator.md).
//! Pure computation: no I/O besides rendering to files on request.
//!
//! # API
//! - [`SimConfig`] holds every constant of docs/simulator.md#state-and-constants, #adversarial-attacks-health-rewards, #flocking-reward as a public field
//!   (defaults = the spec's **Default** column); build one with [`SimConfig::from_features`]
//!   (env `(boundary, L)`, family `"flocking"` task `(v_max, v_min, d_ref, r_perc)` or
//!   `"adversarial"` task `(v_max, v_min, Δh, n_o, r_atta)`) or [`SimConfig::flocking`] /
//!   [`SimConfig::adversarial`], override fields, then [`Env::new`].
//! - [`Env`]: `reset(seed)` (or `reset_to(positions, velocities)` for a hand-placed state),
//!   `step(&actions)` (n_agents × 2 row-major, only learning rows read),
//!   flat `obs()` (n_agents × [`Env::obs_dim`] = 28, dead rows 0), `rewards()`, `alive()`,
//!   `learner_mask()` (rows to act next: learning team, alive, not a leader), and per step one
//!   transition `(prev_obs row, action row, reward, obs row)` for every row of
//!   `transition_mask()` (alive at the step's start — a dying agent's last transition included).
//!   [`StepInfo`] has `done`, the adversarial [`Outcome`] and per-team [`TeamInfo`] (alive,
//!   deaths, kills, attacks, mean reward, order, distance error / metric).
//!   Rows: flocking `0..N` with leaders first; adversarial green `0..n_green` then red (scripted).
//! - [`BatchEnv`]: many envs stepped in parallel (rayon); identical to stepping each in turn.
//! - [`metrics`]: the docs/training.md#evaluation evaluation metrics of a state (distance, order, |d − d_ref|).
//! - [`episode`]: one episode's figures (flocking metrics over its steps; adversarial win,
//!   survivors, kills, self-damage) and [`episode::run_episode`] for any
//!   `FnMut(&[f32] obs, &mut [f32] actions)`.
//! - [`policy`]: the [`policy::Controller`]s `random` and `scripted`.
//! - [`render`]: [`render::snapshot`] (PNG like the paper's Fig. 6) and [`render::gif`].
//!
//! Design, defaults versus reference quirks and measured speed: `docs/simulator.md`.

pub mod adversarial;
pub mod arena;
pub mod batch;
pub mod config;
pub mod env;
pub mod episode;
pub mod flocking;
pub mod metrics;
pub mod neighbours;
mod physics;
pub mod policy;
pub mod render;
pub mod scenario;

pub use arena::{Arena, Vec2};
pub use batch::BatchEnv;
pub use config::{
    AdversarialParams, Boundary, Family, FlockingParams, RedModel, RedPolicy, SimConfig, SimError,
    Task, VelocityClip, ADVERSARIAL_EPISODE_STEPS, MAX_AGENTS, MAX_NEIGHBOURS,
};
pub use env::{Env, Outcome, StepInfo, TeamInfo, ACT_DIM};
pub use neighbours::NONE;
