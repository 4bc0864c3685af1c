//! Deterministic evaluation of a skill (docs/training.md#evaluation): seeded episodes without noise and the
//! metrics the library bars use — flocking distance and order, adversarial win rate and survivors.

use std::path::Path;

use serde::{Deserialize, Serialize};
use skillgraph_sim::episode::{exchange_ratio, learner_mean_reward, AdversarialEpisode};
use skillgraph_sim::metrics::mean_std;
use skillgraph_sim::{render, BatchEnv, RedModel, SimConfig, Task};

use crate::mlp::Mlp;
use crate::policy::{blend_learner_rows, Policy};
use crate::rollout::GroupActor;
use crate::MarlError;

/// Evaluation episodes (docs/training.md#evaluation Default: 20, seeds 200…219).
pub const EVAL_EPISODES: usize = 20;
/// Seed of the first evaluation episode (docs/training.md#evaluation, ref "seed 200 + test id").
pub const EVAL_FIRST_SEED: u64 = 200;
/// Flocking evaluation episode length (docs/training.md#evaluation, ref `eval/`: one 500-step episode).
pub const FLOCKING_EVAL_STEPS: u32 = 500;
/// Flocking metrics are averaged over this many final steps (the library bars, docs/library.md: the last 100).
pub const FLOCKING_EVAL_WINDOW: u32 = 100;
/// The adversarial evaluation episode: until a team is eliminated or this many steps (long
/// enough for a fight to end; training episodes stay 200 steps). Used by evaluation, probes,
/// `sim run`'s default and the scenario's fight report (docs/library.md).
pub const ADVERSARIAL_EVAL_STEPS: u32 = skillgraph_sim::ADVERSARIAL_EPISODE_STEPS;

fn is_default_adversarial_steps(steps: &u32) -> bool {
    *steps == ADVERSARIAL_EVAL_STEPS
}

fn default_adversarial_steps() -> u32 {
    ADVERSARIAL_EVAL_STEPS
}

/// How to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvalConfig {
    pub episodes: usize,
    pub first_seed: u64,
    pub flocking_steps: u32,
    pub flocking_window: u32,
    /// Adversarial step limit (an episode also ends when a team is eliminated).
    #[serde(
        default = "default_adversarial_steps",
        skip_serializing_if = "is_default_adversarial_steps"
    )]
    pub adversarial_steps: u32,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            episodes: EVAL_EPISODES,
            first_seed: EVAL_FIRST_SEED,
            flocking_steps: FLOCKING_EVAL_STEPS,
            flocking_window: FLOCKING_EVAL_WINDOW,
            adversarial_steps: ADVERSARIAL_EVAL_STEPS,
        }
    }
}

/// Mean and population standard deviation over episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
}

impl MeanStd {
    fn of(values: &[f64]) -> Self {
        let (mean, std) = mean_std(values);
        Self { mean, std }
    }
}

impl std::fmt::Display for MeanStd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.4} ± {:.4}", self.mean, self.std)
    }
}

/// Flocking figures, each averaged over the last `window` steps of every episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlockingEval {
    pub episodes: usize,
    pub steps: u32,
    pub window: u32,
    pub d_ref: f64,
    /// Mean |d_ij − d_ref| over each agent's observed neighbours, m.
    pub distance_error: MeanStd,
    /// The same divided by d_ref (the bar is ≤ 0.25).
    pub distance_error_ratio: MeanStd,
    /// Mean cosine between neighbours' velocities.
    pub order: MeanStd,
    /// Fraction of neighbours with |d − d_ref| < 0.05 (docs/training.md#evaluation distance metric).
    pub distance_metric: MeanStd,
    /// Mean per-step reward of the group.
    pub reward: MeanStd,
}

/// Adversarial figures against the scripted red team.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdversarialEval {
    pub episodes: usize,
    pub wins: usize,
    pub win_rate: f64,
    pub green_alive: MeanStd,
    pub red_alive: MeanStd,
    /// Red agents killed per episode.
    pub kills: MeanStd,
    /// (N_green − green alive)/N_green over won episodes (`None` without a win).
    pub self_damage: Option<MeanStd>,
    /// Simulated time at red's elimination over won episodes, s.
    pub time_to_win: Option<MeanStd>,
    /// Mean per-step reward of the green team.
    pub reward: MeanStd,
    /// Exchange ratio: red health lost / green health lost, summed over the episodes (`None`
    /// when green lost no health). Above 1 green trades better than one for one.
    #[serde(default)]
    pub exchange_ratio: Option<f64>,
    /// The red model evaluated against (`None` in evaluations recorded before it was stored).
    #[serde(default)]
    pub red_model: Option<RedModel>,
    /// Step limit of the episodes.
    #[serde(default)]
    pub steps: Option<u32>,
}

/// The evaluation of one skill.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "family", rename_all = "lowercase")]
pub enum Evaluation {
    Flocking(FlockingEval),
    Adversarial(AdversarialEval),
}

impl Evaluation {
    /// Mean per-step reward of the learning group: the return a run maximises.
    pub fn reward(&self) -> f64 {
        match self {
            Evaluation::Flocking(f) => f.reward.mean,
            Evaluation::Adversarial(a) => a.reward.mean,
        }
    }

    /// Which of two policies is better, higher is better: flocking the evaluation return;
    /// adversarial the survivor margin green alive − red alive (the return also pays for attacks
    /// that never kill, so it can prefer a policy that loses more agents).
    pub fn score(&self) -> f64 {
        match self {
            Evaluation::Flocking(f) => f.reward.mean,
            Evaluation::Adversarial(a) => a.green_alive.mean - a.red_alive.mean,
        }
    }
}

