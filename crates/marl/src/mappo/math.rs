//! The arithmetic of MAPPO (docs/training.md#mappo): generalised advantage estimation, the PPO
//! clipped surrogate, the Huber value loss, and value normalisation.

use candle_core::Tensor;
use serde::{Deserialize, Serialize};

use crate::MarlError;

/// Advantages and returns of one trajectory by GAE(λ).
///
/// `values[t]` = V(s_t) for the trajectory's steps; `bootstrap` = V(s_T) of the state after the
/// last step, used only when the trajectory was cut by a step limit (`terminal` false); a
/// terminal trajectory (death, elimination) bootstraps with 0. Returns `(advantages, returns)`
/// with `returns[t] = advantages[t] + values[t]`:
///
/// δ_t = r_t + γ·V(s_{t+1}) − V(s_t),  A_t = δ_t + γλ·A_{t+1},  A_T = 0.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    bootstrap: f32,
    terminal: bool,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    assert_eq!(rewards.len(), values.len(), "one value per reward");
    let n = rewards.len();
    let mut adv = vec![0.0f32; n];
    let mut next_value = if terminal { 0.0 } else { bootstrap };
    let mut running = 0.0f32;
    for t in (0..n).rev() {
        let delta = rewards[t] + gamma * next_value - values[t];
        running = delta + gamma * lambda * running;
        adv[t] = running;
        next_value = values[t];
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

/// Normalises advantages over a batch to mean 0 and standard deviation 1 (ε = 1e-5), as MAPPO
/// does before every update.
pub fn normalise_advantages(adv: &mut [f32]) {
    if adv.is_empty() {
        return;
    }
    let n = adv.len() as f64;
    let mean = adv.iter().map(|&a| f64::from(a)).sum::<f64>() / n;
    let var = adv
        .iter()
        .map(|&a| (f64::from(a) - mean).powi(2))
        .sum::<f64>()
        / n;
    let std = var.sqrt();
    for a in adv.iter_mut() {
        *a = ((f64::from(*a) - mean) / (std + 1e-5)) as f32;
    }
}

/// The PPO clipped surrogate *loss* (to minimise):
/// `−mean(min(ρ·A, clip(ρ, 1 − ε, 1 + ε)·A))` with `ρ = exp(log π_new − log π_old)`.
/// All inputs are `rows`-vectors; gradients flow through `logp_new` only.
pub fn clipped_surrogate(
    logp_new: &Tensor,
    logp_old: &Tensor,
    adv: &Tensor,
    clip: f64,
) -> Result<Tensor, MarlError> {
    let ratio = (logp_new - logp_old)?.exp()?;
    let surr1 = (&ratio * adv)?;
    let surr2 = (ratio.clamp(1.0 - clip, 1.0 + clip)? * adv)?;
    Ok(surr1.minimum(&surr2)?.mean_all()?.neg()?)
}

/// Mean Huber loss of `error` with threshold `delta`: ½e² for |e| ≤ δ, δ(|e| − ½δ) beyond.
pub fn huber(error: &Tensor, delta: f64) -> Result<Tensor, MarlError> {
    let abs = error.abs()?;
    let quad = abs.clamp(0.0, delta)?;
    let lin = (&abs - &quad)?;
    let loss = ((quad.sqr()? * 0.5)? + (lin * delta)?)?;
    Ok(loss.mean_all()?)
}

/// Running value normalisation (MAPPO `ValueNorm`): exponentially weighted mean and mean square
/// of the returns with weight β = 0.99999 and a debiasing term, so that early estimates are not
/// pulled towards 0. The critic learns normalised returns; its outputs are denormalised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ValueNorm {
    pub beta: f64,
    pub mean: f64,
    pub mean_sq: f64,
    pub debias: f64,
}

/// β of [`ValueNorm`] (MAPPO default).
pub const VALUE_NORM_BETA: f64 = 0.99999;
/// Floor of the debiasing term (MAPPO `epsilon`).
const VALUE_NORM_EPS: f64 = 1e-5;
/// Floor of the variance (MAPPO clamps it at 1e-2).
const VALUE_NORM_MIN_VAR: f64 = 1e-2;

