//! Exploration noise of docs/training.md#local-maddpg: with probability ε the whole group acts uniformly at
//! random this step, otherwise μ(o) plus i.i.d. Gaussian noise σ, clipped to [−1, 1].

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Group-wide random-action probability ε (paper "explr rate", docs/training.md#local-maddpg).
pub const PAPER_EPS: f64 = 0.1;
/// Gaussian action-noise scale σ (paper "noise", docs/training.md#local-maddpg).
pub const PAPER_SIGMA: f64 = 0.8;

/// Exploration settings of one learning group. No decay by default (docs/training.md#local-maddpg); with `final_eps` /
/// `final_sigma` the values move linearly to those by the end of training (the ref's
/// commented-out linear decay, configurable per docs/training.md#local-maddpg).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Exploration {
    pub eps: f64,
    pub sigma: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_eps: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_sigma: Option<f64>,
}

impl Default for Exploration {
    fn default() -> Self {
        Self {
            eps: PAPER_EPS,
            sigma: PAPER_SIGMA,
            final_eps: None,
            final_sigma: None,
        }
    }
}

impl Exploration {
    /// The settings in force after `progress` ∈ [0, 1] of the training episodes.
    pub fn at(&self, progress: f64) -> Self {
        let t = progress.clamp(0.0, 1.0);
        let lerp = |from: f64, to: Option<f64>| to.map_or(from, |to| from + (to - from) * t);
        Self {
            eps: lerp(self.eps, self.final_eps),
            sigma: lerp(self.sigma, self.final_sigma),
            ..*self
        }
    }

    /// Turns one group's deterministic actions μ(o) (all rows of one environment) into
    /// exploratory ones, in place: one coin flip for the group, then per-component noise.
    pub fn perturb(&self, actions: &mut [f32], rng: &mut ChaCha8Rng) {
        if rng.random_bool(self.eps) {
            for a in actions.iter_mut() {
                *a = rng.random_range(-1.0f32..=1.0);
            }
        } else {
            let sigma = self.sigma as f32;
            for a in actions.iter_mut() {
                let z: f32 = StandardNormal.sample(rng);
                *a = (*a + sigma * z).clamp(-1.0, 1.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn noisy_actions_stay_in_range_and_centre_on_the_policy() {
        let exp = Exploration {
            eps: 0.0,
            sigma: 0.3,
            ..Exploration::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut sum = 0.0;
        for _ in 0..2000 {
            let mut a = [0.2f32, 0.95];
            exp.perturb(&mut a, &mut rng);
            assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
            sum += a[0];
        }
        assert!((sum / 2000.0 - 0.2).abs() < 0.03);
    }

    #[test]
    fn epsilon_makes_the_whole_group_random_together() {
        let exp = Exploration {
            eps: 0.5,
            sigma: 0.0,
            ..Exploration::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut random_steps, steps) = (0, 4000);
        for _ in 0..steps {
            let mut group = [0.5f32; 10];
            exp.perturb(&mut group, &mut rng);
            let untouched = group.iter().filter(|&&v| v == 0.5).count();
            assert!(
                untouched == 0 || untouched == 10,
                "all rows or none: {group:?}"
            );
            random_steps += usize::from(untouched == 0);
        }
        assert!((random_steps as f64 / steps as f64 - 0.5).abs() < 0.05);
    }

    #[test]
    fn decay_moves_linearly_to_the_final_values() {
        let exp = Exploration {
            final_sigma: Some(0.2),
            ..Exploration::default()
        };
        assert_eq!(exp.at(0.0).sigma, 0.8);
        assert!((exp.at(0.5).sigma - 0.5).abs() < 1e-12);
        assert!((exp.at(1.0).sigma - 0.2).abs() < 1e-12);
        assert_eq!(exp.at(0.7).eps, 0.1, "eps has no final value: constant");
    }
}
