//! The HRL-MAPPO baseline's high level (docs/training.md#mappo) and the decision protocol it shares
//! with the skill graph (docs/hrl.md).
//!
//! **Protocol.** A scenario run (the three-stage demo, [`Scenario`]) is stepped to its end; every
//! [`DECISION_INTERVAL`] steps (from step 0), and at once when a stage starts, each deciding group
//! takes one decision: both groups in stage 1 (each for its own flock), group A in stage 2 (group
//! B is the scripted red team), the survivors in stage 3. A [`Decider`] names the skill(s) the
//! group's learned-acting robots act with until the next decision (a blend: `a = Σ w_j a_j`), and
//! whether that decision succeeds. ρ_succ = successes / decisions.
//!
//! **High-level MAPPO.** One policy per team ([`MappoDecider`]; trained in [`train`]).
//! Observation `o_g = [x_rg, n_g/50, n_r/50]` (x_rg = centre of the other group's alive robots
//! minus the own group's, 0 when either has none; optionally with the relative mean velocity), a
//! discrete action over the `dim` available skills, reward −1 when the chosen skill is not the
//! stage's expected one, centralised value on both groups' observations.

mod decider;
pub mod log;
pub mod train;

pub use decider::{MappoDecider, TeamRecord};
pub use train::{train_high_level, HighLevel, HighLevelSpec};

use std::collections::HashMap;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skillgraph_sim::scenario::{centre, Scenario, ScenarioConfig, Stage, StageQuery, StageRecord};
use skillgraph_sim::Vec2;

use crate::policy::{blend_learner_rows, Policy};
use crate::MarlError;

/// Steps between two decisions (1 s at dt = 0.1 s), both schemes' evaluation.
pub const DECISION_INTERVAL: u32 = 10;
/// Alive counts are divided by this in the observation (the paper's group size).
pub const COUNT_SCALE: f32 = 50.0;
/// Seed of the distractor shuffle (docs/hrl.md).
pub const DISTRACTOR_SEED: u64 = 2024;
/// High-level training scenarios use seeds from here on (evaluation uses 0, 1, …).
pub const TRAIN_SCENARIO_SEEDS: u64 = 1_000_000;

/// The low-level skills the baseline needs: stage 1 flocking (d_ref 0.4), the fight, stage 3
/// flocking (d_ref 0.6).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StageSkills {
    pub flocking: String,
    pub fight: String,
    pub survivors: String,
}

/// The `dim` skills the high level chooses from and the expected index per stage.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Available {
    pub names: Vec<String>,
    /// Expected action per stage (1, 2, 3).
    pub expected: [usize; 3],
}

/// The available skills for `dim` (≥ 2): with dim = 2 the stage-1 flocking skill and the fight
/// skill (stages 1 and 3 expect the flocking one); from dim = 3 also the stage-3 skill; the rest
/// are distractors: the other `library` skills sorted by name, shuffled with
/// [`DISTRACTOR_SEED`], taken in that order (so dim d's set contains dim d − 1's).
pub fn available(
    dim: usize,
    stages: &StageSkills,
    library: &[String],
) -> Result<Available, MarlError> {
    if dim < 2 {
        return Err(MarlError::Config("dim must be at least 2".into()));
    }
    let mut names = vec![stages.flocking.clone(), stages.fight.clone()];
    let expected = if dim == 2 {
        [0, 1, 0]
    } else {
        names.push(stages.survivors.clone());
        [0, 1, 2]
    };
    let mut pool: Vec<String> = library
        .iter()
        .filter(|n| !names.contains(n) && **n != stages.survivors)
        .cloned()
        .collect();
    pool.sort();
    pool.dedup();
    pool.shuffle(&mut ChaCha8Rng::seed_from_u64(DISTRACTOR_SEED));
    let need = dim - names.len();
    if pool.len() < need {
        return Err(MarlError::Config(format!(
            "dim {dim} needs {need} distractors, the library has {}",
            pool.len()
        )));
    }
    names.extend(pool.into_iter().take(need));
    Ok(Available { names, expected })
}

