//! The training step by hand (docs/model.md#loss-and-training): encoder forward and backward with the shared matrix
//! products, the TransH score of every row and its gradient, the loss terms — on flat parameter
//! and gradient buffers that are reused from step to step, so a step allocates nothing
//! large. The encoders' passes are the shared `skillgraph_nn::backprop`; the env and task
//! encoders run on two threads. `tests/gradients.rs` checks every gradient
//! against candle's autograd on the same loss.

use std::ops::Range;

use skillgraph_nn::backprop::{self, Gradients, LayerRef, Stack, Tape};

use crate::encoder::{Activation, Dense};
use crate::loss::{LossSpec, Losses, RIVAL_MARGIN, SELECT_TARGET};
use crate::samples::StepBatch;
use crate::transh::{Tables, LAMBDA};

/// Keeps square roots differentiable at zero (as in [`crate::transh::score_rows`]).
const SQRT_EPS: f32 = 1e-12;

/// Where one dense layer's weight (`out × in`, row-major) and bias sit in the flat buffer.
#[derive(Clone, Copy, Debug)]
struct LayerAt {
    in_dim: usize,
    out_dim: usize,
    w: usize,
    b: usize,
}

/// Every trainable parameter in one flat buffer: env layers, task layers, then the tables
/// `skills`, `w = [w_env; w_task]` and `d = [d_env; d_task]` (each relation table `2n × dim`).
#[derive(Clone, Debug)]
pub struct Params {
    pub data: Vec<f32>,
    env: Vec<LayerAt>,
    task: Vec<LayerAt>,
    activation: Activation,
    n: usize,
    dim: usize,
    skills: usize,
    w: usize,
    d: usize,
    /// Where the task encoder's parameters begin (env ones are before it).
    task_start: usize,
    tables_start: usize,
}

impl Params {
    /// Where the first layer (weights and bias) of each encoder lies in [`Params::data`].
    pub fn first_layer_ranges(&self) -> [Range<usize>; 2] {
        let first = |at: &[LayerAt]| at[0].w..at[0].b + at[0].out_dim;
        [first(&self.env), first(&self.task)]
    }

    /// Where skill `i`'s own parameters lie in [`Params::data`]: its embedding and its env and task
    /// relation vectors `w` and `d`.
    pub fn skill_ranges(&self, i: usize) -> [Range<usize>; 5] {
        let (n, dim) = (self.n, self.dim);
        let row = |start: usize, r: usize| start + r * dim..start + (r + 1) * dim;
        [
            row(self.skills, i),
            row(self.w, i),
            row(self.w, n + i),
            row(self.d, i),
            row(self.d, n + i),
        ]
    }
}

fn place(layers: &[Dense], data: &mut Vec<f32>) -> Vec<LayerAt> {
    layers
        .iter()
        .map(|l| {
            let w = data.len();
            data.extend_from_slice(l.weight());
            let b = data.len();
            data.extend_from_slice(l.bias());
            LayerAt {
                in_dim: l.in_dim(),
                out_dim: l.out_dim(),
                w,
                b,
            }
        })
        .collect()
}

impl Params {
    pub fn new(env: &[Dense], task: &[Dense], tables: &Tables, activation: Activation) -> Params {
        let dim = env.last().expect("an encoder has layers").out_dim();
        let n = tables.skills.len() / dim;
        let mut data = Vec::new();
        let env_at = place(env, &mut data);
        let task_start = data.len();
        let task_at = place(task, &mut data);
        let tables_start = data.len();
        let skills = data.len();
        data.extend_from_slice(&tables.skills);
        let w = data.len();
        data.extend_from_slice(&tables.w_env);
        data.extend_from_slice(&tables.w_task);
        let d = data.len();
        data.extend_from_slice(&tables.d_env);
        data.extend_from_slice(&tables.d_task);
        Params {
            data,
            env: env_at,
            task: task_at,
            activation,
            n,
            dim,
            skills,
            w,
            d,
            task_start,
            tables_start,
        }
    }

