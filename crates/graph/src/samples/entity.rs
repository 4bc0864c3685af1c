//! The entity samples of a library (docs/model.md#samples): `sample_count` points drawn in every class, their
//! normalised features and encoder inputs, the positive (sample, skill) pairs, and the classes'
//! neighbours and shared faces.

use rand_chacha::ChaCha8Rng;

use super::classes::{class_skills, neighbours, shared_faces, TaskFace, RIVAL_REACH};
use super::draw::draw_sample;
use crate::manifest::Resolved;
use crate::schema::{squash, Bounds, Schema, TaskLayout};

/// All entity samples of a library with their normalised encoder inputs.
#[derive(Clone, Debug)]
pub struct SampleLibrary {
    pub env_dim: usize,
    pub task_dim: usize,
    pub n_skills: usize,
    /// Normalised env encoder inputs, `n_env × env_dim` row-major.
    pub env_input: Vec<f32>,
    /// Normalised task encoder inputs (family one-hot ⊕ union slots), `n_task × task_dim`.
    pub task_input: Vec<f32>,
    pub env_class: Vec<usize>,
    pub task_class: Vec<usize>,
    pub task_family: Vec<usize>,
    pub env_bounds: Bounds,
    pub task_bounds: Bounds,
    pub(super) env_margin_weights: Vec<f64>,
    pub(super) env_categorical: Vec<bool>,
    /// Per family: which union slots it uses and whether each feature is categorical.
    pub(super) family_slots: Vec<Vec<usize>>,
    pub(super) family_categorical: Vec<Vec<bool>>,
    /// Normalised class ranges (env: per feature; task: per family feature).
    pub(super) env_class_norm: Vec<Vec<(f64, f64)>>,
    pub(super) task_class_norm: Vec<Vec<(f64, f64)>>,
    pub(super) task_class_family: Vec<usize>,
    /// Per union slot: the margin weight of each family (None = absent from that family).
    pub(super) slot_weights: Vec<Vec<Option<f64>>>,
    pub(super) family_margin_weight: f64,
    /// Normalised env / task features used by δ (task: union slots, absent = 0).
    pub(super) env_norm: Vec<Vec<f64>>,
    pub(super) task_norm: Vec<Vec<f64>>,
    /// Positive (sample, skill) pairs.
    pub env_pos: Vec<(u32, u32)>,
    pub task_pos: Vec<(u32, u32)>,
    /// Number of env / task classes (soft samples come from the other classes).
    pub(super) n_env_classes: usize,
    pub(super) n_task_classes: usize,
    pub(super) skill_env_class: Vec<usize>,
    pub(super) skill_task_class: Vec<usize>,
    /// Skills of each env / task class.
    pub(super) env_class_skills: Vec<Vec<u32>>,
    pub(super) task_class_skills: Vec<Vec<u32>>,
    /// Per env / task class: the other classes (same family) within [`RIVAL_REACH`] of its box.
    pub(super) env_neighbours: Vec<Vec<usize>>,
    pub(super) task_neighbours: Vec<Vec<usize>>,
    /// Share of each class's samples drawn next to one of its faces (see [`draw_sample`]).
    pub(super) edge_fraction: f64,
    /// Faces two task classes of a family share (see [`TaskFace`]).
    pub(super) task_faces: Vec<TaskFace>,
}

