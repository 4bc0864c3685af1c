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
    /// (docs/training.md#local-maddpg; the graph's encoders start the same way).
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

    /// `Wᵀ` as a row-major `in × out` matrix, the layout [`HalfMatrix::pack`] reads.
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

/// The vector unit a [`HalfMatrix`] is packed for: its block widths and its kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HalfPath {
    /// 16 outputs per register (AVX-512F, which widens 16 halves per instruction, and FMA).
    Avx512,
    /// 8 outputs per register (AVX2 with FMA and F16C).
    Avx2,
    /// `f32::mul_add` per weight.
    Portable,
}

impl HalfPath {
    /// The best path this CPU runs.
    pub fn detect() -> HalfPath {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("fma") {
                return HalfPath::Avx512;
            }
            if has!("avx2") && has!("fma") && has!("f16c") {
                return HalfPath::Avx2;
            }
        }
        HalfPath::Portable
    }

    /// Whether this CPU runs the path.
    pub fn available(self) -> bool {
        match (self, HalfPath::detect()) {
            (HalfPath::Portable, _) | (HalfPath::Avx2, HalfPath::Avx2 | HalfPath::Avx512) => true,
            (HalfPath::Avx512, d) => d == HalfPath::Avx512,
            (HalfPath::Avx2, HalfPath::Portable) => false,
        }
    }

    /// Output block widths, widest first: as many of the first as fit, then one of each of the
    /// others where it fits (a narrow block is one chain of dependent additions per register, so
    /// what is left after the widest blocks takes one block of each smaller width); outputs after
    /// the last block are one portable block. 256 outputs are 16 of AVX-512's 32 registers, and
    /// the graph's embedding width is 96.
    fn widths(self) -> &'static [usize] {
        match self {
            HalfPath::Avx512 => &[256, 128, 96, 64, 32, 16],
            HalfPath::Avx2 => &[64, 32, 16, 8],
            HalfPath::Portable => &[],
        }
    }
}

/// A row-major `in × out` matrix of half-precision weights (binary16 bits: a layer's
/// [`Dense::transposed_weight`] rounded by [`half_bits`]), packed for the single-row product
/// `y += Σ_i x_i · W[i, :]`. A single row reads every weight once, so the product is bound by how
/// fast weights arrive and are widened: half precision halves the bytes, a fused multiply-add per
/// weight leaves the adder pipes to the widening, and the packing makes one product read the
/// matrix front to back. The outputs are cut into blocks held in registers across all inputs
/// ([`HalfPath`]'s widths), and each block's weights are stored input by input, contiguous: read in
/// place from a row-major matrix, a block of 64 outputs of a 256-wide layer takes 128 bytes from
/// every 512, and the prefetcher fell behind once the weights left L2 (measured on a 512 KiB-L2
/// AVX2 core: 3.6–4.8 against 2.0–2.3 µs per 256 × 256 product). Every output sums `x_i · w_i` in
/// input order with one fused multiply-add each, on every path, so the result is the same bit for
/// bit whatever the path or block.
#[derive(Clone, Debug, PartialEq)]
pub struct HalfMatrix {
    n_in: usize,
    n_out: usize,
    path: HalfPath,
    /// `(first output, width)` of each block, in order; the blocks cover the outputs.
    blocks: Vec<(usize, usize)>,
    /// Block after block, each `n_in × width`, input-major.
    data: Vec<u16>,
}

impl HalfMatrix {
    /// Packs `w` (row-major `n_in × n_out`) for this CPU's path. Panics unless `w` is
    /// `n_in × n_out`.
    pub fn pack(w: &[u16], n_in: usize, n_out: usize) -> HalfMatrix {
        HalfMatrix::pack_for(HalfPath::detect(), w, n_in, n_out)
    }

    /// Packs `w` for `path` (which [`HalfMatrix::row_product`] runs only where it is
    /// [`HalfPath::available`]).
    pub fn pack_for(path: HalfPath, w: &[u16], n_in: usize, n_out: usize) -> HalfMatrix {
        assert_eq!(
            Some(w.len()),
            n_in.checked_mul(n_out),
            "HalfMatrix: weights are not in × out"
        );
        let mut blocks = Vec::new();
        let mut o = 0;
        for (k, &width) in path.widths().iter().enumerate() {
            while o + width <= n_out {
                blocks.push((o, width));
                o += width;
                if k > 0 {
                    break;
                }
            }
        }
        if o < n_out {
            blocks.push((o, n_out - o));
        }
        let mut data = Vec::with_capacity(w.len());
        for &(o, width) in &blocks {
            for row in w.chunks_exact(n_out) {
                data.extend_from_slice(&row[o..o + width]);
            }
        }
        HalfMatrix {
            n_in,
            n_out,
            path,
            blocks,
            data,
        }
    }

    pub fn in_dim(&self) -> usize {
        self.n_in
    }

    pub fn out_dim(&self) -> usize {
        self.n_out
    }

    pub fn path(&self) -> HalfPath {
        self.path
    }

    /// `y += Σ_i x_i · W[i, :]`. Panics unless `x` is `in` and `y` is `out` long, or if the
    /// matrix was packed for a path this CPU does not run.
    pub fn row_product(&self, x: &[f32], y: &mut [f32]) {
        assert!(
            x.len() == self.n_in && y.len() == self.n_out,
            "HalfMatrix::row_product: x is not in or y is not out long"
        );
        assert!(
            self.path.available(),
            "HalfMatrix: packed for {:?}, which this CPU does not run",
            self.path
        );
        let mut at = 0;
        for &(o, width) in &self.blocks {
            let w = &self.data[at..at + self.n_in * width];
            at += self.n_in * width;
            let ys = &mut y[o..o + width];
            #[cfg(target_arch = "x86_64")]
            {
                // SAFETY: the path is available on this CPU (checked above), and `w` holds
                // `n_in × width` weights for the `width` outputs of `ys`.
                let done = unsafe {
                    match self.path {
                        HalfPath::Avx512 => half_x86::block_avx512(x, w, ys),
                        HalfPath::Avx2 => half_x86::block_avx2(x, w, ys),
                        HalfPath::Portable => false,
                    }
                };
                if done {
                    continue;
                }
            }
            block_portable(x, w, ys);
        }
    }
}

