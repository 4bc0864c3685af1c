//! Adversarial: attack geometry, health, the survival / situation rewards (docs/simulator.md#adversarial-attacks-health-rewards)
//! and the red team's scripted pursuit policy (docs/simulator.md#the-scripted-red-team).

use crate::arena::{Arena, Vec2};
use crate::config::{AdversarialParams, RedPolicy, SimError};
use crate::neighbours::{Grid, TopK, NONE};

/// Team index of the learning (green) team; red is 1.
pub const GREEN: usize = 0;
/// Team index of the scripted (red) team.
pub const RED: usize = 1;

/// Whether `k` (at `p_k` with velocity `v_k`) attacks victim `i` (velocity `v_i`), with
/// `delta = p_k − p_i` (min-image) at distance `d`: k is inside i's rear cone (θ_I > (1 − k_ang)π)
/// and heading at i (θ_II < k_ang·π), within r_atta (checked by the caller). Comparing cosines
/// instead of angles is exact up to rounding: arccos is decreasing. A zero velocity gives
/// cos = 0 (θ = π/2), so a stationary agent neither attacks nor is attacked (docs/simulator.md#adversarial-attacks-health-rewards).
#[inline]
pub fn attacks(cos_k: f64, v_i: Vec2, v_k: Vec2, delta: Vec2, d: f64) -> bool {
    let cos_1 = v_i.dot(&delta) / (v_i.norm() * d + 1e-8);
    let cos_2 = -v_k.dot(&delta) / (v_k.norm() * d + 1e-8);
    // θ_I > (1 − k)π ⇔ cos θ_I < cos((1 − k)π) = −cos(kπ);  θ_II < kπ ⇔ cos θ_II > cos(kπ).
    cos_1 < -cos_k && cos_2 > cos_k
}

/// Scratch and per-step results of the attack pass.
#[derive(Debug, Clone, Default)]
pub(crate) struct AttackPass {
    candidates: Vec<(f64, u32)>,
    /// Credited (attacker, victim) pairs of the last step.
    pub pairs: Vec<(u32, u32)>,
    /// Health lost to attacks in the last step per team (green, red).
    pub damage: [f64; 2],
}

impl AttackPass {
    /// Scratch for `total` agents of which at most `n_o` attack one victim: at most
    /// `total · min(n_o, total)` credited pairs per step. Sizes are checked, not assumed.
    pub fn new(total: usize, n_o: usize) -> Result<Self, SimError> {
        let pairs = total
            .checked_mul(n_o.min(total))
            .ok_or_else(|| SimError::Invalid {
                field: "task.n_o",
                message: format!("{total} agents × n_o = {n_o} attack pairs overflow"),
            })?;
        let mut candidates = Vec::new();
        let mut pair_buf = Vec::new();
        let too_big = |what: &str| SimError::Invalid {
            field: "task.n_o",
            message: format!("cannot allocate the {what} of {total} agents with n_o = {n_o}"),
        };
        candidates
            .try_reserve_exact(total)
            .map_err(|_| too_big("attack candidates"))?;
        pair_buf
            .try_reserve_exact(pairs)
            .map_err(|_| too_big("attack pairs"))?;
        Ok(Self {
            candidates,
            pairs: pair_buf,
            damage: [0.0; 2],
        })
    }

    /// One attack / health update (docs/simulator.md#adversarial-attacks-health-rewards) on the post-move state of the agents alive at
    /// the start of the step. Updates `hp`, marks `dying`, adds rewards. Victims are processed
    /// independently from the same state, so a victim killed now still attacks now.
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &mut self,
        params: &AdversarialParams,
        ref_compat: bool,
        arena: &Arena,
        pos: &[Vec2],
        vel: &[Vec2],
        alive: &[bool],
        n_green: usize,
        grids: &[Grid],
        hp: &mut [f64],
        dying: &mut [bool],
        rewards: &mut [f32],
    ) {
        let cos_k = (params.k_ang * std::f64::consts::PI).cos();
        let regen = if ref_compat {
            0.1
        } else {
            params.regen_fraction * params.delta_h
        };
        self.pairs.clear();
        self.damage = [0.0; 2];
        for i in 0..pos.len() {
            if !alive[i] {
                continue;
            }
            let team = usize::from(i >= n_green);
            self.candidates.clear();
            grids[1 - team].for_each_within(arena, pos[i], params.r_atta, |k, d2, delta| {
                if alive[k as usize] && attacks(cos_k, vel[i], vel[k as usize], delta, d2.sqrt()) {
                    self.candidates.push((d2, k));
                }
            });
            if self.candidates.is_empty() {
                hp[i] = (hp[i] + regen).min(params.hp_max);
                continue;
            }
            let credited = self.candidates.len().min(params.n_o);
            if self.candidates.len() > credited {
                self.candidates
                    .select_nth_unstable_by(credited - 1, |a, b| {
                        a.partial_cmp(b).expect("finite distances")
                    });
            }
            let damage = params.delta_h * credited as f64;
            self.damage[team] += damage;
            rewards[i] -= (params.k_damage * damage) as f32;
            hp[i] = (hp[i] - damage).min(params.hp_max);
            let dies = hp[i] <= 0.0;
            dying[i] = dies;
            // Ref compat: only the learning (green) side's terms — green's credits, red's deaths.
            let credit_attacker = !ref_compat || team == RED;
            if dies && (!ref_compat || team == RED) {
                rewards[i] -= params.k_surv as f32;
            }
            for &(_, k) in &self.candidates[..credited] {
                self.pairs.push((k, i as u32));
                if credit_attacker {
                    rewards[k as usize] +=
                        (params.k_situ + if dies { params.k_surv } else { 0.0 }) as f32;
                }
            }
        }
    }
}

/// The scripted red force on each alive red agent (docs/simulator.md#the-scripted-red-team, [`RedPolicy::force`]): pursue the
/// nearest alive green agent (`paper`: the agent itself, force clipped to ±1 like green's;
/// `reference`: a point 0.2 m behind it, unclipped), times the action gain; added to `force`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn red_forces(
    red: &RedPolicy,
    gain: f64,
    arena: &Arena,
    pos: &[Vec2],
    vel: &[Vec2],
    alive: &[bool],
    n_green: usize,
    green_grid: &Grid,
    force: &mut [Vec2],
) {
    let mut top = TopK::new(1);
    for i in n_green..pos.len() {
        if !alive[i] {
            continue;
        }
        top.clear();
        green_grid.k_nearest(
            arena,
            pos[i],
            NONE,
            |j| alive[j as usize],
            f64::INFINITY,
            &mut top,
        );
        let Some((_, k)) = top.iter().next() else {
            continue;
        };
        let (p_k, v_k) = (pos[k as usize], vel[k as usize]);
        let d = arena.delta(pos[i], p_k);
        let f = red.force([d.x, d.y], [vel[i].x, vel[i].y], [v_k.x, v_k.y]);
        force[i] += Vec2::new(f[0], f[1]) * gain;
    }
}
