//! The paper's three-stage demonstration (docs/scenario.md): two groups on predetermined paths
//! flock, fight when they meet, and the survivors flock on — built from the flocking and
//! adversarial [`Env`]s, one stage at a time, with the robots' state carried across.
//!
//! Stage 1 runs one flocking env per group (each observes only its own group); stage 2 one
//! adversarial env, group A green (acting) and group B red (scripted, docs/simulator.md#the-scripted-red-team); stage 3 one flocking
//! env of the surviving group. The caller acts on each env of [`Scenario::envs`] (rows of its
//! `learner_mask`) and calls [`Scenario::step`]. Choices where the paper and the reference are
//! silent are listed in `docs/scenario.md`.

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::arena::{Arena, Vec2};
use crate::config::{Family, RedModel, SimConfig, SimError, Task};
use crate::env::{Env, Outcome};
use crate::flocking::DEMO_PATH;
use crate::render::Frame;

/// The demo's environment: fixed walls, L = 6 (paper §V-B).
pub const ENVIRONMENT: [f64; 2] = [1.0, 6.0];
/// Stage 1 flocking task (v_max, v_min, d_ref, r_perc): d_ref 0.4 (paper §V-B).
pub const STAGE1_TASK: [f64; 4] = [1.0, 0.0, 0.4, 3.0];
/// Stage 2 adversarial task (v_max, v_min, Δh, n_o, r_atta) (paper §V-B).
pub const STAGE2_TASK: [f64; 5] = [1.0, 0.0, 1.0, 3.0, 0.3];
/// Stage 3 flocking task: d_ref 0.6 (paper §V-B).
pub const STAGE3_TASK: [f64; 4] = [1.0, 0.0, 0.6, 3.0];
/// Robots per group (paper 50 + 50; ref config).
pub const GROUP_SIZE: usize = 50;
/// Leader speed, m/s (ref `leader_v`).
pub const LEADER_SPEED: f64 = 0.3;
/// Corner radius of the leader path, m (ref).
pub const CORNER_RADIUS: f64 = 0.8;
/// Angular sampling of a rounded corner, rad (ref).
pub const ARC_STEP: f64 = 0.24;
/// Sampling of the straight parts of the leader path, m (ref).
pub const PATH_SPACING: f64 = 0.2;
/// Followers start uniformly in a disc of this radius around their leader, m (project choice:
/// compact enough that stage 1 starts well before an encounter).
pub const START_RADIUS: f64 = 0.8;
/// Encounter radius, m: stage 1 ends when a robot of one group is strictly within this distance of
/// the other group's centre (project choice, docs/scenario.md). The paper's rule uses r_perc (3 m),
/// which in a 6 m arena fires within about a second of the start, before the groups have flown any
/// of their paths; at 1 m the groups fly their first straight leg and meet mid-arena (Fig. 8).
pub const ENCOUNTER_RADIUS: f64 = 1.0;
/// Default step limits per stage (project choice; dt = 0.1 s): stage 1 ends earlier on an
/// encounter, stage 2 (the adversarial episode of evaluation, 500 steps) on an elimination;
/// stage 3 always runs its limit.
pub const STAGE_LIMITS: [u32; 3] = [600, crate::config::ADVERSARIAL_EPISODE_STEPS, 300];
/// Group names, by index: A (green in the fight) and B (red).
pub const GROUPS: [&str; 2] = ["A", "B"];

/// The corner polyline rounded with circular arcs and resampled (docs/scenario.md): straight parts every
/// `spacing` m, arcs every `arc_step` rad (at most, so each piece is cut evenly). A corner's arc
/// uses `radius` unless its tangent points would pass the middle of an adjacent segment; then the
/// radius shrinks so that the two arcs of a short segment meet at its middle. Starts at the first
/// corner and ends at the last.
pub fn rounded_path(
    corners: &[[f64; 2]],
    radius: f64,
    arc_step: f64,
    spacing: f64,
) -> Vec<[f64; 2]> {
    let c: Vec<Vec2> = corners.iter().map(|p| Vec2::new(p[0], p[1])).collect();
    let Some(&first) = c.first() else {
        return Vec::new();
    };
    let mut out = vec![first];
    let mut from = first;
    for k in 1..c.len() {
        let arc = if k + 1 < c.len() {
            corner_arc(c[k - 1], c[k], c[k + 1], radius, arc_step)
        } else {
            vec![c[k]]
        };
        push_line(&mut out, from, arc[0], spacing);
        out.extend_from_slice(&arc[1..]);
        from = *arc.last().expect("an arc has points");
    }
    out.iter().map(|p| [p.x, p.y]).collect()
}

