//! Adam, and AdamW when given a weight decay (decoupled, as `candle_nn::AdamW` and PyTorch
//! compute it), over a list of parameter tensors or one flat buffer of which only some ranges
//! move. Each parameter keeps its own update count, so one that starts moving late takes Adam's
//! first-step size.

use std::ops::Range;

/// Adam β₁ (PyTorch default).
pub const BETA1: f32 = 0.9;
/// Adam β₂ (PyTorch default).
pub const BETA2: f32 = 0.999;
/// Adam ε (PyTorch default).
pub const EPS: f32 = 1e-8;

/// Parameters per block checked for one shared update count (such a block takes the
/// vectorised loop).
const BLOCK: usize = 256;

/// Moments and update counts per parameter tensor, with the settings of the update.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    pub lr: f32,
    /// Decoupled weight decay (0: plain Adam).
    pub weight_decay: f32,
    pub eps: f32,
    /// First moments, one vector per tensor.
    pub m: Vec<Vec<f32>>,
    /// Second moments, one vector per tensor.
    pub v: Vec<Vec<f32>>,
    /// Updates each parameter has had: its own bias correction, so a parameter that starts moving
    /// late (the graph's encoders after a warm run's new-skill phase) takes Adam's first-step
    /// size, not the larger one a shared count would give its empty moments.
    t: Vec<Vec<u32>>,
}

/// The constants of one update.
struct Hyper {
    /// `1 − lr · weight_decay`.
    decay: f32,
    lr: f32,
    eps: f32,
}

/// The bias corrections `(1 − β₁ⁿ, 1 − β₂ⁿ)` of the last count asked for.
struct Corrections {
    at: u32,
    c: (f32, f32),
}

impl Corrections {
    fn of(&mut self, n: u32) -> (f32, f32) {
        if n != self.at {
            self.at = n;
            let k = i32::try_from(n).unwrap_or(i32::MAX);
            self.c = (1.0 - BETA1.powi(k), 1.0 - BETA2.powi(k));
        }
        self.c
    }
}

impl Adam {
    /// Zero moments for tensors of `lens` parameters; ε [`EPS`], no weight decay.
    pub fn new(lens: impl IntoIterator<Item = usize>, lr: f32) -> Self {
        let m: Vec<Vec<f32>> = lens.into_iter().map(|n| vec![0.0; n]).collect();
        Self {
            lr,
            weight_decay: 0.0,
            eps: EPS,
            t: m.iter().map(|m| vec![0; m.len()]).collect(),
            v: m.clone(),
            m,
        }
    }

    pub fn with_eps(self, eps: f32) -> Self {
        Self { eps, ..self }
    }

    /// AdamW: each update first scales a parameter by `1 − lr · weight_decay`.
    pub fn with_weight_decay(self, weight_decay: f32) -> Self {
        Self {
            weight_decay,
            ..self
        }
    }

    /// Updates of the most-updated parameter (every parameter's, when all move together).
    pub fn steps(&self) -> u64 {
        self.t.iter().flatten().max().map_or(0, |&n| u64::from(n))
    }

    /// Sets every parameter's update count to `steps` (a checkpoint's moments restored into
    /// [`Adam::m`] and [`Adam::v`]).
    pub fn set_steps(&mut self, steps: u64) {
        let n = u32::try_from(steps).unwrap_or(u32::MAX);
        self.t = self.m.iter().map(|m| vec![n; m.len()]).collect();
    }

