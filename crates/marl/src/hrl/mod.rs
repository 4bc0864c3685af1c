//! The HRL-MAPPO baseline's high level (docs/training.md#mappo) and the decision protocol it shares
//! with the skill graph (docs/hrl.md).
//!
//! **Protocol.** A scenario run (the three-stage demo, [`Scenario`]) is stepped to its end; every
//! [`DECISION_INTERVAL`] steps (from step 0) the deciding group (A in stages 1–2, the survivors in
//! stage 3) takes one decision: a [`Decider`] names the skill(s) to act with until the next
//! decision, and whether that decision succeeds for the current stage. Every learned-acting robot
//! of the stage then acts with the named actor (a blend: `a = Σ w_j a_j`). ρ_succ = successes /
//! decisions.
//!
//! **High-level MAPPO.** Observation `o_g = [x_rg, n_g/50, n_r/50]` (x_rg = centre of the other
//! group's alive robots minus the own group's, 0 when either has none; optionally with the
//! relative mean velocity), a discrete action over the `dim` available skills, reward −1 when the
//! chosen skill is not the stage's expected one, whole-scenario episodes, centralised value on
//! both groups' observations.

use std::collections::HashMap;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skillgraph_sim::scenario::{centre, Scenario, ScenarioConfig, Stage, StageQuery, StageRecord};
use skillgraph_sim::Vec2;

use crate::curve::Curve;
use crate::mappo::learner::{Head, Mappo, PpoBatch, UpdateStats};
use crate::mappo::math::gae;
use crate::mappo::MappoConfig;
use crate::mlp::Workspace;
use crate::policy::{blend_learner_rows, Policy};
use crate::seed::stream;
use crate::train::RoundLog;
use crate::MarlError;

/// Steps between two decisions (1 s at dt = 0.1 s), both schemes.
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

/// Multiplies every value by `1 + u`, u ~ U(−level, level) (the noise axis; 0 = none).
pub fn perturb(values: &mut [f32], level: f64, rng: &mut ChaCha8Rng) {
    if level > 0.0 {
        for v in values.iter_mut() {
            *v *= 1.0 + rng.random_range(-level..=level) as f32;
        }
    }
}

/// What a decider sees at a decision.
pub struct DecisionPoint<'a> {
    pub stage: Stage,
    /// Steps since the run started.
    pub step: u32,
    pub environment: [f64; 2],
    /// The stage's true task (the skill graph's query).
    pub query: &'a StageQuery,
    /// The deciding group's high-level observation and the centralised state.
    pub obs: &'a [f32],
    pub state: &'a [f32],
}

/// A decision: the skills to act with (weights sum to 1) and whether it is a success.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    pub skills: Vec<(String, f32)>,
    pub success: bool,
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
    pub skills: Vec<String>,
    pub success: bool,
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
}

/// Runs the scenario `cfg` from `seed` to its end under the protocol, deciding every
/// `interval` steps with `decider`; `policies` holds every actor a decision may name.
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
    let mut members: Vec<(String, f32)> = Vec::new();
    let mut decided_for = None;
    while !scenario.is_over() {
        let step = scenario.steps().1;
        // Every `interval` steps, and at once when a stage starts: the previous stage's skills
        // may not even read this stage's observations (adversarial skills observe health).
        if step % interval == 0 || decided_for != Some(scenario.stage()) {
            decided_for = Some(scenario.stage());
            let g = scenario.deciding_group();
            let obs = observation(&scenario, g, velocity);
            let st = state(&scenario, g, velocity);
            let point = DecisionPoint {
                stage: scenario.stage(),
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
                skills: choice.skills.iter().map(|(n, _)| n.clone()).collect(),
                success: choice.success,
            });
            members = choice.skills;
        }
        let acting: Vec<(&Policy, f64)> = members
            .iter()
            .map(|(n, w)| (&policies[n], f64::from(*w)))
            .collect();
        if let Some((policy, _)) = acting.iter().find(|(p, _)| p.obs_dim() != 28) {
            // An adversarial skill observes as it was trained (28 values, or 32 with health).
            let _ = scenario.match_obs_dim(policy.obs_dim());
        }
        // A chosen skill that cannot read this stage's observations (another width) does nothing.
        let actions = scenario
            .envs()
            .iter()
            .map(|env| {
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

/// High-level MAPPO as a decider: deterministic (argmax) for evaluation, or sampling and
/// recording its decisions for training.
pub struct MappoDecider<'a> {
    pub learner: &'a Mappo,
    pub available: &'a Available,
    /// Observation noise level (the noise axis).
    pub noise: f64,
    pub rng: ChaCha8Rng,
    /// Sample actions and record the trajectory (training).
    pub explore: bool,
    pub trajectory: PpoBatch,
    pub rewards: Vec<f32>,
    pub values: Vec<f32>,
    ws: Workspace,
}

impl<'a> MappoDecider<'a> {
    pub fn new(
        learner: &'a Mappo,
        available: &'a Available,
        noise: f64,
        seed: u64,
        explore: bool,
    ) -> Self {
        Self {
            learner,
            available,
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
            explore,
            trajectory: PpoBatch::default(),
            rewards: Vec::new(),
            values: Vec::new(),
            ws: Workspace::default(),
        }
    }
}

impl Decider for MappoDecider<'_> {
    fn decide(&mut self, point: &DecisionPoint<'_>) -> Result<Choice, MarlError> {
        let mut obs = point.obs.to_vec();
        perturb(&mut obs, self.noise, &mut self.rng);
        let (a, logp) = if self.explore {
            self.learner.act(&obs, 1, &mut self.ws, Some(&mut self.rng))
        } else {
            self.learner.act(&obs, 1, &mut self.ws, None)
        };
        let chosen = a[0] as usize;
        let expected = self.available.expected[point.stage.number() - 1];
        if self.explore {
            let v = self.learner.values(point.state, 1, &mut self.ws)[0];
            let t = &mut self.trajectory;
            t.rows += 1;
            t.obs.extend_from_slice(&obs);
            t.share.extend_from_slice(point.state);
            t.actions.push(a[0]);
            t.logp.push(logp[0]);
            self.values.push(v);
            self.rewards.push(reward(chosen, expected));
        }
        Ok(Choice {
            skills: vec![(self.available.names[chosen].clone(), 1.0)],
            success: chosen == expected,
        })
    }
}