/// The high-level observation of group `g`: `[x_rg (2), (v_rg (2)), n_g/50, n_r/50]`.
pub fn observation(scenario: &Scenario, g: usize, velocity: bool) -> Vec<f32> {
    let (own_p, other_p) = (scenario.alive_positions(g), scenario.alive_positions(1 - g));
    let rel = |own: Option<Vec2>, other: Option<Vec2>| match (own, other) {
        (Some(a), Some(b)) => b - a,
        _ => Vec2::zeros(),
    };
    let x = rel(centre(&own_p), centre(&other_p));
    let mut o = vec![x.x as f32, x.y as f32];
    if velocity {
        let v = rel(
            centre(&scenario.alive_velocities(g)),
            centre(&scenario.alive_velocities(1 - g)),
        );
        o.extend([v.x as f32, v.y as f32]);
    }
    o.push(own_p.len() as f32 / COUNT_SCALE);
    o.push(other_p.len() as f32 / COUNT_SCALE);
    o
}

/// The centralised value's input: both groups' observations, the deciding group's first.
pub fn state(scenario: &Scenario, g: usize, velocity: bool) -> Vec<f32> {
    let mut s = observation(scenario, g, velocity);
    s.extend(observation(scenario, 1 - g, velocity));
    s
}

/// Observation size with or without velocity.
pub fn obs_dim(velocity: bool) -> usize {
    if velocity {
        6
    } else {
        4
    }
}

/// docs/training.md#mappo reward: −1 when the chosen skill differs from the stage's expected one, else 0.
pub fn reward(chosen: usize, expected: usize) -> f32 {
    if chosen == expected {
        0.0
    } else {
        -1.0
    }
}

/// The span each high-level observation value is scaled by on the drift axis: the arena side
/// `side` for the relative centre, the robots' top speed (1 m/s) for the relative velocity, 1 for a
/// count share (`obs_len` 4 without velocity, 6 with).
pub fn observation_spans(obs_len: usize, side: f64) -> Vec<f32> {
    let mut spans = vec![side as f32; 2];
    if obs_len == obs_dim(true) {
        spans.extend([1.0; 2]);
    }
    spans.extend([1.0; 2]);
    spans
}

/// Adds `u·span` to every value, u ~ U(−level, level) drawn per value (the drift axis; 0 = none):
/// additive, so a value at 0 (an eliminated group's count, the relative centre once one group is
/// gone) moves too.
pub fn perturb_observation(values: &mut [f32], spans: &[f32], level: f64, rng: &mut ChaCha8Rng) {
    if level > 0.0 {
        for (v, span) in values.iter_mut().zip(spans) {
            *v += span * rng.random_range(-level..=level) as f32;
        }
    }
}

/// What a decider sees at a decision.
pub struct DecisionPoint<'a> {
    pub stage: Stage,
    /// The deciding group (0 = A, 1 = B).
    pub group: usize,
    /// Steps since the run started.
    pub step: u32,
    pub environment: [f64; 2],
    /// The stage's true task (the skill graph's query).
    pub query: &'a StageQuery,
    /// The deciding group's high-level observation and the centralised state.
    pub obs: &'a [f32],
    pub state: &'a [f32],
}

/// A decision: the skills to act with (weights sum to 1), whether it is a success, and whether
/// a reference decider would have succeeded on the same decision point (the drift axis's ideal
/// model; `None` without one).
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    pub skills: Vec<(String, f32)>,
    pub success: bool,
    pub reference: Option<bool>,
}

/// One scheme's decision maker.
pub trait Decider {
    fn decide(&mut self, point: &DecisionPoint<'_>) -> Result<Choice, MarlError>;
}

/// One decision of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decision {
    pub stage: Stage,
    pub step: u32,
    pub group: usize,
    pub skills: Vec<String>,
    pub success: bool,
    pub reference: Option<bool>,
}

/// One protocol run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtocolRun {
    pub seed: u64,
    pub decisions: Vec<Decision>,
    pub records: Vec<StageRecord>,
}

impl ProtocolRun {
    /// (successes, decisions).
    pub fn count(&self) -> (usize, usize) {
        (
            self.decisions.iter().filter(|d| d.success).count(),
            self.decisions.len(),
        )
    }

