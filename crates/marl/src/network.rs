//! Trainable mirror of an [`Mlp`] as candle variables: the differentiable forward pass whose
//! gradients (candle autograd) feed Adam. The plain [`Mlp`] stays the master copy.

use candle_core::{DType, Device, Tensor, Var};

use crate::mlp::{Mlp, OutputActivation};
use crate::ops::leaky_relu_ones;
use crate::MarlError;

/// Candle variables of one network. Each layer is one `(in + 1) × out` variable `[W | b]ᵀ`, and
/// every layer input carries a trailing column of ones, so `x Wᵀ + b` is a single matmul node
/// (stored transposed, so no transpose node either).
pub struct Network {
    activation: OutputActivation,
    dims: Vec<(usize, usize)>,
    layers: Vec<Var>,
}

/// `[W | b]ᵀ` row-major, `(in + 1) × out`, from the `out × in` weight and the bias.
fn augmented(weight: &[f32], bias: &[f32], in_dim: usize) -> Vec<f32> {
    let out_dim = bias.len();
    let mut wb = vec![0.0; (in_dim + 1) * out_dim];
    for (o, row) in weight.chunks_exact(in_dim).enumerate() {
        for (k, &w) in row.iter().enumerate() {
            wb[k * out_dim + o] = w;
        }
    }
    wb[in_dim * out_dim..].copy_from_slice(bias);
    wb
}

impl Network {
    /// Variables initialised from the master weights.
    pub fn from_mlp(mlp: &Mlp) -> Result<Self, MarlError> {
        let dims: Vec<(usize, usize)> = mlp
            .layers()
            .iter()
            .map(|l| (l.in_dim(), l.out_dim()))
            .collect();
        let layers = mlp
            .layers()
            .iter()
            .map(|l| {
                Var::from_vec(
                    augmented(l.weight(), l.bias(), l.in_dim()),
                    (l.in_dim() + 1, l.out_dim()),
                    &Device::Cpu,
                )
            })
            .collect::<Result<_, candle_core::Error>>()?;
        Ok(Self {
            activation: mlp.spec().activation,
            dims,
            layers,
        })
    }

    /// Overwrites the variables with the master weights (after an optimiser step).
    pub fn load(&self, mlp: &Mlp) -> Result<(), MarlError> {
        for (var, l) in self.layers.iter().zip(mlp.layers()) {
            let wb = augmented(l.weight(), l.bias(), l.in_dim());
            var.set(&Tensor::from_vec(
                wb,
                (l.in_dim() + 1, l.out_dim()),
                &Device::Cpu,
            )?)?;
        }
        Ok(())
    }

    /// Differentiable forward pass of an input built by [`with_ones`]; gradients flow into this
    /// network's variables.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, MarlError> {
        self.forward_with(x, |v| v.as_tensor().clone())
    }

    /// Forward pass through detached weights: gradients reach `x` but not this network, as in
    /// the actor loss −Q(o, μ(o)) where only μ is updated (docs/training.md#local-maddpg).
    pub fn forward_frozen(&self, x: &Tensor) -> Result<Tensor, MarlError> {
        self.forward_with(x, |v| v.as_tensor().detach())
    }

    fn forward_with(
        &self,
        x: &Tensor,
        param: impl Fn(&Var) -> Tensor,
    ) -> Result<Tensor, MarlError> {
        let last = self.layers.len() - 1;
        let mut h = x.clone();
        for (i, var) in self.layers.iter().enumerate() {
            h = h.matmul(&param(var))?;
            if i < last {
                h = leaky_relu_ones(&h)?;
            }
        }
        if self.activation == OutputActivation::Tanh {
            h = h.tanh()?;
        }
        Ok(h)
    }

    /// Gradients of every parameter in [`Mlp::tensors`] order (zeros where the loss does not
    /// depend on it).
    pub fn gradients(
        &self,
        grads: &candle_core::backprop::GradStore,
    ) -> Result<Vec<Vec<f32>>, MarlError> {
        let mut out = Vec::with_capacity(2 * self.layers.len());
        for (var, &(in_dim, out_dim)) in self.layers.iter().zip(&self.dims) {
            let (mut w, mut b) = (
                Vec::with_capacity(in_dim * out_dim),
                Vec::with_capacity(out_dim),
            );
            match grads.get(var.as_tensor()) {
                Some(g) => {
                    let g = g.flatten_all()?.to_vec1::<f32>()?;
                    for o in 0..out_dim {
                        w.extend((0..in_dim).map(|k| g[k * out_dim + o]));
                    }
                    b.extend_from_slice(&g[in_dim * out_dim..]);
                }
                None => {
                    w.resize(in_dim * out_dim, 0.0);
                    b.resize(out_dim, 0.0);
                }
            }
            out.push(w);
            out.push(b);
        }
        Ok(out)
    }
}

