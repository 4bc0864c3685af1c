//! Environment and task encoders (docs/model.md#encoders): MLPs from normalised features to the embedding
//! space. Weights are drawn from a seeded RNG; a trainable (candle) and a fast inference form share them.

use candle_core::{Device, Tensor, Var};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use skillgraph_nn::Mlp;
/// Hidden-layer activation (the reference uses tanh; the paper says Leaky-ReLU, docs/model.md#encoders), the
/// layer type and the rational tanh: the project's one MLP definition (`skillgraph-nn`).
pub use skillgraph_nn::{tanh, Activation, Dense, LEAKY_SLOPE};

/// The activation on a candle tensor (the trainable form and the gradient oracle).
fn apply_tensor(a: Activation, x: &Tensor) -> candle_core::Result<Tensor> {
    match a {
        Activation::Tanh => x.tanh(),
        Activation::LeakyRelu => {
            let neg = (x.clamp(f32::MIN, 0.0)? * (LEAKY_SLOPE as f64 - 1.0))?;
            x + neg
        }
        Activation::Relu => x.relu(),
        Activation::Identity => Ok(x.clone()),
    }
}

/// Shape of an encoder: hidden widths, output dimension and activation. The output is always tanh
/// (ref), so embeddings start inside the unit cube; the entity-norm loss keeps them in the unit ball.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EncoderConfig {
    pub hidden: Vec<usize>,
    pub dim: usize,
    pub activation: Activation,
}

impl Default for EncoderConfig {
    /// docs/model.md#classes-and-entity-samples: 3 hidden layers of 256, embedding dimension 96, tanh (ref).
    fn default() -> Self {
        EncoderConfig {
            hidden: vec![256, 256, 256],
            dim: 96,
            activation: Activation::Tanh,
        }
    }
}

/// Initial layers of an encoder from `in_dim` through `cfg`.
pub fn init_layers(in_dim: usize, cfg: &EncoderConfig, rng: &mut ChaCha8Rng) -> Vec<Dense> {
    let mut dims = vec![in_dim];
    dims.extend(&cfg.hidden);
    dims.push(cfg.dim);
    dims.windows(2)
        .map(|w| Dense::init(w[0], w[1], rng))
        .collect()
}

/// The trainable form: candle variables, one (weight, bias) pair per layer.
pub struct TrainableEncoder {
    pub layers: Vec<(Var, Var)>,
    activation: Activation,
}

impl TrainableEncoder {
    pub fn new(
        layers: &[Dense],
        activation: Activation,
        dev: &Device,
    ) -> candle_core::Result<Self> {
        let layers = layers
            .iter()
            .map(|l| {
                Ok((
                    Var::from_tensor(&Tensor::from_slice(
                        l.weight(),
                        (l.out_dim(), l.in_dim()),
                        dev,
                    )?)?,
                    Var::from_tensor(&Tensor::from_slice(l.bias(), l.out_dim(), dev)?)?,
                ))
            })
            .collect::<candle_core::Result<Vec<_>>>()?;
        Ok(TrainableEncoder { layers, activation })
    }

    pub fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        let last = self.layers.len() - 1;
        for (i, (w, b)) in self.layers.iter().enumerate() {
            h = h
                .matmul(&w.as_tensor().t()?)?
                .broadcast_add(b.as_tensor())?;
            h = if i == last {
                h.tanh()?
            } else {
                apply_tensor(self.activation, &h)?
            };
        }
        Ok(h)
    }

    /// Current weights as plain layers.
    pub fn export(&self) -> candle_core::Result<Vec<Dense>> {
        self.layers
            .iter()
            .map(|(w, b)| {
                let (out_dim, in_dim) = w.as_tensor().dims2()?;
                let weight = w.as_tensor().flatten_all()?.to_vec1()?;
                Dense::new(in_dim, out_dim, weight, b.as_tensor().to_vec1()?).ok_or_else(|| {
                    candle_core::Error::Msg(format!("layer {out_dim}×{in_dim} has a wrong shape"))
                })
            })
            .collect()
    }
}

/// The inference form: the encoder as the shared [`Mlp`] (hidden activation, tanh at the output)
/// with its weights rounded to half precision ([`Mlp::with_half_row_kernel`]), so a single query
/// runs through the half-precision single-row kernel; batches multiply the same rounded weights.
/// The paper shape's two encoders hold 1.2 MB of f32 weights, more than a 1 MB L2 cache, and a
/// query reads all of them once: in half precision both fit. The trained weights are kept as they
/// are for saving and warm starts ([`Encoder::layers`]); what rounding does to scores and
/// decisions is stated and tested in `model.rs` ([`crate::model::ENCODER_ROUNDING_SCORE_BOUND`]).
#[derive(Clone, Debug)]
pub struct Encoder {
    trained: Vec<Dense>,
    net: Mlp,
}

impl Encoder {
    /// An encoder from its layers; panics unless each layer's input width is the previous one's
    /// output width (layers are checked by [`Dense::new`]).
    pub fn new(layers: Vec<Dense>, activation: Activation) -> Encoder {
        let net = Mlp::new(layers.clone(), activation, Activation::Tanh)
            .expect("encoder layers: at least one, and their widths chain");
        Encoder {
            trained: layers,
            net: net.with_half_row_kernel(),
        }
    }

    /// The trained (unrounded) layers.
    pub fn layers(&self) -> &[Dense] {
        &self.trained
    }

    pub fn activation(&self) -> Activation {
        self.net.hidden()
    }

