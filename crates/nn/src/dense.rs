//! One dense layer in PyTorch's layout (`weight` is `out × in` row-major), its PyTorch-default
//! initialisation, and the register-blocked half-precision single-row product of the latency-bound
//! path (one query).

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

    /// `Wᵀ` as a row-major `in × out` matrix, the layout of [`row_product_half`].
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

/// The IEEE binary16 value nearest `x` (round to nearest even), as its bits.
pub fn half_bits(x: f32) -> u16 {
    half::f16::from_f32(x).to_bits()
}

/// The f32 value of binary16 bits (exact).
pub fn half_value(bits: u16) -> f32 {
    half::f16::from_bits(bits).to_f32()
}

/// `y += Σ_i x_i · W[i, :]` for a row-major `in × out` matrix `w` of half-precision weights
/// (binary16 bits; a layer's [`Dense::transposed_weight`] rounded by [`half_bits`]). A single row
/// reads every weight once, so the product is bound by how fast weights arrive and are widened:
/// half precision halves the bytes (the paper shape's two encoders, 1.2 MB in f32, fit a 1 MB L2
/// cache), and a fused multiply-add per weight leaves the adder pipes to the widening. Outputs are
/// taken in blocks held in registers across all inputs; every output sums `x_i · w_i` in input
/// order with one fused multiply-add each, on every path (AVX-512, AVX2 + FMA + F16C, portable
/// `mul_add`), so the result is the same bit for bit whatever the path or block. Panics unless `w`
/// is `x.len() × y.len()`.
pub fn row_product_half(x: &[f32], w: &[u16], y: &mut [f32]) {
    let out = y.len();
    assert_eq!(
        Some(w.len()),
        x.len().checked_mul(out),
        "row_product_half: weights are not in × out"
    );
    #[allow(unused_mut)]
    let mut o = 0;
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has AVX-512F (which includes the 16-wide half → f32 conversion) and FMA.
            o = unsafe { half_x86::blocks_avx512(x, w, out, y) };
        } else if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("f16c")
        {
            // SAFETY: the CPU has AVX2, FMA and F16C.
            o = unsafe { half_x86::blocks_avx2(x, w, out, y) };
        }
    }
    half_tail(x, w, o, y);
}

/// Outputs `o..` of [`row_product_half`], in portable code.
fn half_tail(x: &[f32], w: &[u16], o: usize, y: &mut [f32]) {
    let out = y.len();
    for (xi, wrow) in x.iter().zip(w.chunks_exact(out)) {
        for (yo, wv) in y[o..].iter_mut().zip(&wrow[o..]) {
            *yo = xi.mul_add(half_value(*wv), *yo);
        }
    }
}

/// The vector forms of [`row_product_half`]: outputs in blocks of registers held across all inputs
/// (a narrow block is one chain of dependent additions per register, so what is left after the
/// widest blocks takes one block of each smaller width); each returns how many leading outputs it
/// computed.
#[cfg(target_arch = "x86_64")]
mod half_x86 {
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx512f,fma")]
    pub(super) fn blocks_avx512(x: &[f32], w: &[u16], out: usize, y: &mut [f32]) -> usize {
        let mut o = 0;
        while o + 256 <= out {
            block_avx512::<16>(x, w, out, o, y);
            o += 256;
        }
        // 256 outputs are 16 of the 32 registers; the remainder takes one pass of each width (the
        // graph's embedding width is 96).
        if o + 128 <= out {
            block_avx512::<8>(x, w, out, o, y);
            o += 128;
        }
        if o + 96 <= out {
            block_avx512::<6>(x, w, out, o, y);
            o += 96;
        }
        if o + 64 <= out {
            block_avx512::<4>(x, w, out, o, y);
            o += 64;
        }
        if o + 32 <= out {
            block_avx512::<2>(x, w, out, o, y);
            o += 32;
        }
        if o + 16 <= out {
            block_avx512::<1>(x, w, out, o, y);
            o += 16;
        }
        o
    }

    /// Outputs `o..o + 16 R`: R registers of 16 sums.
    #[target_feature(enable = "avx512f,fma")]
    #[inline]
    fn block_avx512<const R: usize>(x: &[f32], w: &[u16], out: usize, o: usize, y: &mut [f32]) {
        let ys = &mut y[o..o + 16 * R];
        let mut acc = [_mm512_setzero_ps(); R];
        for (r, a) in acc.iter_mut().enumerate() {
            // SAFETY: `ys` holds 16 R values.
            *a = unsafe { _mm512_loadu_ps(ys.as_ptr().add(16 * r)) };
        }
        for (xi, wrow) in x.iter().zip(w.chunks_exact(out)) {
            let xv = _mm512_set1_ps(*xi);
            let wb = &wrow[o..o + 16 * R];
            for (r, a) in acc.iter_mut().enumerate() {
                // SAFETY: `wb` holds 16 R half values.
                let h = unsafe { _mm256_loadu_si256(wb.as_ptr().add(16 * r).cast()) };
                *a = _mm512_fmadd_ps(xv, _mm512_cvtph_ps(h), *a);
            }
        }
        for (r, a) in acc.iter().enumerate() {
            // SAFETY: as above.
            unsafe { _mm512_storeu_ps(ys.as_mut_ptr().add(16 * r), *a) };
        }
    }

