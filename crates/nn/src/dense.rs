//! One dense layer in PyTorch's layout (`weight` is `out × in` row-major), its PyTorch-default
//! initialisation, and the register-blocked single-row product the latency-bound paths use.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::matmul::{matmul, Strides};

/// One dense layer `y = x Wᵀ + b`. The fields are private so the shapes the matrix products rely on
/// hold by construction; values can change through [`Dense::weight_mut`] / [`Dense::bias_mut`],
/// shapes cannot.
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

    /// PyTorch's `nn.Linear` default: W, then b, ~ U(−1/√fan_in, 1/√fan_in) from the seeded RNG
    /// (SIM_MARL.md §8.2; the graph's encoders start the same way).
    pub fn init(in_dim: usize, out_dim: usize, rng: &mut ChaCha8Rng) -> Dense {
        assert!(in_dim > 0 && out_dim > 0, "a layer needs positive widths");
        let bound = 1.0 / (in_dim as f32).sqrt();
        let mut u = |n: usize| {
            (0..n)
                .map(|_| rng.random_range(-bound..bound))
                .collect::<Vec<f32>>()
        };
        let weight = u(in_dim * out_dim);
        let bias = u(out_dim);
        Dense {
            in_dim,
            out_dim,
            weight,
            bias,
        }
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

    pub fn weight_mut(&mut self) -> &mut [f32] {
        &mut self.weight
    }

    pub fn bias_mut(&mut self) -> &mut [f32] {
        &mut self.bias
    }

    /// Both parameter tensors, mutable at once.
    pub fn split_mut(&mut self) -> (&mut [f32], &mut [f32]) {
        (&mut self.weight, &mut self.bias)
    }

    /// `Wᵀ` as a row-major `in × out` matrix, the layout of [`row_product`].
    pub fn transposed_weight(&self) -> Vec<f32> {
        let mut t = vec![0.0; self.weight.len()];
        for o in 0..self.out_dim {
            for i in 0..self.in_dim {
                t[i * self.out_dim + o] = self.weight[o * self.in_dim + i];
            }
        }
        t
    }

    /// `dst[rows × out] = x[rows × in] Wᵀ + b`; panics unless the slices hold exactly that.
    pub fn forward(&self, x: &[f32], rows: usize, dst: &mut [f32]) {
        assert_eq!(
            Some(x.len()),
            rows.checked_mul(self.in_dim),
            "Dense: input is not rows × in_dim"
        );
        assert_eq!(
            Some(dst.len()),
            rows.checked_mul(self.out_dim),
            "Dense: output is not rows × out_dim"
        );
        for row in dst.chunks_exact_mut(self.out_dim) {
            row.copy_from_slice(&self.bias);
        }
        matmul(
            (rows, self.in_dim, self.out_dim),
            x,
            Strides::row_major(self.in_dim),
            &self.weight,
            Strides::transposed(self.in_dim),
            dst,
            Strides::row_major(self.out_dim),
            true,
        );
    }
}

