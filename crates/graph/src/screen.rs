//! Screening of large libraries (docs/performance.md: a query usable at 100 000 skills). Scoring every skill
//! in full precision reads the relation index's `ŵ` and `c` rows, 4 · dim · 4 bytes per skill
//! (154 MB at 100 000 skills), and the pass is bound by memory bandwidth. A [`Screen`] keeps the
//! same rows a second time in half precision (half the bytes) and gives each skill's score an
//! interval that provably holds the full-precision score. Only the skills whose interval can reach
//! the top-k or the blend band are then scored in full precision, so a screened answer is the
//! answer of the full pass: the same ranking, scores and decision.
//!
//! The bound. With `v = h − (ŵ·h) ŵ + c` and half-precision rows `ŵ' = ŵ + e_w`, `c' = c + e_c`,
//! `v' − v = −(ŵ·h) e_w − (e_w·h) ŵ' + e_c`, so `|‖v'‖ − ‖v‖| ≤ ‖e_w‖ ‖h‖ (2 + ‖e_w‖) + ‖e_c‖`.
//! Rounding to half precision errs by at most `2⁻¹¹ |x|` or `2⁻²⁵` (subnormals) per element, so
//! `‖e_w‖ ≤ 2⁻¹¹ + 2⁻²⁵ √dim` (ŵ is a unit vector) and `‖e_c‖ ≤ 2⁻¹¹ ‖c‖ + 2⁻²⁵ √dim`. Both the
//! screening pass and the full pass compute `‖v‖²` in f32; each is allowed an arithmetic error of
//! `ARITH · (2‖h‖ + ‖c‖ + 1)²`, about three times the worst case of a 96-wide sum.

use rayon::prelude::*;

use crate::transh::{projected_squared_distance, RelationIndex, LAMBDA};

/// Libraries at least this large are screened (below it the full pass is as fast).
pub const SCREEN_MIN_SKILLS: usize = 8192;
/// Skills per parallel chunk of the screening pass.
const CHUNK: usize = 4096;
/// Unit roundoff of half precision (round to nearest, 11 significant bits).
const HALF_ROUNDOFF: f32 = 1.0 / 2048.0;
/// Largest rounding error of a value in half precision's subnormal range (half its spacing 2⁻²⁴).
const HALF_SUBNORMAL_ERROR: f32 = 1.0 / 33_554_432.0;
/// Largest value the screen stores; a relation with larger entries is not screened.
const HALF_MAX: f32 = 65_504.0;
/// Allowed relative arithmetic error of one f32 computation of `‖v‖²`, relative to `(2‖h‖ + ‖c‖ + 1)²`.
const ARITH: f32 = 1e-5;
/// Relative slack on the final score bounds (rounding of `sqrt`, `λ·d`, `exp` and the product).
const SCORE_SLACK: f32 = 1e-5;

/// One relation's rows in half precision, for interval scoring.
#[derive(Clone, Debug)]
pub struct Screen {
    dim: usize,
    /// Per skill: `ŵ` then `c`, each `dim` half-precision values (IEEE binary16 bits).
    rows: Vec<u16>,
    /// `‖c‖` per skill (from the f32 row, rounded up).
    c_norm: Vec<f32>,
    /// Bound on `‖e_w‖`.
    e_w: f32,
    /// Bound on `‖e_c‖ − 2⁻¹¹ ‖c‖`.
    e_c_abs: f32,
}

/// Lower and upper bounds on one skill's full-precision score.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub lo: f32,
    pub hi: f32,
}

impl Screen {
    /// The screen of a relation index, or `None` when an entry does not fit half precision.
    pub fn new(index: &RelationIndex) -> Option<Screen> {
        let dim = index.dim;
        let (w_hat, c) = (index.w_hat(), index.c());
        if w_hat
            .iter()
            .chain(c)
            .any(|x| !x.is_finite() || x.abs() > HALF_MAX)
        {
            return None;
        }
        let mut rows = Vec::with_capacity(2 * w_hat.len());
        let mut c_norm = Vec::with_capacity(index.len());
        for (w, c) in w_hat.chunks_exact(dim).zip(c.chunks_exact(dim)) {
            rows.extend(w.iter().chain(c).map(|&x| half::f16::from_f32(x).to_bits()));
            c_norm.push(norm(c) * (1.0 + 1e-5));
        }
        let tiny = HALF_SUBNORMAL_ERROR * (dim as f32).sqrt();
        Some(Screen {
            dim,
            rows,
            c_norm,
            e_w: HALF_ROUNDOFF * (1.0 + 1e-5) + tiny,
            e_c_abs: tiny,
        })
    }

