//! Adam (PyTorch semantics, no weight decay) over an [`Mlp`]'s master weights, with its moment
//! state exposed so a checkpoint can carry it into a fine-tuning run (SIM_MARL.md §8.3, §8.8).

use serde::{Deserialize, Serialize};

use crate::mlp::Mlp;

/// Adam β₁ (SIM_MARL.md §8.3: β = 0.9/0.999, eps 1e-8, no weight decay).
pub const BETA1: f64 = 0.9;
/// Adam β₂ (SIM_MARL.md §8.3).
pub const BETA2: f64 = 0.999;
/// Adam ε (SIM_MARL.md §8.3).
pub const EPS: f64 = 1e-8;

/// Optimiser settings of one network.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    pub lr: f64,
    /// Optional global gradient-norm clip (SIM_MARL.md §8.3: none by default).
    pub max_grad_norm: Option<f64>,
}

/// First and second moments per parameter tensor plus the step count.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    pub config: AdamConfig,
    pub step: u64,
    pub m: Vec<Vec<f32>>,
    pub v: Vec<Vec<f32>>,
}

impl Adam {
    /// Zero moments shaped like `mlp`'s parameters.
    pub fn new(mlp: &Mlp, config: AdamConfig) -> Self {
        let zeros: Vec<Vec<f32>> = mlp.tensors().map(|t| vec![0.0; t.len()]).collect();
        Self {
            config,
            step: 0,
            m: zeros.clone(),
            v: zeros,
        }
    }

    /// One step θ ← θ − lr·m̂/(√v̂ + ε) with `grads` in [`Mlp::tensors`] order.
    pub fn step(&mut self, params: &mut Mlp, grads: &mut [Vec<f32>]) {
        if let Some(max_norm) = self.config.max_grad_norm {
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
        }
        self.step += 1;
        let t = self.step as i32;
        let bias1 = 1.0 - BETA1.powi(t);
        let bias2_sqrt = (1.0 - BETA2.powi(t)).sqrt();
        let step_size = (self.config.lr / bias1) as f32;
        let (b1, b2) = (BETA1 as f32, BETA2 as f32);
        let (inv_bias2_sqrt, eps) = ((1.0 / bias2_sqrt) as f32, EPS as f32);
        for (((theta, g), m), v) in params
            .tensors_mut()
            .zip(grads.iter())
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            for (((p, &g), m), v) in theta.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                *m = b1 * *m + (1.0 - b1) * g;
                *v = b2 * *v + (1.0 - b2) * g * g;
                *p -= step_size * *m / (v.sqrt() * inv_bias2_sqrt + eps);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::{Dense, MlpSpec, NetShape, OutputActivation};

    fn one_param_mlp(value: f32) -> Mlp {
        let spec = MlpSpec {
            input: 1,
            shape: NetShape {
                hidden: 1,
                layers: 0,
            },
            output: 1,
            activation: OutputActivation::Linear,
        };
        Mlp::from_layers(
            spec,
            vec![Dense::new(1, 1, vec![value], vec![0.0]).unwrap()],
        )
        .unwrap()
    }

    #[test]
    fn first_step_moves_each_parameter_by_lr_against_the_gradient_sign() {
        let mut mlp = one_param_mlp(1.0);
        let mut adam = Adam::new(
            &mlp,
            AdamConfig {
                lr: 0.1,
                max_grad_norm: None,
            },
        );
        adam.step(&mut mlp, &mut [vec![3.0], vec![-0.5]]);
        assert!((mlp.layers()[0].weight()[0] - 0.9).abs() < 1e-6);
        assert!((mlp.layers()[0].bias()[0] - 0.1).abs() < 1e-6);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut mlp = one_param_mlp(4.0);
        let mut adam = Adam::new(
            &mlp,
            AdamConfig {
                lr: 0.05,
                max_grad_norm: Some(1.0),
            },
        );
        for _ in 0..500 {
            let w = mlp.layers()[0].weight()[0];
            adam.step(&mut mlp, &mut [vec![2.0 * (w - 1.5)], vec![0.0]]);
        }
        assert!((mlp.layers()[0].weight()[0] - 1.5).abs() < 1e-2);
    }
}
