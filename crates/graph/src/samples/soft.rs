//! Soft samples (docs/model.md#samples): for each positive, a sample of another class or a virtual point
//! between and around the classes, with its margin δ from the positive's class.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::entity::SampleLibrary;
use super::rows::{Ent, Rows, VirtualTask};

/// How the margin δ of a soft sample from another class is measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SoftMargin {
    /// δ(e, e') between the positive's sample and the soft sample (the reference).
    Sample,
    /// δ from the soft sample to the nearest point of the skill's class, the same measure as for
    /// virtual points, so every soft constraint agrees with the calibration target.
    Class,
}

/// How soft samples are drawn: the fraction of virtual points and the margin of real ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftSampling {
    pub virtual_fraction: f64,
    pub margin: SoftMargin,
    /// Share of the virtual task rows whose point is drawn next to the positive's own sample
    /// ([`LOCAL_SPAN`]) instead of from the step's pool.
    pub local_fraction: f64,
    /// Smallest margin of a virtual point that lies inside another class (of the same family)
    /// but not in the skill's own (0: δ as measured). Near a shared edge δ is close to 0, so the
    /// skill would be fitted to ≈ 1 at a point the other class's skill must win.
    pub neighbour_margin: f64,
    /// Add a rival row to every positive whose sample lies within
    /// [`RIVAL_REACH`](super::RIVAL_REACH) of another class (of the family): the positive's sample
    /// scored by a skill of the nearest such class.
    pub rivals: bool,
    /// Add `batch / MIRROR_PAIRS_DIVISOR` mirror pairs: two virtual task points mirrored across a
    /// face two task classes share, each scored by a skill of either class.
    pub mirrors: bool,
    /// With mirror pairs: for each pair whose two skills share an environment class, a virtual
    /// env point of that class scored by both (a twin pair), so their env scores can be held
    /// equal and the face is decided by the task scores alone.
    pub twins: bool,
}

/// A local virtual task point moves every numeric feature of a sample by up to this much
/// (normalised units): within and just across its class edges, where one class meets the next.
pub const LOCAL_SPAN: f64 = 0.15;

/// How far beyond the library's normalised bounds virtual soft samples are drawn.
pub const VIRTUAL_SPAN: f64 = 0.25;
/// Each step draws `batch / VIRTUAL_POOL_DIVISOR` virtual points per kind; every virtual soft row
/// pairs one of them with its skill, so few extra entities are encoded.
const VIRTUAL_POOL_DIVISOR: usize = 4;

/// A uniformly drawn sample of another class than `class` (rejection sampling: every class has
/// the same number of samples, so a draw is rejected with probability 1 / `n_classes`); `None` when
/// the library has a single class.
fn outside(
    class_of: &[usize],
    n_classes: usize,
    class: usize,
    rng: &mut ChaCha8Rng,
) -> Option<u32> {
    if n_classes < 2 {
        return None;
    }
    loop {
        let e = rng.random_range(0..class_of.len());
        if class_of[e] != class {
            return Some(e as u32);
        }
    }
}

impl SampleLibrary {
    /// A virtual environment point: a random sample's categorical features with every numeric
    /// feature drawn uniformly in the normalised bounds widened by [`VIRTUAL_SPAN`].
    fn virtual_env(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let mut p = self.env_norm[rng.random_range(0..self.n_env())].clone();
        for (j, x) in p.iter_mut().enumerate() {
            if !self.env_categorical[j] {
                *x = rng.random_range(-VIRTUAL_SPAN..1.0 + VIRTUAL_SPAN);
            }
        }
        p
    }

    /// A virtual task point next to task sample `t`: each numeric feature moved uniformly by up
    /// to [`LOCAL_SPAN`].
    fn local_task(&self, t: usize, rng: &mut ChaCha8Rng) -> VirtualTask {
        let fam = self.task_family[t];
        let mut p = self.task_norm[t].clone();
        for (j, &slot) in self.family_slots[fam].iter().enumerate() {
            if !self.family_categorical[fam][j] {
                p[slot] += rng.random_range(-LOCAL_SPAN..LOCAL_SPAN);
            }
        }
        (p, fam)
    }