    #[target_feature(enable = "avx2,fma,f16c")]
    pub(super) fn blocks_avx2(x: &[f32], w: &[u16], out: usize, y: &mut [f32]) -> usize {
        let mut o = 0;
        while o + 64 <= out {
            block_avx2::<8>(x, w, out, o, y);
            o += 64;
        }
        if o + 32 <= out {
            block_avx2::<4>(x, w, out, o, y);
            o += 32;
        }
        if o + 16 <= out {
            block_avx2::<2>(x, w, out, o, y);
            o += 16;
        }
        if o + 8 <= out {
            block_avx2::<1>(x, w, out, o, y);
            o += 8;
        }
        o
    }

    /// Outputs `o..o + 8 R`: R registers of 8 sums.
    #[target_feature(enable = "avx2,fma,f16c")]
    #[inline]
    fn block_avx2<const R: usize>(x: &[f32], w: &[u16], out: usize, o: usize, y: &mut [f32]) {
        let ys = &mut y[o..o + 8 * R];
        let mut acc = [_mm256_setzero_ps(); R];
        for (r, a) in acc.iter_mut().enumerate() {
            // SAFETY: `ys` holds 8 R values.
            *a = unsafe { _mm256_loadu_ps(ys.as_ptr().add(8 * r)) };
        }
        for (xi, wrow) in x.iter().zip(w.chunks_exact(out)) {
            let xv = _mm256_set1_ps(*xi);
            let wb = &wrow[o..o + 8 * R];
            for (r, a) in acc.iter_mut().enumerate() {
                // SAFETY: `wb` holds 8 R half values.
                let h = unsafe { _mm_loadu_si128(wb.as_ptr().add(8 * r).cast()) };
                *a = _mm256_fmadd_ps(xv, _mm256_cvtph_ps(h), *a);
            }
        }
        for (r, a) in acc.iter().enumerate() {
            // SAFETY: as above.
            unsafe { _mm256_storeu_ps(ys.as_mut_ptr().add(8 * r), *a) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Inputs, half-precision weights and the same weights widened to f32, for `in × out`.
    fn half_case(inp: usize, out: usize, seed: u64) -> (Vec<f32>, Vec<u16>, Vec<f32>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x: Vec<f32> = (0..inp).map(|_| rng.random_range(-1.0..1.0)).collect();
        let h: Vec<u16> = (0..inp * out)
            .map(|_| half_bits(rng.random_range(-0.2..0.2)))
            .collect();
        let wide = h.iter().map(|&b| half_value(b)).collect();
        (x, h, wide)
    }

    #[test]
    fn the_half_product_is_one_fused_sum_per_output_on_every_path() {
        // Every block width of both vector paths and a portable remainder.
        for (k, out) in [
            1, 7, 8, 16, 24, 40, 56, 64, 96, 100, 128, 200, 256, 300, 607,
        ]
        .into_iter()
        .enumerate()
        {
            let (x, h, wide) = half_case(37, out, k as u64);
            let bias: Vec<f32> = (0..out).map(|o| o as f32 * 0.01).collect();
            // The definition: per output, fused multiply-adds in input order.
            let mut want = bias.clone();
            for (o, yo) in want.iter_mut().enumerate() {
                for (i, xi) in x.iter().enumerate() {
                    *yo = xi.mul_add(wide[i * out + o], *yo);
                }
            }
            let mut got = bias.clone();
            row_product_half(&x, &h, &mut got);
            assert_eq!(got, want, "dispatched path, {out} outputs");
            let mut portable = bias.clone();
            half_tail(&x, &h, 0, &mut portable);
            assert_eq!(portable, want, "portable path, {out} outputs");
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
                && std::arch::is_x86_feature_detected!("f16c")
            {
                let mut avx2 = bias.clone();
                // SAFETY: the CPU has AVX2, FMA and F16C.
                let o = unsafe { half_x86::blocks_avx2(&x, &h, out, &mut avx2) };
                half_tail(&x, &h, o, &mut avx2);
                assert_eq!(avx2, want, "AVX2 path, {out} outputs");
            }
            // And close to the sum in f64.
            for (o, g) in got.iter().enumerate() {
                let exact: f64 = bias[o] as f64
                    + (0..37)
                        .map(|i| x[i] as f64 * wide[i * out + o] as f64)
                        .sum::<f64>();
                assert!((*g as f64 - exact).abs() < 1e-5, "{out} outputs");
            }
        }
    }

    #[test]
    fn half_rounding_is_to_nearest_and_widening_is_exact() {
        assert_eq!(half_value(half_bits(0.1)), 0.099975586);
        assert_eq!(half_value(half_bits(-2.5)), -2.5);
        assert_eq!(half_value(half_bits(1.0 + 1.0 / 4096.0)), 1.0);
        for bits in [0x0001u16, 0x03ff, 0x3c00, 0x7bff, 0xc000] {
            assert_eq!(half_bits(half_value(bits)), bits);
        }
    }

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
    fn init_is_seeded_and_within_pytorch_bounds() {
        let a = Dense::init(16, 5, &mut ChaCha8Rng::seed_from_u64(7));
        let b = Dense::init(16, 5, &mut ChaCha8Rng::seed_from_u64(7));
        assert_eq!(a, b);
        assert!(a.weight().iter().chain(a.bias()).all(|v| v.abs() <= 0.25));
        assert_eq!((a.weight().len(), a.bias().len()), (80, 5));
    }
}