/// How the high level is trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HighLevelSpec {
    pub config: MappoConfig,
    pub interval: u32,
    pub velocity: bool,
}

impl Default for HighLevelSpec {
    fn default() -> Self {
        Self {
            config: MappoConfig::high_level(),
            interval: DECISION_INTERVAL,
            velocity: false,
        }
    }
}

/// A trained high-level policy and its per-episode curve (reward = mean per decision).
pub struct HighLevel {
    pub learner: Mappo,
    pub curve: Curve,
    pub train_s: f64,
}

/// Trains the high level for `available` on `scenario` (the base case), one whole-scenario
/// episode per PPO update, scenario seeds [`TRAIN_SCENARIO_SEEDS`] + 1000·seed + episode.
pub fn train_high_level(
    spec: &HighLevelSpec,
    scenario: &ScenarioConfig,
    available: &Available,
    policies: &HashMap<String, Policy>,
    seed: u64,
    mut on_episode: impl FnMut(usize, f64, &UpdateStats),
) -> Result<HighLevel, MarlError> {
    let started = std::time::Instant::now();
    let mut config = spec.config;
    config.seed = seed;
    let od = obs_dim(spec.velocity);
    let mut init = stream(seed, 20);
    let mut learner = Mappo::new(
        config,
        Head::Discrete {
            actions: available.names.len(),
        },
        od,
        2 * od,
        &mut init,
    )?;
    let mut update_rng = stream(seed, 21);
    let mut curve = Curve::default();
    for episode in 0..config.episodes {
        let t0 = std::time::Instant::now();
        let scenario_seed = TRAIN_SCENARIO_SEEDS + 1000 * seed + episode as u64;
        let mut decider = MappoDecider::new(&learner, available, 0.0, scenario_seed ^ 0x5eed, true);
        run_protocol(
            scenario,
            scenario_seed,
            spec.interval,
            spec.velocity,
            &mut decider,
            policies,
        )?;
        let MappoDecider {
            mut trajectory,
            rewards,
            values,
            ..
        } = decider;
        let (adv, ret) = gae(
            &rewards,
            &values,
            0.0,
            true,
            config.gamma as f32,
            config.gae_lambda as f32,
        );
        trajectory.adv = adv;
        trajectory.returns = ret;
        let rollout_s = t0.elapsed().as_secs_f64();
        let stats = learner.update(&trajectory, &mut update_rng)?;
        let mean = rewards.iter().map(|&r| f64::from(r)).sum::<f64>() / rewards.len().max(1) as f64;
        on_episode(episode + 1, mean, &stats);
        curve.push(RoundLog {
            episode: episode + 1,
            reward: mean,
            reward_std: 0.0,
            critic_loss: stats.value_loss,
            actor_loss: stats.policy_loss,
            updates: stats.steps,
            env_steps: 0,
            transitions: rewards.len(),
            rollout_s,
            update_s: t0.elapsed().as_secs_f64() - rollout_s,
            distance_error: None,
            order: None,
            green_alive: None,
            red_alive: None,
            wins: None,
        });
    }
    Ok(HighLevel {
        learner,
        curve,
        train_s: started.elapsed().as_secs_f64(),
    })
}
