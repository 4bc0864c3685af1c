//! TransH score (docs/model.md#transh-score): project head and tail onto the relation's hyperplane, translate by
//! `d`, and map the distance to (0, 1]. Also the reference initialisation of the embedding tables.

use candle_core::Tensor;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Score sharpness λ in S = exp(−λ‖·‖) (docs/model.md#transh-score, paper §V-B: λ = 3).
pub const LAMBDA: f32 = 3.0;
/// Relative Gaussian noise on row norms and on the orthogonalised translations at initialisation (ref: 20 %).
pub const INIT_NOISE: f64 = 0.2;
/// Keeps square roots differentiable at zero distance.
const SQRT_EPS: f64 = 1e-12;

/// `x − (ŵ·x) ŵ`: the projection of `x` onto the hyperplane with unit normal `ŵ`.
pub fn project(x: &[f32], w_hat: &[f32]) -> Vec<f32> {
    let a: f32 = x.iter().zip(w_hat).map(|(x, w)| x * w).sum();
    x.iter().zip(w_hat).map(|(x, w)| x - a * w).collect()
}

/// Unit vector along `w` (zero stays zero).
pub fn unit(w: &[f32]) -> Vec<f32> {
    let n = w.iter().map(|x| x * x).sum::<f32>().sqrt();
    w.iter()
        .map(|x| if n > 0.0 { x / n } else { 0.0 })
        .collect()
}

/// S(h, (w, d), t) = exp(−λ ‖h⊥ + d − t⊥‖) for one triple.
pub fn score(h: &[f32], w: &[f32], d: &[f32], t: &[f32]) -> f32 {
    let w_hat = unit(w);
    let (hp, tp) = (project(h, &w_hat), project(t, &w_hat));
    let dist = hp
        .iter()
        .zip(d)
        .zip(&tp)
        .map(|((h, d), t)| (h + d - t).powi(2))
        .sum::<f32>()
        .sqrt();
    (-LAMBDA * dist).exp()
}

/// Row-wise score of `rows × dim` tensors (differentiable). Uses `h⊥ − t⊥ = (h − t)⊥`.
pub fn score_rows(h: &Tensor, w: &Tensor, d: &Tensor, t: &Tensor) -> candle_core::Result<Tensor> {
    let w_hat = w.broadcast_div(&(w.sqr()?.sum_keepdim(1)? + SQRT_EPS)?.sqrt()?)?;
    let u = (h - t)?;
    let along = (&u * &w_hat)?.sum_keepdim(1)?;
    let v = ((u - w_hat.broadcast_mul(&along)?)? + d)?;
    let dist = (v.sqr()?.sum(1)? + SQRT_EPS)?.sqrt()?;
    (dist * -(LAMBDA as f64))?.exp()
}

/// The embedding tables of a graph (`n_skills × dim` each, row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct Tables {
    pub skills: Vec<f32>,
    pub w_env: Vec<f32>,
    pub d_env: Vec<f32>,
    pub w_task: Vec<f32>,
    pub d_task: Vec<f32>,
}

