//! Environment and task encoders (SPEC §3.1): MLPs from normalised features to the embedding
//! space. Weights are drawn from a seeded RNG; a trainable (candle) and a fast inference form share them.

use candle_core::{Device, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Hidden-layer activation. The reference uses tanh; the paper says Leaky-ReLU (SPEC §3.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    Tanh,
    LeakyRelu,
    Relu,
}

/// Negative slope of Leaky-ReLU (PyTorch default).
pub const LEAKY_SLOPE: f32 = 0.01;

/// tanh of f32 as a rational function (odd degree-13 numerator over even degree-6 denominator,
/// the minimax fit Eigen uses for `ptanh_float`), clamped where tanh rounds to ±1 in f32: within
/// 5e-7 of the exact value everywhere (test below), and unlike libm's `tanhf` it vectorises, which
/// makes it ~30× cheaper per element in the encoders' forward passes.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    const A: [f32; 7] = [
        4.893_524_6e-3,
        6.372_619_3e-4,
        1.485_722_4e-5,
        5.122_297e-8,
        -8.604_672e-11,
        2.000_188e-13,
        -2.760_768_5e-16,
    ];
    const B: [f32; 4] = [4.893_525e-3, 2.268_434_6e-3, 1.185_347_1e-4, 1.198_258_4e-6];
    let x = x.clamp(-CLAMP, CLAMP);
    let x2 = x * x;
    let mut p = A[6];
    for a in A[..6].iter().rev() {
        p = p * x2 + a;
    }
    let q = ((B[3] * x2 + B[2]) * x2 + B[1]) * x2 + B[0];
    x * p / q
}

/// [`tanh`] over a slice, compiled for AVX2/AVX-512 too and picked at run time.
#[multiversion::multiversion(targets("x86_64+avx512f+avx2+fma", "x86_64+avx2+fma"))]
pub fn tanh_slice(xs: &mut [f32]) {
    for x in xs.iter_mut() {
        *x = tanh(*x);
    }
}

impl Activation {
    /// Applies the activation to every element in place (tanh through [`tanh_slice`]).
    pub fn apply_slice(self, xs: &mut [f32]) {
        match self {
            Activation::Tanh => tanh_slice(xs),
            Activation::LeakyRelu => xs.iter_mut().for_each(|x| {
                if *x <= 0.0 {
                    *x *= LEAKY_SLOPE
                }
            }),
            Activation::Relu => xs.iter_mut().for_each(|x| *x = x.max(0.0)),
        }
    }

