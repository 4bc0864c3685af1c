//! The shared physics of one step (docs/simulator.md#one-step): agent–agent contact forces, wall forces
//! and the velocity limits (v_max clip, v_min floor).

use crate::arena::{Arena, Vec2};
use crate::config::{SimConfig, VelocityClip};
use crate::neighbours::{Grid, NONE};

/// Each agent's observed neighbours on the current positions (the last observation pass):
/// `n_h` slots per row, nearest first, the first `k_team` teammates, then opponents.
pub(crate) struct NeighbourLists<'a> {
    pub slots: &'a [u32],
    pub dist: &'a [f64],
    pub n_h: usize,
    pub k_team: usize,
    pub r_perc: f64,
}

/// Adds the agent–agent contact forces (docs/simulator.md#one-step step 2), on i: `k_ball·|δ|·(p_i − p_j)/(d + 1e-8)`
/// for every alive j closer than r_i + r_j. Dead agents have no contacts (docs/simulator.md#adversarial-attacks-health-rewards Default).
///
/// The contact partners come from the neighbour lists whenever those are provably complete
/// within the contact reach — a list that is not full holds every agent of its group within
/// r_perc ≥ reach; a full one every agent closer than its last entry — otherwise from the grid.
#[allow(clippy::too_many_arguments)]
pub(crate) fn add_contact_forces(
    cfg: &SimConfig,
    arena: &Arena,
    pos: &[Vec2],
    alive: &[bool],
    n_green: usize,
    grids: &[Grid],
    lists: &NeighbourLists<'_>,
    force: &mut [Vec2],
) {
    let reach = 2.0 * cfg.radius;
    if cfg.k_ball == 0.0 || reach == 0.0 {
        return;
    }
    let n_h = lists.n_h;
    for i in 0..pos.len() {
        if !alive[i] {
            continue;
        }
        let p = pos[i];
        let mut f = Vec2::zeros();
        let mut push = |j: u32, delta: Vec2, d: f64| {
            if j as usize != i && alive[j as usize] && d < reach {
                f -= delta * (cfg.k_ball * (reach - d) / (d + 1e-8));
            }
        };
        let team = usize::from(i >= n_green);
        for (group, range) in [(team, 0..lists.k_team), (1 - team, lists.k_team..n_h)] {
            if range.is_empty() {
                continue;
            }
            let slots = &lists.slots[i * n_h + range.start..i * n_h + range.end];
            let dist = &lists.dist[i * n_h + range.start..i * n_h + range.end];
            let last = slots.len() - 1;
            if lists.r_perc >= reach && (slots[last] == NONE || dist[last] >= reach) {
                for (&j, &d) in slots.iter().zip(dist) {
                    if j == NONE || d >= reach {
                        break;
                    }
                    push(j, arena.delta(p, pos[j as usize]), d);
                }
            } else {
                grids[group]
                    .for_each_within(arena, p, reach, |j, d2, delta| push(j, delta, d2.sqrt()));
            }
        }
        force[i] += f;
    }
}

/// The spring-and-damper wall force on one agent in a fixed arena (docs/simulator.md#one-step step 3).
#[inline]
pub(crate) fn wall_force(cfg: &SimConfig, half: f64, p: Vec2, v: Vec2) -> Vec2 {
    let r = cfg.radius;
    let mut f = Vec2::zeros();
    for axis in 0..2 {
        let low = (p[axis] - r) + half; // e_left / e_bottom
        let high = half - (p[axis] + r); // e_right / e_top
        let mut contacts = 0.0;
        if low < 0.0 {
            f[axis] += cfg.k_wall * -low;
            contacts += 1.0;
        }
        if high < 0.0 {
            f[axis] -= cfg.k_wall * -high;
            contacts += 1.0;
        }
        f[axis] -= cfg.c_wall * contacts * v[axis];
    }
    f
}

/// The velocity limits of docs/simulator.md#one-step step 7: the v_max clip (per component or on the norm) and the
/// v_min floor (a zero velocity stays zero: it has no direction to rescale).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct VelocityLimit {
    clip: VelocityClip,
    v_max: f64,
    v_min: f64,
}

impl VelocityLimit {
    pub fn new(cfg: &SimConfig) -> Self {
        Self {
            clip: cfg.velocity_clip,
            v_max: cfg.v_max,
            v_min: cfg.v_min,
        }
    }

    #[inline]
    pub fn apply(&self, v: &mut Vec2) {
        match self.clip {
            VelocityClip::Component => {
                v.x = v.x.clamp(-self.v_max, self.v_max);
                v.y = v.y.clamp(-self.v_max, self.v_max);
            }
            VelocityClip::Norm => {
                let n = v.norm();
                if n > self.v_max {
                    *v *= self.v_max / n;
                }
            }
        }
        if self.v_min > 0.0 {
            let n = v.norm();
            if n > 0.0 && n < self.v_min {
                *v *= self.v_min / n;
            }
        }
    }
}
