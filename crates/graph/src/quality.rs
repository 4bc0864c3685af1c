//! How well a model answers its own library: seeded query points inside every skill's classes —
//! the centre, points near each class edge and uniform draws — must each be answered `select`
//! with that skill (a point exactly on an edge two classes share may select either).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::manifest::SkillSpec;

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
/// (docs/decisions/008-twin-pairs.md). Every in-class point
/// measured that went to the neighbour lay this close; the switch itself can lie farther off at a
/// few places on a face ([`FACE_SWITCH_BOUND`]).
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
        let all = all_ranges(s);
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

/// A face two skills' classes share: `lower`'s range of one feature ends where `upper`'s begins,
/// and every other range of the two overlaps (same family). Features are numbered env first, then
/// task, as in [`SkillSpec`].
#[derive(Clone, Debug, PartialEq)]
pub struct SharedFace {
    pub lower: usize,
    pub upper: usize,
    pub feature: usize,
    /// The feature's value on the face.
    pub value: f64,
}

fn all_ranges(s: &SkillSpec) -> Vec<(f64, f64)> {
    s.env_ranges.iter().chain(&s.task_ranges).copied().collect()
}

/// Every face two skills' classes share (each pair once, the lower class first). It compares every
/// pair of skills, so it is meant for a library's own quality figures, not a query path.
pub fn shared_faces(skills: &[SkillSpec]) -> Vec<SharedFace> {
    let mut faces = Vec::new();
    for (i, a) in skills.iter().enumerate() {
        let ra = all_ranges(a);
        for (j, b) in skills.iter().enumerate() {
            if i == j || a.family != b.family {
                continue;
            }
            let rb = all_ranges(b);
            let touching: Vec<usize> = (0..ra.len())
                .filter(|&k| {
                    ra[k].1 > ra[k].0 && rb[k].1 > rb[k].0 && (ra[k].1 - rb[k].0).abs() < 1e-12
                })
                .collect();
            let overlap = (0..ra.len()).all(|k| {
                touching.contains(&k) || ra[k].0.max(rb[k].0) <= ra[k].1.min(rb[k].1) + 1e-12
            });
            if let ([k], true) = (touching.as_slice(), overlap) {
                faces.push(SharedFace {
                    lower: i,
                    upper: j,
                    feature: *k,
                    value: ra[*k].1,
                });
            }
        }
    }
    faces
}

/// The answer is looked for within this fraction of each class's width on either side of a
/// shared face.
pub const SWITCH_SEARCH: f64 = 0.05;

/// Where two skills' classes share a face, the answer turns from one to the other within this
/// fraction of a class width of it ([`face_switches`]). Measured on the paper library's 12 faces
/// (64 points each): the largest offset is 0.85 % with the shipped model and 0.85–2.05 % over six
/// training seeds, the median 0.16–0.32 % (docs/decisions/README.md, "Where the answer switches at a
/// shared face").
pub const FACE_SWITCH_BOUND: f64 = 0.025;

/// Where the answer turns from one skill to the other across a shared face, on the line through
/// one point of the face along its feature.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceSwitch {
    /// Index into the faces the switches were measured for.
    pub face: usize,
    /// Where S_lower − S_upper changes sign, in class widths from the face: negative inside the
    /// lower class (a fraction of its width), positive inside the upper one. `None` when it keeps
    /// one sign within [`SWITCH_SEARCH`] on both sides (one skill wins across the face).
    pub offset: Option<f64>,
    /// A third skill scores above both at the switch.
    pub other_first: bool,
}

