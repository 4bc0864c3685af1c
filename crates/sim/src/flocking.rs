//! Flocking: the leaders' fixed motion (docs/simulator.md#flocking-leaders) and the attraction / repulsion /
//! alignment reward over each agent's observed neighbours (docs/simulator.md#flocking-reward).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::arena::{Arena, Vec2};
use crate::config::{Boundary, FlockingParams};
use crate::neighbours::NONE;
use crate::physics::VelocityLimit;

/// A leader's waypoint counts as reached within this distance, m (ref).
const WAYPOINT_REACHED: f64 = 0.1;
/// The corner points of the demo leader path (docs/scenario.md), inside |x|, |y| ≤ 2.3.
pub const DEMO_PATH: [[f64; 2]; 8] = [
    [2.0, -1.5],
    [-1.0, -1.5],
    [-1.5, -0.8],
    [-1.0, 0.0],
    [1.0, 0.0],
    [1.5, 0.8],
    [1.0, 1.5],
    [-2.0, 1.5],
];
/// Half-extent of [`DEMO_PATH`].
pub const DEMO_EXTENT: f64 = 2.3;

/// The default fixed-arena leader path: the demo path's corners scaled by (h − 0.5)/2.3 so it
/// keeps 0.5 m from the walls (docs/simulator.md#flocking-leaders Default; the corners are not rounded).
pub fn default_leader_path(half: f64) -> Vec<[f64; 2]> {
    let scale = (half - 0.5).max(0.5 * half) / DEMO_EXTENT;
    DEMO_PATH
        .iter()
        .map(|p| [p[0] * scale, p[1] * scale])
        .collect()
}

/// The leaders' motion: one shared velocity on a periodic arena, a virtual centre following
/// waypoints on a fixed one (each leader = centre + its own offset).
#[derive(Debug, Clone)]
pub(crate) struct Leaders {
    pub count: usize,
    speed: f64,
    boundary: Boundary,
    path: Vec<Vec2>,
    closed: bool,
    waypoint: usize,
    stopped: bool,
    centre: Vec2,
    /// The leaders' common velocity (periodic heading, or the centre's velocity).
    pub velocity: Vec2,
    offsets: Vec<Vec2>,
    /// Leaders obey the same velocity limits as everyone (docs/simulator.md#one-step step 7), centre included.
    limit: VelocityLimit,
}

impl Leaders {
    pub fn new(params: &FlockingParams, arena: &Arena, limit: VelocityLimit) -> Self {
        let path = params
            .leader_path
            .clone()
            .unwrap_or_else(|| default_leader_path(arena.half));
        Self {
            count: params.n_leaders,
            speed: params.leader_speed,
            boundary: arena.boundary,
            path: path.iter().map(|p| Vec2::new(p[0], p[1])).collect(),
            closed: params.leader_path_closed,
            waypoint: 0,
            stopped: false,
            centre: Vec2::zeros(),
            velocity: Vec2::zeros(),
            offsets: vec![Vec2::zeros(); params.n_leaders],
            limit,
        }
    }

    /// Starts an episode with the leaders at `pos[..count]` (drawn by the caller). Periodic: a
    /// random heading k·2π/15, k ∈ {0..15} (ref, k = 15 duplicates 0). Fixed: the centre starts
    /// at the first waypoint and each leader keeps its offset from the leaders' mean, so a single
    /// leader rides the path itself. Writes the leaders' positions and velocities.
    pub fn reset(&mut self, rng: &mut ChaCha8Rng, pos: &mut [Vec2], vel: &mut [Vec2]) {
        if self.count == 0 {
            return;
        }
        match self.boundary {
            Boundary::Periodic => {
                let k = rng.random_range(0..=15u32) as f64;
                let theta = k * std::f64::consts::TAU / 15.0;
                self.velocity = self.speed * Vec2::new(theta.cos(), theta.sin());
                self.limit.apply(&mut self.velocity);
            }
            Boundary::Fixed => self.start_on_path(self.path[0], pos, 0),
        }
        vel[..self.count].fill(self.velocity);
    }