    pub fn len(&self) -> usize {
        self.c_norm.len()
    }

    pub fn is_empty(&self) -> bool {
        self.c_norm.is_empty()
    }

    /// The score interval of skill `j` for the head `h` (`h_norm` = ‖h‖, rounded up).
    pub fn interval(&self, h: &[f32], h_norm: f32, j: usize) -> Interval {
        let mut q = [0.0];
        squared_distances(h, self, j, &mut q);
        let q = q[0];
        let (lo, hi) = self.distance_bounds(q, h_norm, self.c_norm[j]);
        Interval {
            lo: (-LAMBDA * hi).exp() * (1.0 - SCORE_SLACK),
            hi: (-LAMBDA * lo).exp() * (1.0 + SCORE_SLACK),
        }
    }

    /// Bounds on the distance `‖v‖` the full pass computes, from a screened squared distance.
    #[inline(always)]
    fn distance_bounds(&self, q: f32, h_norm: f32, c_norm: f32) -> (f32, f32) {
        let delta = self.e_w * h_norm * (2.0 + self.e_w) + HALF_ROUNDOFF * c_norm + self.e_c_abs;
        let m = 2.0 * h_norm + c_norm + 1.0;
        let eps = ARITH * m * m;
        // ‖v'‖ from the screened sum, then ‖v‖ = ‖v'‖ ± δ, then the full pass's sum ± ε.
        let v_lo = ((q - eps).max(0.0).sqrt() - delta).max(0.0);
        let v_hi = (q + eps).sqrt() + delta;
        (
            (v_lo * v_lo - eps).max(0.0).sqrt(),
            (v_hi * v_hi + eps).sqrt(),
        )
    }
}

/// ‖h − (ŵ·h) ŵ + c‖² for one half-precision row `[ŵ, c]`, in portable code (the half → f32
/// conversion is plain bit arithmetic).
fn squared_distance(h: &[f32], dim: usize, row: &[u16]) -> f32 {
    let (w, c) = row.split_at(dim);
    projected_squared_distance(&h[..dim], w, c, half_to_f32)
}

/// IEEE binary16 → f32 for finite values (normal and subnormal), exactly: the exponent and
/// mantissa bits shifted into f32 position and rescaled by 2¹¹², then the sign.
#[inline(always)]
fn half_to_f32(h: u16) -> f32 {
    let h = h as u32;
    let magnitude = f32::from_bits((h & 0x7fff) << 13) * f32::from_bits(0x7780_0000);
    f32::from_bits(magnitude.to_bits() | ((h & 0x8000) << 16))
}

fn norm(x: &[f32]) -> f32 {
    x.iter().map(|v| v * v).sum::<f32>().sqrt()
}

/// What a screened query must keep exact: the `top_k` best and every skill above `floor`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keep {
    pub top_k: usize,
    pub floor: f64,
}

/// Below this k-th best total score the screen keeps every skill exact (f32 rounds subnormal
/// scores too coarsely for relative bounds).
const SMALLEST_SCREENED_SCORE: f64 = 1e-30;

/// The skills of a screened library that can reach the k-th best score or `floor`, with their
/// exact scores (as the full pass computes them); every other skill scores below all of them and
/// below `floor`, so it can enter neither the ranking nor the blend band. Works in distances: a
/// skill's total score is `exp(−λ (d_e + d_t))` up to rounding, so the k-th best lower bound on
/// the score is the k-th smallest upper bound on the distance sum.
#[derive(Clone, Debug, PartialEq)]
pub struct Screened {
    /// Skill indices, ascending.
    pub ids: Vec<usize>,
    pub env: Vec<f32>,
    pub task: Vec<f32>,
    pub total: Vec<f32>,
}