/// The arc rounding corner `c` between `prev` and `next`: its entry point, then samples up to its
/// exit point (just `[c]` where the path does not turn).
fn corner_arc(prev: Vec2, c: Vec2, next: Vec2, radius: f64, arc_step: f64) -> Vec<Vec2> {
    let (a, b) = (c - prev, next - c);
    let (u, w) = (a / a.norm(), b / b.norm());
    let turn = u.dot(&w).clamp(-1.0, 1.0).acos();
    if turn < 1e-9 || !turn.is_finite() || radius <= 0.0 {
        return vec![c];
    }
    let half_tan = (0.5 * turn).tan();
    let t = (radius * half_tan).min(0.5 * a.norm()).min(0.5 * b.norm());
    let r = t / half_tan;
    let (entry, side) = (c - u * t, (u.x * w.y - u.y * w.x).signum());
    let centre = entry + Vec2::new(-u.y, u.x) * (side * r);
    let start = (entry - centre).y.atan2((entry - centre).x);
    let pieces = (turn / arc_step).ceil().max(1.0) as usize;
    let mut arc = vec![entry];
    for j in 1..=pieces {
        let theta = start + side * turn * j as f64 / pieces as f64;
        arc.push(centre + Vec2::new(theta.cos(), theta.sin()) * r);
    }
    arc
}

/// Appends the points from `a` (excluded) to `b` (included), evenly, at most `spacing` apart.
fn push_line(out: &mut Vec<Vec2>, a: Vec2, b: Vec2, spacing: f64) {
    let length = (b - a).norm();
    if length < 1e-12 {
        return;
    }
    let pieces = (length / spacing).ceil().max(1.0) as usize;
    for j in 1..=pieces {
        out.push(a + (b - a) * (j as f64 / pieces as f64));
    }
}

/// Group A's leader path: the demo corners rounded and sampled (ref values).
pub fn leader_path() -> Vec<[f64; 2]> {
    rounded_path(&DEMO_PATH, CORNER_RADIUS, ARC_STEP, PATH_SPACING)
}

/// A path point-reflected through the origin ((x, y) → (−x, −y)): group B's leader path. The demo
/// corners are point-symmetric under reversal, so this is also group A's path run backwards: the
/// leaders start at opposite ends and meet in the middle.
pub fn reflected(path: &[[f64; 2]]) -> Vec<[f64; 2]> {
    path.iter().map(|p| [-p[0], -p[1]]).collect()
}

/// The mean position of `points` (a group's centre: its alive robots), `None` if empty.
pub fn centre(points: &[Vec2]) -> Option<Vec2> {
    (!points.is_empty()).then(|| points.iter().sum::<Vec2>() / points.len() as f64)
}

/// The encounter rule (docs/scenario.md): some robot of one group is strictly within `radius` of the other
/// group's centre (the paper: r_perc; the scenario: [`ScenarioConfig::encounter_radius`]). `a`
/// and `b` are the groups' alive robots.
pub fn encounter(arena: &Arena, a: &[Vec2], b: &[Vec2], radius: f64) -> bool {
    let near = |robots: &[Vec2], other: &[Vec2]| {
        centre(other).is_some_and(|c| robots.iter().any(|&p| arena.delta(p, c).norm() < radius))
    };
    near(a, b) || near(b, a)
}

/// The paper's test-time variations (docs/training.md#mappo): initial robot number ×1.1 / ×0.9, leader speed
/// ×1.4 / ×0.6.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Case {
    Base,
    InitNum11,
    InitNum09,
    LeaderV14,
    LeaderV06,
}

impl Case {
    /// All five, in the paper's order.
    pub const ALL: [Case; 5] = [
        Case::Base,
        Case::InitNum11,
        Case::InitNum09,
        Case::LeaderV14,
        Case::LeaderV06,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Case::Base => "base",
            Case::InitNum11 => "init-num-1.1",
            Case::InitNum09 => "init-num-0.9",
            Case::LeaderV14 => "leader-v-1.4",
            Case::LeaderV06 => "leader-v-0.6",
        }
    }

    pub fn parse(text: &str) -> Option<Case> {
        Case::ALL.into_iter().find(|c| c.name() == text.trim())
    }

    /// Factor on the robots per group.
    pub fn agent_factor(self) -> f64 {
        match self {
            Case::InitNum11 => 1.1,
            Case::InitNum09 => 0.9,
            _ => 1.0,
        }
    }

    /// Factor on the leader speed.
    pub fn speed_factor(self) -> f64 {
        match self {
            Case::LeaderV14 => 1.4,
            Case::LeaderV06 => 0.6,
            _ => 1.0,
        }
    }
}

