//! Negatives (docs/model.md#samples): each positive's sample with the relation of the other kind (env ↔
//! task), and entity-to-entity pairs of two samples scored with random skills' relations.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::entity::SampleLibrary;
use super::rows::{Ent, Rows};

/// Two distinct samples for an entity-to-entity negative, drawn from a step's positives (falling
/// back to any sample); the same sample twice in a library with a single sample.
fn pair_among(pos: &[(u32, u32)], n: usize, rng: &mut ChaCha8Rng) -> (u32, u32) {
    if n < 2 {
        return (0, 0);
    }
    let draw = |rng: &mut ChaCha8Rng, k: usize| -> u32 {
        if k < 8 {
            pos[rng.random_range(0..pos.len())].0
        } else {
            rng.random_range(0..n) as u32
        }
    };
    let mut k = 0;
    loop {
        let (i, j) = (draw(rng, k), draw(rng, k));
        if i != j {
            return (i, j);
        }
        k += 1;
    }
}

impl SampleLibrary {
    /// One wrong-relation row per positive: an env sample with its skill's task relation, and the
    /// reverse.
    pub(super) fn wrong_relation_rows(
        &self,
        env_pos: &[(u32, u32)],
        task_pos: &[(u32, u32)],
        rows: &mut Rows,
    ) {
        let n = self.n_skills as u32;
        for &(e, s) in env_pos {
            rows.push(Ent::Env(e), n + s, n + s, Ent::Skill(s));
        }
        for &(t, s) in task_pos {
            rows.push(Ent::Task(t), s, s, Ent::Skill(s));
        }
    }

    /// `batch` env and `batch` task entity-to-entity rows.
    pub(super) fn entity_pair_rows(
        &self,
        env_pos: &[(u32, u32)],
        task_pos: &[(u32, u32)],
        rows: &mut Rows,
        rng: &mut ChaCha8Rng,
    ) {
        let (n, batch) = (self.n_skills as u32, rows.batch);
        // Entity-to-entity pairs are drawn among the step's positive samples, which are uniform over
        // all samples, so their encodings are reused. The reference fixes one random (w, d) skill
        // pair per ordered sample pair when the set is built (n(n−1) entries, quadratic in the
        // library); drawing the two skills afresh with each row has the same expected loss and needs
        // no table.
        for _ in 0..batch {
            let (i, j) = pair_among(env_pos, self.n_env(), rng);
            let (ws, ds) = (rng.random_range(0..n), rng.random_range(0..n));
            rows.push(Ent::Env(i), ws, ds, Ent::Env(j));
        }
        for _ in 0..batch {
            let (i, j) = pair_among(task_pos, self.n_task(), rng);
            let (ws, ds) = (rng.random_range(0..n), rng.random_range(0..n));
            rows.push(Ent::Task(i), n + ws, n + ds, Ent::Task(j));
        }
    }
}
