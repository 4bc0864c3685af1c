//! Global gradient-norm clipping (PyTorch `clip_grad_norm_`), applied before an optimiser step.

/// Scales `grads` so that their global L2 norm is at most `max_norm` (PyTorch
/// `clip_grad_norm_`, factor `max_norm / (norm + 1e-6)`); returns the norm before clipping.
pub fn clip_grad_norm(grads: &mut [Vec<f32>], max_norm: f64) -> f64 {
    let norm = grads
        .iter()
        .flatten()
        .map(|&g| f64::from(g) * f64::from(g))
        .sum::<f64>()
        .sqrt();
    if norm > max_norm {
        let scale = (max_norm / (norm + 1e-6)) as f32;
        grads.iter_mut().flatten().for_each(|g| *g *= scale);
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_norm_above_the_bound_is_scaled_down_to_it() {
        // ‖(3, 4)‖ = 5 → factor 1 / (5 + 1e-6).
        let mut g = vec![vec![3.0f32], vec![4.0]];
        let norm = clip_grad_norm(&mut g, 1.0);
        assert!((norm - 5.0).abs() < 1e-12);
        let scale = (1.0 / (5.0 + 1e-6)) as f32;
        assert_eq!(g, vec![vec![3.0 * scale], vec![4.0 * scale]]);
    }

    #[test]
    fn a_norm_within_the_bound_is_left_alone() {
        let mut g = vec![vec![0.3f32, -0.4]];
        assert!((clip_grad_norm(&mut g, 1.0) - 0.5).abs() < 1e-7);
        assert_eq!(g, vec![vec![0.3f32, -0.4]]);
    }
}