    fn apply_tensor(self, x: &Tensor) -> candle_core::Result<Tensor> {
        match self {
            Activation::Tanh => x.tanh(),
            Activation::LeakyRelu => {
                let neg = (x.clamp(f32::MIN, 0.0)? * (LEAKY_SLOPE as f64 - 1.0))?;
                x + neg
            }
            Activation::Relu => x.relu(),
        }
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
    /// SPEC §4: 3 hidden layers of 256, embedding dimension 96, tanh (ref).
    fn default() -> Self {
        EncoderConfig {
            hidden: vec![256, 256, 256],
            dim: 96,
            activation: Activation::Tanh,
        }
    }
}

/// One dense layer, PyTorch layout: `weight` is `out × in` row-major. The fields are private so
/// the shapes the matrix products rely on hold by construction.
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    in_dim: usize,
    out_dim: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl Dense {
    /// A layer from its weights; `None` unless `weight` holds `out_dim × in_dim` values and `bias`
    /// `out_dim`, with both dimensions positive.
    pub fn new(in_dim: usize, out_dim: usize, weight: Vec<f32>, bias: Vec<f32>) -> Option<Dense> {
        let ok = in_dim > 0
            && out_dim > 0
            && in_dim.checked_mul(out_dim) == Some(weight.len())
            && bias.len() == out_dim;
        ok.then_some(Dense {
            in_dim,
            out_dim,
            weight,
            bias,
        })
    }

    pub fn in_dim(&self) -> usize {
        self.in_dim
    }

    pub fn out_dim(&self) -> usize {
        self.out_dim
    }

    /// `out_dim × in_dim`, row-major.
    pub fn weight(&self) -> &[f32] {
        &self.weight
    }

    pub fn bias(&self) -> &[f32] {
        &self.bias
    }

    /// PyTorch's default init: W, b ~ U(−1/√fan_in, 1/√fan_in), from the seeded RNG.
    pub fn init(in_dim: usize, out_dim: usize, rng: &mut ChaCha8Rng) -> Dense {
        let bound = 1.0 / (in_dim as f32).sqrt();
        let mut u = |n: usize| {
            (0..n)
                .map(|_| rng.random_range(-bound..bound))
                .collect::<Vec<f32>>()
        };
        Dense {
            in_dim,
            out_dim,
            weight: u(in_dim * out_dim),
            bias: u(out_dim),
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
                    Var::from_tensor(&Tensor::from_slice(&l.weight, (l.out_dim, l.in_dim), dev)?)?,
                    Var::from_tensor(&Tensor::from_slice(&l.bias, l.out_dim, dev)?)?,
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
                self.activation.apply_tensor(&h)?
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

/// The inference form: weights transposed to `in × out` so a row-vector product is a sequence of
/// vectorised axpys; batches use a blocked matrix product.
#[derive(Clone, Debug)]
pub struct Encoder {
    layers: Vec<Dense>,
    transposed: Vec<Vec<f32>>,
    activation: Activation,
}

/// Batches at least this large go through the blocked matrix product.
const GEMM_MIN_ROWS: usize = 4;

impl Encoder {
    /// An encoder from its layers; panics unless each layer's input width is the previous one's
    /// output width (layers are checked by [`Dense::new`]).
    pub fn new(layers: Vec<Dense>, activation: Activation) -> Encoder {
        assert!(!layers.is_empty(), "an encoder needs at least one layer");
        assert!(
            layers.windows(2).all(|w| w[0].out_dim == w[1].in_dim),
            "encoder layer widths do not chain"
        );
        let transposed = layers
            .iter()
            .map(|l| {
                let mut t = vec![0.0; l.weight.len()];
                for o in 0..l.out_dim {
                    for i in 0..l.in_dim {
                        t[i * l.out_dim + o] = l.weight[o * l.in_dim + i];
                    }
                }
                t
            })
            .collect();
        Encoder {
            layers,
            transposed,
            activation,
        }
    }

    pub fn layers(&self) -> &[Dense] {
        &self.layers
    }

    pub fn activation(&self) -> Activation {
        self.activation
    }

    pub fn in_dim(&self) -> usize {
        self.layers[0].in_dim
    }

    pub fn out_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].out_dim
    }

    /// Encodes `rows` inputs (`rows × in_dim` row-major) into `rows × out_dim`; panics unless `x`
    /// holds exactly `rows × in_dim` values.
    pub fn forward_batch(&self, x: &[f32], rows: usize) -> Vec<f32> {
        assert_eq!(
            Some(x.len()),
            rows.checked_mul(self.in_dim()),
            "forward_batch: input length is not rows × in_dim"
        );
        let mut h = x.to_vec();
        let last = self.layers.len() - 1;
        for (li, (l, wt)) in self.layers.iter().zip(&self.transposed).enumerate() {
            let mut y = Vec::with_capacity(rows * l.out_dim);
            for _ in 0..rows {
                y.extend_from_slice(&l.bias);
            }
            if rows >= GEMM_MIN_ROWS {
                assert!(h.len() == rows * l.in_dim && wt.len() == l.in_dim * l.out_dim);
                assert!(y.len() == rows * l.out_dim);
                // SAFETY: the asserts above: the slices hold exactly rows×in, in×out and rows×out
                // f32 values with the row-major strides passed here.
                unsafe {
                    matrixmultiply::sgemm(
                        rows,
                        l.in_dim,
                        l.out_dim,
                        1.0,
                        h.as_ptr(),
                        l.in_dim as isize,
                        1,
                        wt.as_ptr(),
                        l.out_dim as isize,
                        1,
                        1.0,
                        y.as_mut_ptr(),
                        l.out_dim as isize,
                        1,
                    );
                }
            } else {
                for (xr, yr) in h.chunks_exact(l.in_dim).zip(y.chunks_exact_mut(l.out_dim)) {
                    axpy_rows(xr, wt, yr);
                }
            }
            let act = if li == last {
                Activation::Tanh
            } else {
                self.activation
            };
            act.apply_slice(&mut y);
            h = y;
        }
        h
    }

    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.forward_batch(x, 1)
    }
}

/// `y += Σ_i x_i · W[i, :]` for a row-major `in × out` matrix, compiled for AVX2/AVX-512 too and
/// picked at run time. The outputs are taken in blocks held in registers across all inputs, so each
/// weight is read once and `y` is loaded and stored once per block; every output sums its inputs in
/// the same order whatever the block, so the result does not depend on the block size.
#[multiversion::multiversion(targets("x86_64+avx512f+avx2+fma", "x86_64+avx2+fma"))]
fn axpy_rows(x: &[f32], w: &[f32], y: &mut [f32]) {
    let out = y.len();
    let mut o = 0;
    // 256 outputs are 16 AVX-512 registers (of 32): one pass over the weights, row after row.
    // With AVX2's 16 registers a block of 64 (8 of them) is the widest that does not spill.
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        while o + 256 <= out {
            axpy_block::<256>(x, w, out, o, y);
            o += 256;
        }
    }
    while o + 64 <= out {
        axpy_block::<64>(x, w, out, o, y);
        o += 64;
    }
    while o + 8 <= out {
        axpy_block::<8>(x, w, out, o, y);
        o += 8;
    }
    for (xi, wrow) in x.iter().zip(w.chunks_exact(out)) {
        for (yo, wv) in y[o..].iter_mut().zip(&wrow[o..]) {
            *yo += xi * wv;
        }
    }
}

