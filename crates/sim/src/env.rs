//! One simulator instance (flocking or adversarial): a gym-like `reset(seed)` / `step(actions)`
//! over struct-of-arrays state, with flat observation, reward and mask buffers reused every step.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::adversarial::{red_forces, AttackPass, GREEN, RED};
use crate::arena::{Arena, Vec2};
use crate::config::{Boundary, SimConfig, SimError, Task};
use crate::flocking::{self, Leaders};
use crate::metrics::neighbour_metrics;
use crate::neighbours::{Grid, TopK, NONE};
use crate::physics::{self, VelocityLimit};

/// Action dimension: a 2-D force in [−1, 1]² (docs/simulator.md#observation-and-action).
pub const ACT_DIM: usize = 2;

/// How an adversarial episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Red eliminated while green has survivors (the paper's "win").
    GreenWins,
    /// Green eliminated while red has survivors.
    RedWins,
    /// Both teams eliminated in the same step.
    BothEliminated,
    /// The length limit was reached with both teams alive.
    Timeout,
}

/// Per-team figures after a step (flocking: only `green` is used).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct TeamInfo {
    /// Agents alive after the step.
    pub alive: u32,
    /// Agents of this team that died in this step.
    pub deaths: u32,
    /// Opponents this team has killed so far in the episode.
    pub kills: u32,
    /// Credited attacks this team made in this step.
    pub attacks: u32,
    /// Health this team lost to attacks since the episode's start (adversarial).
    pub damage_taken: f64,
    /// Mean reward over the team's agents alive at the start of the step.
    pub mean_reward: f64,
    /// Order (alignment): mean cosine between an agent's velocity and its observed teammates',
    /// averaged over the team's agents (0 for an agent without teammates in view), docs/training.md#evaluation.
    pub order: f64,
    /// Flocking: mean |d − d_ref| over each agent's observed neighbours, averaged over the
    /// agents that have neighbours (`None` in adversarial).
    pub distance_error: Option<f64>,
    /// Flocking: the distance metric of docs/training.md#evaluation, the fraction of an agent's observed neighbours
    /// with |d − d_ref| < 0.05 (0 without neighbours), averaged over agents.
    pub distance_metric: Option<f64>,
}

/// What one step (or reset) reports besides the buffers.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct StepInfo {
    /// Steps taken in this episode.
    pub step: u32,
    /// Simulated time, s.
    pub time: f64,
    /// The episode is over (length limit, or a team eliminated); further steps do nothing.
    pub done: bool,
    /// Adversarial, once done.
    pub outcome: Option<Outcome>,
    pub green: TeamInfo,
    pub red: TeamInfo,
}

/// One environment instance. Rows: flocking `0..N` (leaders first); adversarial green
/// `0..n_green` then red. See the crate docs for the step contract.
#[derive(Debug, Clone)]
pub struct Env {
    cfg: SimConfig,
    arena: Arena,
    limit: VelocityLimit,
    n: usize,
    n_green: usize,
    n_leaders: usize,
    obs_dim: usize,
    pos: Vec<Vec2>,
    vel: Vec<Vec2>,
    force: Vec<Vec2>,
    hp: Vec<f64>,
    alive: Vec<bool>,
    was_alive: Vec<bool>,
    dying: Vec<bool>,
    learner: Vec<bool>,
    transition: Vec<bool>,
    grids: Vec<Grid>,
    /// Neighbour slots per row: flocking n_h; adversarial n_h/2 teammates then n_h/2 enemies.
    nbr: Vec<u32>,
    nbr_dist: Vec<f64>,
    heading: Vec<Vec2>,
    /// Per-row selections of the neighbour pass (teammates; opponents in adversarial).
    team_tops: Vec<TopK>,
    enemy_tops: Vec<TopK>,
    obs: Vec<f32>,
    prev_obs: Vec<f32>,
    rewards: Vec<f32>,
    leaders: Option<Leaders>,
    attack: AttackPass,
    /// Health lost to attacks since the episode's start, per team.
    damage_taken: [f64; 2],
    /// Adversarial health observation (docs/simulator.md#observation-and-action option) and its scale.
    observe_health: bool,
    inv_hp_max: f64,
    rng: ChaCha8Rng,
    info: StepInfo,
}