/// Screens every skill of both relations for the encoded heads, then scores exactly the skills
/// that can rank or blend (`keep`); each relation is given as its index, its screen and its head.
pub fn screened_scores(
    env: (&RelationIndex, &Screen, &[f32]),
    task: (&RelationIndex, &Screen, &[f32]),
    keep: Keep,
) -> Screened {
    let (env_index, env_screen, h_env) = env;
    let (task_index, task_screen, h_task) = task;
    let n = env_screen.len();
    let k = keep.top_k.clamp(1, n.max(1));
    let (ne, nt) = (norm(h_env) * (1.0 + 1e-5), norm(h_task) * (1.0 + 1e-5));
    let mut low_dist = vec![0.0f32; n];
    // Each chunk keeps its k smallest upper bounds; the k-th smallest of their union is the
    // library's.
    let best_highs: Vec<f32> = low_dist
        .par_chunks_mut(CHUNK)
        .enumerate()
        .flat_map_iter(|(chunk, lows)| {
            let mut highs = Smallest::new(k);
            let first = chunk * CHUNK;
            let mut q_env = [0.0f32; CHUNK];
            let mut q_task = [0.0f32; CHUNK];
            let m = lows.len();
            squared_distances(h_env, env_screen, first, &mut q_env[..m]);
            squared_distances(h_task, task_screen, first, &mut q_task[..m]);
            let mut high = [0.0f32; CHUNK];
            distance_sum_bounds(
                (env_screen, ne, &q_env[..m]),
                (task_screen, nt, &q_task[..m]),
                first,
                lows,
                &mut high[..m],
            );
            for &v in &high[..m] {
                highs.push(v);
            }
            highs.into_values()
        })
        .collect();
    let kth_high = Smallest::kth(best_highs, k);
    let kth_low_score = ((-LAMBDA * kth_high).exp() * (1.0 - SCORE_SLACK)) as f64;
    let threshold = keep.floor.min(kth_low_score) * (1.0 - 1e-6);
    // A skill can reach the threshold only if exp(−λ d_lo)·(1 + slack) ≥ threshold.
    let max_low = if threshold < SMALLEST_SCREENED_SCORE {
        f32::INFINITY
    } else {
        let d = -(threshold / (1.0 + SCORE_SLACK as f64)).ln() / LAMBDA as f64;
        (d * (1.0 + 1e-6) + 1e-6) as f32
    };
    let ids: Vec<usize> = (0..n).filter(|&j| low_dist[j] <= max_low).collect();
    let env: Vec<f32> = ids.iter().map(|&j| env_index.score_one(h_env, j)).collect();
    let task: Vec<f32> = ids
        .iter()
        .map(|&j| task_index.score_one(h_task, j))
        .collect();
    let total = env.iter().zip(&task).map(|(a, b)| a * b).collect();
    Screened {
        ids,
        env,
        task,
        total,
    }
}

/// Lower and upper bounds on `d_e + d_t` of the skills `first..first + low.len()` from their
/// screened squared distances; compiled for AVX2/AVX-512 too and picked at run time (the loop
/// vectorises, square roots included).
#[multiversion::multiversion(targets("x86_64+avx512f+avx2+fma", "x86_64+avx2+fma"))]
fn distance_sum_bounds(
    env: (&Screen, f32, &[f32]),
    task: (&Screen, f32, &[f32]),
    first: usize,
    low: &mut [f32],
    high: &mut [f32],
) {
    let ((es, ne, qe), (ts, nt, qt)) = (env, task);
    let m = low.len();
    let (ce, ct) = (&es.c_norm[first..first + m], &ts.c_norm[first..first + m]);
    for i in 0..m {
        let (el, eh) = es.distance_bounds(qe[i], ne, ce[i]);
        let (tl, th) = ts.distance_bounds(qt[i], nt, ct[i]);
        low[i] = el + tl;
        high[i] = eh + th;
    }
}

/// Screened squared distances of the skills `first..first + out.len()`: with the CPU's
/// half-precision conversion (F16C) where it has one and the width is a multiple of 8, else
/// portable code.
fn squared_distances(h: &[f32], screen: &Screen, first: usize, out: &mut [f32]) {
    let dim = screen.dim;
    let rows = &screen.rows[2 * first * dim..2 * (first + out.len()) * dim];
    #[cfg(target_arch = "x86_64")]
    if dim.is_multiple_of(8)
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
        && std::arch::is_x86_feature_detected!("f16c")
    {
        // SAFETY: the CPU has the features the function is compiled for (checked above).
        unsafe { squared_distances_f16c(h, dim, rows, out) };
        return;
    }
    for (row, o) in rows.chunks_exact(2 * dim).zip(out.iter_mut()) {
        *o = squared_distance(h, dim, row);
    }
}