impl SampleLibrary {
    /// Draws `sample_count` samples per class within the class ranges (seeded): uniformly, an
    /// `edge_fraction` of them next to a class face ([`draw_sample`]).
    pub fn build(
        schema: &Schema,
        resolved: &Resolved,
        sample_count: usize,
        edge_fraction: f64,
        rng: &mut ChaCha8Rng,
    ) -> SampleLibrary {
        let layout: TaskLayout = schema.task_layout();
        let n_fam = schema.families.len();
        let env_dim = schema.environment.len();
        let n_slots = layout.slots.len();

        let mut env_raw = Vec::new();
        let mut env_class = Vec::new();
        for (c, ranges) in resolved.env_classes.iter().enumerate() {
            for _ in 0..sample_count {
                env_raw.push(draw_sample(rng, ranges, edge_fraction));
                env_class.push(c);
            }
        }
        let mut task_raw = Vec::new();
        let mut task_present = Vec::new();
        let mut task_class = Vec::new();
        let mut task_family = Vec::new();
        for (c, (fam, ranges)) in resolved.task_classes.iter().enumerate() {
            for _ in 0..sample_count {
                let mut row = vec![0.0; n_slots];
                let mut present = vec![false; n_slots];
                for (j, x) in draw_sample(rng, ranges, edge_fraction)
                    .into_iter()
                    .enumerate()
                {
                    let slot = layout.family_slots[*fam][j];
                    row[slot] = x;
                    present[slot] = true;
                }
                task_raw.push(row);
                task_present.push(present);
                task_class.push(c);
                task_family.push(*fam);
            }
        }
        let env_bounds = Bounds::of(&schema.environment);
        let task_bounds = Bounds::of_tasks(schema, &layout);
        let env_norm: Vec<Vec<f64>> = env_raw
            .iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(j, &x)| env_bounds.normalise(j, x))
                    .collect()
            })
            .collect();
        let task_norm: Vec<Vec<f64>> = task_raw
            .iter()
            .zip(&task_present)
            .map(|(r, p)| {
                (0..n_slots)
                    .map(|j| {
                        if p[j] {
                            task_bounds.normalise(j, r[j])
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let env_input = env_norm
            .iter()
            .flatten()
            .map(|&x| squash(x) as f32)
            .collect();
        let task_input = task_norm
            .iter()
            .zip(&task_family)
            .flat_map(|(r, &f)| {
                (0..n_fam)
                    .map(move |k| if k == f { 1.0 } else { 0.0 })
                    .chain(r.iter().map(|&x| squash(x) as f32))
            })
            .collect();

        let slot_weights = (0..n_slots)
            .map(|slot| {
                (0..n_fam)
                    .map(|f| {
                        layout.family_slots[f]
                            .iter()
                            .position(|&s| s == slot)
                            .map(|j| schema.families[f].features[j].margin_weight)
                    })
                    .collect()
            })
            .collect();

        let env_class_norm = resolved
            .env_classes
            .iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(j, &(lo, hi))| {
                        (env_bounds.normalise(j, lo), env_bounds.normalise(j, hi))
                    })
                    .collect()
            })
            .collect();
        let task_class_norm = resolved
            .task_classes
            .iter()
            .map(|(f, r)| {
                r.iter()
                    .enumerate()
                    .map(|(j, &(lo, hi))| {
                        let slot = layout.family_slots[*f][j];
                        (
                            task_bounds.normalise(slot, lo),
                            task_bounds.normalise(slot, hi),
                        )
                    })
                    .collect()
            })
            .collect();
        let skill_env_class: Vec<usize> = resolved.skills.iter().map(|s| s.env_class).collect();
        let skill_task_class: Vec<usize> = resolved.skills.iter().map(|s| s.task_class).collect();
        // Samples of one class are contiguous, `sample_count` per class, so positives are built in
        // time linear in the library.
        let positives = |skill_class: &[usize]| -> Vec<(u32, u32)> {
            let mut out = Vec::with_capacity(skill_class.len() * sample_count);
            for (s, &c) in skill_class.iter().enumerate() {
                for e in c * sample_count..(c + 1) * sample_count {
                    out.push((e as u32, s as u32));
                }
            }
            out
        };
        let n_skills = resolved.skills.len();

        let mut lib = SampleLibrary {
            env_dim,
            task_dim: layout.input_dim(),
            n_skills,
            env_input,
            task_input,
            env_pos: positives(&skill_env_class),
            task_pos: positives(&skill_task_class),
            n_env_classes: resolved.env_classes.len(),
            n_task_classes: resolved.task_classes.len(),
            env_class,
            task_class,
            task_family,
            env_bounds,
            task_bounds,
            env_margin_weights: schema.environment.iter().map(|f| f.margin_weight).collect(),
            env_categorical: schema
                .environment
                .iter()
                .map(|f| f.categories.is_some())
                .collect(),
            family_categorical: schema
                .families
                .iter()
                .map(|f| f.features.iter().map(|x| x.categories.is_some()).collect())
                .collect(),
            family_slots: layout.family_slots.clone(),
            env_class_norm,
            task_class_norm,
            task_class_family: resolved.task_classes.iter().map(|(f, _)| *f).collect(),
            slot_weights,
            family_margin_weight: schema.family_margin_weight,
            env_norm,
            task_norm,
            env_class_skills: class_skills(&skill_env_class, resolved.env_classes.len()),
            task_class_skills: class_skills(&skill_task_class, resolved.task_classes.len()),
            skill_env_class,
            skill_task_class,
            env_neighbours: Vec::new(),
            task_neighbours: Vec::new(),
            edge_fraction,
            task_faces: Vec::new(),
        };
        let family_weights: Vec<Vec<f64>> = (0..n_fam)
            .map(|f| {
                lib.family_slots[f]
                    .iter()
                    .map(|&slot| lib.slot_weights[slot][f].unwrap_or(0.0))
                    .collect()
            })
            .collect();
        lib.env_neighbours = neighbours(
            &lib.env_class_norm,
            |_, _| true,
            |_| (&lib.env_margin_weights[..], 0.0),
            RIVAL_REACH,
        );
        lib.task_neighbours = neighbours(
            &lib.task_class_norm,
            |a, b| lib.task_class_family[a] == lib.task_class_family[b],
            |a| {
                (
                    &family_weights[lib.task_class_family[a]][..],
                    lib.family_margin_weight,
                )
            },
            RIVAL_REACH,
        );
        lib.task_faces = shared_faces(&lib.task_class_norm, &lib.task_class_family);
        // a pair is scored by a skill of each class: faces of a class without skills give none
        let (faces, skills) = (&mut lib.task_faces, &lib.task_class_skills);
        faces.retain(|f| !skills[f.lower].is_empty() && !skills[f.upper].is_empty());
        lib
    }

    pub fn n_env(&self) -> usize {
        self.env_class.len()
    }

    /// Redraws every sample uniformly within its class (seeded): training that resamples each
    /// iteration sees the whole class boxes, not only `sample_count` fixed points per class.
    pub fn resample(&mut self, rng: &mut ChaCha8Rng) {
        let n_fam = self.family_slots.len();
        for i in 0..self.n_env() {
            let c = self.env_class[i];
            let x = draw_sample(rng, &self.env_class_norm[c], self.edge_fraction);
            for (j, x) in x.into_iter().enumerate() {
                self.env_norm[i][j] = x;
                self.env_input[i * self.env_dim + j] = squash(x) as f32;
            }
        }
        for i in 0..self.n_task() {
            let c = self.task_class[i];
            let fam = self.task_family[i];
            let x = draw_sample(rng, &self.task_class_norm[c], self.edge_fraction);
            for (&slot, x) in self.family_slots[fam].iter().zip(x) {
                self.task_norm[i][slot] = x;
                self.task_input[i * self.task_dim + n_fam + slot] = squash(x) as f32;
            }
        }
    }

    pub fn n_task(&self) -> usize {
        self.task_class.len()
    }

    /// Appends the task encoder input of a normalised point of `family`: the family one-hot ⊕
    /// the squashed union slots.
    pub(super) fn task_input_of(&self, norm: &[f64], family: usize, out: &mut Vec<f32>) {
        let n_fam = self.family_slots.len();
        out.extend((0..n_fam).map(|k| if k == family { 1.0 } else { 0.0 }));
        out.extend(norm.iter().map(|&x| squash(x) as f32));
    }
}