/// Outputs `o..o + B` of [`axpy_rows`].
#[inline(always)]
fn axpy_block<const B: usize>(x: &[f32], w: &[f32], out: usize, o: usize, y: &mut [f32]) {
    let mut acc = [0.0f32; B];
    acc.copy_from_slice(&y[o..o + B]);
    for (xi, wrow) in x.iter().zip(w.chunks_exact(out)) {
        let wb: &[f32; B] = wrow[o..o + B].try_into().expect("a block of B weights");
        for k in 0..B {
            acc[k] += xi * wb[k];
        }
    }
    y[o..o + B].copy_from_slice(&acc);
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
    #[should_panic(expected = "rows × in_dim")]
    fn forward_batch_checks_the_input_length() {
        Encoder::new(tiny(), Activation::Tanh).forward_batch(&[1.0; 7], 4);
    }

    #[test]
    fn rational_tanh_is_within_5e_7_of_the_exact_value() {
        let mut worst = 0.0f64;
        for i in -2_000_000..=2_000_000 {
            let x = i as f32 * 1e-5; // [−20, 20] in steps of 1e-5
            let err = (tanh(x) as f64 - (x as f64).tanh()).abs();
            worst = worst.max(err);
        }
        assert!(worst < 5e-7, "largest error {worst:e}");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(f32::INFINITY), 1.0);
        assert_eq!(tanh(-1e30), -1.0);
        assert!(tanh(f32::NAN).is_nan());
        let mut xs = [-3.0f32, -0.5, 0.0, 0.25, 9.0];
        let want = xs.map(tanh);
        Activation::Tanh.apply_slice(&mut xs);
        assert_eq!(xs, want);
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
    fn the_blocked_single_row_product_equals_a_plain_sum_for_every_width() {
        // widths that take the 256-, 64- and 8-blocks and the remainder
        for out in [300usize, 256, 96, 13] {
            let inp = 37;
            let w: Vec<f32> = (0..inp * out)
                .map(|i| ((i * 31 % 17) as f32 - 8.0) * 0.01)
                .collect();
            let x: Vec<f32> = (0..inp).map(|i| (i as f32 * 0.7).sin()).collect();
            let mut y: Vec<f32> = (0..out).map(|o| o as f32 * 0.001).collect();
            let mut want = y.clone();
            for (o, yo) in want.iter_mut().enumerate() {
                for i in 0..inp {
                    *yo += x[i] * w[i * out + o];
                }
            }
            axpy_rows(&x, &w, &mut y);
            assert_eq!(y, want, "width {out}");
        }
    }

    #[test]
    fn trainable_and_inference_forms_agree() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let cfg = EncoderConfig {
            hidden: vec![16],
            dim: 4,
            activation: Activation::LeakyRelu,
        };
        let layers = init_layers(3, &cfg, &mut rng);
        let t = TrainableEncoder::new(&layers, cfg.activation, &Device::Cpu).unwrap();
        let x = [0.2f32, -0.7, 0.9];
        let got = t
            .forward(&Tensor::from_slice(&x, (1, 3), &Device::Cpu).unwrap())
            .unwrap();
        let got = got.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let want = Encoder::new(layers, cfg.activation).forward(&x);
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).abs() < 1e-5);
        }
    }

    #[test]
    fn init_is_reproducible_and_bounded_by_fan_in() {
        let cfg = EncoderConfig::default();
        let a = init_layers(9, &cfg, &mut ChaCha8Rng::seed_from_u64(1));
        let b = init_layers(9, &cfg, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(a, b);
        assert_eq!(a.len(), 4);
        assert!(a[1].weight.iter().all(|w| w.abs() <= 1.0 / 16.0));
    }
}
