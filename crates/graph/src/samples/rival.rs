//! Rival rows (docs/decisions/006-select-hinge.md): a positive's sample that lies next to
//! another class, scored by a skill of that class, for the rival hinge.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::classes::RIVAL_REACH;
use super::entity::SampleLibrary;
use super::rows::{Ent, Rows};

/// A rival row looks for the nearest class among at most this many of the positive's class
/// neighbours (drawn at random when it has more), so a step's cost stays linear in the batch.
pub const MAX_RIVAL_CANDIDATES: usize = 16;

impl SampleLibrary {
    /// A rival row for every positive whose sample lies within [`RIVAL_REACH`] of a neighbour
    /// class, each with its anchor, the positive's row.
    pub(super) fn rival_rows(
        &self,
        env_pos: &[(u32, u32)],
        task_pos: &[(u32, u32)],
        rows: &mut Rows,
        rng: &mut ChaCha8Rng,
    ) {
        let (n, batch) = (self.n_skills as u32, rows.batch);
        for (k, &(e, s)) in env_pos.iter().enumerate() {
            let p = &self.env_norm[e as usize];
            let classes = &self.env_neighbours[self.skill_env_class[s as usize]];
            let near = nearest(classes, rng, |c| self.env_class_margin(p, c));
            if let Some((c, _)) = near {
                let skills = &self.env_class_skills[c];
                let b = skills[rng.random_range(0..skills.len())];
                rows.push(Ent::Env(e), b, b, Ent::Skill(b));
                rows.rival_anchor.push(k as u32);
            }
        }
        for (k, &(t, s)) in task_pos.iter().enumerate() {
            let (p, fam) = (&self.task_norm[t as usize], self.task_family[t as usize]);
            let classes = &self.task_neighbours[self.skill_task_class[s as usize]];
            let near = nearest(classes, rng, |c| self.task_class_margin(p, fam, c));
            if let Some((c, _)) = near {
                let skills = &self.task_class_skills[c];
                let b = skills[rng.random_range(0..skills.len())];
                rows.push(Ent::Task(t), n + b, n + b, Ent::Skill(b));
                rows.rival_anchor.push((batch + k) as u32);
            }
        }
    }
}

/// The class among `candidates` nearest a sample by `margin`, if one is nearer than
/// [`RIVAL_REACH`] without containing it (a class that contains the sample may select it too);
/// among [`MAX_RIVAL_CANDIDATES`] random ones when there are more.
fn nearest(
    candidates: &[usize],
    rng: &mut ChaCha8Rng,
    margin: impl Fn(usize) -> f64,
) -> Option<(usize, f64)> {
    let within = |c: usize| Some((c, margin(c))).filter(|&(_, d)| d > 0.0 && d < RIVAL_REACH);
    let closer = |a: Option<(usize, f64)>, b: Option<(usize, f64)>| match (a, b) {
        (Some(x), Some(y)) if y.1 < x.1 => Some(y),
        (None, y) => y,
        (x, _) => x,
    };
    if candidates.len() <= MAX_RIVAL_CANDIDATES {
        candidates.iter().map(|&c| within(c)).fold(None, closer)
    } else {
        (0..MAX_RIVAL_CANDIDATES)
            .map(|_| within(candidates[rng.random_range(0..candidates.len())]))
            .fold(None, closer)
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
    fn rival_rows_score_a_positive_next_to_another_class_with_that_classs_skill() {
        let s = face_samples();
        let soft = SoftSampling {
            rivals: true,
            ..face_sampling()
        };
        let batch = 256;
        let b = s.step_batch(batch, soft, &mut ChaCha8Rng::seed_from_u64(3));
        assert!(b.rival_anchor.len() > 20, "{}", b.rival_anchor.len());
        assert_eq!(b.head.len(), 8 * batch + b.rival_anchor.len());
        let n = s.n_skills as u32;
        let task_from = (b.env_used.len() + b.virtual_env) as u32;
        for (k, &a) in b.rival_anchor.iter().enumerate() {
            let (r, a) = (8 * batch + k, a as usize);
            // env positives have no neighbour class in the paper library
            assert!((batch..2 * batch).contains(&a), "anchor {a}");
            assert_eq!(
                b.head[r], b.head[a],
                "the rival scores the positive's own sample"
            );
            let (own, rival) = (b.rel_w[a] - n, b.rel_w[r] - n);
            let sample = b.task_used[(b.head[a] - task_from) as usize] as usize;
            let own_class = s.skill_task_class[own as usize];
            let rival_class = s.skill_task_class[rival as usize];
            assert_eq!(s.task_class[sample], own_class);
            assert!(s.task_neighbours[own_class].contains(&rival_class));
            let d = s.task_class_margin(&s.task_norm[sample], s.task_family[sample], rival_class);
            assert!(d > 0.0 && d < RIVAL_REACH, "δ {d}");
        }
        let none = s.step_batch(
            batch,
            SoftSampling {
                rivals: false,
                mirrors: false,
                twins: false,
                ..soft
            },
            &mut ChaCha8Rng::seed_from_u64(3),
        );
        assert!(none.rival_anchor.is_empty() && none.head.len() == 8 * batch);
    }
}
