//! The margin δ (docs/model.md#samples): between two samples, and from a point to a class box, on normalised
//! features weighted per environment feature or per family feature.

use super::entity::SampleLibrary;

impl SampleLibrary {
    /// Environment margin δ(e, e') = Σ k_j |p_j − p'_j| / Σ k_j on normalised features (docs/model.md#samples).
    pub fn env_margin(&self, a: usize, b: usize) -> f64 {
        self.env_margin_of(&self.env_norm[a], &self.env_norm[b])
    }

    fn env_margin_of(&self, a: &[f64], b: &[f64]) -> f64 {
        weighted_distance(a, b, &self.env_margin_weights)
    }

    /// Task margin δ(t, t'): within a family Σ k_j|Δp_j| / (k_family + Σ k_j) (the reference's
    /// weights); across families the mismatch adds k_family and every feature only one family has
    /// counts as maximally different, so unrelated families are a full margin apart.
    pub fn task_margin(&self, a: usize, b: usize) -> f64 {
        self.task_margin_of(
            &self.task_norm[a],
            self.task_family[a],
            &self.task_norm[b],
            self.task_family[b],
        )
    }

    fn task_margin_of(&self, a: &[f64], fa: usize, b: &[f64], fb: usize) -> f64 {
        let mut num = if fa == fb {
            0.0
        } else {
            self.family_margin_weight
        };
        let mut den = self.family_margin_weight;
        for (slot, weights) in self.slot_weights.iter().enumerate() {
            match (weights[fa], weights[fb]) {
                (Some(ka), Some(kb)) => {
                    let k = ka.max(kb);
                    num += k * (a[slot] - b[slot]).abs();
                    den += k;
                }
                (Some(k), None) | (None, Some(k)) => {
                    num += k;
                    den += k;
                }
                (None, None) => {}
            }
        }
        if den > 0.0 {
            (num / den).min(1.0)
        } else {
            0.0
        }
    }

    /// Margin of a virtual env point from a class: the weighted distance to the class box.
    pub(super) fn env_class_margin(&self, p: &[f64], class: usize) -> f64 {
        let d: Vec<f64> = p
            .iter()
            .zip(&self.env_class_norm[class])
            .map(|(&x, &r)| box_distance(x, r))
            .collect();
        weighted_distance(&d, &vec![0.0; d.len()], &self.env_margin_weights)
    }

    /// Margin of a virtual task point from a class: the task margin to the nearest point of the
    /// class box (other families: a full margin).
    pub(super) fn task_class_margin(&self, p: &[f64], family: usize, class: usize) -> f64 {
        if self.task_class_family[class] != family {
            return 1.0;
        }
        let mut near = p.to_vec();
        for (&slot, &(lo, hi)) in self.family_slots[family]
            .iter()
            .zip(&self.task_class_norm[class])
        {
            near[slot] = p[slot].clamp(lo, hi);
        }
        self.task_margin_of(p, family, &near, family)
    }
}

/// Distance of `x` from the interval `[lo, hi]` (0 inside).
fn box_distance(x: f64, (lo, hi): (f64, f64)) -> f64 {
    (lo - x).max(x - hi).max(0.0)
}

fn weighted_distance(a: &[f64], b: &[f64], k: &[f64]) -> f64 {
    let den: f64 = k.iter().sum();
    if den <= 0.0 {
        return 0.0;
    }
    a.iter()
        .zip(b)
        .zip(k)
        .map(|((x, y), w)| w * (x - y).abs())
        .sum::<f64>()
        / den
}

#[cfg(test)]
mod tests {
    use super::super::entity::tests::paper_samples;

    #[test]
    fn env_margin_weights_boundary_095_and_length_005() {
        let s = paper_samples(5);
        // samples 0..5 are the fixed class, 5..10 periodic
        let (a, b) = (0, 5);
        let expected = 0.95 * (s.env_norm[a][0] - s.env_norm[b][0]).abs() / 1.0
            + 0.05 * (s.env_norm[a][1] - s.env_norm[b][1]).abs();
        assert!((s.env_margin(a, b) - expected).abs() < 1e-12);
        assert!(s.env_margin(a, b) > 0.94);
    }

    #[test]
    fn task_margin_uses_the_library_weights_within_a_family() {
        let s = paper_samples(5);
        // floc_1 (d_ref 0.4, r_perc 2) vs floc_4 (d_ref 0.8, r_perc 3): slots d_ref = 2, r_perc = 3
        let (a, b) = (0, 3 * 5);
        let dd = (s.task_norm[a][2] - s.task_norm[b][2]).abs();
        let dr = (s.task_norm[a][3] - s.task_norm[b][3]).abs();
        // shipped weights (paper §V-B): d_ref 1, r_perc 3, velocities 0, family mismatch 0
        let expected = (1.0 * dd + 3.0 * dr) / 4.0;
        assert!((s.task_margin(a, b) - expected).abs() < 1e-12);
        assert_eq!(s.task_margin(a, a), 0.0);
        // across families every feature differs: a full margin
        assert!((s.task_margin(0, 8 * 5) - 1.0).abs() < 1e-12);
    }
}