impl Env {
    /// Builds an environment (validating `cfg`) in a state seeded with 0; call [`Env::reset`].
    pub fn new(cfg: SimConfig) -> Result<Self, SimError> {
        cfg.validate()?;
        let arena = Arena::new(cfg.boundary, cfg.length);
        // Validated team sizes (≤ MAX_AGENTS each) cannot overflow here.
        let n = cfg.total_agents();
        let (n_green, leaders, grids, n_o) = match &cfg.task {
            Task::Flocking(f) => (
                n,
                Some(Leaders::new(f, &arena, VelocityLimit::new(&cfg))),
                vec![Grid::new(&arena, n)],
                0,
            ),
            Task::Adversarial(a) => {
                // One grid per team, with the same cells (the cross-team pass pairs them up).
                let per_team = cfg.n_agents.max(a.n_red);
                let grids = vec![Grid::new(&arena, per_team), Grid::new(&arena, per_team)];
                (cfg.n_agents, None, grids, a.n_o)
            }
        };
        let n_leaders = leaders.as_ref().map_or(0, |l| l.count);
        let adversarial = n_green < n;
        let obs_dim = cfg.obs_dim();
        let size = |what: &str, a: usize, b: usize| {
            a.checked_mul(b).ok_or_else(|| SimError::Invalid {
                field: "n_agents",
                message: format!("{what}: {a} × {b} overflows"),
            })
        };
        let slots = size("neighbour slots", n, cfg.n_h)?;
        let obs_len = size("observations", n, obs_dim)?;
        let attack = AttackPass::new(n, n_o)?;
        let mut env = Self {
            arena,
            limit: VelocityLimit::new(&cfg),
            n,
            n_green,
            n_leaders,
            obs_dim,
            pos: vec![Vec2::zeros(); n],
            vel: vec![Vec2::zeros(); n],
            force: vec![Vec2::zeros(); n],
            hp: vec![0.0; n],
            alive: vec![true; n],
            was_alive: vec![true; n],
            dying: vec![false; n],
            learner: vec![false; n],
            transition: vec![false; n],
            grids,
            nbr: vec![NONE; slots],
            nbr_dist: vec![0.0; slots],
            heading: vec![Vec2::zeros(); n],
            team_tops: vec![TopK::new(if adversarial { cfg.n_h / 2 } else { cfg.n_h }); n],
            enemy_tops: vec![TopK::new(if adversarial { cfg.n_h / 2 } else { 0 }); n],
            obs: vec![0.0; obs_len],
            prev_obs: vec![0.0; obs_len],
            rewards: vec![0.0; n],
            leaders,
            attack,
            damage_taken: [0.0; 2],
            observe_health: matches!(&cfg.task, Task::Adversarial(a) if a.observe_health),
            inv_hp_max: match &cfg.task {
                Task::Adversarial(a) => 1.0 / a.hp_max,
                Task::Flocking(_) => 0.0,
            },
            rng: ChaCha8Rng::seed_from_u64(0),
            info: StepInfo::default(),
            cfg,
        };
        env.reset(0);
        Ok(env)
    }

    /// Starts a new episode from a state drawn with `seed` (docs/simulator.md#one-step) and computes its observations.
    pub fn reset(&mut self, seed: u64) -> &StepInfo {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        let h = self.arena.half;
        match &self.cfg.task {
            Task::Flocking(_) => {
                for i in 0..self.n {
                    // Leaders start in the central half (docs/simulator.md#one-step Default), followers anywhere.
                    let span = if i < self.n_leaders { 0.5 * h } else { h };
                    self.pos[i] = Vec2::new(
                        self.rng.random_range(-span..=span),
                        self.rng.random_range(-span..=span),
                    );
                    // Ref draws U(−0.5, 0.5) per component; the limits apply from the start.
                    self.vel[i] = Vec2::new(
                        self.rng.random_range(-0.5..=0.5),
                        self.rng.random_range(-0.5..=0.5),
                    );
                    self.limit.apply(&mut self.vel[i]);
                }
                if let Some(leaders) = &mut self.leaders {
                    leaders.reset(&mut self.rng, &mut self.pos, &mut self.vel);
                }
            }
            Task::Adversarial(_) => {
                let span = (h - self.cfg.radius).max(0.0);
                for i in 0..self.n {
                    self.pos[i] = Vec2::new(
                        self.rng.random_range(-span..=span),
                        self.rng.random_range(-span..=span),
                    );
                    self.vel[i] = Vec2::zeros();
                }
            }
        }
        self.start_episode()
    }