#[cfg(test)]
pub(super) mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::manifest::tests::shipped;
    use crate::samples::draw::EDGE_BAND;
    use crate::schema::squash;

    pub(in crate::samples) fn paper_samples(count: usize) -> SampleLibrary {
        let lib = shipped();
        SampleLibrary::build(
            &lib.schema,
            &lib.resolve().unwrap(),
            count,
            0.0,
            &mut ChaCha8Rng::seed_from_u64(7),
        )
    }

    /// Samples drawn all next to a class face.
    pub(in crate::samples) fn face_samples() -> SampleLibrary {
        let lib = shipped();
        SampleLibrary::build(
            &lib.schema,
            &lib.resolve().unwrap(),
            50,
            1.0,
            &mut ChaCha8Rng::seed_from_u64(7),
        )
    }

    #[test]
    fn samples_stay_inside_their_class_ranges() {
        let lib = shipped();
        let resolved = lib.resolve().unwrap();
        let s = paper_samples(20);
        for (i, &c) in s.task_class.iter().enumerate() {
            let (fam, ranges) = &resolved.task_classes[c];
            let slots = &lib.schema.task_layout().family_slots[*fam];
            for (j, &(lo, hi)) in ranges.iter().enumerate() {
                let x = s.task_norm[i][slots[j]];
                let (a, b) = (
                    s.task_bounds.normalise(slots[j], lo),
                    s.task_bounds.normalise(slots[j], hi),
                );
                assert!(x >= a - 1e-9 && x <= b + 1e-9);
            }
        }
        assert!(s.env_input.iter().all(|&x| (0.0..=1.0).contains(&x)));
    }

    #[test]
    fn resampling_keeps_every_sample_inside_its_class() {
        let mut s = paper_samples(10);
        let before = s.task_input.clone();
        s.resample(&mut ChaCha8Rng::seed_from_u64(4));
        assert_ne!(before, s.task_input);
        for i in 0..s.n_task() {
            let c = s.task_class[i];
            let fam = s.task_family[i];
            for (j, &slot) in s.family_slots[fam].iter().enumerate() {
                let (lo, hi) = s.task_class_norm[c][j];
                let x = s.task_norm[i][slot];
                assert!(x >= lo - 1e-12 && x <= hi + 1e-12);
                let input = s.task_input[i * s.task_dim + s.family_slots.len() + slot];
                assert!((input as f64 - squash(x)).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn face_samples_lie_inside_their_class_with_one_feature_next_to_a_face() {
        let s = face_samples();
        let near_face = |x: &[f64], ranges: &[(f64, f64)]| {
            x.iter().zip(ranges).any(|(&v, &(lo, hi))| {
                hi > lo && (v - lo).min(hi - v) <= EDGE_BAND * (hi - lo) + 1e-12
            })
        };
        let inside = |x: &[f64], ranges: &[(f64, f64)]| {
            x.iter()
                .zip(ranges)
                .all(|(&v, &(lo, hi))| v >= lo - 1e-12 && v <= hi + 1e-12)
        };
        for i in 0..s.n_env() {
            let box_ = &s.env_class_norm[s.env_class[i]];
            assert!(inside(&s.env_norm[i], box_) && near_face(&s.env_norm[i], box_));
        }
        for i in 0..s.n_task() {
            let fam = s.task_family[i];
            let x: Vec<f64> = s.family_slots[fam]
                .iter()
                .map(|&slot| s.task_norm[i][slot])
                .collect();
            let box_ = &s.task_class_norm[s.task_class[i]];
            assert!(inside(&x, box_) && near_face(&x, box_), "sample {i}: {x:?}");
        }
        // uniform draws (fraction 0) are the reference's: most lie away from every face
        let uniform = paper_samples(50);
        let away = (0..uniform.n_task())
            .filter(|&i| {
                let fam = uniform.task_family[i];
                let x: Vec<f64> = uniform.family_slots[fam]
                    .iter()
                    .map(|&slot| uniform.task_norm[i][slot])
                    .collect();
                !near_face(&x, &uniform.task_class_norm[uniform.task_class[i]])
            })
            .count();
        assert!(away > uniform.n_task() / 4, "{away}");
    }

    #[test]
    fn flocking_classes_that_share_an_r_perc_edge_are_neighbours_and_no_others() {
        // task classes in library order: floc_1..floc_8, adve_1..adve_8; floc_1 [0.35, 0.45] ×
        // r_perc [1.5, 2.5] touches floc_3 (same d_ref, r_perc [2.5, 3.5]); floc_2 is 0.3 m of
        // d_ref away (δ = 1 · 0.6 / 4 = 0.15 > RIVAL_REACH)
        let s = face_samples();
        let want: Vec<Vec<usize>> = vec![
            vec![2],
            vec![3],
            vec![0, 4],
            vec![1, 5],
            vec![2, 6],
            vec![3, 7],
            vec![4],
            vec![5],
        ];
        assert_eq!(&s.task_neighbours[..8], &want[..]);
        assert!(s.task_neighbours[8..].iter().all(Vec::is_empty));
        assert!(s.env_neighbours.iter().all(Vec::is_empty));
    }
}