impl Default for ValueNorm {
    fn default() -> Self {
        Self {
            beta: VALUE_NORM_BETA,
            mean: 0.0,
            mean_sq: 0.0,
            debias: 0.0,
        }
    }
}

impl ValueNorm {
    /// Folds a batch of returns into the running statistics.
    pub fn update(&mut self, batch: &[f32]) {
        if batch.is_empty() {
            return;
        }
        let n = batch.len() as f64;
        let mean = batch.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
        let mean_sq = batch.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>() / n;
        let w = self.beta;
        self.mean = self.mean * w + mean * (1.0 - w);
        self.mean_sq = self.mean_sq * w + mean_sq * (1.0 - w);
        self.debias = self.debias * w + (1.0 - w);
    }

    /// Debiased mean and variance.
    pub fn mean_var(&self) -> (f64, f64) {
        let d = self.debias.max(VALUE_NORM_EPS);
        let mean = self.mean / d;
        let var = (self.mean_sq / d - mean * mean).max(VALUE_NORM_MIN_VAR);
        (mean, var)
    }

    pub fn normalise(&self, x: f32) -> f32 {
        let (mean, var) = self.mean_var();
        ((f64::from(x) - mean) / var.sqrt()) as f32
    }

    pub fn denormalise(&self, x: f32) -> f32 {
        let (mean, var) = self.mean_var();
        (f64::from(x) * var.sqrt() + mean) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    fn close(a: f32, b: f32, tol: f32) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn gae_matches_the_hand_computed_recursion() {
        // γ = 0.9, λ = 0.5, r = (1, 0, 2), V = (0.5, 1, 1.5), cut by the step limit with V(s_3) = 2.
        // δ_2 = 2 + 0.9·2 − 1.5 = 2.3;  δ_1 = 0 + 0.9·1.5 − 1 = 0.35;  δ_0 = 1 + 0.9·1 − 0.5 = 1.4
        // A_2 = 2.3;  A_1 = 0.35 + 0.45·2.3 = 1.385;  A_0 = 1.4 + 0.45·1.385 = 2.02325
        let (adv, ret) = gae(&[1.0, 0.0, 2.0], &[0.5, 1.0, 1.5], 2.0, false, 0.9, 0.5);
        for (a, b) in adv.iter().zip([2.02325, 1.385, 2.3]) {
            assert!(close(*a, b, 1e-5), "{adv:?}");
        }
        for (a, b) in ret.iter().zip([2.52325, 2.385, 3.8]) {
            assert!(close(*a, b, 1e-5), "{ret:?}");
        }
        // Terminal: the last step does not bootstrap. δ_2 = 2 − 1.5 = 0.5, A_1 = 0.35 + 0.45·0.5.
        let (adv, _) = gae(&[1.0, 0.0, 2.0], &[0.5, 1.0, 1.5], 2.0, true, 0.9, 0.5);
        for (a, b) in adv.iter().zip([1.4 + 0.45 * 0.575, 0.575, 0.5]) {
            assert!(close(*a, b, 1e-5), "{adv:?}");
        }
        // λ = 1, γ = 1: the advantage is the Monte-Carlo return minus the value.
        let (adv, _) = gae(&[1.0, 1.0], &[0.0, 0.0], 0.0, true, 1.0, 1.0);
        assert_eq!(adv, vec![2.0, 1.0]);
    }

    fn vector(values: &[f32]) -> Tensor {
        Tensor::from_slice(values, values.len(), &Device::Cpu).unwrap()
    }

    #[test]
    fn clipped_objective_matches_hand_computed_values_and_gradients() {
        // ratios e^{ln 1.5} = 1.5, 0.5, 1.1 with advantages 2, −1, 1 and ε = 0.2:
        // row 0: min(3, 1.2·2) = 2.4 (clipped, no gradient); row 1: min(−0.5, 0.8·−1) = −0.8
        // (clipped, no gradient); row 2: min(1.1, 1.1) = 1.1 (inside, gradient ρ·A = 1.1).
        let old = vector(&[0.0, 0.0, 0.0]);
        let new =
            Var::from_slice(&[1.5f32.ln(), 0.5f32.ln(), 1.1f32.ln()], 3, &Device::Cpu).unwrap();
        let adv = vector(&[2.0, -1.0, 1.0]);
        let loss = clipped_surrogate(new.as_tensor(), &old, &adv, 0.2).unwrap();
        let value = loss.to_scalar::<f32>().unwrap();
        assert!(close(value, -(2.4 - 0.8 + 1.1) / 3.0, 1e-6), "{value}");
        let grads = loss.backward().unwrap();
        let g = grads
            .get(new.as_tensor())
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert!(close(g[0], 0.0, 1e-7) && close(g[1], 0.0, 1e-7), "{g:?}");
        assert!(close(g[2], -1.1 / 3.0, 1e-6), "{g:?}");
        // A ratio below 1 − ε with a positive advantage is not clipped (the min keeps ρ·A).
        let new = Var::from_slice(&[0.5f32.ln()], 1, &Device::Cpu).unwrap();
        let loss =
            clipped_surrogate(new.as_tensor(), &vector(&[0.0]), &vector(&[1.0]), 0.2).unwrap();
        assert!(close(loss.to_scalar::<f32>().unwrap(), -0.5, 1e-6));
    }

    #[test]
    fn huber_is_quadratic_inside_and_linear_outside() {
        // δ = 1: e = 0.5 → 0.125; e = −3 → 1·(3 − 0.5) = 2.5; mean 1.3125.
        let loss = huber(&vector(&[0.5, -3.0]), 1.0).unwrap();
        assert!(close(loss.to_scalar::<f32>().unwrap(), 1.3125, 1e-6));
    }

    #[test]
    fn value_norm_matches_hand_computed_statistics() {
        let mut norm = ValueNorm::default();
        norm.update(&[1.0, 2.0, 3.0]);
        // After one batch the debiased statistics are the batch's: mean 2, E[x²] = 14/3, var 2/3.
        let (mean, var) = norm.mean_var();
        assert!((mean - 2.0).abs() < 1e-9 && (var - 2.0 / 3.0).abs() < 1e-9);
        assert!(close(
            norm.normalise(3.0),
            1.0 / (2.0f32 / 3.0).sqrt(),
            1e-5
        ));
        assert!(close(norm.denormalise(norm.normalise(-7.5)), -7.5, 1e-5));
        // A second batch {5}: weights w(1 − w) and (1 − w), debias w(1 − w) + (1 − w), so
        // mean = (2w + 5)/(w + 1) and E[x²] = (14/3·w + 25)/(w + 1).
        norm.update(&[5.0]);
        let w = VALUE_NORM_BETA;
        let want_mean = (2.0 * w + 5.0) / (w + 1.0);
        let want_sq = (14.0 / 3.0 * w + 25.0) / (w + 1.0);
        let (mean, var) = norm.mean_var();
        assert!((mean - want_mean).abs() < 1e-9, "{mean} vs {want_mean}");
        assert!((var - (want_sq - want_mean * want_mean)).abs() < 1e-9);
        // The variance is floored at 1e-2 (a constant batch).
        let mut flat = ValueNorm::default();
        flat.update(&[4.0, 4.0]);
        let (mean, var) = flat.mean_var();
        assert!((mean - 4.0).abs() < 1e-9 && var == 1e-2, "{mean} {var}");
    }

    #[test]
    fn advantages_are_normalised_to_zero_mean_unit_std() {
        let mut a = vec![1.0f32, 3.0];
        normalise_advantages(&mut a);
        assert!(close(a[0], -1.0, 1e-4) && close(a[1], 1.0, 1e-4), "{a:?}");
    }
}