impl fmt::Display for Case {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The demo's stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Both groups flock along their paths (d_ref 0.4).
    Flocking,
    /// The groups fight.
    Adversarial,
    /// The survivors flock (d_ref 0.6).
    Survivors,
}

impl Stage {
    pub const ALL: [Stage; 3] = [Stage::Flocking, Stage::Adversarial, Stage::Survivors];

    /// 1, 2 or 3.
    pub fn number(self) -> usize {
        match self {
            Stage::Flocking => 1,
            Stage::Adversarial => 2,
            Stage::Survivors => 3,
        }
    }
}

/// One stage's skill-graph query: the environment and the stage's family + task.
#[derive(Debug, Clone, PartialEq)]
pub struct StageQuery {
    pub family: Family,
    pub task: Vec<f64>,
}

/// Everything a scenario run needs.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioConfig {
    /// Environment features (boundary, L) of every stage.
    pub environment: [f64; 2],
    /// The stages' family + task, in stage order.
    pub queries: [StageQuery; 3],
    /// Robots per group (leader included), A and B.
    pub agents: [usize; 2],
    /// Leader speed, m/s.
    pub leader_speed: f64,
    /// Followers start within this radius of their leader, m.
    pub start_radius: f64,
    /// Step limits per stage.
    pub limits: [u32; 3],
    /// Stage 1 ends when a robot is strictly within this distance of the other group's centre, m.
    pub encounter_radius: f64,
    /// The scripted red rule group B fights with in stage 2 (docs/simulator.md#the-scripted-red-team; default `paper`, as the
    /// adversarial evaluation).
    pub red: RedModel,
}

impl ScenarioConfig {
    /// The paper's scenario with `agents` robots per group.
    pub fn paper(agents: usize) -> Self {
        Self {
            environment: ENVIRONMENT,
            queries: [
                StageQuery {
                    family: Family::Flocking,
                    task: STAGE1_TASK.to_vec(),
                },
                StageQuery {
                    family: Family::Adversarial,
                    task: STAGE2_TASK.to_vec(),
                },
                StageQuery {
                    family: Family::Flocking,
                    task: STAGE3_TASK.to_vec(),
                },
            ],
            agents: [agents; 2],
            leader_speed: LEADER_SPEED,
            start_radius: START_RADIUS,
            limits: STAGE_LIMITS,
            encounter_radius: ENCOUNTER_RADIUS,
            red: RedModel::Paper,
        }
    }

    /// The paper's scenario varied by `case` from `agents` robots per group (rounded, ≥ 2).
    pub fn for_case(case: Case, agents: usize) -> Self {
        let mut cfg = Self::paper(agents);
        let n = ((agents as f64 * case.agent_factor()).round() as usize).max(2);
        cfg.agents = [n; 2];
        cfg.leader_speed *= case.speed_factor();
        cfg
    }

    /// The simulator configuration of one stage (validated).
    pub fn stage_config(&self, stage: Stage) -> Result<SimConfig, SimError> {
        let q = &self.queries[stage.number() - 1];
        let mut cfg = SimConfig::from_features(&self.environment, q.family.name(), &q.task)?;
        cfg.episode_len = self.limits[stage.number() - 1];
        cfg.set_red_model(self.red);
        cfg.validate()?;
        Ok(cfg)
    }
}

/// How a stage ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StageEnd {
    /// Stage 1: a robot came within the encounter radius of the other group's centre.
    Encounter,
    /// Stage 1: the step limit came first (the scenario stops).
    NoEncounter,
    /// Stage 2: the other group was eliminated; `survivor` is the surviving group's index.
    Eliminated { survivor: usize },
    /// Stage 2: both groups lost their last robots in the same step (the scenario stops).
    BothEliminated,
    /// Stage 2: the step limit came with both groups alive (the scenario stops).
    Timeout,
    /// Stage 3: the step limit (its normal end).
    Finished,
}

