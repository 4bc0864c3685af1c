//! The multi-layer perceptron both the graph's encoders and the swarm policies run: dense layers,
//! one activation after the hidden layers and one after the last, and one forward pass. Batches go
//! through [`crate::matmul`]; a network built [`Mlp::with_half_row_kernel`] rounds its weights to
//! half precision, keeps them transposed and packed in half precision too and runs inputs of fewer
//! than [`ROW_KERNEL_MAX_ROWS`] rows through the register-blocked [`HalfMatrix::row_product`], the
//! latency-bound case (one query).

use crate::activation::Activation;
use crate::dense::{half_bits, half_value, Dense, HalfMatrix};

/// Inputs with fewer rows than this take the single-row kernel when the network has one.
pub const ROW_KERNEL_MAX_ROWS: usize = 4;

/// Reusable activation buffers so a hot forward pass does not allocate.
#[derive(Debug, Default)]
pub struct Workspace {
    ping: Vec<f32>,
    pong: Vec<f32>,
}

/// `input → layers → output` with `hidden` after every layer but the last and `output` after it.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    layers: Vec<Dense>,
    hidden: Activation,
    output: Activation,
    /// Each layer's `Wᵀ` (`in × out`) in half precision, packed for the single-row kernel;
    /// dropped whenever weights may change.
    transposed: Option<Vec<HalfMatrix>>,
}

impl Mlp {
    /// A network from its layers; `None` unless there is at least one layer and each layer's input
    /// width is the previous one's output width.
    pub fn new(layers: Vec<Dense>, hidden: Activation, output: Activation) -> Option<Mlp> {
        let chains =
            !layers.is_empty() && layers.windows(2).all(|w| w[0].out_dim() == w[1].in_dim());
        chains.then_some(Mlp {
            layers,
            hidden,
            output,
            transposed: None,
        })
    }

    /// The same network with every weight (not the biases) rounded to the nearest half-precision
    /// value, and those weights kept transposed in half precision for the single-row kernel
    /// ([`HalfMatrix::row_product`]: half the bytes). Batches multiply the same rounded weights in f32, so
    /// both paths compute one network; its outputs differ from the unrounded network's by the
    /// rounding (at most 2⁻¹¹ of each weight). An inference copy: the kernel is dropped by
    /// [`Mlp::tensors_mut`].
    pub fn with_half_row_kernel(mut self) -> Mlp {
        for l in &mut self.layers {
            for w in l.weight_mut() {
                *w = half_value(half_bits(*w));
            }
        }
        self.transposed = Some(
            self.layers
                .iter()
                .map(|l| {
                    let bits: Vec<u16> = l.transposed_weight().into_iter().map(half_bits).collect();
                    HalfMatrix::pack(&bits, l.in_dim(), l.out_dim())
                })
                .collect(),
        );
        self
    }

    pub fn layers(&self) -> &[Dense] {
        &self.layers
    }

    pub fn hidden(&self) -> Activation {
        self.hidden
    }

    pub fn output(&self) -> Activation {
        self.output
    }

    pub fn in_dim(&self) -> usize {
        self.layers[0].in_dim()
    }