    /// A virtual task point of a random family (see [`Self::virtual_env`]).
    fn virtual_task(&self, rng: &mut ChaCha8Rng) -> VirtualTask {
        let src = rng.random_range(0..self.n_task());
        let fam = self.task_family[src];
        let mut p = self.task_norm[src].clone();
        for (j, &slot) in self.family_slots[fam].iter().enumerate() {
            if !self.family_categorical[fam][j] {
                p[slot] = rng.random_range(-VIRTUAL_SPAN..1.0 + VIRTUAL_SPAN);
            }
        }
        (p, fam)
    }

    /// The step's pools of virtual env and task points (`batch / VIRTUAL_POOL_DIVISOR` of each),
    /// none when no soft sample is virtual.
    pub(super) fn virtual_pools(
        &self,
        batch: usize,
        virtual_fraction: f64,
        rng: &mut ChaCha8Rng,
    ) -> (Vec<Vec<f64>>, Vec<VirtualTask>) {
        let pool = (batch / VIRTUAL_POOL_DIVISOR).max(1);
        if virtual_fraction > 0.0 {
            (
                (0..pool).map(|_| self.virtual_env(rng)).collect(),
                (0..pool).map(|_| self.virtual_task(rng)).collect(),
            )
        } else {
            (Vec::new(), Vec::new())
        }
    }

    /// One env soft row per env positive.
    pub(super) fn env_soft_rows(
        &self,
        env_pos: &[(u32, u32)],
        soft: SoftSampling,
        rows: &mut Rows,
        rng: &mut ChaCha8Rng,
    ) {
        for &(e, s) in env_pos {
            let class = self.skill_env_class[s as usize];
            let virt = !rows.venv.is_empty() && rng.random_bool(soft.virtual_fraction);
            rows.soft_virtual.push(if virt { 1.0 } else { 0.0 });
            if virt {
                // A pool point inside the skill's class has δ = 0: its target is a positive's.
                let k = rng.random_range(0..rows.venv.len());
                let mut delta = self.env_class_margin(&rows.venv[k], class);
                if soft.neighbour_margin > 0.0
                    && delta > 0.0
                    && (0..self.n_env_classes)
                        .any(|c| c != class && self.env_class_margin(&rows.venv[k], c) == 0.0)
                {
                    delta = delta.max(soft.neighbour_margin);
                }
                rows.soft_margin.push(delta as f32);
                rows.push(Ent::VirtualEnv(k as u32), s, s, Ent::Skill(s));
                continue;
            }
            // A library with a single class has no outside samples: the soft row degenerates to the
            // positive itself with δ = 0, which the ranking term ignores.
            let e2 = outside(&self.env_class, self.n_env_classes, class, rng).unwrap_or(e);
            rows.soft_margin.push(match soft.margin {
                SoftMargin::Sample => self.env_margin(e as usize, e2 as usize),
                SoftMargin::Class => self.env_class_margin(&self.env_norm[e2 as usize], class),
            } as f32);
            rows.push(Ent::Env(e2), s, s, Ent::Skill(s));
        }
    }

