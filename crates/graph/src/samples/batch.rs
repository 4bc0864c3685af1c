//! One training step's rows (docs/model.md#loss-and-training): `batch` of each of the eight kinds, then the rival,
//! mirror and twin rows, with the encoder inputs of the distinct samples they use.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::entity::SampleLibrary;
use super::rows::{Ent, Rows};
use super::soft::SoftSampling;
use crate::schema::squash;

/// Row kinds of a step batch, in order; each kind holds `batch` rows.
pub const KINDS: [&str; 8] = [
    "env_pos",
    "task_pos",
    "env_soft",
    "task_soft",
    "env_wrong_rel",
    "task_wrong_rel",
    "env_e2e",
    "task_e2e",
];

/// One training step's rows. Entity rows index `[env rows | task rows | skills]`, where env rows are
/// the distinct real samples used followed by the virtual ones (likewise tasks); relation rows index
/// `[env relations (n_skills) | task relations (n_skills)]`.
#[derive(Clone, Debug, Default)]
pub struct StepBatch {
    pub batch: usize,
    pub env_used: Vec<u32>,
    pub task_used: Vec<u32>,
    /// Encoder inputs of the env rows (`env_used` gathered, then virtual samples), row-major.
    pub env_inputs: Vec<f32>,
    pub task_inputs: Vec<f32>,
    pub virtual_env: usize,
    pub virtual_task: usize,
    pub head: Vec<u32>,
    pub tail: Vec<u32>,
    pub rel_w: Vec<u32>,
    pub rel_d: Vec<u32>,
    /// δ of each soft row (env soft then task soft), `2 × batch`.
    pub soft_margin: Vec<f32>,
    /// 1 for soft rows that are virtual points (their δ is the distance to the skill's class and
    /// their score is fitted to 1 − δ), 0 for real samples of other classes (hinge only).
    pub soft_virtual: Vec<f32>,
    /// Rival rows follow the eight kinds (rows `8 × batch ..`): for each, the positive row whose
    /// sample it scores with a skill of a nearby other class.
    pub rival_anchor: Vec<u32>,
    /// Mirror pairs follow the rival rows: the first of each pair's four rows (below the face by
    /// the lower skill, by the upper skill, then above the face likewise).
    pub mirror: Vec<u32>,
    /// Twin pairs, among the mirror pairs' rows: the first of two rows scoring one virtual env
    /// point of the pair's shared environment class by the lower skill, then by the upper one.
    pub twin: Vec<u32>,
}

impl StepBatch {
    /// Distinct entity samples (real and virtual) encoded in this step.
    pub fn distinct_entities(&self) -> usize {
        self.env_used.len() + self.task_used.len() + self.virtual_env + self.virtual_task
    }
}

/// Tracks which samples a step uses and their row in the encoded block.
struct Used {
    slot: Vec<u32>,
    list: Vec<u32>,
}

impl Used {
    fn new(n: usize) -> Used {
        Used {
            slot: vec![u32::MAX; n],
            list: Vec::new(),
        }
    }

    fn row(&mut self, sample: u32) -> u32 {
        let s = &mut self.slot[sample as usize];
        if *s == u32::MAX {
            *s = self.list.len() as u32;
            self.list.push(sample);
        }
        *s
    }

    fn finish(self) -> Vec<u32> {
        self.list
    }
}

impl SampleLibrary {
    /// Draws one step's rows: `batch` of each of the eight [`KINDS`]. Soft samples (and so their
    /// margins) are redrawn at every call; a `virtual_fraction` of them are virtual points between
    /// and around the classes, so the score decays with the margin distance everywhere, not only
    /// at other classes' samples.
    pub fn step_batch(&self, batch: usize, soft: SoftSampling, rng: &mut ChaCha8Rng) -> StepBatch {
        let mut rows = Rows::new(batch, self.virtual_pools(batch, soft.virtual_fraction, rng));
        let (env_pos, task_pos) = self.draw_positives(batch, rng);
        self.positive_rows(&env_pos, &task_pos, &mut rows);
        self.env_soft_rows(&env_pos, soft, &mut rows, rng);
        self.task_soft_rows(&task_pos, soft, &mut rows, rng);
        self.wrong_relation_rows(&env_pos, &task_pos, &mut rows);
        self.entity_pair_rows(&env_pos, &task_pos, &mut rows, rng);
        if soft.rivals {
            self.rival_rows(&env_pos, &task_pos, &mut rows, rng);
        }
        if soft.mirrors && !self.task_faces.is_empty() {
            self.mirror_rows(soft.twins, &mut rows, rng);
        }
        self.assemble(rows)
    }

    /// The step's `batch` env and `batch` task positives, drawn uniformly.
    #[allow(clippy::type_complexity)]
    fn draw_positives(
        &self,
        batch: usize,
        rng: &mut ChaCha8Rng,
    ) -> (Vec<(u32, u32)>, Vec<(u32, u32)>) {
        let env_pos: Vec<(u32, u32)> = (0..batch)
            .map(|_| self.env_pos[rng.random_range(0..self.env_pos.len())])
            .collect();
        let task_pos: Vec<(u32, u32)> = (0..batch)
            .map(|_| self.task_pos[rng.random_range(0..self.task_pos.len())])
            .collect();
        (env_pos, task_pos)
    }

