//! Drawing points in a class box: uniformly, or with one feature next to a face of the box, so
//! the class edges, where two classes meet, are as well covered as the interior.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Samples drawn per class (docs/model.md#feature-schema, ref: 50).
pub const DEFAULT_SAMPLE_COUNT: usize = 50;

/// Edge samples lie within this fraction of the class width from one face of their class.
pub const EDGE_BAND: f64 = 0.05;

pub(super) fn draw(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// One sample of a class box: uniform, or with probability `edge_fraction` uniform except for one
/// varying feature drawn within [`EDGE_BAND`] of the class width from its low or high end (no
/// extra draw when the fraction is 0, so such runs repeat the uniform ones exactly).
pub(super) fn draw_sample(
    rng: &mut ChaCha8Rng,
    ranges: &[(f64, f64)],
    edge_fraction: f64,
) -> Vec<f64> {
    let mut x: Vec<f64> = ranges.iter().map(|&r| draw(rng, r)).collect();
    if edge_fraction > 0.0 && rng.random_bool(edge_fraction) {
        let varying: Vec<usize> = (0..ranges.len())
            .filter(|&j| ranges[j].1 > ranges[j].0)
            .collect();
        if !varying.is_empty() {
            let j = varying[rng.random_range(0..varying.len())];
            let (lo, hi) = ranges[j];
            let inset = rng.random_range(0.0..=EDGE_BAND) * (hi - lo);
            x[j] = if rng.random_bool(0.5) {
                lo + inset
            } else {
                hi - inset
            };
        }
    }
    x
}