    /// Starts a new episode from a hand-placed state (tests, scripted scenarios): `positions`
    /// and `velocities` give one (x, y) per row (positions are wrapped into a periodic arena).
    /// Health is full and everyone alive; leaders keep their positions (see
    /// [`crate::flocking`] for how their motion is derived).
    pub fn reset_to(&mut self, positions: &[[f64; 2]], velocities: &[[f64; 2]]) -> &StepInfo {
        assert_eq!(positions.len(), self.n, "reset_to: one position per agent");
        assert_eq!(velocities.len(), self.n, "reset_to: one velocity per agent");
        for i in 0..self.n {
            self.pos[i] = Vec2::new(positions[i][0], positions[i][1]);
            self.arena.wrap(&mut self.pos[i]);
            self.vel[i] = Vec2::new(velocities[i][0], velocities[i][1]);
        }
        if let Some(leaders) = &mut self.leaders {
            leaders.reset_to(&mut self.pos, &mut self.vel);
        }
        self.start_episode()
    }

    fn start_episode(&mut self) -> &StepInfo {
        let hp_max = match &self.cfg.task {
            Task::Adversarial(a) => a.hp_max,
            Task::Flocking(_) => 0.0,
        };
        self.hp.fill(hp_max);
        self.alive.fill(true);
        self.was_alive.fill(true);
        self.dying.fill(false);
        self.rewards.fill(0.0);
        self.transition.fill(false);
        self.attack.pairs.clear();
        self.damage_taken = [0.0; 2];
        self.info = StepInfo::default();
        self.rebuild_grids();
        self.observe();
        self.prev_obs.copy_from_slice(&self.obs);
        self.update_learner_mask();
        self.summarise(&[0, 0], &[0, 0]);
        &self.info
    }

    /// Advances one step (docs/simulator.md#one-step). `actions` holds n_agents × 2 values, row-major; only the
    /// learning rows are read (clamped to [−1, 1], non-finite → 0): red is scripted and leaders
    /// move on their own. After the call, [`Env::prev_obs`], [`Env::obs`], [`Env::rewards`] and
    /// [`Env::transition_mask`] describe one transition per learning agent that was alive at the
    /// start of the step (a dying agent's last one included, docs/training.md#local-maddpg Default). A finished episode
    /// is not advanced: the call only clears rewards and the transition mask.
    pub fn step(&mut self, actions: &[f32]) -> &StepInfo {
        assert_eq!(
            actions.len(),
            self.n * ACT_DIM,
            "step: expected n_agents × 2 actions"
        );
        if self.info.done {
            self.rewards.fill(0.0);
            self.transition.fill(false);
            return &self.info;
        }
        self.was_alive.copy_from_slice(&self.alive);
        for i in 0..self.n {
            self.transition[i] = self.learner[i];
        }
        self.compute_forces(actions);
        self.integrate();
        self.rebuild_grids();
        self.rewards.fill(0.0);
        self.dying.fill(false);
        let (kills, deaths) = match &self.cfg.task {
            Task::Adversarial(a) => {
                self.attack.run(
                    a,
                    self.cfg.ref_compat,
                    &self.arena,
                    &self.pos,
                    &self.vel,
                    &self.alive,
                    self.n_green,
                    &self.grids,
                    &mut self.hp,
                    &mut self.dying,
                    &mut self.rewards,
                );
                self.damage_taken[GREEN] += self.attack.damage[GREEN];
                self.damage_taken[RED] += self.attack.damage[RED];
                if a.reward_sharing > 0.0 {
                    share_rewards(
                        a.reward_sharing as f32,
                        &self.was_alive,
                        self.n_green,
                        &mut self.rewards,
                    );
                }
                let green_deaths = self.dying[..self.n_green].iter().filter(|&&d| d).count() as u32;
                let red_deaths = self.dying[self.n_green..].iter().filter(|&&d| d).count() as u32;
                ([red_deaths, green_deaths], [green_deaths, red_deaths])
            }
            Task::Flocking(_) => ([0, 0], [0, 0]),
        };
        std::mem::swap(&mut self.obs, &mut self.prev_obs);
        self.observe();
        if let Task::Flocking(f) = &self.cfg.task {
            for i in 0..self.n {
                let s = i * self.cfg.n_h..(i + 1) * self.cfg.n_h;
                self.rewards[i] =
                    flocking::reward(f, i, &self.nbr[s.clone()], &self.nbr_dist[s], &self.heading)
                        as f32;
            }
        }
        // The dying received this step's observation and reward; from now on they are gone.
        for i in 0..self.n {
            if self.dying[i] {
                self.alive[i] = false;
                self.vel[i] = Vec2::zeros();
            }
        }
        self.info.step += 1;
        self.info.time += self.cfg.dt;
        self.update_learner_mask();
        self.summarise(&kills, &deaths);
        &self.info
    }