/// `y += Σ_i x_i · W[i, :]` for a row-major `in × out` matrix `w` (a layer's
/// [`Dense::transposed_weight`]), compiled for AVX2/AVX-512 too and picked at run time. The
/// outputs are taken in blocks held in registers across all inputs, so each weight is read once
/// and `y` is loaded and stored once per block; every output sums its inputs in the same order
/// whatever the block, so the result does not depend on the block size. Panics unless `w` is
/// `x.len() × y.len()`.
#[multiversion::multiversion(targets("x86_64+avx512f+avx2+fma", "x86_64+avx2+fma"))]
pub fn row_product(x: &[f32], w: &[f32], y: &mut [f32]) {
    let out = y.len();
    assert_eq!(
        Some(w.len()),
        x.len().checked_mul(out),
        "row_product: weights are not in × out"
    );
    let mut o = 0;
    // 256 outputs are 16 AVX-512 registers (of 32): one pass over the weights, row after row, and
    // a remainder of 128 or 96 (the graph's embedding width) one more pass. With AVX2's 16
    // registers a block of 64 (8 of them) is the widest that does not spill. What is left takes
    // one block of each smaller width: a narrow block is one chain of dependent additions per
    // register, so four passes of 8 outputs cost more than one of 32.
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        while o + 256 <= out {
            row_block::<256>(x, w, out, o, y);
            o += 256;
        }
        if o + 128 <= out {
            row_block::<128>(x, w, out, o, y);
            o += 128;
        }
        if o + 96 <= out {
            row_block::<96>(x, w, out, o, y);
            o += 96;
        }
    }
    while o + 64 <= out {
        row_block::<64>(x, w, out, o, y);
        o += 64;
    }
    if o + 32 <= out {
        row_block::<32>(x, w, out, o, y);
        o += 32;
    }
    if o + 16 <= out {
        row_block::<16>(x, w, out, o, y);
        o += 16;
    }
    if o + 8 <= out {
        row_block::<8>(x, w, out, o, y);
        o += 8;
    }
    for (xi, wrow) in x.iter().zip(w.chunks_exact(out)) {
        for (yo, wv) in y[o..].iter_mut().zip(&wrow[o..]) {
            *yo += xi * wv;
        }
    }
}

/// Outputs `o..o + B` of [`row_product`].
#[inline(always)]
fn row_block<const B: usize>(x: &[f32], w: &[f32], out: usize, o: usize, y: &mut [f32]) {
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

    #[test]
    fn layers_with_wrong_shapes_cannot_be_built() {
        assert!(Dense::new(2, 2, vec![1.0; 3], vec![0.0; 2]).is_none());
        assert!(Dense::new(2, 2, vec![1.0; 4], vec![0.0; 1]).is_none());
        assert!(Dense::new(0, 2, vec![], vec![0.0; 2]).is_none());
        assert!(Dense::new(2, 2, vec![1.0; 4], vec![0.0; 2]).is_some());
    }

    #[test]
    fn forward_is_x_times_w_transposed_plus_b() {
        // W = [[1, −1], [0.5, 2]], b = (0, 0.1); x = (1, 0.5) → (0.5, 1.6); x = (2, 0) → (2, 1.1)
        let l = Dense::new(2, 2, vec![1.0, -1.0, 0.5, 2.0], vec![0.0, 0.1]).unwrap();
        let mut y = [0.0f32; 4];
        l.forward(&[1.0, 0.5, 2.0, 0.0], 2, &mut y);
        assert_eq!(y, [0.5, 1.6, 2.0, 1.1]);
        assert_eq!(l.transposed_weight(), vec![1.0, 0.5, -1.0, 2.0]);
    }

    #[test]
    #[should_panic(expected = "input is not rows × in_dim")]
    fn forward_checks_the_input_length() {
        let l = Dense::new(2, 2, vec![1.0; 4], vec![0.0; 2]).unwrap();
        l.forward(&[1.0; 3], 2, &mut [0.0; 4]);
    }

    #[test]
    fn the_blocked_single_row_product_equals_a_plain_sum_for_every_width() {
        // widths that take every block (256, 128, 96, 64, 32, 16, 8) and the remainder
        for out in [300usize, 256, 200, 96, 120, 56, 13] {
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
            row_product(&x, &w, &mut y);
            assert_eq!(y, want, "width {out}");
        }
    }

    #[test]
    fn init_is_seeded_and_within_pytorch_bounds() {
        let a = Dense::init(16, 5, &mut ChaCha8Rng::seed_from_u64(7));
        let b = Dense::init(16, 5, &mut ChaCha8Rng::seed_from_u64(7));
        assert_eq!(a, b);
        assert!(a.weight().iter().chain(a.bias()).all(|v| v.abs() <= 0.25));
        assert_eq!((a.weight().len(), a.bias().len()), (80, 5));
    }
}