    fn layers(&self, at: &[LayerAt]) -> Vec<Dense> {
        at.iter()
            .map(|l| {
                let w = self.data[l.w..l.w + l.in_dim * l.out_dim].to_vec();
                let b = self.data[l.b..l.b + l.out_dim].to_vec();
                Dense::new(l.in_dim, l.out_dim, w, b).expect("shapes hold by construction")
            })
            .collect()
    }

    pub fn env_layers(&self) -> Vec<Dense> {
        self.layers(&self.env)
    }

    pub fn task_layers(&self) -> Vec<Dense> {
        self.layers(&self.task)
    }

    pub fn tables(&self) -> Tables {
        let nd = self.n * self.dim;
        let s = |from: usize| self.data[from..from + nd].to_vec();
        Tables {
            skills: s(self.skills),
            w_env: s(self.w),
            w_task: s(self.w + nd),
            d_env: s(self.d),
            d_task: s(self.d + nd),
        }
    }

    pub fn len(&self) -> usize {
        self.data.len()
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
}

/// One encoder's layers read in place from the flat buffer, tanh after the last
/// (docs/model.md#encoders).
struct Encoder<'a> {
    data: &'a [f32],
    at: &'a [LayerAt],
    hidden: Activation,
}

impl Stack for Encoder<'_> {
    fn depth(&self) -> usize {
        self.at.len()
    }

    fn layer(&self, i: usize) -> LayerRef<'_> {
        let l = self.at[i];
        LayerRef {
            in_dim: l.in_dim,
            out_dim: l.out_dim,
            weight: &self.data[l.w..l.w + l.in_dim * l.out_dim],
            bias: &self.data[l.b..l.b + l.out_dim],
        }
    }

    fn hidden(&self) -> Activation {
        self.hidden
    }

    fn output(&self) -> Activation {
        Activation::Tanh
    }
}

/// One encoder's slice of the flat gradient, which starts at parameter offset `base`.
struct EncoderGrads<'a> {
    grads: &'a mut [f32],
    at: &'a [LayerAt],
    base: usize,
}

impl Gradients for EncoderGrads<'_> {
    fn layer(&mut self, i: usize, in_dim: usize, out_dim: usize) -> (&mut [f32], &mut [f32]) {
        let l = self.at[i];
        assert!(l.in_dim == in_dim && l.out_dim == out_dim && l.b == l.w + in_dim * out_dim);
        let (w, b) =
            self.grads[l.w - self.base..l.b - self.base + out_dim].split_at_mut(in_dim * out_dim);
        (w, b)
    }
}

/// Σ_k f(k) over `0..dim` in eight interleaved partial sums (so the compiler vectorises it), the
/// order of [`crate::transh::dot`].
#[inline(always)]
fn lane_sum(dim: usize, f: impl Fn(usize) -> f32) -> f32 {
    let mut acc = [0.0f32; 8];
    let full = dim - dim % 8;
    let mut base = 0;
    while base < full {
        for (k, a) in acc.iter_mut().enumerate() {
            *a += f(base + k);
        }
        base += 8;
    }
    let tail: f32 = (full..dim).map(&f).sum();
    acc.iter().sum::<f32>() + tail
}

/// One row's TransH distance: `(‖w‖, (h − t)·ŵ, ‖(h − t) − ((h − t)·ŵ) ŵ + d‖)`; compiled for
/// AVX2/AVX-512 too and picked at run time.
#[multiversion::multiversion(targets("x86_64+avx512f+avx2+fma", "x86_64+avx2+fma"))]
fn row_forward(h: &[f32], t: &[f32], w: &[f32], d: &[f32]) -> (f32, f32, f32) {
    let dim = h.len();
    let (t, w, d) = (&t[..dim], &w[..dim], &d[..dim]);
    let wn = (dot(w, w) + SQRT_EPS).sqrt();
    let along = lane_sum(dim, |k| (h[k] - t[k]) * w[k]) / wn;
    let sq = lane_sum(dim, |k| {
        let x = (h[k] - t[k]) - along * w[k] / wn + d[k];
        x * x
    });
    (wn, along, (sq + SQRT_EPS).sqrt())
}