    pub fn rho_succ(&self) -> f64 {
        let (s, t) = self.count();
        if t == 0 {
            0.0
        } else {
            s as f64 / t as f64
        }
    }

    /// The reference decider's ρ_succ on the same decision points (`None` without one).
    pub fn reference_rho_succ(&self) -> Option<f64> {
        let hits: Vec<bool> = self.decisions.iter().filter_map(|d| d.reference).collect();
        (!hits.is_empty()).then(|| hits.iter().filter(|&&h| h).count() as f64 / hits.len() as f64)
    }
}

/// The groups that decide in the scenario's current stage, one per env of the stage (env k acts
/// on group k's decision): both in stage 1, A in the fight (B is the scripted red team), the
/// survivors' group in stage 3.
pub fn deciding_groups(scenario: &Scenario) -> Vec<usize> {
    match scenario.stage() {
        Stage::Flocking => vec![0, 1],
        _ => vec![scenario.deciding_group()],
    }
}

/// Runs the scenario `cfg` from `seed` to its end under the protocol, deciding every
/// `interval` steps with `decider` (once per deciding group, [`deciding_groups`]); `policies`
/// holds every actor a decision may name.
pub fn run_protocol(
    cfg: &ScenarioConfig,
    seed: u64,
    interval: u32,
    velocity: bool,
    decider: &mut dyn Decider,
    policies: &HashMap<String, Policy>,
) -> Result<ProtocolRun, MarlError> {
    if interval == 0 {
        return Err(MarlError::Config(
            "the decision interval must be at least 1".into(),
        ));
    }
    let mut scenario = Scenario::new(cfg.clone(), seed)?;
    let mut decisions = Vec::new();
    // Per env of the stage: the skills its robots act with.
    let mut members: Vec<Vec<(String, f32)>> = Vec::new();
    let mut decided_for = None;
    while !scenario.is_over() {
        let step = scenario.steps().1;
        // Every `interval` steps, and at once when a stage starts: the previous stage's skills
        // may not even read this stage's observations (adversarial skills observe health).
        if step % interval == 0 || decided_for != Some(scenario.stage()) {
            decided_for = Some(scenario.stage());
            members.clear();
            for g in deciding_groups(&scenario) {
                let obs = observation(&scenario, g, velocity);
                let st = state(&scenario, g, velocity);
                let point = DecisionPoint {
                    stage: scenario.stage(),
                    group: g,
                    step,
                    environment: cfg.environment,
                    query: scenario.query(),
                    obs: &obs,
                    state: &st,
                };
                let choice = decider.decide(&point)?;
                for (name, _) in &choice.skills {
                    if !policies.contains_key(name) {
                        return Err(MarlError::Config(format!(
                            "the decided skill `{name}` has no loaded actor"
                        )));
                    }
                }
                decisions.push(Decision {
                    stage: scenario.stage(),
                    step,
                    group: g,
                    skills: choice.skills.iter().map(|(n, _)| n.clone()).collect(),
                    success: choice.success,
                    reference: choice.reference,
                });
                members.push(choice.skills);
            }
        }
        let acting: Vec<Vec<(&Policy, f64)>> = members
            .iter()
            .map(|m| {
                m.iter()
                    .map(|(n, w)| (&policies[n], f64::from(*w)))
                    .collect()
            })
            .collect();
        if let Some((policy, _)) = acting.iter().flatten().find(|(p, _)| p.obs_dim() != 28) {
            // An adversarial skill observes as it was trained (28 values, or 32 with health).
            let _ = scenario.match_obs_dim(policy.obs_dim());
        }
        // A chosen skill that cannot read this stage's observations (another width) does nothing.
        let actions = scenario
            .envs()
            .iter()
            .zip(&acting)
            .map(|(env, acting)| {
                let fitting: Vec<(&Policy, f64)> = acting
                    .iter()
                    .copied()
                    .filter(|(p, _)| p.obs_dim() == env.obs_dim())
                    .collect();
                blend_learner_rows(env, &fitting)
            })
            .collect::<Result<Vec<_>, _>>()?;
        scenario.step(&actions)?;
    }
    Ok(ProtocolRun {
        seed,
        decisions,
        records: scenario.records().to_vec(),
    })
}