    fn compute_forces(&mut self, actions: &[f32]) {
        self.force.fill(Vec2::zeros());
        let lists = physics::NeighbourLists {
            slots: &self.nbr,
            dist: &self.nbr_dist,
            n_h: self.cfg.n_h,
            k_team: if self.grids.len() > 1 {
                self.cfg.n_h / 2
            } else {
                self.cfg.n_h
            },
            r_perc: self.cfg.r_perc,
        };
        physics::add_contact_forces(
            &self.cfg,
            &self.arena,
            &self.pos,
            &self.alive,
            self.n_green,
            &self.grids,
            &lists,
            &mut self.force,
        );
        if self.cfg.boundary == Boundary::Fixed {
            for i in 0..self.n {
                if self.alive[i] {
                    self.force[i] +=
                        physics::wall_force(&self.cfg, self.arena.half, self.pos[i], self.vel[i]);
                }
            }
        }
        let gain = self.cfg.force_gain;
        for i in self.n_leaders..self.n_green {
            if self.alive[i] {
                let a = |x: f32| {
                    if x.is_finite() {
                        f64::from(x.clamp(-1.0, 1.0))
                    } else {
                        0.0
                    }
                };
                self.force[i] += Vec2::new(a(actions[2 * i]), a(actions[2 * i + 1])) * gain;
            }
        }
        if let Task::Adversarial(a) = &self.cfg.task {
            red_forces(
                &a.red,
                gain,
                &self.arena,
                &self.pos,
                &self.vel,
                &self.alive,
                self.n_green,
                &self.grids[GREEN],
                &mut self.force,
            );
        }
    }

    fn integrate(&mut self) {
        let dt = self.cfg.dt;
        let inv_m = 1.0 / self.cfg.mass;
        if let Some(leaders) = &mut self.leaders {
            leaders.steer_step();
        }
        let leader_vel = self.leaders.as_ref().map_or(Vec2::zeros(), |l| l.velocity);
        for i in 0..self.n {
            if !self.alive[i] {
                self.vel[i] = Vec2::zeros();
                continue;
            }
            let mut v = if i < self.n_leaders {
                leader_vel
            } else {
                self.vel[i] + self.force[i] * (inv_m * dt)
            };
            self.limit.apply(&mut v);
            self.vel[i] = v;
            let mut p = self.pos[i] + v * dt;
            self.arena.wrap(&mut p);
            self.pos[i] = p;
        }
        if let Some(leaders) = &mut self.leaders {
            leaders.place(dt, &mut self.pos);
        }
    }