/// Per-row scratch of [`row_backward`]: g_v, g_ŵ and g_u (the gradient of h; t's is −g_u).
struct RowBuffers {
    gv: Vec<f32>,
    gwh: Vec<f32>,
    gu: Vec<f32>,
}

/// Backward of one row's distance given `k_v = (dL/ddist) / dist`: adds into the rows of `g_d`
/// and `g_w` and leaves g_u in `row.gu`; compiled for AVX2/AVX-512 too and picked at run time.
#[multiversion::multiversion(targets("x86_64+avx512f+avx2+fma", "x86_64+avx2+fma"))]
fn row_backward(
    (h, t, w, d): (&[f32], &[f32], &[f32], &[f32]),
    (wn, along, k_v): (f32, f32, f32),
    g_d: &mut [f32],
    g_w: &mut [f32],
    row: &mut RowBuffers,
) {
    let dim = h.len();
    let (t, w, d) = (&t[..dim], &w[..dim], &d[..dim]);
    let (gv, gwh, gu) = (&mut row.gv[..dim], &mut row.gwh[..dim], &mut row.gu[..dim]);
    let (g_d, g_w) = (&mut g_d[..dim], &mut g_w[..dim]);
    for k in 0..dim {
        let u = h[k] - t[k];
        gv[k] = k_v * (u - along * w[k] / wn + d[k]);
    }
    let wh_gv = lane_sum(dim, |k| gv[k] * w[k] / wn);
    // v = u − (u·ŵ) ŵ + d: g_u = g_v − ŵ (ŵ·g_v); g_ŵ = −(ŵ·g_v) u − (u·ŵ) g_v
    for k in 0..dim {
        let u = h[k] - t[k];
        gu[k] = gv[k] - w[k] / wn * wh_gv;
        g_d[k] += gv[k];
        gwh[k] = -wh_gv * u - along * gv[k];
    }
    let w_gwh = lane_sum(dim, |k| w[k] * gwh[k]);
    // ŵ = w / ‖w‖: g_w = g_ŵ / ‖w‖ − w (w·g_ŵ) / ‖w‖³
    let wn3 = wn * wn * wn;
    for k in 0..dim {
        g_w[k] += gwh[k] / wn - w[k] * w_gwh / wn3;
    }
}

/// Buffers reused from step to step.
#[derive(Default)]
pub struct Workspace {
    env: Tape,
    task: Tape,
    /// Per row: score, distance, ŵ·u, ‖w‖.
    s: Vec<f32>,
    dist: Vec<f32>,
    along: Vec<f32>,
    wn: Vec<f32>,
    g_s: Vec<f32>,
    /// Gradient of the entity block `[env rows | task rows | skills]`.
    g_ent: Vec<f32>,
    pub grads: Vec<f32>,
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    crate::transh::dot(a, b)
}

