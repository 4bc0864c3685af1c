//! How well a model answers its own library: seeded query points inside every skill's classes —
//! the centre, points near each class edge and uniform draws — must each be answered `select`
//! with that skill (a point exactly on an edge two classes share may select either).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::library::SkillSpec;

/// Edge points sit this fraction of the class width inside the class.
pub const EDGE_INSET: f64 = 0.02;
/// In-class points per skill the model quality counts (centre, two per varying feature, the rest
/// uniform).
pub const DEFAULT_POINTS_PER_SKILL: usize = 24;
/// About this many in-class queries measure a model's stored quality (fewer points per skill in
/// libraries above `POINT_BUDGET / DEFAULT_POINTS_PER_SKILL` = 32 skills).
pub const POINT_BUDGET: usize = 32 * DEFAULT_POINTS_PER_SKILL;
/// Seed of the quality points (fixed, so every model is measured on the same points).
pub const QUALITY_SEED: u64 = 0x5eed;

/// A query point inside one skill's classes, and the skills that may select it.
#[derive(Clone, Debug, PartialEq)]
pub struct InClassPoint {
    pub skill: usize,
    pub env: Vec<f64>,
    pub family: usize,
    pub task: Vec<f64>,
    /// The skill itself and every skill of the same family whose classes also contain the point
    /// (only possible on a shared edge, or for classes that overlap).
    pub accept: Vec<usize>,
}

/// A point within this fraction of its own class's width of another class of its family lies next
/// to a face the two share: there the two skills' scores differ by less than 0.001, and the
/// half-precision rounding alone moves the switch by about 0.1 % of a class width
/// (docs/decisions.md, "Twin pairs: one env score per environment class").
pub const SHARED_FACE_BAND: f64 = 0.01;

impl InClassPoint {
    /// The skills of the point's family, other than those it accepts, whose classes hold the point
    /// once each of their ranges is widened by `band` × the width of the point's own class in that
    /// feature (a feature with a single value is not widened): the neighbours across a face the
    /// point lies within `band` of.
    pub fn neighbours_within(&self, skills: &[SkillSpec], band: f64) -> Vec<usize> {
        let own = &skills[self.skill];
        let widened = |x: &[f64], theirs: &[(f64, f64)], mine: &[(f64, f64)]| {
            x.iter()
                .zip(theirs)
                .zip(mine)
                .all(|((&v, &(lo, hi)), &(a, b))| {
                    let pad = band * (b - a) + 1e-12;
                    v >= lo - pad && v <= hi + pad
                })
        };
        skills
            .iter()
            .enumerate()
            .filter(|(j, o)| {
                !self.accept.contains(j)
                    && o.family == self.family
                    && widened(&self.env, &o.env_ranges, &own.env_ranges)
                    && widened(&self.task, &o.task_ranges, &own.task_ranges)
            })
            .map(|(j, _)| j)
            .collect()
    }
}

fn inside(x: &[f64], ranges: &[(f64, f64)]) -> bool {
    x.iter()
        .zip(ranges)
        .all(|(&v, &(lo, hi))| v >= lo - 1e-12 && v <= hi + 1e-12)
}

fn draw(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// `per_skill` points inside each skill's classes (seeded): the centre first, then for every
/// feature with a non-empty range one point [`EDGE_INSET`] inside each end (other features drawn
/// uniformly), then uniform draws. Features shared by env and task are drawn independently.
pub fn in_class_points(skills: &[SkillSpec], per_skill: usize, seed: u64) -> Vec<InClassPoint> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(skills.len() * per_skill);
    for (i, s) in skills.iter().enumerate() {
        let all: Vec<(f64, f64)> = s.env_ranges.iter().chain(&s.task_ranges).copied().collect();
        let n_env = s.env_ranges.len();
        let varying: Vec<usize> = (0..all.len()).filter(|&j| all[j].1 > all[j].0).collect();
        for k in 0..per_skill {
            let mut p: Vec<f64> = if k == 0 {
                all.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect()
            } else {
                all.iter().map(|&r| draw(&mut rng, r)).collect()
            };
            if k >= 1 && k <= 2 * varying.len() {
                let j = varying[(k - 1) / 2];
                let (lo, hi) = all[j];
                p[j] = if k % 2 == 1 {
                    lo + EDGE_INSET * (hi - lo)
                } else {
                    hi - EDGE_INSET * (hi - lo)
                };
            }
            let (env, task) = (p[..n_env].to_vec(), p[n_env..].to_vec());
            let accept = skills
                .iter()
                .enumerate()
                .filter(|(j, o)| {
                    *j == i
                        || (o.family == s.family
                            && inside(&env, &o.env_ranges)
                            && inside(&task, &o.task_ranges))
                })
                .map(|(j, _)| j)
                .collect();
            out.push(InClassPoint {
                skill: i,
                env,
                family: s.family,
                task,
                accept,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::library::tests::shipped;

    #[test]
    fn points_lie_inside_their_classes_and_shared_edges_accept_both_neighbours() {
        let skills = shipped().resolve().unwrap().skills;
        let points = in_class_points(&skills, 12, 1);
        assert_eq!(points.len(), 32 * 12);
        for p in &points {
            let s = &skills[p.skill];
            assert!(inside(&p.env, &s.env_ranges) && inside(&p.task, &s.task_ranges));
            assert_eq!(p.accept[0].min(p.skill), p.accept[0]);
            assert!(p.accept.contains(&p.skill));
        }
        // floc_3 r_perc [2.5, 3.5] points near 2.5 are inside floc_3 only
        let floc3 = skills
            .iter()
            .position(|s| s.name == "floc_3_fixed")
            .unwrap();
        let near_edge = points
            .iter()
            .filter(|p| p.skill == floc3 && (p.task[3] - 2.52).abs() < 1e-9)
            .count();
        assert_eq!(near_edge, 1);
        assert!(points
            .iter()
            .filter(|p| p.skill == floc3)
            .all(|p| p.accept == vec![floc3]));
        // floc_3's point 2 % inside its r_perc edge at 2.5 is not within 1 % of floc_1's class;
        // the same point moved to 0.5 % inside is, and only floc_1's
        let p = points
            .iter()
            .find(|p| p.skill == floc3 && (p.task[3] - 2.52).abs() < 1e-9)
            .unwrap();
        assert!(p.neighbours_within(&skills, SHARED_FACE_BAND).is_empty());
        let mut closer = p.clone();
        closer.task[3] = 2.505;
        let floc1_ = skills
            .iter()
            .position(|s| s.name == "floc_1_fixed")
            .unwrap();
        assert_eq!(
            closer.neighbours_within(&skills, SHARED_FACE_BAND),
            vec![floc1_]
        );
        // a point exactly on the shared edge r_perc = 2.5 would accept floc_1 and floc_3
        let on_edge = [1.0, 0.0, 0.4, 2.5];
        let floc1 = skills
            .iter()
            .position(|s| s.name == "floc_1_fixed")
            .unwrap();
        assert!(
            inside(&on_edge, &skills[floc1].task_ranges)
                && inside(&on_edge, &skills[floc3].task_ranges)
        );
    }
}