fn normal_rows(n: usize, dim: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    (0..n)
        .map(|_| {
            (0..dim)
                .map(|_| rng.sample::<f64, _>(StandardNormal))
                .collect()
        })
        .collect()
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Each row divided by its norm perturbed by [`INIT_NOISE`] (ref): rows of norm ≈ 1.
fn unit_ish(rows: &mut [Vec<f64>], rng: &mut ChaCha8Rng) {
    for row in rows {
        let n = norm(row)
            * (1.0 + INIT_NOISE * rng.sample::<f64, _>(StandardNormal))
                .abs()
                .max(0.5);
        row.iter_mut().for_each(|x| *x /= n);
    }
}

/// Translations made orthogonal to their normals (Gram–Schmidt) plus [`INIT_NOISE`] noise (ref).
fn orthogonalise(d: &mut [Vec<f64>], w: &[Vec<f64>], rng: &mut ChaCha8Rng) {
    for (d, w) in d.iter_mut().zip(w) {
        let w_n = norm(w);
        let a = d.iter().zip(w).map(|(d, w)| d * w).sum::<f64>() / (w_n * w_n);
        d.iter_mut().zip(w).for_each(|(d, w)| *d -= a * w);
        let scale = INIT_NOISE * norm(d) / (d.len() as f64).sqrt();
        d.iter_mut()
            .for_each(|x| *x += scale * rng.sample::<f64, _>(StandardNormal));
    }
}

impl Tables {
    /// The reference initialisation (docs/model.md#encoders): normal rows scaled to unit-ish norm; each `d`
    /// orthogonal to its `w` up to noise.
    pub fn init(n_skills: usize, dim: usize, rng: &mut ChaCha8Rng) -> Tables {
        let mut skills = normal_rows(n_skills, dim, rng);
        let mut w_env = normal_rows(n_skills, dim, rng);
        let mut w_task = normal_rows(n_skills, dim, rng);
        let mut d_env = normal_rows(n_skills, dim, rng);
        let mut d_task = normal_rows(n_skills, dim, rng);
        for t in [
            &mut skills,
            &mut w_env,
            &mut w_task,
            &mut d_env,
            &mut d_task,
        ] {
            unit_ish(t, rng);
        }
        orthogonalise(&mut d_env, &w_env, rng);
        orthogonalise(&mut d_task, &w_task, rng);
        let flat = |t: Vec<Vec<f64>>| t.into_iter().flatten().map(|x| x as f32).collect();
        Tables {
            skills: flat(skills),
            w_env: flat(w_env),
            d_env: flat(d_env),
            w_task: flat(w_task),
            d_task: flat(d_task),
        }
    }
}

/// Per-skill constants for fast scoring of one relation: `ŵ` and `c = d − s⊥`, so that
/// S = exp(−λ ‖h − (ŵ·h) ŵ + c‖) costs two passes over `dim` per skill.
#[derive(Clone, Debug)]
pub struct RelationIndex {
    pub dim: usize,
    w_hat: Vec<f32>,
    c: Vec<f32>,
}

impl RelationIndex {
    pub fn new(dim: usize, skills: &[f32], w: &[f32], d: &[f32]) -> RelationIndex {
        let mut w_hat = Vec::with_capacity(w.len());
        let mut c = Vec::with_capacity(w.len());
        for ((s, w), d) in skills
            .chunks_exact(dim)
            .zip(w.chunks_exact(dim))
            .zip(d.chunks_exact(dim))
        {
            let wh = unit(w);
            let sp = project(s, &wh);
            c.extend(d.iter().zip(&sp).map(|(d, s)| d - s));
            w_hat.extend(wh);
        }
        RelationIndex { dim, w_hat, c }
    }

    pub fn len(&self) -> usize {
        self.c.len() / self.dim
    }

    pub fn is_empty(&self) -> bool {
        self.c.is_empty()
    }

    /// The unit normals `ŵ`, one row of `dim` per skill.
    pub(crate) fn w_hat(&self) -> &[f32] {
        &self.w_hat
    }

    /// The offsets `c = d − s⊥`, one row of `dim` per skill.
    pub(crate) fn c(&self) -> &[f32] {
        &self.c
    }

    /// The score of skill `j` alone, computed exactly as [`RelationIndex::score_all`] does.
    pub(crate) fn score_one(&self, h: &[f32], j: usize) -> f32 {
        let rows = j * self.dim..(j + 1) * self.dim;
        let mut out = [0.0];
        score_chunk(
            h,
            self.dim,
            &self.w_hat[rows.clone()],
            &self.c[rows],
            &mut out,
        );
        out[0]
    }

    /// Scores the encoded head `h` against every skill, writing into `out`. Large libraries are
    /// split into chunks scored in parallel (the pass is memory-bound).
    pub fn score_all(&self, h: &[f32], out: &mut [f32]) {
        use rayon::prelude::*;
        let dim = self.dim;
        if out.len() < PARALLEL_MIN_SKILLS {
            score_chunk(h, dim, &self.w_hat, &self.c, out);
        } else {
            out.par_chunks_mut(PARALLEL_CHUNK)
                .zip(self.w_hat.par_chunks(PARALLEL_CHUNK * dim))
                .zip(self.c.par_chunks(PARALLEL_CHUNK * dim))
                .for_each(|((out, w), c)| score_chunk(h, dim, w, c, out));
        }
    }
}

/// S = exp(−λ ‖h − (ŵ·h) ŵ + c‖) for consecutive skills; compiled for AVX2/AVX-512 too and picked
/// at run time.
#[multiversion::multiversion(targets("x86_64+avx512f+avx2+fma", "x86_64+avx2+fma"))]
fn score_chunk(h: &[f32], dim: usize, w_hat: &[f32], c: &[f32], out: &mut [f32]) {
    for ((w, c), o) in w_hat
        .chunks_exact(dim)
        .zip(c.chunks_exact(dim))
        .zip(out.iter_mut())
    {
        let q = projected_squared_distance(&h[..dim], w, c, |x| x);
        *o = (-LAMBDA * q.sqrt()).exp();
    }
}

/// ‖h − (ŵ·h) ŵ + c‖² for one skill whose `ŵ` and `c` rows are stored as `T` and read through
/// `to_f32` (f32 rows: the identity; the screen's half-precision rows: their conversion), with
/// eight independent accumulators so the compiler vectorises both passes.
#[inline(always)]
pub(crate) fn projected_squared_distance<T: Copy>(
    h: &[f32],
    w: &[T],
    c: &[T],
    to_f32: impl Fn(T) -> f32,
) -> f32 {
    let dim = h.len();
    let mut acc = [0.0f32; 8];
    for (hk, wk) in h.chunks_exact(8).zip(w.chunks_exact(8)) {
        for k in 0..8 {
            acc[k] += hk[k] * to_f32(wk[k]);
        }
    }
    let a = acc.iter().sum::<f32>()
        + h.chunks_exact(8)
            .remainder()
            .iter()
            .zip(w.chunks_exact(8).remainder())
            .map(|(x, y)| x * to_f32(*y))
            .sum::<f32>();
    let mut sq = [0.0f32; 8];
    for ((hk, wk), ck) in h
        .chunks_exact(8)
        .zip(w.chunks_exact(8))
        .zip(c.chunks_exact(8))
    {
        for k in 0..8 {
            let v = hk[k] - a * to_f32(wk[k]) + to_f32(ck[k]);
            sq[k] += v * v;
        }
    }
    let tail = dim - dim % 8;
    let rest: f32 = (tail..dim)
        .map(|k| (h[k] - a * to_f32(w[k]) + to_f32(c[k])).powi(2))
        .sum();
    sq.iter().sum::<f32>() + rest
}

/// Libraries at least this large are scored in parallel chunks of [`PARALLEL_CHUNK`] skills.
const PARALLEL_MIN_SKILLS: usize = 8192;
const PARALLEL_CHUNK: usize = 4096;

/// Dot product written so the compiler vectorises it (eight independent accumulators).
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    acc.iter().sum::<f32>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use rand::SeedableRng;

    #[test]
    fn projection_removes_the_normal_component() {
        // x = (1, 2, 3), w = z axis → (1, 2, 0)
        assert_eq!(
            project(&[1.0, 2.0, 3.0], &[0.0, 0.0, 1.0]),
            vec![1.0, 2.0, 0.0]
        );
    }

    #[test]
    fn score_matches_a_hand_computed_triple() {
        // w = (0, 0, 2) → ŵ = z. h⊥ = (1, 0, 0), t⊥ = (0, 1, 0), d = (0, 0.5, 0):
        // h⊥ + d − t⊥ = (1, −0.5, 0), norm √1.25, S = exp(−3 √1.25) = 0.034_941
        let s = score(
            &[1.0, 0.0, 5.0],
            &[0.0, 0.0, 2.0],
            &[0.0, 0.5, 0.0],
            &[0.0, 1.0, -1.0],
        );
        assert!((s - (-3.0f32 * 1.25f32.sqrt()).exp()).abs() < 1e-6);
        assert!((s - 0.034_941).abs() < 1e-5);
        // a head that lands exactly on the tail scores 1
        assert!(
            (score(
                &[0.0, 1.0, 0.3],
                &[0.0, 0.0, 1.0],
                &[0.0, 0.0, 0.0],
                &[0.0, 1.0, 0.9]
            ) - 1.0)
                .abs()
                < 1e-6
        );
    }

    #[test]
    fn tensor_score_equals_the_scalar_score() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let t = Tables::init(4, 8, &mut rng);
        let dev = Device::Cpu;
        let m = |v: &[f32]| Tensor::from_slice(v, (4, 8), &dev).unwrap();
        let s = score_rows(&m(&t.skills), &m(&t.w_env), &m(&t.d_env), &m(&t.w_task))
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        for r in 0..4 {
            let row = |v: &[f32]| v[r * 8..(r + 1) * 8].to_vec();
            let e = score(
                &row(&t.skills),
                &row(&t.w_env),
                &row(&t.d_env),
                &row(&t.w_task),
            );
            assert!((s[r] - e).abs() < 1e-5, "{} vs {}", s[r], e);
        }
    }

    #[test]
    fn relation_index_scores_equal_direct_scores() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let t = Tables::init(5, 16, &mut rng);
        let idx = RelationIndex::new(16, &t.skills, &t.w_task, &t.d_task);
        let h: Vec<f32> = (0..16).map(|i| (i as f32 * 0.37).sin() * 0.2).collect();
        let mut out = vec![0.0; 5];
        idx.score_all(&h, &mut out);
        for s in 0..5 {
            let r = |v: &[f32]| v[s * 16..(s + 1) * 16].to_vec();
            assert!((out[s] - score(&h, &r(&t.w_task), &r(&t.d_task), &r(&t.skills))).abs() < 1e-5);
        }
    }

    #[test]
    fn parallel_scoring_of_a_large_library_equals_direct_scores() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = PARALLEL_MIN_SKILLS + 1000;
        let t = Tables::init(n, 8, &mut rng);
        let idx = RelationIndex::new(8, &t.skills, &t.w_env, &t.d_env);
        let h = [0.1f32, -0.2, 0.3, 0.0, 0.05, -0.1, 0.2, 0.15];
        let mut out = vec![0.0; n];
        idx.score_all(&h, &mut out);
        for s in [0, 4095, 4096, n - 1] {
            let r = |v: &[f32]| v[s * 8..(s + 1) * 8].to_vec();
            assert!((out[s] - score(&h, &r(&t.w_env), &r(&t.d_env), &r(&t.skills))).abs() < 1e-5);
        }
    }

    #[test]
    fn init_rows_are_unit_ish_and_translations_nearly_orthogonal() {
        let mut rng = ChaCha8Rng::seed_from_u64(226);
        let dim = 96;
        let t = Tables::init(32, dim, &mut rng);
        let norms: Vec<f32> = t
            .skills
            .chunks(dim)
            .map(|r| r.iter().map(|x| x * x).sum::<f32>().sqrt())
            .collect();
        let mean = norms.iter().sum::<f32>() / norms.len() as f32;
        assert!((mean - 1.0).abs() < 0.15, "mean row norm {mean}");
        assert!(norms.iter().all(|&n| n > 0.5 && n < 2.0));
        for (w, d) in t.w_env.chunks(dim).zip(t.d_env.chunks(dim)) {
            let cos = dot(w, d) / (dot(w, w).sqrt() * dot(d, d).sqrt());
            assert!(cos.abs() < 0.1, "d not orthogonal to w: cos {cos}");
        }
    }
}