    /// A row for every positive: its sample with its skill's own relation.
    fn positive_rows(&self, env_pos: &[(u32, u32)], task_pos: &[(u32, u32)], rows: &mut Rows) {
        let n = self.n_skills as u32;
        for &(e, s) in env_pos {
            rows.push(Ent::Env(e), s, s, Ent::Skill(s));
        }
        for &(t, s) in task_pos {
            rows.push(Ent::Task(t), n + s, n + s, Ent::Skill(s));
        }
    }

    /// The batch of `rows`: every entity numbered in the encoded block, the inputs of the
    /// distinct samples gathered.
    fn assemble(&self, rows: Rows) -> StepBatch {
        let Rows {
            batch,
            ents,
            rel_w,
            rel_d,
            soft_margin,
            soft_virtual,
            venv,
            vtask,
            rival_anchor,
            mirror,
            twin,
        } = rows;
        let mut env = Used::new(self.n_env());
        let mut task = Used::new(self.n_task());
        // Rows of the real samples in first-use order, then the virtual ones.
        let ids: Vec<((u8, u32), (u8, u32))> = ents
            .iter()
            .map(|&(h, t)| {
                let mut id = |e: Ent| match e {
                    Ent::Env(i) => (0u8, env.row(i)),
                    Ent::VirtualEnv(i) => (1, i),
                    Ent::Task(i) => (2, task.row(i)),
                    Ent::VirtualTask(i) => (3, i),
                    Ent::Skill(i) => (4, i),
                };
                (id(h), id(t))
            })
            .collect();
        let env_used = env.finish();
        let task_used = task.finish();
        let offsets = {
            let ne = env_used.len() as u32;
            let nt = task_used.len() as u32;
            let (n_venv, n_vtask) = (venv.len() as u32, vtask.len() as u32);
            [
                0,
                ne,
                ne + n_venv,
                ne + n_venv + nt,
                ne + n_venv + nt + n_vtask,
            ]
        };
        let place = |(kind, i): (u8, u32)| offsets[kind as usize] + i;
        let gather = |src: &[f32], dim: usize, rows: &[u32], extra: Vec<f32>| {
            let mut v = Vec::with_capacity(rows.len() * dim + extra.len());
            for &r in rows {
                v.extend_from_slice(&src[r as usize * dim..(r as usize + 1) * dim]);
            }
            v.extend(extra);
            v
        };
        StepBatch {
            batch,
            head: ids.iter().map(|&(h, _)| place(h)).collect(),
            tail: ids.iter().map(|&(_, t)| place(t)).collect(),
            env_inputs: gather(
                &self.env_input,
                self.env_dim,
                &env_used,
                venv.iter().flatten().map(|&x| squash(x) as f32).collect(),
            ),
            task_inputs: gather(&self.task_input, self.task_dim, &task_used, {
                let mut v = Vec::new();
                for (p, fam) in &vtask {
                    self.task_input_of(p, *fam, &mut v);
                }
                v
            }),
            virtual_env: venv.len(),
            virtual_task: vtask.len(),
            env_used,
            task_used,
            rel_w,
            rel_d,
            soft_margin,
            soft_virtual,
            rival_anchor,
            mirror,
            twin,
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::samples::entity::tests::paper_samples;
    use crate::samples::SoftMargin;

    #[test]
    fn sample_counts_per_kind_follow_the_library() {
        let s = paper_samples(50);
        assert_eq!(s.n_env(), 2 * 50);
        assert_eq!(s.n_task(), 16 * 50);
        // each env class is shared by 16 skills; each task class by 2 skills
        assert_eq!(s.env_pos.len(), 32 * 50);
        assert_eq!(s.task_pos.len(), 32 * 50);
        assert_eq!(s.env_dim, 2);
        assert_eq!(s.task_dim, 9);
        let b = s.step_batch(
            64,
            SoftSampling {
                virtual_fraction: 0.5,
                margin: SoftMargin::Class,
                local_fraction: 0.5,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        assert_eq!(b.head.len(), 8 * 64);
        assert_eq!(b.soft_margin.len(), 2 * 64);
        assert!(b.distinct_entities() <= 900);
    }

    #[test]
    fn batches_are_reproducible_by_seed() {
        let s = paper_samples(10);
        let a = s.step_batch(
            32,
            SoftSampling {
                virtual_fraction: 0.5,
                margin: SoftMargin::Class,
                local_fraction: 0.5,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut ChaCha8Rng::seed_from_u64(9),
        );
        let b = s.step_batch(
            32,
            SoftSampling {
                virtual_fraction: 0.5,
                margin: SoftMargin::Class,
                local_fraction: 0.5,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut ChaCha8Rng::seed_from_u64(9),
        );
        assert_eq!(a.head, b.head);
        assert_eq!(a.soft_margin, b.soft_margin);
    }
}