/// What acts in an evaluation: one actor, batched over the episodes, or a blend of policies
/// acting as `/v1/act` blends them ([`blend_learner_rows`]).
#[derive(Clone, Copy)]
pub enum Acting<'a> {
    Actor(&'a Mlp),
    Blend(&'a [(&'a Policy, f64)]),
}

/// Runs `cfg.episodes` deterministic episodes of `actor` in parallel (episode k seeded
/// `first_seed + k`) and, if `snapshot` is given, renders episode 0's final state there.
pub fn evaluate(
    actor: &Mlp,
    sim: &SimConfig,
    cfg: &EvalConfig,
    snapshot: Option<&Path>,
) -> Result<Evaluation, MarlError> {
    evaluate_acting(Acting::Actor(actor), sim, cfg, snapshot)
}

/// [`evaluate`] of whatever `acting` names.
pub fn evaluate_acting(
    acting: Acting<'_>,
    sim: &SimConfig,
    cfg: &EvalConfig,
    snapshot: Option<&Path>,
) -> Result<Evaluation, MarlError> {
    if cfg.episodes == 0 {
        return Err(MarlError::Config(
            "evaluation needs at least one episode".into(),
        ));
    }
    let mut sim = sim.clone();
    let flocking = matches!(sim.task, Task::Flocking(_));
    if flocking {
        sim.episode_len = cfg.flocking_steps;
    } else {
        sim.episode_len = cfg.adversarial_steps;
    }
    let window_start = sim.episode_len.saturating_sub(cfg.flocking_window);
    let mut batch = BatchEnv::new(sim.clone(), cfg.episodes)?;
    let seeds: Vec<u64> = (0..cfg.episodes as u64)
        .map(|k| cfg.first_seed + k)
        .collect();
    batch.reset(&seeds);
    let n = cfg.episodes;
    let mut actions = vec![0.0f32; n * batch.env(0).n_agents() * batch.env(0).act_dim()];
    let mut group = GroupActor::default();
    let (mut err, mut order, mut hits, mut reward) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut window_steps = vec![0u32; n];
    while batch.envs().iter().any(|e| !e.done()) {
        let running: Vec<bool> = batch.envs().iter().map(|e| !e.done()).collect();
        match acting {
            Acting::Actor(actor) => group.act(actor, batch.envs().iter(), &mut actions, None),
            Acting::Blend(members) => {
                let block = actions.len() / n;
                for (env, out) in batch.envs().iter().zip(actions.chunks_mut(block)) {
                    out.copy_from_slice(&blend_learner_rows(env, members)?);
                }
            }
        }
        batch.step(&actions);
        for (k, env) in batch.envs().iter().enumerate().filter(|(k, _)| running[*k]) {
            let info = env.info();
            if !flocking || info.step > window_start {
                reward[k] += learner_mean_reward(env);
                window_steps[k] += 1;
                err[k] += info.green.distance_error.unwrap_or(0.0);
                order[k] += info.green.order;
                hits[k] += info.green.distance_metric.unwrap_or(0.0);
            }
        }
    }
    if let Some(path) = snapshot {
        render::snapshot(batch.env(0), path)?;
    }
    let per_step = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(&window_steps)
            .map(|(x, &s)| x / f64::from(s.max(1)))
            .collect()
    };
    Ok(match &sim.task {
        Task::Flocking(f) => {
            let e = per_step(&err);
            let ratio: Vec<f64> = e.iter().map(|x| x / f.d_ref).collect();
            Evaluation::Flocking(FlockingEval {
                episodes: n,
                steps: sim.episode_len,
                window: cfg.flocking_window.min(sim.episode_len),
                d_ref: f.d_ref,
                distance_error: MeanStd::of(&e),
                distance_error_ratio: MeanStd::of(&ratio),
                order: MeanStd::of(&per_step(&order)),
                distance_metric: MeanStd::of(&per_step(&hits)),
                reward: MeanStd::of(&per_step(&reward)),
            })
        }
        Task::Adversarial(a) => {
            let eps: Vec<AdversarialEpisode> = batch
                .envs()
                .iter()
                .map(AdversarialEpisode::from_env)
                .collect();
            let pick = |f: fn(&AdversarialEpisode) -> f64| eps.iter().map(f).collect::<Vec<f64>>();
            let won: Vec<&AdversarialEpisode> = eps.iter().filter(|e| e.win).collect();
            let over_won = |f: fn(&AdversarialEpisode) -> f64| {
                (!won.is_empty())
                    .then(|| MeanStd::of(&won.iter().map(|e| f(e)).collect::<Vec<f64>>()))
            };
            Evaluation::Adversarial(AdversarialEval {
                episodes: n,
                wins: won.len(),
                win_rate: won.len() as f64 / n as f64,
                green_alive: MeanStd::of(&pick(|e| f64::from(e.green_alive))),
                red_alive: MeanStd::of(&pick(|e| f64::from(e.red_alive))),
                kills: MeanStd::of(&pick(|e| f64::from(e.kills))),
                self_damage: over_won(|e| e.self_damage),
                time_to_win: over_won(|e| e.time),
                reward: MeanStd::of(&per_step(&reward)),
                exchange_ratio: exchange_ratio(&eps),
                red_model: Some(a.red.model),
                steps: Some(sim.episode_len),
            })
        }
    })
}