    fn rebuild_grids(&mut self) {
        let alive = &self.alive;
        let (n, n_green) = (self.n as u32, self.n_green as u32);
        self.grids[0].rebuild(&self.pos, (0..n_green).filter(|&j| alive[j as usize]));
        if self.grids.len() > 1 {
            self.grids[1].rebuild(&self.pos, (n_green..n).filter(|&j| alive[j as usize]));
        }
    }

    /// The neighbour pass and observation rows (docs/simulator.md#observation-and-action) for every agent alive now; also the unit
    /// headings v/(‖v‖ + 1e-8) that reward and metrics share.
    fn observe(&mut self) {
        let n_h = self.cfg.n_h;
        let r2 = self.cfg.r_perc * self.cfg.r_perc;
        let adversarial = self.grids.len() > 1;
        let k_team = self.team_tops.first().map_or(0, TopK::capacity);
        for i in 0..self.n {
            let v = self.vel[i];
            self.heading[i] = v / (v.norm() + 1e-8);
            self.team_tops[i].clear();
            self.enemy_tops[i].clear();
        }
        let arena = self.arena;
        // The symmetric pass offers every pair within neighbouring cells once to both agents;
        // each agent's search then continues from ring 2 (usually stopping at once).
        let (first_ring, grids) = (
            if self.grids[0].has_distinct_blocks() {
                2
            } else {
                0
            },
            &self.grids,
        );
        if first_ring > 0 {
            let (team, enemy) = (&mut self.team_tops, &mut self.enemy_tops);
            for grid in grids {
                grid.for_each_near_pair(&arena, r2, |a, b, d2| {
                    team[a as usize].offer(d2, b);
                    team[b as usize].offer(d2, a);
                });
            }
            if adversarial {
                grids[0].for_each_near_cross_pair(&grids[1], &arena, r2, |a, b, d2| {
                    enemy[a as usize].offer(d2, b);
                    enemy[b as usize].offer(d2, a);
                });
            }
        }
        for i in 0..self.n {
            let o = &mut self.obs[i * self.obs_dim..(i + 1) * self.obs_dim];
            let nbr = &mut self.nbr[i * n_h..(i + 1) * n_h];
            let dist = &mut self.nbr_dist[i * n_h..(i + 1) * n_h];
            o.fill(0.0);
            nbr.fill(NONE);
            dist.fill(0.0);
            if !self.alive[i] {
                continue;
            }
            let team = usize::from(i >= self.n_green);
            let (p, v) = (self.pos[i], self.vel[i]);
            let top_team = &mut self.team_tops[i];
            grids[team].k_nearest_from(first_ring, &arena, p, i as u32, |_| true, r2, top_team);
            let top_enemy = &mut self.enemy_tops[i];
            if adversarial {
                grids[1 - team].k_nearest_from(
                    first_ring,
                    &arena,
                    p,
                    NONE,
                    |_| true,
                    r2,
                    top_enemy,
                );
            }
            let (own, slots) = o.split_at_mut(4);
            own.copy_from_slice(&[p.x as f32, p.y as f32, v.x as f32, v.y as f32]);
            let found = self.team_tops[i].iter().enumerate().chain(
                self.enemy_tops[i]
                    .iter()
                    .enumerate()
                    .map(|(s, e)| (k_team + s, e)),
            );
            if self.observe_health {
                // Own health, then the observed enemies' (÷ hp_max; empty slots stay 0).
                let base = 4 * (1 + n_h);
                slots[base - 4] = (self.hp[i] * self.inv_hp_max) as f32;
                for (s, (_, j)) in self.enemy_tops[i].iter().enumerate() {
                    slots[base - 3 + s] = (self.hp[j as usize] * self.inv_hp_max) as f32;
                }
            }
            for (s, (d2, j)) in found {
                nbr[s] = j;
                dist[s] = d2.sqrt();
                let dp = arena.delta(p, self.pos[j as usize]);
                let dv = self.vel[j as usize] - v;
                slots[4 * s..4 * s + 4].copy_from_slice(&[
                    dp.x as f32,
                    dp.y as f32,
                    dv.x as f32,
                    dv.y as f32,
                ]);
            }
        }
    }