    pub fn in_dim(&self) -> usize {
        self.net.in_dim()
    }

    pub fn out_dim(&self) -> usize {
        self.net.out_dim()
    }

    /// Encodes `rows` inputs (`rows × in_dim` row-major) into `rows × out_dim`; panics unless `x`
    /// holds exactly `rows × in_dim` values.
    pub fn forward_batch(&self, x: &[f32], rows: usize) -> Vec<f32> {
        self.net.forward(x, rows)
    }

    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.forward_batch(x, 1)
    }

    /// [`Encoder::forward_batch`] through the trained, unrounded weights (the reference of the
    /// rounding; it builds the network anew on each call).
    pub fn forward_exact(&self, x: &[f32], rows: usize) -> Vec<f32> {
        Mlp::new(self.trained.clone(), self.net.hidden(), self.net.output())
            .expect("the trained layers chain")
            .forward(x, rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn tiny() -> Vec<Dense> {
        vec![
            Dense::new(2, 2, vec![1.0, -1.0, 0.5, 2.0], vec![0.0, 0.1]).unwrap(),
            Dense::new(2, 1, vec![1.0, 1.0], vec![-0.2]).unwrap(),
        ]
    }

    #[test]
    fn layers_with_wrong_shapes_cannot_be_built() {
        assert!(Dense::new(2, 2, vec![1.0; 3], vec![0.0; 2]).is_none());
        assert!(Dense::new(2, 2, vec![1.0; 4], vec![0.0; 1]).is_none());
        assert!(Dense::new(0, 2, vec![], vec![0.0; 2]).is_none());
        let r = std::panic::catch_unwind(|| {
            Encoder::new(vec![tiny()[1].clone(), tiny()[1].clone()], Activation::Tanh)
        });
        assert!(r.is_err(), "widths 2→1 then 2→1 do not chain");
    }

    #[test]
    fn forward_matches_a_hand_computed_mlp() {
        // x = (1, 0.5): hidden pre = (1·1 − 1·0.5, 0.5·1 + 2·0.5 + 0.1) = (0.5, 1.6)
        // out = tanh(tanh(0.5) + tanh(1.6) − 0.2)
        let enc = Encoder::new(tiny(), Activation::Tanh);
        let want = (0.5f32.tanh() + 1.6f32.tanh() - 0.2).tanh();
        assert!((enc.forward(&[1.0, 0.5])[0] - want).abs() < 1e-6);
        let leaky = Encoder::new(tiny(), Activation::LeakyRelu);
        let x = [-1.0, 0.0]; // hidden pre = (−1, −0.4) → leaky (−0.01, −0.004)
        assert!((leaky.forward(&x)[0] - (-0.01f32 - 0.004 - 0.2).tanh()).abs() < 1e-6);
    }

    #[test]
    fn batch_product_equals_row_by_row() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let cfg = EncoderConfig {
            hidden: vec![32, 32],
            dim: 8,
            activation: Activation::Tanh,
        };
        let enc = Encoder::new(init_layers(9, &cfg, &mut rng), cfg.activation);
        let x: Vec<f32> = (0..9 * 10).map(|i| (i as f32 * 0.1).cos()).collect();
        let batch = enc.forward_batch(&x, 10);
        for r in 0..10 {
            let single = enc.forward(&x[r * 9..(r + 1) * 9]);
            for k in 0..8 {
                assert!((batch[r * 8 + k] - single[k]).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn the_inference_form_is_the_trainable_form_over_half_rounded_weights() {
        use skillgraph_nn::dense::{half_bits, half_value};
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let cfg = EncoderConfig {
            hidden: vec![16],
            dim: 4,
            activation: Activation::LeakyRelu,
        };
        let layers = init_layers(3, &cfg, &mut rng);
        let rounded: Vec<Dense> = layers
            .iter()
            .map(|l| {
                let w = l
                    .weight()
                    .iter()
                    .map(|&w| half_value(half_bits(w)))
                    .collect();
                Dense::new(l.in_dim(), l.out_dim(), w, l.bias().to_vec()).unwrap()
            })
            .collect();
        let forward = |layers: &[Dense], x: &[f32]| {
            let t = TrainableEncoder::new(layers, cfg.activation, &Device::Cpu).unwrap();
            let y = t
                .forward(&Tensor::from_slice(x, (1, x.len()), &Device::Cpu).unwrap())
                .unwrap();
            y.flatten_all().unwrap().to_vec1::<f32>().unwrap()
        };
        let x = [0.2f32, -0.7, 0.9];
        let enc = Encoder::new(layers.clone(), cfg.activation);
        assert_eq!(
            enc.layers(),
            &layers[..],
            "the trained weights are kept unrounded"
        );
        let got = enc.forward(&x);
        for (a, b) in forward(&rounded, &x).iter().zip(&got) {
            assert!((a - b).abs() < 1e-6);
        }
        for (a, b) in forward(&layers, &x).iter().zip(&got) {
            assert!((a - b).abs() < 1e-3);
        }
    }

    #[test]
    fn init_is_reproducible_and_bounded_by_fan_in() {
        let cfg = EncoderConfig::default();
        let a = init_layers(9, &cfg, &mut ChaCha8Rng::seed_from_u64(1));
        let b = init_layers(9, &cfg, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(a, b);
        assert_eq!(a.len(), 4);
        assert!(a[1].weight().iter().all(|w| w.abs() <= 1.0 / 16.0));
    }
}