    /// One update of every tensor: `params` and `grads` in the order of construction.
    pub fn step_tensors<'a>(
        &mut self,
        params: impl IntoIterator<Item = &'a mut [f32]>,
        grads: &[Vec<f32>],
    ) {
        let h = self.hyper();
        let mut c = Corrections {
            at: 0,
            c: (0.0, 0.0),
        };
        for (k, (p, g)) in params.into_iter().zip(grads).enumerate() {
            assert!(p.len() == self.m[k].len() && g.len() == p.len());
            let all = 0..p.len();
            self.update(k, p, g, all, &h, &mut c);
        }
    }

    /// One update of a single flat tensor.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        let all = 0..params.len();
        self.step_ranges(params, grads, std::slice::from_ref(&all));
    }

    /// One update (and decay) of only the parameters in `ranges` of a single flat tensor; the
    /// others, and their moments, stay as they are.
    pub fn step_ranges(&mut self, params: &mut [f32], grads: &[f32], ranges: &[Range<usize>]) {
        assert!(self.m.len() == 1, "a flat step needs one tensor");
        assert!(params.len() == self.m[0].len() && grads.len() == params.len());
        let h = self.hyper();
        let mut c = Corrections {
            at: 0,
            c: (0.0, 0.0),
        };
        for r in ranges {
            self.update(0, params, grads, r.clone(), &h, &mut c);
        }
    }

    fn hyper(&self) -> Hyper {
        Hyper {
            decay: 1.0 - self.lr * self.weight_decay,
            lr: self.lr,
            eps: self.eps,
        }
    }

    /// Updates `range` of tensor `k`. Neighbouring parameters almost always share their count:
    /// the corrections are recomputed only when it changes, and a block whose parameters all
    /// share it takes the vectorised loop (the same operations, so the same bits).
    fn update(
        &mut self,
        k: usize,
        params: &mut [f32],
        grads: &[f32],
        range: Range<usize>,
        h: &Hyper,
        c: &mut Corrections,
    ) {
        let mut start = range.start;
        while start < range.end {
            let end = (start + BLOCK).min(range.end);
            let t = &mut self.t[k][start..end];
            let (p, g) = (&mut params[start..end], &grads[start..end]);
            let (m, v) = (&mut self.m[k][start..end], &mut self.v[k][start..end]);
            if t.iter().all(|&n| n == t[0]) {
                let n = t[0] + 1;
                t.fill(n);
                block(p, g, m, v, c.of(n), h);
            } else {
                for i in 0..t.len() {
                    t[i] += 1;
                    let one = i..i + 1;
                    block(
                        &mut p[one.clone()],
                        &g[one.clone()],
                        &mut m[one.clone()],
                        &mut v[one],
                        c.of(t[i]),
                        h,
                    );
                }
            }
            start = end;
        }
    }
}