    /// Like [`Leaders::reset`] for a hand-placed state: the leaders keep their positions; the
    /// shared velocity is the first leader's (periodic) or the centre is the leaders' mean,
    /// heading to the first waypoint (fixed).
    pub fn reset_to(&mut self, pos: &mut [Vec2], vel: &mut [Vec2]) {
        if self.count == 0 {
            return;
        }
        match self.boundary {
            Boundary::Periodic => {
                self.velocity = vel[0];
                self.limit.apply(&mut self.velocity);
            }
            Boundary::Fixed => {
                let mean = pos[..self.count].iter().sum::<Vec2>() / self.count as f64;
                self.start_on_path(mean, pos, 0);
            }
        }
        vel[..self.count].fill(self.velocity);
    }

    fn start_on_path(&mut self, centre: Vec2, pos: &mut [Vec2], waypoint: usize) {
        let mean = pos[..self.count].iter().sum::<Vec2>() / self.count as f64;
        for (o, p) in self.offsets.iter_mut().zip(&mut pos[..self.count]) {
            *o = *p - mean;
            *p = centre + *o;
        }
        self.centre = centre;
        self.waypoint = waypoint;
        self.stopped = false;
        self.velocity = Vec2::zeros();
        self.steer();
    }

    /// Points the centre's velocity at the current waypoint, advancing past reached ones.
    fn steer(&mut self) {
        if self.stopped {
            self.velocity *= 0.001;
            return;
        }
        let to = self.path[self.waypoint] - self.centre;
        if to.norm() < WAYPOINT_REACHED {
            if self.waypoint + 1 < self.path.len() {
                self.waypoint += 1;
            } else if self.closed {
                self.waypoint = 0;
            } else {
                // Ref: at the last point the velocity decays by 0.001 per step.
                self.stopped = true;
                self.velocity *= 0.001;
                return;
            }
        }
        let to = self.path[self.waypoint] - self.centre;
        let d = to.norm();
        self.velocity = if d > 0.0 {
            to * (self.speed / d)
        } else {
            Vec2::zeros()
        };
        self.limit.apply(&mut self.velocity);
    }

    /// docs/simulator.md#one-step step 6: the velocity the leaders take this step.
    pub fn steer_step(&mut self) {
        if self.count > 0 && self.boundary == Boundary::Fixed {
            self.steer();
        }
    }

    /// docs/simulator.md#one-step step 8 (fixed arena): moves the centre and overwrites the leaders' positions.
    pub fn place(&mut self, dt: f64, pos: &mut [Vec2]) {
        if self.count == 0 || self.boundary != Boundary::Fixed {
            return;
        }
        self.centre += self.velocity * dt;
        for (p, o) in pos[..self.count].iter_mut().zip(&self.offsets) {
            *p = self.centre + *o;
        }
    }
}

/// The flocking reward of one agent (docs/simulator.md#flocking-reward, ref form with dead-band) over its observed
/// neighbours `slots` at distances `dist`, with unit headings `heading` (v/(‖v‖ + 1e-8)):
/// `r = −Σ pen(d) − k_alig·‖mean_j v̂_j − v̂_i‖`, 0 without neighbours.
pub(crate) fn reward(
    params: &FlockingParams,
    i: usize,
    slots: &[u32],
    dist: &[f64],
    heading: &[Vec2],
) -> f64 {
    let mut penalty = 0.0;
    let mut heading_sum = Vec2::zeros();
    let mut count = 0usize;
    for (&j, &d) in slots.iter().zip(dist) {
        if j == NONE {
            break;
        }
        penalty += if d < params.d_ref {
            params.k_repl * (params.d_ref - d - params.dead_band)
        } else {
            params.k_attr * (d - params.d_ref - params.dead_band)
        };
        heading_sum += heading[j as usize];
        count += 1;
    }
    if count == 0 {
        return 0.0;
    }
    -penalty - params.k_alig * (heading_sum / count as f64 - heading[i]).norm()
}
