//! Mirror and twin pairs (docs/decisions/007-mirror-pairs.md): two virtual task
//! points mirrored across a face two task classes share, each scored by a skill of either class,
//! and a virtual env point of the pair's shared environment class scored by both skills.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::draw::{draw, draw_sample, EDGE_BAND};
use super::entity::SampleLibrary;
use super::rows::{Ent, Rows};

/// A step with mirror pairs draws `batch / MIRROR_PAIRS_DIVISOR` of them (32 at batch 256: 64
/// more distinct virtual entities to encode).
pub const MIRROR_PAIRS_DIVISOR: usize = 8;

impl SampleLibrary {
    /// `batch / MIRROR_PAIRS_DIVISOR` mirror pairs at random shared faces, with `twins` a twin
    /// pair after each whose two skills share an environment class.
    pub(super) fn mirror_rows(&self, twins: bool, rows: &mut Rows, rng: &mut ChaCha8Rng) {
        let n = self.n_skills as u32;
        let mut row = (8 * rows.batch + rows.rival_anchor.len()) as u32;
        for _ in 0..(rows.batch / MIRROR_PAIRS_DIVISOR).max(1) {
            let f = &self.task_faces[rng.random_range(0..self.task_faces.len())];
            let (lo_box, hi_box) = (
                &self.task_class_norm[f.lower],
                &self.task_class_norm[f.upper],
            );
            let mut p = vec![0.0; self.task_norm[0].len()];
            for (m, &slot) in self.family_slots[f.family].iter().enumerate() {
                if m != f.feature {
                    let r = (lo_box[m].0.max(hi_box[m].0), lo_box[m].1.min(hi_box[m].1));
                    p[slot] = draw(rng, r);
                }
            }
            let slot = self.family_slots[f.family][f.feature];
            let face = lo_box[f.feature].1;
            let u = rng.random_range(0.0..=EDGE_BAND);
            let mut above = p.clone();
            p[slot] = face - u * (face - lo_box[f.feature].0);
            above[slot] = face + u * (hi_box[f.feature].1 - face);
            let lows = &self.task_class_skills[f.lower];
            let sa = lows[rng.random_range(0..lows.len())];
            let highs: Vec<u32> = self.task_class_skills[f.upper]
                .iter()
                .copied()
                .filter(|&b| self.skill_env_class[b as usize] == self.skill_env_class[sa as usize])
                .collect();
            let highs = if highs.is_empty() {
                self.task_class_skills[f.upper].clone()
            } else {
                highs
            };
            let sb = highs[rng.random_range(0..highs.len())];
            let k = rows.vtask.len() as u32;
            rows.vtask.push((p, f.family));
            rows.vtask.push((above, f.family));
            for (pt, sk) in [(k, sa), (k, sb), (k + 1, sa), (k + 1, sb)] {
                rows.push(Ent::VirtualTask(pt), n + sk, n + sk, Ent::Skill(sk));
            }
            rows.mirror.push(row);
            row += 4;
            let class = self.skill_env_class[sa as usize];
            if twins && self.skill_env_class[sb as usize] == class {
                let k = rows.venv.len() as u32;
                rows.venv.push(draw_sample(
                    rng,
                    &self.env_class_norm[class],
                    self.edge_fraction,
                ));
                for sk in [sa, sb] {
                    rows.push(Ent::VirtualEnv(k), sk, sk, Ent::Skill(sk));
                }
                rows.twin.push(row);
                row += 2;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::samples::entity::tests::face_samples;
    use crate::samples::soft::tests::face_sampling;
    use crate::samples::SoftSampling;

    #[test]
    fn mirror_pairs_lie_on_either_side_of_a_shared_face_at_the_same_fraction_of_each_class() {
        let s = face_samples();
        // the flocking classes of the paper library meet at six r_perc faces (r_perc is feature 3)
        assert_eq!(s.task_faces.len(), 6);
        assert!(s.task_faces.iter().all(|f| f.feature == 3));
        for f in &s.task_faces {
            let (lo, hi) = (&s.task_class_norm[f.lower], &s.task_class_norm[f.upper]);
            assert_eq!(lo[f.feature].1, hi[f.feature].0);
        }
        let soft = SoftSampling {
            mirrors: true,
            ..face_sampling()
        };
        let batch = 256;
        let b = s.step_batch(batch, soft, &mut ChaCha8Rng::seed_from_u64(4));
        assert_eq!(b.mirror.len(), batch / MIRROR_PAIRS_DIVISOR);
        assert_eq!(b.head.len(), 8 * batch + 4 * b.mirror.len());
        let n = s.n_skills as u32;
        let first_virtual_task = (b.env_used.len() + b.virtual_env + b.task_used.len()) as u32;
        let task_from = (b.env_used.len() + b.virtual_env) as usize;
        let n_fam = s.family_slots.len();
        let point = |head: u32| -> Vec<f64> {
            let row = head as usize - task_from;
            b.task_inputs[row * s.task_dim + n_fam..(row + 1) * s.task_dim]
                .iter()
                .map(|&x| x as f64)
                .collect()
        };
        for &r in &b.mirror {
            let r = r as usize;
            assert!(b.head[r..r + 4].iter().all(|&h| h >= first_virtual_task));
            assert_eq!(
                b.head[r],
                b.head[r + 1],
                "one point below the face, two skills"
            );
            assert_eq!(
                b.head[r + 2],
                b.head[r + 3],
                "one point above the face, two skills"
            );
            assert_eq!(
                (b.rel_w[r], b.rel_w[r + 1]),
                (b.rel_w[r + 2], b.rel_w[r + 3])
            );
            let (a, c) = (b.rel_w[r] - n, b.rel_w[r + 1] - n);
            let (ca, cc) = (
                s.skill_task_class[a as usize],
                s.skill_task_class[c as usize],
            );
            let f = s
                .task_faces
                .iter()
                .find(|f| f.lower == ca && f.upper == cc)
                .expect("the two skills' classes share a face");
            assert_eq!(s.skill_env_class[a as usize], s.skill_env_class[c as usize]);
            let slot = s.family_slots[f.family][f.feature];
            let (below, above) = (point(b.head[r]), point(b.head[r + 2]));
            assert!(
                s.task_class_margin(&below, f.family, ca) < 1e-6,
                "below is in the lower class"
            );
            assert!(
                s.task_class_margin(&above, f.family, cc) < 1e-6,
                "above is in the upper class"
            );
            let (lo, hi) = (
                &s.task_class_norm[ca][f.feature],
                &s.task_class_norm[cc][f.feature],
            );
            let face = lo.1;
            let (u_below, u_above) = (
                (face - below[slot]) / (lo.1 - lo.0),
                (above[slot] - face) / (hi.1 - hi.0),
            );
            assert!((u_below - u_above).abs() < 1e-5 && u_below <= EDGE_BAND + 1e-6);
            for (j, (x, y)) in below.iter().zip(&above).enumerate() {
                if j != slot {
                    assert_eq!(x, y, "the pair differs in the face's feature only");
                }
            }
        }
    }

    #[test]
    fn twin_rows_score_one_env_point_of_a_mirror_pairs_shared_class_by_both_skills() {
        let s = face_samples();
        let soft = SoftSampling {
            mirrors: true,
            twins: true,
            ..face_sampling()
        };
        let batch = 256;
        let b = s.step_batch(batch, soft, &mut ChaCha8Rng::seed_from_u64(4));
        // every mirror pair of the paper library has two skills of one environment class
        assert_eq!(b.twin.len(), b.mirror.len());
        assert_eq!(
            b.head.len(),
            8 * batch + 4 * b.mirror.len() + 2 * b.twin.len()
        );
        let n = s.n_skills as u32;
        let (first_virtual, end_virtual) = (b.env_used.len(), b.env_used.len() + b.virtual_env);
        for (&m, &t) in b.mirror.iter().zip(&b.twin) {
            let (m, t) = (m as usize, t as usize);
            assert_eq!(t, m + 4, "a pair's twin rows follow its mirror rows");
            assert_eq!(b.head[t], b.head[t + 1], "one env point, two skills");
            let h = b.head[t] as usize;
            assert!(
                (first_virtual..end_virtual).contains(&h),
                "a virtual env point"
            );
            let (a, c) = (b.rel_w[t], b.rel_w[t + 1]);
            assert!(a < n && c < n, "env relations");
            assert_eq!((b.rel_d[t], b.rel_d[t + 1]), (a, c));
            assert_eq!((b.tail[t], b.tail[t + 1]), (b.tail[m], b.tail[m + 1]));
            assert_eq!((a + n, c + n), (b.rel_w[m], b.rel_w[m + 1]));
            let class = s.skill_env_class[a as usize];
            assert_eq!(class, s.skill_env_class[c as usize]);
            let point: Vec<f64> = b.env_inputs[h * s.env_dim..(h + 1) * s.env_dim]
                .iter()
                .map(|&x| x as f64)
                .collect();
            assert!(
                s.env_class_margin(&point, class) < 1e-6,
                "the point lies in the shared class"
            );
        }
        // without the twin loss no twin rows are drawn
        let b = s.step_batch(
            batch,
            SoftSampling {
                twins: false,
                ..soft
            },
            &mut ChaCha8Rng::seed_from_u64(4),
        );
        assert!(b.twin.is_empty());
        assert_eq!(b.head.len(), 8 * batch + 4 * b.mirror.len());
    }
}