    fn update_learner_mask(&mut self) {
        for i in 0..self.n {
            self.learner[i] = self.alive[i] && i >= self.n_leaders && i < self.n_green;
        }
    }

    fn summarise(&mut self, kills: &[u32; 2], deaths: &[u32; 2]) {
        let teams = if self.grids.len() > 1 { 2 } else { 1 };
        let mut out = [TeamInfo::default(); 2];
        for (team, info) in out.iter_mut().enumerate().take(teams) {
            let rows = if team == GREEN {
                0..self.n_green
            } else {
                self.n_green..self.n
            };
            info.alive = self.alive[rows.clone()].iter().filter(|&&a| a).count() as u32;
            info.deaths = deaths[team];
            info.damage_taken = self.damage_taken[team];
            let previous = if team == GREEN {
                self.info.green.kills
            } else {
                self.info.red.kills
            };
            info.kills = previous + kills[team];
            let (mut reward_sum, mut counted) = (0.0, 0usize);
            for i in rows.clone() {
                if self.was_alive[i] {
                    reward_sum += f64::from(self.rewards[i]);
                    counted += 1;
                }
            }
            info.mean_reward = if counted > 0 {
                reward_sum / counted as f64
            } else {
                0.0
            };
            let d_ref = match &self.cfg.task {
                Task::Flocking(f) => Some(f.d_ref),
                Task::Adversarial(_) => None,
            };
            let k_team = if teams == 2 {
                self.cfg.n_h / 2
            } else {
                self.cfg.n_h
            };
            let m = neighbour_metrics(
                &self.heading,
                &self.alive,
                rows,
                &self.nbr,
                &self.nbr_dist,
                self.cfg.n_h,
                k_team,
                d_ref,
            );
            info.order = m.order;
            info.distance_error = m.distance_error;
            info.distance_metric = m.distance_metric;
        }
        for &(attacker, _) in &self.attack.pairs {
            let team = usize::from(attacker as usize >= self.n_green);
            out[team].attacks += 1;
        }
        self.info.green = out[GREEN];
        self.info.red = out[RED];
        let limit = self.info.step >= self.cfg.episode_len;
        self.info.outcome = None;
        if teams == 2 {
            let (g, r) = (self.info.green.alive, self.info.red.alive);
            self.info.outcome = match (g, r) {
                (0, 0) => Some(Outcome::BothEliminated),
                (_, 0) => Some(Outcome::GreenWins),
                (0, _) => Some(Outcome::RedWins),
                _ if limit => Some(Outcome::Timeout),
                _ => None,
            };
        }
        self.info.done = limit || self.info.outcome.is_some();
    }
}

/// Team reward sharing: each row's reward becomes (1 − s)·own + s·(its team's mean over the rows
/// alive at the step's start).
fn share_rewards(s: f32, was_alive: &[bool], n_green: usize, rewards: &mut [f32]) {
    for rows in [0..n_green, n_green..rewards.len()] {
        let (mut sum, mut count) = (0.0f32, 0usize);
        for i in rows.clone().filter(|&i| was_alive[i]) {
            sum += rewards[i];
            count += 1;
        }
        if count == 0 {
            continue;
        }
        let mean = sum / count as f32;
        for i in rows.filter(|&i| was_alive[i]) {
            rewards[i] = (1.0 - s) * rewards[i] + s * mean;
        }
    }
}

/// Read access and small setters.
impl Env {
    /// Adversarial: observe as a policy of `obs_dim` inputs expects (28, or 32 with health,
    /// docs/simulator.md#observation-and-action), in place and at any step: the buffers are resized and the current observations
    /// recomputed. An error names a width no layout gives.
    pub fn match_obs_dim(&mut self, obs_dim: usize) -> Result<(), SimError> {
        if obs_dim == self.obs_dim {
            return Ok(());
        }
        let mut cfg = self.cfg.clone();
        cfg.match_obs_dim(obs_dim)?;
        self.observe_health = matches!(&cfg.task, Task::Adversarial(a) if a.observe_health);
        self.cfg = cfg;
        self.obs_dim = obs_dim;
        self.obs = vec![0.0; self.n * obs_dim];
        self.observe();
        self.prev_obs = self.obs.clone();
        Ok(())
    }