/// A row-major `rows × cols` matrix with a column of ones appended: a [`Network`] input.
pub fn with_ones(data: &[f32], rows: usize, cols: usize) -> Result<Tensor, MarlError> {
    let mut v = Vec::with_capacity(rows * (cols + 1));
    for row in data.chunks_exact(cols) {
        v.extend_from_slice(row);
        v.push(1.0);
    }
    Ok(Tensor::from_vec(v, (rows, cols + 1), &Device::Cpu)?)
}

/// A row-major `rows × cols` f32 matrix as a tensor.
pub fn matrix(data: &[f32], rows: usize, cols: usize) -> Result<Tensor, MarlError> {
    Ok(Tensor::from_slice(data, (rows, cols), &Device::Cpu)?)
}

/// The scalar value of a 0-d or 1-element tensor.
pub fn scalar(t: &Tensor) -> Result<f32, MarlError> {
    Ok(t.to_dtype(DType::F32)?.flatten_all()?.to_vec1::<f32>()?[0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::{MlpSpec, NetShape};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn candle_forward_matches_plain_forward() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for activation in [OutputActivation::Tanh, OutputActivation::Linear] {
            let spec = MlpSpec {
                input: 6,
                shape: NetShape {
                    hidden: 8,
                    layers: 3,
                },
                output: 2,
                activation,
            };
            let mlp = Mlp::init(spec, &mut rng);
            let net = Network::from_mlp(&mlp).unwrap();
            let x: Vec<f32> = (0..10 * 6).map(|i| (i as f32 * 0.71).cos() * 2.0).collect();
            let plain = mlp.forward(&x, 10);
            let t = net.forward(&with_ones(&x, 10, 6).unwrap()).unwrap();
            let candle: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
            for (a, b) in plain.iter().zip(&candle) {
                assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn gradients_come_back_in_weight_then_bias_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let spec = MlpSpec {
            input: 3,
            shape: NetShape {
                hidden: 4,
                layers: 0,
            },
            output: 2,
            activation: OutputActivation::Linear,
        };
        let net = Network::from_mlp(&Mlp::init(spec, &mut rng)).unwrap();
        let x = with_ones(&[0.5, -1.0, 2.0], 1, 3).unwrap();
        let grads = net
            .gradients(
                &net.forward(&x)
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .backward()
                    .unwrap(),
            )
            .unwrap();
        assert_eq!(
            grads,
            vec![vec![0.5, -1.0, 2.0, 0.5, -1.0, 2.0], vec![1.0, 1.0]]
        );
    }

    #[test]
    fn frozen_forward_gives_no_parameter_gradients() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let spec = MlpSpec {
            input: 3,
            shape: NetShape {
                hidden: 4,
                layers: 1,
            },
            output: 1,
            activation: OutputActivation::Linear,
        };
        let net = Network::from_mlp(&Mlp::init(spec, &mut rng)).unwrap();
        let x = Var::from_slice(&[0.5f32, -1.0, 2.0, 1.0], (1, 4), &Device::Cpu).unwrap();
        let grads = net
            .forward_frozen(x.as_tensor())
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
        assert!(grads.get(x.as_tensor()).is_some());
        assert!(net
            .gradients(&grads)
            .unwrap()
            .iter()
            .all(|g| g.iter().all(|&v| v == 0.0)));
    }
}