    pub fn out_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].out_dim()
    }

    /// Number of scalar parameters.
    pub fn param_count(&self) -> usize {
        self.tensors().map(<[f32]>::len).sum()
    }

    /// Parameter tensors in file order (`fc1.weight`, `fc1.bias`, `fc2.weight`, …).
    pub fn tensors(&self) -> impl Iterator<Item = &[f32]> {
        self.layers.iter().flat_map(|l| [l.weight(), l.bias()])
    }

    /// Mutable parameter tensors in the order of [`Mlp::tensors`]; drops the transposed copies, so
    /// a network whose weights change runs every batch through the matrix product.
    pub fn tensors_mut(&mut self) -> impl Iterator<Item = &mut [f32]> {
        self.transposed = None;
        self.layers.iter_mut().flat_map(|l| {
            let (w, b) = l.split_mut();
            [w, b]
        })
    }

    /// Forward pass of `rows` inputs (`rows × in_dim`, row-major) into `out` (`rows × out_dim`);
    /// panics unless the slices hold exactly that.
    pub fn forward_into(&self, x: &[f32], rows: usize, ws: &mut Workspace, out: &mut [f32]) {
        assert_eq!(
            Some(x.len()),
            rows.checked_mul(self.in_dim()),
            "Mlp: input is not rows × in_dim"
        );
        assert_eq!(
            Some(out.len()),
            rows.checked_mul(self.out_dim()),
            "Mlp: output is not rows × out_dim"
        );
        let last = self.layers.len() - 1;
        let row_kernel = self
            .transposed
            .as_ref()
            .filter(|_| rows < ROW_KERNEL_MAX_ROWS);
        let Workspace { ping, pong } = ws;
        for (i, layer) in self.layers.iter().enumerate() {
            let src: &[f32] = if i == 0 { x } else { ping };
            let dst: &mut [f32] = if i == last {
                out
            } else {
                pong.resize(rows * layer.out_dim(), 0.0);
                pong
            };
            match row_kernel {
                Some(t) => {
                    for (xr, yr) in src
                        .chunks_exact(layer.in_dim())
                        .zip(dst.chunks_exact_mut(layer.out_dim()))
                    {
                        yr.copy_from_slice(layer.bias());
                        t[i].row_product(xr, yr);
                    }
                }
                None => layer.forward(src, rows, dst),
            }
            if i == last {
                self.output.apply_slice(dst);
            } else {
                self.hidden.apply_slice(dst);
                std::mem::swap(ping, pong);
            }
        }
    }

    /// Allocating form of [`Mlp::forward_into`].
    pub fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut out = vec![0.0; rows * self.out_dim()];
        self.forward_into(x, rows, &mut Workspace::default(), &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn tiny() -> Vec<Dense> {
        vec![
            Dense::new(2, 2, vec![1.0, -1.0, 0.5, 2.0], vec![0.0, 0.1]).unwrap(),
            Dense::new(2, 1, vec![1.0, 1.0], vec![-0.2]).unwrap(),
        ]
    }

    #[test]
    fn layers_that_do_not_chain_cannot_be_built() {
        assert!(Mlp::new(vec![], Activation::Tanh, Activation::Tanh).is_none());
        let twice = vec![tiny()[1].clone(), tiny()[1].clone()];
        assert!(Mlp::new(twice, Activation::Tanh, Activation::Tanh).is_none());
    }

    #[test]
    fn forward_matches_a_hand_computed_network() {
        // x = (1, 0.5): hidden pre = (1·1 − 1·0.5, 0.5·1 + 2·0.5 + 0.1) = (0.5, 1.6)
        // out = tanh(tanh(0.5) + tanh(1.6) − 0.2)
        let net = Mlp::new(tiny(), Activation::Tanh, Activation::Tanh).unwrap();
        let want = (0.5f32.tanh() + 1.6f32.tanh() - 0.2).tanh();
        assert!((net.forward(&[1.0, 0.5], 1)[0] - want).abs() < 1e-6);
        // x = (−1, 0): hidden pre = (−1, −0.4) → leaky (−0.01, −0.004); no output activation
        let leaky = Mlp::new(tiny(), Activation::LeakyRelu, Activation::Identity).unwrap();
        assert!((leaky.forward(&[-1.0, 0.0], 1)[0] - (-0.01 - 0.004 - 0.2)).abs() < 1e-6);
    }

    #[test]
    fn the_half_row_kernel_runs_the_rounded_network_and_weight_changes_drop_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let layers = vec![
            Dense::init(9, 64, &mut rng),
            Dense::init(64, 300, &mut rng),
            Dense::init(300, 96, &mut rng),
        ];
        let exact = Mlp::new(layers, Activation::Tanh, Activation::Tanh).unwrap();
        let half = exact.clone().with_half_row_kernel();
        for (a, b) in exact.layers().iter().zip(half.layers()) {
            assert_eq!(a.bias(), b.bias(), "biases stay f32");
            for (wa, wb) in a.weight().iter().zip(b.weight()) {
                assert!((wa - wb).abs() <= wa.abs() / 2048.0 + 1e-7);
                assert_eq!(half_value(half_bits(*wb)), *wb, "weights hold half values");
            }
        }
        // Batches multiply the rounded weights in f32: the plain network over them, exactly.
        let rounded = Mlp::new(half.layers().to_vec(), Activation::Tanh, Activation::Tanh).unwrap();
        let x: Vec<f32> = (0..9 * 5).map(|i| (i as f32 * 0.3).sin()).collect();
        let batch = half.forward(&x, 5);
        assert_eq!(batch, rounded.forward(&x, 5));
        for r in 0..5 {
            let row = &x[r * 9..(r + 1) * 9];
            let single = half.forward(row, 1);
            for k in 0..96 {
                assert!(
                    (batch[r * 96 + k] - single[k]).abs() < 1e-5,
                    "batch and row agree"
                );
            }
            let far = exact
                .forward(row, 1)
                .iter()
                .zip(&single)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max);
            assert!(far > 0.0 && far < 2e-3, "rounding moves outputs by {far}");
        }
        let mut changed = half.clone();
        changed.tensors_mut().next().unwrap()[0] += 1.0;
        let mut plain_changed = rounded.clone();
        plain_changed.tensors_mut().next().unwrap()[0] += 1.0;
        assert_eq!(
            changed.forward(&x[..9], 1),
            plain_changed.forward(&x[..9], 1),
            "a changed network runs the matrix product"
        );
        assert_eq!(
            exact.param_count(),
            9 * 64 + 64 + 64 * 300 + 300 + 300 * 96 + 96
        );
    }

    #[test]
    #[should_panic(expected = "input is not rows × in_dim")]
    fn forward_checks_the_input_length() {
        let net = Mlp::new(tiny(), Activation::Tanh, Activation::Tanh).unwrap();
        net.forward(&[1.0; 7], 4);
    }
}