/// Computes the loss of `b` and its gradient with respect to every parameter into `ws.grads`.
pub fn loss_and_grad(
    p: &Params,
    b: &StepBatch,
    env_dim: usize,
    task_dim: usize,
    spec: &LossSpec,
    ws: &mut Workspace,
) -> Losses {
    let dim = p.dim;
    let n = p.n;
    let e_rows = b.env_inputs.len() / env_dim;
    let t_rows = b.task_inputs.len() / task_dim;
    let act = p.activation;
    let env_net = Encoder {
        data: &p.data,
        at: &p.env,
        hidden: act,
    };
    let task_net = Encoder {
        data: &p.data,
        at: &p.task,
        hidden: act,
    };
    {
        let (env, task) = (&mut ws.env, &mut ws.task);
        rayon::join(
            || backprop::forward(&env_net, &b.env_inputs, e_rows, env),
            || backprop::forward(&task_net, &b.task_inputs, t_rows, task),
        );
    }
    let env_enc = ws.env.output();
    let task_enc = ws.task.output();
    let skills = &p.data[p.skills..p.skills + n * dim];
    let w_all = &p.data[p.w..p.w + 2 * n * dim];
    let d_all = &p.data[p.d..p.d + 2 * n * dim];
    let ent = |i: u32| -> &[f32] {
        let i = i as usize;
        if i < e_rows {
            &env_enc[i * dim..(i + 1) * dim]
        } else if i < e_rows + t_rows {
            let i = i - e_rows;
            &task_enc[i * dim..(i + 1) * dim]
        } else {
            let i = i - e_rows - t_rows;
            &skills[i * dim..(i + 1) * dim]
        }
    };
    let rows = b.head.len();
    assert!(b.tail.len() == rows && b.rel_w.len() == rows && b.rel_d.len() == rows);
    ws.s.resize(rows, 0.0);
    ws.dist.resize(rows, 0.0);
    ws.along.resize(rows, 0.0);
    ws.wn.resize(rows, 0.0);
    for r in 0..rows {
        let (h, t) = (ent(b.head[r]), ent(b.tail[r]));
        let (wr, dr) = (b.rel_w[r] as usize, b.rel_d[r] as usize);
        let w = &w_all[wr * dim..(wr + 1) * dim];
        let d = &d_all[dr * dim..(dr + 1) * dim];
        let (wn, along, dist) = row_forward(h, t, w, d);
        ws.s[r] = (-LAMBDA * dist).exp();
        ws.dist[r] = dist;
        ws.along[r] = along;
        ws.wn[r] = wn;
    }

    // Loss terms on the row scores: kinds are [pos 2n | soft 2n | neg 4n] with n = batch.
    let nb = b.batch;
    let s = &ws.s;
    ws.g_s.clear();
    ws.g_s.resize(rows, 0.0);
    let g_s = &mut ws.g_s;
    let mut pos_sq = 0.0f64;
    for r in 0..2 * nb {
        let x = s[r] - 1.0;
        pos_sq += (x * x) as f64;
        g_s[r] = spec.score * 2.0 * x / (2 * nb) as f32;
    }
    let mut neg_sq = 0.0f64;
    for r in 4 * nb..8 * nb {
        neg_sq += (s[r] * s[r]) as f64;
        g_s[r] = spec.score * 2.0 * s[r] / (4 * nb) as f32;
    }
    let score = pos_sq / (2 * nb) as f64 + neg_sq / (4 * nb) as f64;
    let n_virt: f32 = b.soft_virtual.iter().sum();
    let n_real = (2.0 * nb as f32 - n_virt).max(1.0);
    let (mut ranking, mut calibration) = (0.0f64, 0.0f64);
    for k in 0..2 * nb {
        let r = 2 * nb + k;
        let gap = s[r] - (1.0 - b.soft_margin[k]);
        let virt = b.soft_virtual[k];
        if gap > 0.0 && virt == 0.0 {
            ranking += gap as f64;
            g_s[r] += spec.ranking / n_real;
        }
        if virt != 0.0 {
            calibration += (gap * gap * virt) as f64;
            g_s[r] += spec.score * 2.0 * gap * virt / n_virt.max(1.0);
        }
    }
    let ranking = ranking / n_real as f64;
    let calibration = calibration / n_virt.max(1.0) as f64;
    // The select hinge: ReLU(SELECT_TARGET − S)² over the in-class rows (the positives and the
    // virtual points inside their skill's class, δ = 0).
    let mut select = 0.0f64;
    if spec.select > 0.0 {
        let in_class = |k: usize| b.soft_virtual[k] != 0.0 && b.soft_margin[k] == 0.0;
        let count = (2 * nb + (0..2 * nb).filter(|&k| in_class(k)).count()) as f32;
        let rows_in = (0..2 * nb).chain((0..2 * nb).filter(|&k| in_class(k)).map(|k| 2 * nb + k));
        for r in rows_in {
            let short = SELECT_TARGET as f32 - s[r];
            if short > 0.0 {
                select += (short * short) as f64;
                g_s[r] -= spec.select * 2.0 * short / count;
            }
        }
        select /= count as f64;
    }
    // The rival hinge: ReLU(S_rival − S_anchor + RIVAL_MARGIN)² over the rival rows.
    let mut rival = 0.0f64;
    if spec.rival > 0.0 && !b.rival_anchor.is_empty() {
        let count = b.rival_anchor.len() as f32;
        for (k, &a) in b.rival_anchor.iter().enumerate() {
            let (r, a) = (8 * nb + k, a as usize);
            let over = s[r] - s[a] + RIVAL_MARGIN as f32;
            if over > 0.0 {
                rival += (over * over) as f64;
                let g = spec.rival * 2.0 * over / count;
                g_s[r] += g;
                g_s[a] -= g;
            }
        }
        rival /= count as f64;
    }

    // The mirror loss: (D(below) + D(above))² with D = S_lower − S_upper, so the two skills'
    // difference is odd about the face and its zero lies on it.
    let mut mirror = 0.0f64;
    if spec.mirror > 0.0 && !b.mirror.is_empty() {
        let count = b.mirror.len() as f32;
        for &r in &b.mirror {
            let r = r as usize;
            let sum = (s[r] - s[r + 1]) + (s[r + 2] - s[r + 3]);
            mirror += (sum * sum) as f64;
            let g = spec.mirror * 2.0 * sum / count;
            g_s[r] += g;
            g_s[r + 1] -= g;
            g_s[r + 2] += g;
            g_s[r + 3] -= g;
        }
        mirror /= count as f64;
    }
    // The twin loss: (S_e,lower − S_e,upper)² at an env point of the class both skills share.
    let mut twin = 0.0f64;
    if spec.twin > 0.0 && !b.twin.is_empty() {
        let count = b.twin.len() as f32;
        for &r in &b.twin {
            let r = r as usize;
            let diff = s[r] - s[r + 1];
            twin += (diff * diff) as f64;
            let g = spec.twin * 2.0 * diff / count;
            g_s[r] += g;
            g_s[r + 1] -= g;
        }
        twin /= count as f64;
    }

    // Backward through the scores into entities and relations.
    let n_ent = e_rows + t_rows + n;
    ws.g_ent.clear();
    ws.g_ent.resize(n_ent * dim, 0.0);
    ws.grads.clear();
    ws.grads.resize(p.data.len(), 0.0);
    let (enc_grads, table_grads) = ws.grads.split_at_mut(p.tables_start);
    let nd = n * dim;
    let (g_skills_t, rest) = table_grads.split_at_mut(nd);
    let (g_w, g_d) = rest.split_at_mut(2 * nd);
    let mut row = RowBuffers {
        gv: vec![0.0; dim],
        gwh: vec![0.0; dim],
        gu: vec![0.0; dim],
    };
    for r in 0..rows {
        let g = g_s[r];
        if g == 0.0 {
            continue;
        }
        let (hi, ti) = (b.head[r] as usize, b.tail[r] as usize);
        let (h, t) = (ent(b.head[r]), ent(b.tail[r]));
        let (wr, dr) = (b.rel_w[r] as usize, b.rel_d[r] as usize);
        let w = &w_all[wr * dim..(wr + 1) * dim];
        let d = &d_all[dr * dim..(dr + 1) * dim];
        // dS/ddist = −λ S; dv = g_dist · v / dist
        let g_dist = g * (-LAMBDA * s[r]);
        let k_v = g_dist / ws.dist[r];
        row_backward(
            (h, t, w, d),
            (ws.wn[r], ws.along[r], k_v),
            &mut g_d[dr * dim..(dr + 1) * dim],
            &mut g_w[wr * dim..(wr + 1) * dim],
            &mut row,
        );
        // (head and tail may be one row: the two updates one after the other)
        for (e, gu) in ws.g_ent[hi * dim..(hi + 1) * dim].iter_mut().zip(&row.gu) {
            *e += gu;
        }
        for (e, gu) in ws.g_ent[ti * dim..(ti + 1) * dim].iter_mut().zip(&row.gu) {
            *e -= gu;
        }
    }

    // Entity norms: mean ReLU(‖x‖ − 1) over each block (env rows, task rows, skills).
    let mut entity = 0.0f64;
    let blocks = [(0, e_rows), (e_rows, t_rows), (e_rows + t_rows, n)];
    for (from, count) in blocks {
        if count == 0 {
            continue;
        }
        let mut sum = 0.0f64;
        for i in from..from + count {
            let x = ent(i as u32);
            let norm = (dot(x, x) + SQRT_EPS).sqrt();
            if norm > 1.0 {
                sum += (norm - 1.0) as f64;
                let k = spec.regular / (count as f32 * norm);
                for j in 0..dim {
                    ws.g_ent[i * dim + j] += k * x[j];
                }
            }
        }
        entity += sum / count as f64;
    }

    // Orthogonality: mean ReLU((ŵ·d̂)² − ε²) over the 2n relations.
    let eps2 = spec.orth_epsilon * spec.orth_epsilon;
    let mut orth = 0.0f64;
    for r in 0..2 * n {
        let w = &w_all[r * dim..(r + 1) * dim];
        let d = &d_all[r * dim..(r + 1) * dim];
        let wn = (dot(w, w) + SQRT_EPS).sqrt();
        let dn = (dot(d, d) + SQRT_EPS).sqrt();
        let c = dot(w, d) / (wn * dn);
        let f = c * c - eps2;
        if f > 0.0 {
            orth += f as f64;
            let gc = spec.regular * 2.0 * c / (2 * n) as f32;
            for k in 0..dim {
                let (wh, dh) = (w[k] / wn, d[k] / dn);
                g_w[r * dim + k] += gc * (dh - c * wh) / wn;
                g_d[r * dim + k] += gc * (wh - c * dh) / dn;
            }
        }
    }
    let orth = orth / (2 * n) as f64;

    // Skills' gradient, then both encoders' backward passes on two threads.
    g_skills_t.copy_from_slice(&ws.g_ent[(e_rows + t_rows) * dim..]);
    if spec.encoder_grads {
        let (g_env, g_task) = enc_grads.split_at_mut(p.task_start);
        let mut g_env = EncoderGrads {
            grads: g_env,
            at: &p.env,
            base: 0,
        };
        let mut g_task = EncoderGrads {
            grads: g_task,
            at: &p.task,
            base: p.task_start,
        };
        let (d_env, d_task) = ws.g_ent[..(e_rows + t_rows) * dim].split_at(e_rows * dim);
        let (env, task) = (&mut ws.env, &mut ws.task);
        rayon::join(
            || backprop::backward(&env_net, env, d_env, Some(&mut g_env), None),
            || backprop::backward(&task_net, task, d_task, Some(&mut g_task), None),
        );
    }
    let total = spec.ranking as f64 * ranking
        + spec.score as f64 * (score + calibration)
        + spec.select as f64 * select
        + spec.rival as f64 * rival
        + spec.mirror as f64 * mirror
        + spec.twin as f64 * twin
        + spec.regular as f64 * (entity + orth);
    Losses {
        total,
        ranking,
        score,
        calibration,
        select,
        entity,
        orth,
        rival,
        mirror,
        twin,
    }
}