    /// One task soft row per task positive; a `local_fraction` of the virtual ones are drawn next
    /// to the positive's own sample.
    pub(super) fn task_soft_rows(
        &self,
        task_pos: &[(u32, u32)],
        soft: SoftSampling,
        rows: &mut Rows,
        rng: &mut ChaCha8Rng,
    ) {
        let n = self.n_skills as u32;
        for &(t, s) in task_pos {
            let class = self.skill_task_class[s as usize];
            let virt = !rows.vtask.is_empty() && rng.random_bool(soft.virtual_fraction);
            rows.soft_virtual.push(if virt { 1.0 } else { 0.0 });
            if virt {
                // (no draw at all when the fraction is 0, so such runs repeat earlier ones exactly)
                let local = soft.local_fraction > 0.0 && rng.random_bool(soft.local_fraction);
                let k = if local {
                    rows.vtask.push(self.local_task(t as usize, rng));
                    rows.vtask.len() - 1
                } else {
                    rng.random_range(0..rows.vtask.len())
                };
                let (p, fam) = &rows.vtask[k];
                let mut delta = self.task_class_margin(p, *fam, class);
                if soft.neighbour_margin > 0.0
                    && delta > 0.0
                    && (0..self.n_task_classes)
                        .any(|c| c != class && self.task_class_margin(p, *fam, c) == 0.0)
                {
                    delta = delta.max(soft.neighbour_margin);
                }
                rows.soft_margin.push(delta as f32);
                rows.push(Ent::VirtualTask(k as u32), n + s, n + s, Ent::Skill(s));
                continue;
            }
            let t2 = outside(&self.task_class, self.n_task_classes, class, rng).unwrap_or(t);
            rows.soft_margin.push(match soft.margin {
                SoftMargin::Sample => self.task_margin(t as usize, t2 as usize),
                SoftMargin::Class => self.task_class_margin(
                    &self.task_norm[t2 as usize],
                    self.task_family[t2 as usize],
                    class,
                ),
            } as f32);
            rows.push(Ent::Task(t2), n + s, n + s, Ent::Skill(s));
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::samples::entity::tests::paper_samples;

    /// Every soft sample a virtual point with its class margin; no rival, mirror or twin rows.
    pub(in crate::samples) fn face_sampling() -> SoftSampling {
        SoftSampling {
            virtual_fraction: 1.0,
            margin: SoftMargin::Class,
            local_fraction: 0.0,
            neighbour_margin: 0.0,
            rivals: false,
            mirrors: false,
            twins: false,
        }
    }

    #[test]
    fn soft_samples_come_from_outside_the_positive_class() {
        let s = paper_samples(10);
        let b = s.step_batch(
            200,
            SoftSampling {
                virtual_fraction: 0.0,
                margin: SoftMargin::Sample,
                local_fraction: 0.0,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut ChaCha8Rng::seed_from_u64(3),
        );
        let ne = b.env_used.len() as u32;
        let task_soft_rows = 3 * 200..4 * 200;
        for r in task_soft_rows {
            let sample = b.task_used[(b.head[r] - ne) as usize] as usize;
            let skill = (b.tail[r] - ne - b.task_used.len() as u32) as usize;
            assert_ne!(s.task_class[sample], s.skill_task_class[skill]);
        }
        assert!(b.soft_margin.iter().all(|&m| m > 0.0 && m <= 1.0));
    }

    #[test]
    fn local_virtual_points_stay_next_to_their_sample_in_its_family() {
        let s = paper_samples(10);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for t in (0..s.n_task()).step_by(7) {
            let (p, fam) = s.local_task(t, &mut rng);
            assert_eq!(fam, s.task_family[t]);
            for (slot, (&x, &x0)) in p.iter().zip(&s.task_norm[t]).enumerate() {
                if s.family_slots[fam].contains(&slot) {
                    assert!((x - x0).abs() <= LOCAL_SPAN, "slot {slot}: {x0} -> {x}");
                } else {
                    assert_eq!(x, x0);
                }
            }
        }
        // every virtual task row local: the margins are those of points next to the positives,
        // so most lie inside their own class (δ = 0) and none is a full margin away
        let b = s.step_batch(
            64,
            SoftSampling {
                virtual_fraction: 1.0,
                margin: SoftMargin::Class,
                local_fraction: 1.0,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut rng,
        );
        let task_soft = &b.soft_margin[64..];
        assert!(task_soft.iter().all(|&m| m < 0.5), "{task_soft:?}");
        assert!(task_soft.iter().filter(|&&m| m == 0.0).count() > 10);
    }
}