    /// Sets the scripted red team's strength (the force scale of [`crate::RedPolicy`]); a
    /// training curriculum weakens red this way. No-op in flocking.
    pub fn set_red_strength(&mut self, strength: f64) {
        if let Task::Adversarial(a) = &mut self.cfg.task {
            a.red.strength = strength.clamp(0.0, 1.0);
        }
    }

    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    pub fn arena(&self) -> &Arena {
        &self.arena
    }

    /// Observation length per row (28 for the paper families).
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action length per row (2).
    pub fn act_dim(&self) -> usize {
        ACT_DIM
    }

    /// Total rows (flocking N; adversarial green + red).
    pub fn n_agents(&self) -> usize {
        self.n
    }

    /// Rows `0..n_green()` are the learning team (all rows in flocking).
    pub fn n_green(&self) -> usize {
        self.n_green
    }

    /// Flocking leaders are rows `0..n_leaders()`.
    pub fn n_leaders(&self) -> usize {
        self.n_leaders
    }

    /// Observations, n_agents × obs_dim row-major, after the last step or reset; dead rows 0.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// Observations at the start of the last step (the `o` of its transitions).
    pub fn prev_obs(&self) -> &[f32] {
        &self.prev_obs
    }

    /// One observation row.
    pub fn obs_row(&self, i: usize) -> &[f32] {
        &self.obs[i * self.obs_dim..(i + 1) * self.obs_dim]
    }

    /// Rewards of the last step per row (0 after a reset and for rows not alive at its start).
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// Alive now.
    pub fn alive(&self) -> &[bool] {
        &self.alive
    }

    /// Alive at the start of the last step.
    pub fn was_alive(&self) -> &[bool] {
        &self.was_alive
    }

    /// Rows whose actions the next step reads: the learning team's alive, non-leader agents.
    pub fn learner_mask(&self) -> &[bool] {
        &self.learner
    }

    /// Rows of the last step that make a transition (prev_obs, action, reward, obs): learner
    /// rows alive at its start, those that died in it included. All false after a reset.
    pub fn transition_mask(&self) -> &[bool] {
        &self.transition
    }

    /// Rows that died in the last step (their `obs` row is their last observation).
    pub fn died(&self) -> &[bool] {
        &self.dying
    }

    /// The last step's (or reset's) summary.
    pub fn info(&self) -> &StepInfo {
        &self.info
    }

    pub fn done(&self) -> bool {
        self.info.done
    }

    pub fn positions(&self) -> &[Vec2] {
        &self.pos
    }

    pub fn velocities(&self) -> &[Vec2] {
        &self.vel
    }

    /// Health per row (adversarial; 0 in flocking).
    pub fn hp(&self) -> &[f64] {
        &self.hp
    }

    /// Sets one agent's health (tests and scenarios); it takes effect in the next step.
    pub fn set_hp(&mut self, i: usize, hp: f64) {
        self.hp[i] = hp;
    }

    /// Team of a row: 0 green (the learning team; everyone in flocking), 1 red.
    pub fn team(&self, i: usize) -> usize {
        usize::from(i >= self.n_green)
    }

    /// Row `i`'s observed neighbours (agent indices, nearest first, [`NONE`] = empty slot):
    /// flocking n_h; adversarial n_h/2 teammates then n_h/2 enemies.
    pub fn neighbours(&self, i: usize) -> &[u32] {
        &self.nbr[i * self.cfg.n_h..(i + 1) * self.cfg.n_h]
    }

    /// Distances matching [`Env::neighbours`] (0 for empty slots).
    pub fn neighbour_distances(&self, i: usize) -> &[f64] {
        &self.nbr_dist[i * self.cfg.n_h..(i + 1) * self.cfg.n_h]
    }

    /// Credited (attacker, victim) pairs of the last step (adversarial).
    pub fn attacks(&self) -> &[(u32, u32)] {
        &self.attack.pairs
    }
}
