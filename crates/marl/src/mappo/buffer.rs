//! An experience buffer across episodes (the high level's training regime, docs/hrl.md): a ring of
//! at most `capacity` rows that keep the log-probability, advantage and return of their collection,
//! and fresh batches drawn from it without replacement.

use rand::seq::index;
use rand_chacha::ChaCha8Rng;

use super::batch::PpoBatch;

/// The rows of past episodes, the oldest overwritten first once `capacity` rows are stored.
#[derive(Debug, Clone, PartialEq)]
pub struct Buffer {
    capacity: usize,
    rows: PpoBatch,
    /// Where the next row is written once the buffer is full.
    next: usize,
}

impl Buffer {
    /// An empty buffer of `capacity` (≥ 1) rows.
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "a buffer holds at least one row");
        Self {
            capacity,
            rows: PpoBatch::default(),
            next: 0,
        }
    }

    /// Rows stored.
    pub fn len(&self) -> usize {
        self.rows.rows
    }

    pub fn is_empty(&self) -> bool {
        self.rows.rows == 0
    }

    /// Appends an episode's rows (with their advantages and returns), overwriting the oldest
    /// rows once the buffer is full.
    pub fn push(&mut self, batch: &PpoBatch) {
        let widths = |b: &PpoBatch| {
            let n = b.rows.max(1);
            (b.obs.len() / n, b.share.len() / n, b.actions.len() / n)
        };
        let (od, sd, ac) = widths(batch);
        for r in 0..batch.rows {
            let row = PpoBatch {
                rows: 1,
                obs: batch.obs[r * od..(r + 1) * od].to_vec(),
                share: batch.share[r * sd..(r + 1) * sd].to_vec(),
                actions: batch.actions[r * ac..(r + 1) * ac].to_vec(),
                logp: vec![batch.logp[r]],
                adv: vec![batch.adv[r]],
                returns: vec![batch.returns[r]],
            };
            if self.rows.rows < self.capacity {
                self.rows.extend(&row);
            } else {
                let at = self.next;
                let copy = |dst: &mut [f32], src: &[f32]| {
                    let w = src.len();
                    dst[at * w..(at + 1) * w].copy_from_slice(src);
                };
                copy(&mut self.rows.obs, &row.obs);
                copy(&mut self.rows.share, &row.share);
                copy(&mut self.rows.actions, &row.actions);
                copy(&mut self.rows.logp, &row.logp);
                copy(&mut self.rows.adv, &row.adv);
                copy(&mut self.rows.returns, &row.returns);
                self.next = (self.next + 1) % self.capacity;
            }
        }
    }

    /// Positions of `rows` stored rows drawn uniformly without replacement (all of them, in
    /// random order, when fewer are stored).
    pub fn draw(&self, rows: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
        index::sample(rng, self.len(), rows.min(self.len())).into_vec()
    }

    /// The rows at `positions` as one batch.
    pub fn gather(&self, positions: &[usize]) -> PpoBatch {
        let n = self.len().max(1);
        let (od, sd, ac) = (
            self.rows.obs.len() / n,
            self.rows.share.len() / n,
            self.rows.actions.len() / n,
        );
        let pick = |src: &[f32], w: usize| -> Vec<f32> {
            positions
                .iter()
                .flat_map(|&i| src[i * w..(i + 1) * w].iter().copied())
                .collect()
        };
        PpoBatch {
            rows: positions.len(),
            obs: pick(&self.rows.obs, od),
            share: pick(&self.rows.share, sd),
            actions: pick(&self.rows.actions, ac),
            logp: pick(&self.rows.logp, 1),
            adv: pick(&self.rows.adv, 1),
            returns: pick(&self.rows.returns, 1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// An episode of `rows` rows numbered from `first`: every column holds the row's number.
    fn episode(first: usize, rows: usize) -> PpoBatch {
        let ids: Vec<f32> = (first..first + rows).map(|i| i as f32).collect();
        PpoBatch {
            rows,
            obs: ids.iter().flat_map(|&i| [i, -i]).collect(),
            share: ids.clone(),
            actions: ids.clone(),
            logp: ids.clone(),
            adv: ids.clone(),
            returns: ids,
        }
    }

    #[test]
    fn the_oldest_rows_are_overwritten_once_full() {
        let mut b = Buffer::new(6);
        b.push(&episode(0, 4));
        assert_eq!(b.len(), 4);
        b.push(&episode(4, 4));
        // rows 0..8 through a 6-row ring: 6 and 7 replace 0 and 1 at positions 0 and 1
        assert_eq!(b.len(), 6);
        let all = b.gather(&[0, 1, 2, 3, 4, 5]);
        assert_eq!(all.returns, vec![6.0, 7.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(
            all.obs,
            vec![6.0, -6.0, 7.0, -7.0, 2.0, -2.0, 3.0, -3.0, 4.0, -4.0, 5.0, -5.0]
        );
        b.push(&episode(8, 1));
        assert_eq!(b.gather(&[2]).logp, vec![8.0]);
    }

    #[test]
    fn draws_span_episodes_without_replacement() {
        let mut b = Buffer::new(10);
        for e in 0..3 {
            b.push(&episode(3 * e, 3));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let first = b.draw(4, &mut rng);
        let second = b.draw(4, &mut rng);
        // Seed 5, 9 rows stored (episode e holds rows 3e..3e + 3; nothing wrapped, so a row's
        // number is its position), checked by hand: the first draw takes rows 1 and 2 of the
        // first episode and 6 and 8 of the third, each once; the second is drawn afresh from all
        // 9 rows, so it may name rows of the first again (8 and 2).
        assert_eq!(first, vec![8, 1, 2, 6]);
        assert_eq!(second, vec![8, 5, 2, 7]);
        let batch = b.gather(&first);
        assert_eq!(batch.rows, 4);
        assert_eq!(batch.adv, vec![8.0, 1.0, 2.0, 6.0]);
        assert_eq!(batch.obs, vec![8.0, -8.0, 1.0, -1.0, 2.0, -2.0, 6.0, -6.0]);
        let mut sorted = first.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), 4);
        // asking for more rows than are stored gives each stored row once
        let mut all = b.draw(50, &mut rng);
        all.sort_unstable();
        assert_eq!(all, (0..9).collect::<Vec<_>>());
    }
}