impl fmt::Display for StageEnd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StageEnd::Encounter => f.write_str("encounter"),
            StageEnd::NoEncounter => f.write_str("no encounter within the step limit"),
            StageEnd::Eliminated { survivor } => write!(
                f,
                "group {} eliminated, group {} survives",
                GROUPS[1 - survivor],
                GROUPS[*survivor]
            ),
            StageEnd::BothEliminated => f.write_str("both groups eliminated"),
            StageEnd::Timeout => f.write_str("step limit with both groups alive"),
            StageEnd::Finished => f.write_str("step limit"),
        }
    }
}

/// What one finished stage reports.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StageRecord {
    pub stage: Stage,
    /// Steps the stage took.
    pub steps: u32,
    pub end: StageEnd,
    /// Robots alive per group (A, B) at the stage's end.
    pub alive: [u32; 2],
    /// Flocking stages: order (alignment) at the end, averaged over the flocking groups.
    pub order: Option<f64>,
    /// Flocking stages: mean |d − d_ref| at the end, averaged over the flocking groups.
    pub distance_error: Option<f64>,
    /// The fight: health lost to attacks by group A and group B.
    pub damage: Option<[f64; 2]>,
}

/// A robot's identity: its group and its index in the group (0 = the group's leader).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Robot {
    pub group: usize,
    pub index: usize,
}

/// The running demo. See the module docs for the stepping contract.
#[derive(Debug, Clone)]
pub struct Scenario {
    cfg: ScenarioConfig,
    arena: Arena,
    paths: [Vec<[f64; 2]>; 2],
    stage: Stage,
    over: bool,
    envs: Vec<Env>,
    /// Per env, the robot behind each row.
    rows: Vec<Vec<Robot>>,
    /// Per group and robot: last known position and velocity, alive.
    pos: [Vec<Vec2>; 2],
    vel: [Vec<Vec2>; 2],
    alive: [Vec<bool>; 2],
    stage_steps: u32,
    steps: u32,
    records: Vec<StageRecord>,
    stage_frames: Vec<Frame>,
}

impl Scenario {
    /// Stage 1 from a state drawn with `seed`: each leader at the start of its path, its
    /// followers uniform in a disc of `start_radius` around it (kept inside the walls), everyone
    /// moving with the leader's initial velocity.
    pub fn new(cfg: ScenarioConfig, seed: u64) -> Result<Self, SimError> {
        let flock = cfg.stage_config(Stage::Flocking)?;
        for (field, n) in [("agents.A", cfg.agents[0]), ("agents.B", cfg.agents[1])] {
            if n == 0 {
                return Err(SimError::Invalid {
                    field,
                    message: "a group needs at least 1 robot".into(),
                });
            }
        }
        if !(cfg.encounter_radius.is_finite() && cfg.encounter_radius > 0.0) {
            return Err(SimError::Invalid {
                field: "encounter_radius",
                message: format!("must be a finite number > 0, got {}", cfg.encounter_radius),
            });
        }
        if !(cfg.start_radius.is_finite() && cfg.start_radius >= 0.0) {
            return Err(SimError::Invalid {
                field: "start_radius",
                message: format!("must be a finite number ≥ 0, got {}", cfg.start_radius),
            });
        }
        let arena = Arena::new(flock.boundary, flock.length);
        let path = leader_path();
        let paths = [path.clone(), reflected(&path)];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let margin = (arena.half - flock.radius - 0.05).max(0.0);
        let mut scenario = Self {
            arena,
            paths,
            stage: Stage::Flocking,
            over: false,
            envs: Vec::new(),
            rows: Vec::new(),
            pos: [Vec::new(), Vec::new()],
            vel: [Vec::new(), Vec::new()],
            alive: [vec![true; cfg.agents[0]], vec![true; cfg.agents[1]]],
            stage_steps: 0,
            steps: 0,
            records: Vec::new(),
            stage_frames: Vec::new(),
            cfg,
        };
        for g in 0..2 {
            let path = &scenario.paths[g];
            let start = Vec2::new(path[0][0], path[0][1]);
            let heading = path
                .get(1)
                .map(|p| Vec2::new(p[0], p[1]) - start)
                .filter(|d| d.norm() > 0.0)
                .map_or(Vec2::zeros(), |d| d / d.norm());
            let v = heading * scenario.cfg.leader_speed;
            let n = scenario.cfg.agents[g];
            scenario.pos[g] = (0..n)
                .map(|i| {
                    if i == 0 {
                        return start;
                    }
                    let r = scenario.cfg.start_radius * rng.random::<f64>().sqrt();
                    let theta = rng.random_range(0.0..std::f64::consts::TAU);
                    let p = start + Vec2::new(theta.cos(), theta.sin()) * r;
                    Vec2::new(p.x.clamp(-margin, margin), p.y.clamp(-margin, margin))
                })
                .collect();
            scenario.vel[g] = vec![v; n];
            let robots: Vec<Robot> = (0..n).map(|index| Robot { group: g, index }).collect();
            let env = scenario.flocking_env(&flock, g, path.clone(), &robots)?;
            scenario.envs.push(env);
            scenario.rows.push(robots);
        }
        Ok(scenario)
    }