/// [`squared_distance`] for consecutive rows with 8-wide F16C conversion and FMA; `dim` is a
/// multiple of 8.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,f16c")]
fn squared_distances_f16c(h: &[f32], dim: usize, rows: &[u16], out: &mut [f32]) {
    use std::arch::x86_64::*;
    debug_assert!(dim.is_multiple_of(8));
    let hsum = |v: __m256| {
        let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps::<1>(s, s)))
    };
    // SAFETY (every load below): each chunk holds exactly 8 elements, so the 8-wide unaligned
    // load of f32 (32 bytes) or of binary16 (16 bytes) reads inside it.
    let load_h = |x: &[f32]| unsafe { _mm256_loadu_ps(x.as_ptr()) };
    let load_half = |x: &[u16]| unsafe { _mm256_cvtph_ps(_mm_loadu_si128(x.as_ptr().cast())) };
    for (row, o) in rows.chunks_exact(2 * dim).zip(out.iter_mut()) {
        let (w, c) = row.split_at(dim);
        let (mut a0, mut a1) = (_mm256_setzero_ps(), _mm256_setzero_ps());
        for (k, (hk, wk)) in h.chunks_exact(8).zip(w.chunks_exact(8)).enumerate() {
            let p = _mm256_mul_ps(load_h(hk), load_half(wk));
            if k % 2 == 0 {
                a0 = _mm256_add_ps(a0, p);
            } else {
                a1 = _mm256_add_ps(a1, p);
            }
        }
        let a = _mm256_set1_ps(hsum(_mm256_add_ps(a0, a1)));
        let (mut s0, mut s1) = (_mm256_setzero_ps(), _mm256_setzero_ps());
        for (k, ((hk, wk), ck)) in h
            .chunks_exact(8)
            .zip(w.chunks_exact(8))
            .zip(c.chunks_exact(8))
            .enumerate()
        {
            let v = _mm256_add_ps(
                _mm256_fnmadd_ps(a, load_half(wk), load_h(hk)),
                load_half(ck),
            );
            if k % 2 == 0 {
                s0 = _mm256_fmadd_ps(v, v, s0);
            } else {
                s1 = _mm256_fmadd_ps(v, v, s1);
            }
        }
        *o = hsum(_mm256_add_ps(s0, s1));
    }
}

/// The `k` smallest values pushed so far.
struct Smallest {
    k: usize,
    values: Vec<f32>,
    /// The largest kept value once `k` are kept.
    max: f32,
}

impl Smallest {
    fn new(k: usize) -> Smallest {
        Smallest {
            k,
            values: Vec::with_capacity(2 * k),
            max: f32::INFINITY,
        }
    }

    fn push(&mut self, v: f32) {
        if v >= self.max {
            return;
        }
        self.values.push(v);
        if self.values.len() == 2 * self.k {
            self.shrink();
        }
    }

    fn shrink(&mut self) {
        self.values
            .select_nth_unstable_by(self.k - 1, f32::total_cmp);
        self.values.truncate(self.k);
        self.max = self
            .values
            .iter()
            .copied()
            .fold(f32::NEG_INFINITY, f32::max);
    }

    fn into_values(mut self) -> Vec<f32> {
        if self.values.len() > self.k {
            self.shrink();
        }
        self.values
    }