/// The update of consecutive parameters sharing the bias corrections `(c1, c2)`:
/// θ ← θ·(1 − lr·λ) − lr·m̂/(√v̂ + ε); compiled for AVX2/AVX-512 too and picked at run time.
#[multiversion::multiversion(targets("x86_64+avx512f+avx2+fma", "x86_64+avx2+fma"))]
fn block(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], (c1, c2): (f32, f32), h: &Hyper) {
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        *m = BETA1 * *m + (1.0 - BETA1) * g;
        *v = BETA2 * *v + (1.0 - BETA2) * g * g;
        let (mh, vh) = (*m / c1, *v / c2);
        *p = *p * h.decay - h.lr * mh / (vh.sqrt() + h.eps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_step_moves_each_parameter_by_lr_against_its_gradient_sign() {
        // t = 1: m̂ = g, v̂ = g², so the step is lr · g / (|g| + ε).
        let mut p = vec![vec![1.0f32, -2.0], vec![0.5]];
        let mut adam = Adam::new([2, 1], 0.1).with_eps(1e-5);
        adam.step_tensors(
            p.iter_mut().map(Vec::as_mut_slice),
            &[vec![4.0, -0.5], vec![3.0]],
        );
        assert!((p[0][0] - 0.9).abs() < 1e-5, "{p:?}");
        assert!((p[0][1] + 1.9).abs() < 1e-5, "{p:?}");
        assert!((p[1][0] - 0.4).abs() < 1e-5, "{p:?}");
        assert_eq!(adam.steps(), 1);
    }

    #[test]
    fn the_second_step_matches_hand_computed_moments() {
        // g = 1 then 3, lr 0.1, no decay, ε 0:
        // m = 0.1, then 0.09 + 0.3 = 0.39; v = 0.001, then 0.000999 + 0.009 = 0.009999;
        // m̂ = 0.39 / 0.19 = 2.052632, v̂ = 0.009999 / 0.001999 = 5.002001, √v̂ = 2.236515;
        // step 2 = 0.1 · 2.052632 / 2.236515 = 0.0917781; after step 1 (0.1): 1 − 0.1917781.
        let mut p = [1.0f32];
        let mut adam = Adam::new([1], 0.1).with_eps(0.0);
        adam.step(&mut p, &[1.0]);
        adam.step(&mut p, &[3.0]);
        assert!((p[0] - 0.808_222).abs() < 1e-5, "{}", p[0]);
    }

    #[test]
    fn weight_decay_scales_the_parameter_before_the_adam_step() {
        // AdamW, t = 1: θ ← θ·(1 − lr·λ) − lr·sign(g) = 2 · (1 − 0.1 · 0.5) − 0.1 = 1.8.
        let mut p = [2.0f32];
        let mut adam = Adam::new([1], 0.1).with_weight_decay(0.5);
        adam.step(&mut p, &[7.0]);
        assert!((p[0] - 1.8).abs() < 1e-6, "{}", p[0]);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut p = [4.0f32];
        let mut adam = Adam::new([1], 0.05);
        for _ in 0..500 {
            let g = 2.0 * (p[0] - 1.5);
            adam.step(&mut p, &[g]);
        }
        assert!((p[0] - 1.5).abs() < 1e-2, "{}", p[0]);
    }

    #[test]
    fn restored_steps_continue_the_bias_correction() {
        let mut a = Adam::new([3], 0.01);
        let mut pa = [0.3f32, -0.2, 0.9];
        for g in [[0.1f32, 0.2, -0.3], [0.4, -0.1, 0.2]] {
            a.step(&mut pa, &g);
        }
        let mut b = Adam::new([3], 0.01);
        b.m.clone_from(&a.m);
        b.v.clone_from(&a.v);
        b.set_steps(a.steps());
        let mut pb = pa;
        a.step(&mut pa, &[0.5, 0.5, -0.5]);
        b.step(&mut pb, &[0.5, 0.5, -0.5]);
        assert_eq!(pa, pb);
        assert_eq!(b.steps(), 3);
    }

    #[test]
    fn a_parameter_that_starts_moving_late_takes_adams_first_step() {
        // Parameter 0 alone for 5 steps (g = 1), then both (g = (1, 2)). Parameter 1's first
        // update is Adam's first step, lr · m̂/√v̂ = lr · g/|g| = 0.1; a count shared with
        // parameter 0 (t = 6) would give 0.1 · (0.2/0.4686)/√(0.004/0.005985) = 0.0522.
        let mut opt = Adam::new([2], 0.1);
        let mut p = vec![0.0f32, 0.0];
        for _ in 0..5 {
            opt.step_ranges(&mut p, &[1.0, 0.0], &[0..1]);
        }
        assert_eq!(p[1], 0.0, "outside its range a parameter stays");
        let before = p[0];
        opt.step(&mut p, &[1.0, 2.0]);
        assert!((p[1] + 0.1).abs() < 1e-6, "{}", p[1]);
        // parameter 0 at its sixth step with a constant gradient: m̂/√v̂ = 1 again
        assert!((before - p[0] - 0.1).abs() < 1e-5, "{}", before - p[0]);
    }

    #[test]
    fn blocks_sharing_a_step_count_update_exactly_as_one_parameter_at_a_time() {
        // 700 parameters: a first range moved alone for 3 steps leaves the block at 256..512 with
        // mixed counts and the others uniform; every update must equal the textbook formula.
        let len = 700;
        let (lr, wd) = (0.01f32, 0.1f32);
        let mut opt = Adam::new([len], lr).with_weight_decay(wd);
        let mut p: Vec<f32> = (0..len).map(|i| (i as f32 * 0.37).sin()).collect();
        let (mut m, mut v, mut t) = (vec![0.0f32; len], vec![0.0f32; len], vec![0u32; len]);
        let mut want = p.clone();
        let grad = |step: usize| -> Vec<f32> {
            (0..len)
                .map(|i| ((i * 7 + step * 13) as f32 * 0.11).cos())
                .collect()
        };
        for step in 0..6 {
            let ranges = if step < 3 { vec![0..300] } else { vec![0..len] };
            let g = grad(step);
            opt.step_ranges(&mut p, &g, &ranges);
            for r in &ranges {
                for i in r.clone() {
                    t[i] += 1;
                    let n = t[i] as i32;
                    let (c1, c2) = (1.0 - 0.9f32.powi(n), 1.0 - 0.999f32.powi(n));
                    m[i] = 0.9 * m[i] + (1.0 - 0.9) * g[i];
                    v[i] = 0.999 * v[i] + (1.0 - 0.999) * g[i] * g[i];
                    want[i] =
                        want[i] * (1.0 - lr * wd) - lr * (m[i] / c1) / ((v[i] / c2).sqrt() + 1e-8);
                }
            }
        }
        assert_eq!(p, want);
    }
}
