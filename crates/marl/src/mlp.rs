//! The multi-layer perceptron of docs/training.md#local-maddpg as plain f32 weights: PyTorch-default init,
//! soft update, and the batched forward pass (the shared `skillgraph-nn` network) used for
//! rollouts, targets and serving.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skillgraph_nn::{Activation, Mlp as NnMlp};

/// The layer type and the buffers of a forward pass, and the negative slope of the hidden
/// Leaky-ReLU (docs/training.md#local-maddpg, ref `MLPNetwork`): shared with the graph's encoders.
pub use skillgraph_nn::{Dense, Workspace, LEAKY_SLOPE};

/// What follows the last linear layer: tanh for the actor μ, nothing for the critic Q (docs/training.md#local-maddpg).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputActivation {
    Tanh,
    Linear,
}

/// Hidden width and number of hidden layers of one network (paper table docs/training.md#local-maddpg).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct NetShape {
    pub hidden: usize,
    pub layers: usize,
}

/// Full architecture of one network: `input → hidden × layers → output`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MlpSpec {
    pub input: usize,
    pub shape: NetShape,
    pub output: usize,
    pub activation: OutputActivation,
}

impl MlpSpec {
    /// `(in, out)` of each linear layer, `fc1` first.
    pub fn layer_dims(&self) -> Vec<(usize, usize)> {
        let mut dims = Vec::with_capacity(self.shape.layers + 1);
        let mut fan_in = self.input;
        for _ in 0..self.shape.layers {
            dims.push((fan_in, self.shape.hidden));
            fan_in = self.shape.hidden;
        }
        dims.push((fan_in, self.output));
        dims
    }
}

impl OutputActivation {
    /// The shared network's activation for this output.
    pub fn activation(self) -> Activation {
        match self {
            OutputActivation::Tanh => Activation::Tanh,
            OutputActivation::Linear => Activation::Identity,
        }
    }
}

/// An MLP as plain weights (the master copy trained by Adam, the target networks, the served
/// actor): the project's one network definition, [`skillgraph_nn::Mlp`], with Leaky-ReLU hidden
/// layers and its architecture, which holds by construction.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    spec: MlpSpec,
    net: NnMlp,
}

impl Mlp {
    /// Fresh network with PyTorch-default init drawn from `rng`, `fc1` first.
    pub fn init(spec: MlpSpec, rng: &mut ChaCha8Rng) -> Self {
        let layers = spec
            .layer_dims()
            .into_iter()
            .map(|(i, o)| Dense::init(i, o, rng))
            .collect();
        Self::from_layers(spec, layers).expect("layer_dims chain input → … → output")
    }

    /// A network from its layers; `None` unless they chain `spec.input → hidden × layers → output`.
    pub fn from_layers(spec: MlpSpec, layers: Vec<Dense>) -> Option<Self> {
        let dims: Vec<(usize, usize)> = layers.iter().map(|l| (l.in_dim(), l.out_dim())).collect();
        if dims != spec.layer_dims() {
            return None;
        }
        let net = NnMlp::new(layers, Activation::LeakyRelu, spec.activation.activation())?;
        Some(Self { spec, net })
    }

    pub fn spec(&self) -> &MlpSpec {
        &self.spec
    }

    /// The shared network these weights are (what the hand-written backward pass runs on).
    pub fn network(&self) -> &NnMlp {
        &self.net
    }

    pub fn layers(&self) -> &[Dense] {
        self.net.layers()
    }

    pub fn input_dim(&self) -> usize {
        self.spec.input
    }

    pub fn output_dim(&self) -> usize {
        self.spec.output
    }

    /// Number of scalar parameters.
    pub fn param_count(&self) -> usize {
        self.net.param_count()
    }

    /// Parameter tensors in file order (`fc1.weight`, `fc1.bias`, `fc2.weight`, …).
    pub fn tensors(&self) -> impl Iterator<Item = &[f32]> {
        self.net.tensors()
    }

    /// Mutable parameter tensors in the same order as [`Mlp::tensors`] (values only: shapes stay).
    pub fn tensors_mut(&mut self) -> impl Iterator<Item = &mut [f32]> {
        self.net.tensors_mut()
    }

    /// Target update θ′ ← (1 − τ)·θ′ + τ·θ (docs/training.md#local-maddpg).
    pub fn soft_update_from(&mut self, source: &Mlp, tau: f32) {
        for (dst, src) in self.tensors_mut().zip(source.tensors()) {
            for (d, &s) in dst.iter_mut().zip(src) {
                *d = (1.0 - tau) * *d + tau * s;
            }
        }
    }