    /// The k-th smallest of `values` (infinity when there are fewer).
    fn kth(mut values: Vec<f32>, k: usize) -> f32 {
        if values.len() < k {
            return f32::INFINITY;
        }
        values.select_nth_unstable_by(k - 1, f32::total_cmp);
        values[k - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transh::Tables;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn half_conversion_is_exact_for_normal_and_subnormal_values() {
        for bits in (0u16..0x7c00).chain(0x8000..0xfc00) {
            let want = half::f16::from_bits(bits).to_f32();
            assert_eq!(
                half_to_f32(bits).to_bits(),
                want.to_bits(),
                "bits {bits:#06x}"
            );
        }
    }

    fn index(n: usize, dim: usize, seed: u64) -> RelationIndex {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let t = Tables::init(n, dim, &mut rng);
        RelationIndex::new(dim, &t.skills, &t.w_env, &t.d_env)
    }

    fn head(dim: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect()
    }

    #[test]
    fn every_interval_holds_the_full_precision_score() {
        let dim = 96;
        let idx = index(2_000, dim, 3);
        let screen = Screen::new(&idx).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut widest = 0.0f32;
        for _ in 0..20 {
            let h = head(dim, &mut rng);
            let hn = norm(&h) * (1.0 + 1e-5);
            for j in 0..idx.len() {
                let exact = idx.score_one(&h, j);
                let iv = screen.interval(&h, hn, j);
                assert!(iv.lo <= exact && exact <= iv.hi, "{iv:?} vs {exact}");
                widest = widest.max((iv.hi - iv.lo) / exact.max(f32::MIN_POSITIVE));
            }
        }
        // The intervals are narrow enough to prune: a few per cent of the score.
        assert!(widest < 0.2, "relative width {widest}");
    }

    #[test]
    fn a_head_on_a_skill_gives_an_interval_reaching_one() {
        // h⊥ = s⊥ − d: a zero distance, where the square root amplifies rounding most.
        let dim = 8;
        let skills = vec![0.5f32; dim];
        let w = [vec![1.0f32], vec![0.0; dim - 1]].concat();
        let d: Vec<f32> = (0..dim).map(|i| if i == 0 { 0.0 } else { 0.25 }).collect();
        let idx = RelationIndex::new(dim, &skills, &w, &d);
        let screen = Screen::new(&idx).unwrap();
        // c = d − s⊥ = (0, −0.25, …); v = h − (ŵ·h)ŵ + c = 0 for h = (x, 0.25, …).
        let h: Vec<f32> = (0..dim).map(|i| if i == 0 { 0.7 } else { 0.25 }).collect();
        let exact = idx.score_one(&h, 0);
        assert!((exact - 1.0).abs() < 1e-6);
        let iv = screen.interval(&h, norm(&h), 0);
        assert!(iv.lo <= exact && exact <= iv.hi && iv.hi >= 1.0, "{iv:?}");
    }

    #[test]
    fn rows_beyond_half_precision_are_not_screened() {
        let idx = RelationIndex::new(2, &[0.0, 0.0], &[1.0, 0.0], &[0.0, 1e6]);
        assert!(Screen::new(&idx).is_none());
    }

    #[test]
    fn screened_scores_keep_the_top_k_and_the_band_exact() {
        let dim = 96;
        let (ei, ti) = (index(20_000, dim, 5), index(20_000, dim, 6));
        let (es, ts) = (Screen::new(&ei).unwrap(), Screen::new(&ti).unwrap());
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for top_k in [1, 32] {
            let (he, ht) = (head(dim, &mut rng), head(dim, &mut rng));
            let mut full_e = vec![0.0; ei.len()];
            let mut full_t = vec![0.0; ti.len()];
            ei.score_all(&he, &mut full_e);
            ti.score_all(&ht, &mut full_t);
            let full: Vec<f32> = full_e.iter().zip(&full_t).map(|(a, b)| a * b).collect();
            let mut order: Vec<usize> = (0..full.len()).collect();
            order.sort_by(|&a, &b| full[b].total_cmp(&full[a]).then(a.cmp(&b)));
            // A floor inside the library's score range keeps a band of skills exact too.
            let floor = full[order[200]] as f64;
            let got = screened_scores((&ei, &es, &he), (&ti, &ts, &ht), Keep { top_k, floor });
            let mut ranked: Vec<usize> = (0..got.ids.len()).collect();
            ranked.sort_by(|&a, &b| got.total[b].total_cmp(&got.total[a]).then(a.cmp(&b)));
            let ranked: Vec<usize> = ranked[..top_k].iter().map(|&i| got.ids[i]).collect();
            assert_eq!(ranked, order[..top_k]);
            for (i, &j) in got.ids.iter().enumerate() {
                assert_eq!(
                    (got.env[i], got.task[i], got.total[i]),
                    (full_e[j], full_t[j], full[j])
                );
            }
            for &j in &order[..=200] {
                assert!(
                    got.ids.binary_search(&j).is_ok(),
                    "skill {j} above the floor is kept"
                );
            }
            let kept = got.ids.len();
            assert!(kept < full.len() / 20, "{kept} kept");
        }
    }
}
