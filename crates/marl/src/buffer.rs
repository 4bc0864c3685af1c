//! Replay buffer of per-agent transitions (o, a, r, o′, d) as preallocated struct-of-arrays
//! ring (docs/training.md#local-maddpg): oldest rows overwritten, uniform sampling over filled rows.

use rand::seq::index;
use rand_chacha::ChaCha8Rng;

/// Paper buffer size for both families (docs/training.md#local-maddpg).
pub const PAPER_CAPACITY: usize = 500_000;

/// One sampled minibatch, row-major like the buffer.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    pub size: usize,
    pub obs: Vec<f32>,
    pub act: Vec<f32>,
    pub rew: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub done: Vec<f32>,
}

/// Fixed-capacity ring of transitions; rows are written at `next` and wrap to 0.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    obs_dim: usize,
    act_dim: usize,
    capacity: usize,
    len: usize,
    next: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
}

impl ReplayBuffer {
    /// Allocates all `capacity` rows up front.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        assert!(capacity > 0, "replay buffer needs at least one row");
        Self {
            obs_dim,
            act_dim,
            capacity,
            len: 0,
            next: 0,
            obs: vec![0.0; capacity * obs_dim],
            act: vec![0.0; capacity * act_dim],
            rew: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            done: vec![0.0; capacity],
        }
    }

    /// Rows written so far, at most the capacity.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Appends one transition, overwriting the oldest row once full.
    pub fn push(&mut self, obs: &[f32], act: &[f32], rew: f32, next_obs: &[f32], done: bool) {
        let (i, od, ad) = (self.next, self.obs_dim, self.act_dim);
        self.obs[i * od..(i + 1) * od].copy_from_slice(obs);
        self.act[i * ad..(i + 1) * ad].copy_from_slice(act);
        self.rew[i] = rew;
        self.next_obs[i * od..(i + 1) * od].copy_from_slice(next_obs);
        self.done[i] = f32::from(u8::from(done));
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Fills `batch` with `size` distinct rows drawn uniformly from the filled ones.
    /// Panics if fewer than `size` rows are filled (the trainer waits until they are).
    pub fn sample_into(&self, size: usize, rng: &mut ChaCha8Rng, batch: &mut Batch) {
        assert!(
            size <= self.len,
            "cannot sample {size} distinct rows from {}",
            self.len
        );
        let (od, ad) = (self.obs_dim, self.act_dim);
        batch.size = size;
        for v in [
            &mut batch.obs,
            &mut batch.act,
            &mut batch.rew,
            &mut batch.next_obs,
            &mut batch.done,
        ] {
            v.clear();
        }
        for i in index::sample(rng, self.len, size) {
            batch.obs.extend_from_slice(&self.obs[i * od..(i + 1) * od]);
            batch.act.extend_from_slice(&self.act[i * ad..(i + 1) * ad]);
            batch.rew.push(self.rew[i]);
            batch
                .next_obs
                .extend_from_slice(&self.next_obs[i * od..(i + 1) * od]);
            batch.done.push(self.done[i]);
        }
    }

    /// Allocating convenience wrapper around [`ReplayBuffer::sample_into`].
    pub fn sample(&self, size: usize, rng: &mut ChaCha8Rng) -> Batch {
        let mut batch = Batch::default();
        self.sample_into(size, rng, &mut batch);
        batch
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use std::collections::HashSet;

    fn push_marked(buf: &mut ReplayBuffer, mark: f32) {
        buf.push(&[mark, mark], &[mark], mark, &[-mark, -mark], mark > 100.0);
    }

    #[test]
    fn ring_overwrites_oldest_rows_after_wrap_around() {
        let mut buf = ReplayBuffer::new(4, 2, 1);
        for k in 0..6 {
            push_marked(&mut buf, k as f32);
        }
        assert_eq!(buf.len(), 4);
        let rows: HashSet<i32> = buf.rew.iter().map(|&r| r as i32).collect();
        assert_eq!(rows, HashSet::from([2, 3, 4, 5]));
        assert_eq!(&buf.obs[0..2], &[4.0, 4.0]);
        assert_eq!(&buf.next_obs[2..4], &[-5.0, -5.0]);
    }

    #[test]
    fn sampling_draws_distinct_filled_rows_only() {
        let mut buf = ReplayBuffer::new(100, 2, 1);
        for k in 1..=10 {
            push_marked(&mut buf, k as f32);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..50 {
            let batch = buf.sample(10, &mut rng);
            let marks: HashSet<i32> = batch.rew.iter().map(|&r| r as i32).collect();
            assert_eq!(
                marks,
                (1..=10).collect(),
                "all filled rows, none twice, never an empty one"
            );
            for r in 0..batch.size {
                let m = batch.rew[r];
                assert_eq!(&batch.obs[2 * r..2 * r + 2], &[m, m]);
                assert_eq!(batch.act[r], m);
                assert_eq!(&batch.next_obs[2 * r..2 * r + 2], &[-m, -m]);
            }
        }
    }

    #[test]
    fn sampling_is_uniform_and_seeded() {
        let mut buf = ReplayBuffer::new(8, 2, 1);
        for k in 0..8 {
            push_marked(&mut buf, k as f32);
        }
        let mut counts = [0usize; 8];
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..4000 {
            for r in buf.sample(2, &mut rng).rew {
                counts[r as usize] += 1;
            }
        }
        assert!(
            counts.iter().all(|&c| (800..1200).contains(&c)),
            "{counts:?}"
        );
        let a = buf.sample(3, &mut ChaCha8Rng::seed_from_u64(9)).rew;
        let b = buf.sample(3, &mut ChaCha8Rng::seed_from_u64(9)).rew;
        assert_eq!(a, b);
    }
}