    /// Batched forward pass of `rows` inputs (row-major) into `out` (`rows × output`); panics
    /// unless the slices hold exactly that.
    pub fn forward_into(&self, x: &[f32], rows: usize, ws: &mut Workspace, out: &mut [f32]) {
        self.net.forward_into(x, rows, ws, out);
    }

    /// Allocating convenience wrapper around [`Mlp::forward_into`].
    pub fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        self.net.forward(x, rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn spec(activation: OutputActivation) -> MlpSpec {
        MlpSpec {
            input: 3,
            shape: NetShape {
                hidden: 5,
                layers: 2,
            },
            output: 2,
            activation,
        }
    }

    /// Straightforward scalar reference of the same network.
    fn naive_forward(mlp: &Mlp, x: &[f32]) -> Vec<f32> {
        let mut h = x.to_vec();
        for (i, l) in mlp.layers().iter().enumerate() {
            let mut y: Vec<f32> = (0..l.out_dim())
                .map(|o| {
                    l.bias()[o]
                        + (0..l.in_dim())
                            .map(|k| l.weight()[o * l.in_dim() + k] * h[k])
                            .sum::<f32>()
                })
                .collect();
            if i + 1 < mlp.layers().len() {
                y.iter_mut()
                    .for_each(|v| *v = if *v > 0.0 { *v } else { 0.01 * *v });
            } else if mlp.spec().activation == OutputActivation::Tanh {
                y.iter_mut().for_each(|v| *v = v.tanh());
            }
            h = y;
        }
        h
    }

    #[test]
    fn batched_forward_matches_scalar_reference() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for act in [OutputActivation::Tanh, OutputActivation::Linear] {
            let mlp = Mlp::init(spec(act), &mut rng);
            let x: Vec<f32> = (0..4 * 3).map(|i| (i as f32 * 0.37).sin() * 3.0).collect();
            let y = mlp.forward(&x, 4);
            for r in 0..4 {
                let want = naive_forward(&mlp, &x[r * 3..r * 3 + 3]);
                for (a, b) in y[r * 2..r * 2 + 2].iter().zip(&want) {
                    assert!((a - b).abs() < 1e-5, "{a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn init_stays_within_pytorch_bounds_and_is_seeded() {
        let a = Mlp::init(
            spec(OutputActivation::Tanh),
            &mut ChaCha8Rng::seed_from_u64(7),
        );
        let b = Mlp::init(
            spec(OutputActivation::Tanh),
            &mut ChaCha8Rng::seed_from_u64(7),
        );
        assert_eq!(a, b);
        for l in a.layers() {
            let bound = 1.0 / (l.in_dim() as f32).sqrt();
            assert!(l.weight().iter().chain(l.bias()).all(|v| v.abs() <= bound));
        }
        assert_eq!(a.param_count(), 3 * 5 + 5 + 5 * 5 + 5 + 5 * 2 + 2);
    }

    #[test]
    fn layers_that_do_not_match_the_architecture_are_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mlp = Mlp::init(spec(OutputActivation::Tanh), &mut rng);
        let mut layers = mlp.layers().to_vec();
        assert!(Mlp::from_layers(*mlp.spec(), layers.clone()).is_some());
        layers[1] = Dense::init(4, 5, &mut rng);
        assert!(
            Mlp::from_layers(*mlp.spec(), layers.clone()).is_none(),
            "do not chain"
        );
        layers.truncate(2);
        assert!(
            Mlp::from_layers(*mlp.spec(), layers).is_none(),
            "a layer short"
        );
    }

    #[test]
    fn soft_update_moves_target_by_tau() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let source = Mlp::init(spec(OutputActivation::Linear), &mut rng);
        let mut target = Mlp::init(spec(OutputActivation::Linear), &mut rng);
        let before = target.clone();
        target.soft_update_from(&source, 0.01);
        for ((t, b), s) in target.tensors().zip(before.tensors()).zip(source.tensors()) {
            for ((t, b), s) in t.iter().zip(b).zip(s) {
                assert!((t - (0.99 * b + 0.01 * s)).abs() < 1e-7);
            }
        }
        target.soft_update_from(&source, 1.0);
        assert_eq!(target, source);
    }
}