/// `per_face` seeded points on each face (the other features uniform where the two classes
/// overlap), and for each the switch found by bisection to 1e-9 of a class width. `score` gives
/// every skill's S for raw env features, a family and its raw task features.
pub fn face_switches(
    skills: &[SkillSpec],
    faces: &[SharedFace],
    per_face: usize,
    seed: u64,
    mut score: impl FnMut(&[f64], usize, &[f64]) -> Vec<f32>,
) -> Vec<FaceSwitch> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(faces.len() * per_face);
    for (n, f) in faces.iter().enumerate() {
        let (a, b) = (&skills[f.lower], &skills[f.upper]);
        let (ra, rb) = (all_ranges(a), all_ranges(b));
        let n_env = a.env_ranges.len();
        let (below, above) = (
            ra[f.feature].1 - ra[f.feature].0,
            rb[f.feature].1 - rb[f.feature].0,
        );
        for _ in 0..per_face {
            let mut p: Vec<f64> = (0..ra.len())
                .map(|k| draw(&mut rng, (ra[k].0.max(rb[k].0), ra[k].1.min(rb[k].1))))
                .collect();
            let mut at = |t: f64| {
                p[f.feature] = f.value + t * if t < 0.0 { below } else { above };
                score(&p[..n_env], a.family, &p[n_env..])
            };
            let diff = |s: &[f32]| s[f.lower] - s[f.upper];
            let (mut lo, mut hi) = (-SWITCH_SEARCH, SWITCH_SEARCH);
            let (d_lo, d_hi) = (diff(&at(lo)), diff(&at(hi)));
            if d_lo <= 0.0 || d_hi >= 0.0 {
                out.push(FaceSwitch {
                    face: n,
                    offset: None,
                    other_first: false,
                });
                continue;
            }
            while hi - lo > 1e-9 {
                let mid = 0.5 * (lo + hi);
                if diff(&at(mid)) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let t = 0.5 * (lo + hi);
            let s = at(t);
            let pair = s[f.lower].max(s[f.upper]);
            out.push(FaceSwitch {
                face: n,
                offset: Some(t),
                other_first: s
                    .iter()
                    .enumerate()
                    .any(|(k, &v)| k != f.lower && k != f.upper && v > pair),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::tests::shipped;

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

    fn spec(name: &str, family: usize, task_ranges: Vec<(f64, f64)>) -> SkillSpec {
        SkillSpec {
            name: name.into(),
            family,
            env_class: 0,
            task_class: 0,
            env_ranges: vec![(0.0, 1.0)],
            task_ranges,
            obs_dim: 1,
            act_dim: 1,
        }
    }

    #[test]
    fn shared_faces_are_touching_ranges_with_every_other_range_overlapping() {
        let skills = vec![
            spec("a", 0, vec![(0.0, 1.0), (0.0, 1.0)]),
            spec("b", 0, vec![(1.0, 2.0), (0.5, 1.5)]),
            // touches a at x = 1 but its y range lies apart from a's
            spec("c", 0, vec![(1.0, 2.0), (2.5, 3.0)]),
            // touches a in x and y at once: a corner, not a face
            spec("d", 0, vec![(1.0, 2.0), (1.0, 2.0)]),
            // another family
            spec("e", 1, vec![(1.0, 2.0), (0.0, 1.0)]),
        ];
        let faces = shared_faces(&skills);
        assert_eq!(
            faces,
            vec![SharedFace {
                lower: 0,
                upper: 1,
                feature: 1,
                value: 1.0
            }]
        );
        // the paper library: the flocking skills' r_perc classes share 12 faces
        let paper = shipped().resolve().unwrap().skills;
        let faces = shared_faces(&paper);
        assert_eq!(faces.len(), 12);
        let r_perc = paper[0].env_ranges.len() + 3;
        assert!(faces.iter().all(|f| f.feature == r_perc
            && paper[f.lower].task_ranges[3].1 == f.value
            && paper[f.upper].task_ranges[3].0 == f.value));
    }

    #[test]
    fn a_face_switch_is_where_the_two_scores_cross_in_class_widths_from_the_face() {
        // a: x in [0, 1]; b: x in [1, 3] (width 2); c scores 0.5 everywhere
        let skills = vec![
            spec("a", 0, vec![(0.0, 1.0)]),
            spec("b", 0, vec![(1.0, 3.0)]),
            spec("c", 1, vec![(0.0, 1.0)]),
        ];
        let faces = shared_faces(&skills);
        assert_eq!(faces.len(), 1);
        // the scores cross at x = 1.006: 0.3 % of b's width above the face
        let crossing = |x: f64| {
            vec![
                (0.9 - (x - 1.006)) as f32,
                (0.9 + 2.0 * (x - 1.006)) as f32,
                0.5,
            ]
        };
        let sw = face_switches(&skills, &faces, 3, 1, |_, _, t| crossing(t[0]));
        assert_eq!(sw.len(), 3);
        for s in &sw {
            assert!((s.offset.unwrap() - 0.003).abs() < 1e-6, "{s:?}");
            assert!(!s.other_first);
        }
        // crossing 0.02 below the face: 2 % of a's width inside a, and c first there
        let sw = face_switches(&skills, &faces, 1, 1, |_, _, t| {
            let mut s = crossing(t[0] + 0.026);
            s[2] = 0.95;
            s
        });
        assert!((sw[0].offset.unwrap() + 0.02).abs() < 1e-6, "{sw:?}");
        assert!(sw[0].other_first);
        // a wins on both sides of the face: no switch within SWITCH_SEARCH
        let sw = face_switches(&skills, &faces, 1, 1, |_, _, _| vec![0.99, 0.9, 0.0]);
        assert_eq!(sw[0].offset, None);
    }
}