    /// A fixed-arena flocking env of `robots` (all of group `g`, the first is the leader) with
    /// the leader riding `path`, started from the robots' current state.
    fn flocking_env(
        &self,
        base: &SimConfig,
        g: usize,
        path: Vec<[f64; 2]>,
        robots: &[Robot],
    ) -> Result<Env, SimError> {
        let mut cfg = base.clone();
        cfg.n_agents = robots.len();
        if let Task::Flocking(f) = &mut cfg.task {
            f.n_leaders = 1;
            f.leader_speed = self.cfg.leader_speed;
            f.leader_path = Some(path);
            f.leader_path_closed = false;
        }
        let mut env = Env::new(cfg)?;
        let (p, v) = self.state_of(g, robots);
        env.reset_to(&p, &v);
        Ok(env)
    }

    fn state_of(&self, g: usize, robots: &[Robot]) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        debug_assert!(robots.iter().all(|r| r.group == g));
        robots
            .iter()
            .map(|r| {
                let (p, v) = (self.pos[g][r.index], self.vel[g][r.index]);
                ([p.x, p.y], [v.x, v.y])
            })
            .unzip()
    }

    /// The current stage (the last one once the scenario is over).
    pub fn stage(&self) -> Stage {
        self.stage
    }

    /// No further stage: the last one ended.
    pub fn is_over(&self) -> bool {
        self.over
    }

    pub fn config(&self) -> &ScenarioConfig {
        &self.cfg
    }

    pub fn arena(&self) -> &Arena {
        &self.arena
    }

    /// The current stage's query (environment = [`ScenarioConfig::environment`]).
    pub fn query(&self) -> &StageQuery {
        &self.cfg.queries[self.stage.number() - 1]
    }

    /// Leader paths of groups A and B.
    pub fn paths(&self) -> &[Vec<[f64; 2]>; 2] {
        &self.paths
    }

    /// The current stage's envs: stage 1 one per group (A, B); stage 2 the fight (A green, B red);
    /// stage 3 the survivors. Each needs actions for the rows of its `learner_mask`.
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// During the fight: observe as a skill of `obs_dim` inputs was trained to (28, or 32 with
    /// health, docs/simulator.md#observation-and-action), from this step on. Other stages are left alone; a width no layout gives is
    /// an error.
    pub fn match_obs_dim(&mut self, obs_dim: usize) -> Result<(), SimError> {
        if self.stage != Stage::Adversarial {
            return Ok(());
        }
        self.envs[0].match_obs_dim(obs_dim)
    }

    /// Mutable access for hand edits (tests, scripted demos), e.g. [`Env::set_hp`].
    pub fn env_mut(&mut self, k: usize) -> &mut Env {
        &mut self.envs[k]
    }

    /// The robot behind each row of env `k`.
    pub fn robots(&self, k: usize) -> &[Robot] {
        &self.rows[k]
    }

    /// Steps taken in the current stage and in all.
    pub fn steps(&self) -> (u32, u32) {
        (self.stage_steps, self.steps)
    }

    /// Robots alive per group.
    pub fn alive_counts(&self) -> [u32; 2] {
        [0, 1].map(|g| self.alive[g].iter().filter(|&&a| a).count() as u32)
    }

    /// Alive robots' positions of group `g`.
    pub fn alive_positions(&self, g: usize) -> Vec<Vec2> {
        self.pos[g]
            .iter()
            .zip(&self.alive[g])
            .filter_map(|(&p, &a)| a.then_some(p))
            .collect()
    }

    /// Alive robots' velocities of group `g` (same order as [`Scenario::alive_positions`]).
    pub fn alive_velocities(&self, g: usize) -> Vec<Vec2> {
        self.vel[g]
            .iter()
            .zip(&self.alive[g])
            .filter_map(|(&v, &a)| a.then_some(v))
            .collect()
    }

    /// The group whose robots act with a learned skill in the current stage and decide for it:
    /// group A in stages 1 and 2 (in stage 1 its decision serves both groups; in stage 2 B is
    /// scripted), the survivors' group in stage 3.
    pub fn deciding_group(&self) -> usize {
        match self.stage {
            Stage::Survivors => self.rows[0].first().map_or(0, |r| r.group),
            _ => 0,
        }
    }

    /// The finished stages' records.
    pub fn records(&self) -> &[StageRecord] {
        &self.records
    }

    /// Each finished stage's last state as a picture (see [`Scenario::frame`]).
    pub fn stage_frames(&self) -> &[Frame] {
        &self.stage_frames
    }

    /// One step of every env of the current stage with `actions[k]` (env k's rows × 2; only its
    /// learner rows are read), then the stage transition rules. Returns the record of a stage
    /// that just ended. Does nothing once the scenario is over.
    pub fn step(&mut self, actions: &[Vec<f32>]) -> Result<Option<StageRecord>, SimError> {
        if self.over {
            return Ok(None);
        }
        assert_eq!(actions.len(), self.envs.len(), "one action buffer per env");
        for (k, env) in self.envs.iter_mut().enumerate() {
            env.step(&actions[k]);
            for (row, r) in self.rows[k].iter().enumerate() {
                self.pos[r.group][r.index] = env.positions()[row];
                self.vel[r.group][r.index] = env.velocities()[row];
                self.alive[r.group][r.index] = env.alive()[row];
            }
        }
        self.stage_steps += 1;
        self.steps += 1;
        let limit = self.stage_steps >= self.cfg.limits[self.stage.number() - 1];
        let end = match self.stage {
            Stage::Flocking => {
                let (a, b) = (self.alive_positions(0), self.alive_positions(1));
                if encounter(&self.arena, &a, &b, self.cfg.encounter_radius) {
                    Some(StageEnd::Encounter)
                } else {
                    limit.then_some(StageEnd::NoEncounter)
                }
            }
            Stage::Adversarial => match self.envs[0].info().outcome {
                Some(Outcome::GreenWins) => Some(StageEnd::Eliminated { survivor: 0 }),
                Some(Outcome::RedWins) => Some(StageEnd::Eliminated { survivor: 1 }),
                Some(Outcome::BothEliminated) => Some(StageEnd::BothEliminated),
                Some(Outcome::Timeout) => Some(StageEnd::Timeout),
                None => limit.then_some(StageEnd::Timeout),
            },
            Stage::Survivors => limit.then_some(StageEnd::Finished),
        };
        let Some(end) = end else {
            return Ok(None);
        };
        let record = self.record(end);
        self.records.push(record);
        self.stage_frames.push(self.frame());
        match end {
            StageEnd::Encounter => self.start_fight()?,
            StageEnd::Eliminated { survivor } => self.start_survivors(survivor)?,
            _ => self.over = true,
        }
        Ok(Some(record))
    }

    fn record(&self, end: StageEnd) -> StageRecord {
        let flocking = self.stage != Stage::Adversarial;
        let mean = |values: Vec<Option<f64>>| {
            let v: Vec<f64> = values.into_iter().flatten().collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        StageRecord {
            stage: self.stage,
            steps: self.stage_steps,
            end,
            alive: self.alive_counts(),
            order: flocking
                .then(|| {
                    mean(
                        self.envs
                            .iter()
                            .map(|e| Some(e.info().green.order))
                            .collect(),
                    )
                })
                .flatten(),
            distance_error: flocking
                .then(|| {
                    mean(
                        self.envs
                            .iter()
                            .map(|e| e.info().green.distance_error)
                            .collect(),
                    )
                })
                .flatten(),
            damage: (!flocking).then(|| {
                let info = self.envs[0].info();
                [info.green.damage_taken, info.red.damage_taken]
            }),
        }
    }

    /// Stage 2: one adversarial env, every robot of A (green) then B (red), leaders fighting like
    /// everyone else, full health, positions and velocities carried over.
    fn start_fight(&mut self) -> Result<(), SimError> {
        let mut cfg = self.cfg.stage_config(Stage::Adversarial)?;
        let rows: [Vec<Robot>; 2] = [0, 1].map(|g| {
            (0..self.pos[g].len())
                .filter(|&i| self.alive[g][i])
                .map(|index| Robot { group: g, index })
                .collect()
        });
        cfg.n_agents = rows[0].len();
        if let Task::Adversarial(a) = &mut cfg.task {
            a.n_red = rows[1].len();
        }
        let mut env = Env::new(cfg)?;
        let (mut p, mut v) = self.state_of(0, &rows[0]);
        let (pb, vb) = self.state_of(1, &rows[1]);
        p.extend(pb);
        v.extend(vb);
        env.reset_to(&p, &v);
        self.envs = vec![env];
        self.rows = vec![rows.concat()];
        self.stage = Stage::Adversarial;
        self.stage_steps = 0;
        Ok(())
    }

    /// Stage 3: the survivors of group `g` flock. Their leader is the group's own leader if it
    /// survived, else the survivor nearest their centre; it rides the rest of the group's path
    /// from the path point nearest to it.
    fn start_survivors(&mut self, g: usize) -> Result<(), SimError> {
        let cfg = self.cfg.stage_config(Stage::Survivors)?;
        let mut robots: Vec<Robot> = (0..self.pos[g].len())
            .filter(|&i| self.alive[g][i])
            .map(|index| Robot { group: g, index })
            .collect();
        let c = centre(&self.alive_positions(g)).unwrap_or_else(Vec2::zeros);
        let dist = |r: &Robot| (self.pos[g][r.index] - c).norm();
        let leader = if robots.first().is_some_and(|r| r.index == 0) {
            0
        } else {
            (0..robots.len())
                .min_by(|&a, &b| dist(&robots[a]).total_cmp(&dist(&robots[b])))
                .unwrap_or(0)
        };
        robots.swap(0, leader);
        let at = self.pos[g][robots[0].index];
        let path = &self.paths[g];
        let nearest = (0..path.len())
            .min_by(|&a, &b| {
                let d = |k: usize| (Vec2::new(path[k][0], path[k][1]) - at).norm();
                d(a).total_cmp(&d(b))
            })
            .unwrap_or(0);
        let rest = path[(nearest + 1).min(path.len() - 1)..].to_vec();
        let env = self.flocking_env(&cfg, g, rest, &robots)?;
        self.envs = vec![env];
        self.rows = vec![robots];
        self.stage = Stage::Survivors;
        self.stage_steps = 0;
        Ok(())
    }

    /// The current state as one picture: group A green, B red (the dead grey, where they fell),
    /// leaders ringed, flocking links and attacks as in [`Frame::capture`].
    pub fn frame(&self) -> Frame {
        let q = self.query();
        let [a, b] = self.alive_counts();
        let mut frame = Frame {
            title: format!(
                "stage {} {} · step {} ({} in stage) · A {a} v B {b}",
                self.stage.number(),
                q.family,
                self.steps,
                self.stage_steps
            ),
            caption: vec![format!(
                "task {} ({})",
                q.family,
                q.task
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )],
            half: self.arena.half,
            boundary: self.arena.boundary,
            radius: self.envs[0].config().radius,
            pos: Vec::new(),
            vel: Vec::new(),
            team: Vec::new(),
            alive: Vec::new(),
            leader: Vec::new(),
            links: Vec::new(),
            attacks: Vec::new(),
        };
        let mut shown = [0, 1].map(|g| vec![false; self.pos[g].len()]);
        for (env, rows) in self.envs.iter().zip(&self.rows) {
            let part = Frame::capture(env);
            let base = frame.pos.len() as u32;
            frame.pos.extend(part.pos);
            frame.vel.extend(part.vel);
            frame.alive.extend(part.alive);
            frame.leader.extend(part.leader);
            frame.team.extend(rows.iter().map(|r| r.group as u8));
            let shift = |(i, j): (u32, u32)| (i + base, j + base);
            frame.links.extend(part.links.into_iter().map(shift));
            frame.attacks.extend(part.attacks.into_iter().map(shift));
            for r in rows {
                shown[r.group][r.index] = true;
            }
        }
        for (g, shown) in shown.iter().enumerate() {
            for (i, p) in self.pos[g].iter().enumerate() {
                if !shown[i] {
                    frame.pos.push([p.x, p.y]);
                    frame.vel.push([0.0, 0.0]);
                    frame.team.push(g as u8);
                    frame.alive.push(false);
                    frame.leader.push(false);
                }
            }
        }
        frame
    }
}