/// One block of [`HalfMatrix::row_product`] in portable code: `w` is `x.len() × ys.len()`,
/// input-major.
fn block_portable(x: &[f32], w: &[u16], ys: &mut [f32]) {
    for (xi, wrow) in x.iter().zip(w.chunks_exact(ys.len())) {
        for (yo, wv) in ys.iter_mut().zip(wrow) {
            *yo = xi.mul_add(half_value(*wv), *yo);
        }
    }
}

/// The vector blocks of [`HalfMatrix::row_product`]: `ys.len() / lanes` registers of sums held
/// across all inputs. Each returns false for a width it has no kernel for (the portable block
/// takes it).
#[cfg(target_arch = "x86_64")]
mod half_x86 {
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx512f,fma")]
    pub(super) fn block_avx512(x: &[f32], w: &[u16], ys: &mut [f32]) -> bool {
        match ys.len() {
            256 => regs_avx512::<16>(x, w, ys),
            128 => regs_avx512::<8>(x, w, ys),
            96 => regs_avx512::<6>(x, w, ys),
            64 => regs_avx512::<4>(x, w, ys),
            32 => regs_avx512::<2>(x, w, ys),
            16 => regs_avx512::<1>(x, w, ys),
            _ => return false,
        }
        true
    }

    /// R registers of 16 sums; `w` is `x.len() × 16 R`, input-major.
    #[target_feature(enable = "avx512f,fma")]
    #[inline]
    fn regs_avx512<const R: usize>(x: &[f32], w: &[u16], ys: &mut [f32]) {
        let mut acc = [_mm512_setzero_ps(); R];
        for (r, a) in acc.iter_mut().enumerate() {
            // SAFETY: `ys` holds 16 R values.
            *a = unsafe { _mm512_loadu_ps(ys.as_ptr().add(16 * r)) };
        }
        for (xi, wb) in x.iter().zip(w.chunks_exact(16 * R)) {
            let xv = _mm512_set1_ps(*xi);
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
    pub(super) fn block_avx2(x: &[f32], w: &[u16], ys: &mut [f32]) -> bool {
        match ys.len() {
            64 => regs_avx2::<8>(x, w, ys),
            32 => regs_avx2::<4>(x, w, ys),
            16 => regs_avx2::<2>(x, w, ys),
            8 => regs_avx2::<1>(x, w, ys),
            _ => return false,
        }
        true
    }

    /// R registers of 8 sums; `w` is `x.len() × 8 R`, input-major.
    #[target_feature(enable = "avx2,fma,f16c")]
    #[inline]
    fn regs_avx2<const R: usize>(x: &[f32], w: &[u16], ys: &mut [f32]) {
        let mut acc = [_mm256_setzero_ps(); R];
        for (r, a) in acc.iter_mut().enumerate() {
            // SAFETY: `ys` holds 8 R values.
            *a = unsafe { _mm256_loadu_ps(ys.as_ptr().add(8 * r)) };
        }
        for (xi, wb) in x.iter().zip(w.chunks_exact(8 * R)) {
            let xv = _mm256_set1_ps(*xi);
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
            HalfMatrix::pack(&h, 37, out).row_product(&x, &mut got);
            assert_eq!(got, want, "dispatched path, {out} outputs");
            for path in [HalfPath::Portable, HalfPath::Avx2, HalfPath::Avx512] {
                if path.available() {
                    let m = HalfMatrix::pack_for(path, &h, 37, out);
                    let covered: usize = m.blocks.iter().map(|b| b.1).sum();
                    assert_eq!(covered, out, "{path:?} blocks cover the outputs");
                    let mut y = bias.clone();
                    m.row_product(&x, &mut y);
                    assert_eq!(y, want, "{path:?} path, {out} outputs");
                }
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
    fn a_packed_matrix_cuts_its_outputs_into_the_paths_blocks_stored_input_by_input() {
        let blocks = |path, out| HalfMatrix::pack_for(path, &vec![0; 3 * out], 3, out).blocks;
        assert_eq!(
            blocks(HalfPath::Avx2, 300),
            [
                (0, 64),
                (64, 64),
                (128, 64),
                (192, 64),
                (256, 32),
                (288, 8),
                (296, 4)
            ]
        );
        assert_eq!(blocks(HalfPath::Avx512, 96), [(0, 96)]);
        assert_eq!(
            blocks(HalfPath::Avx512, 600),
            [(0, 256), (256, 256), (512, 64), (576, 16), (592, 8)]
        );
        assert_eq!(blocks(HalfPath::Portable, 5), [(0, 5)]);
        // W = [[1, 2, 3], [4, 5, 6]] (2 × 3) on AVX2: one portable block of 3, row after row;
        // with 10 outputs, a block of 8 then one of 2, each input by input
        let w: Vec<u16> = (1..=6).collect();
        assert_eq!(HalfMatrix::pack_for(HalfPath::Avx2, &w, 2, 3).data, w);
        let w: Vec<u16> = (0..20).collect();
        let m = HalfMatrix::pack_for(HalfPath::Avx2, &w, 2, 10);
        let want: Vec<u16> = (0..8).chain(10..18).chain([8, 9, 18, 19]).collect();
        assert_eq!(m.data, want);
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
