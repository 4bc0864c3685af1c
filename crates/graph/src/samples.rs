//! The sample library (SPEC §3.3): entity samples drawn per class, normalisation bounds, positives,
//! wrong-relation and entity-to-entity negatives, soft samples and their margin δ, per-step batches.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::library::Resolved;
use crate::schema::{squash, Bounds, Schema, TaskLayout};

/// A virtual task point: raw features and its family.
type VirtualTask = (Vec<f64>, usize);

/// Samples drawn per class (SPEC §2, ref: 50).
pub const DEFAULT_SAMPLE_COUNT: usize = 50;

/// Row kinds of a step batch, in order; each kind holds `batch` rows.
pub const KINDS: [&str; 8] = [
    "env_pos",
    "task_pos",
    "env_soft",
    "task_soft",
    "env_wrong_rel",
    "task_wrong_rel",
    "env_e2e",
    "task_e2e",
];

/// All entity samples of a library with their normalised encoder inputs.
#[derive(Clone, Debug)]
pub struct SampleLibrary {
    pub env_dim: usize,
    pub task_dim: usize,
    pub n_skills: usize,
    /// Normalised env encoder inputs, `n_env × env_dim` row-major.
    pub env_input: Vec<f32>,
    /// Normalised task encoder inputs (family one-hot ⊕ union slots), `n_task × task_dim`.
    pub task_input: Vec<f32>,
    pub env_class: Vec<usize>,
    pub task_class: Vec<usize>,
    pub task_family: Vec<usize>,
    pub env_bounds: Bounds,
    pub task_bounds: Bounds,
    env_margin_weights: Vec<f64>,
    env_categorical: Vec<bool>,
    /// Per family: which union slots it uses and whether each feature is categorical.
    family_slots: Vec<Vec<usize>>,
    family_categorical: Vec<Vec<bool>>,
    /// Normalised class ranges (env: per feature; task: per family feature).
    env_class_norm: Vec<Vec<(f64, f64)>>,
    task_class_norm: Vec<Vec<(f64, f64)>>,
    task_class_family: Vec<usize>,
    /// Per union slot: the margin weight of each family (None = absent from that family).
    slot_weights: Vec<Vec<Option<f64>>>,
    family_margin_weight: f64,
    /// Normalised env / task features used by δ (task: union slots, absent = 0).
    env_norm: Vec<Vec<f64>>,
    task_norm: Vec<Vec<f64>>,
    /// Positive (sample, skill) pairs.
    pub env_pos: Vec<(u32, u32)>,
    pub task_pos: Vec<(u32, u32)>,
    /// Number of env / task classes (soft samples come from the other classes).
    n_env_classes: usize,
    n_task_classes: usize,
    skill_env_class: Vec<usize>,
    skill_task_class: Vec<usize>,
    /// Skills of each env / task class.
    env_class_skills: Vec<Vec<u32>>,
    task_class_skills: Vec<Vec<u32>>,
    /// Per env / task class: the other classes (same family) within [`RIVAL_REACH`] of its box.
    env_neighbours: Vec<Vec<usize>>,
    task_neighbours: Vec<Vec<usize>>,
    /// Share of each class's samples drawn next to one of its faces (see [`draw_sample`]).
    edge_fraction: f64,
    /// Faces two task classes of a family share (see [`TaskFace`]).
    task_faces: Vec<TaskFace>,
}

/// A face two task classes of one family share: feature `feature` (family order) ends at the
/// lower class where it starts at the upper one, and every other feature's ranges overlap over a
/// positive length (or are one and the same value).
#[derive(Clone, Debug)]
struct TaskFace {
    family: usize,
    lower: usize,
    upper: usize,
    feature: usize,
}

/// How the margin δ of a soft sample from another class is measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SoftMargin {
    /// δ(e, e') between the positive's sample and the soft sample (the reference).
    Sample,
    /// δ from the soft sample to the nearest point of the skill's class, the same measure as for
    /// virtual points, so every soft constraint agrees with the calibration target.
    Class,
}

/// How soft samples are drawn: the fraction of virtual points and the margin of real ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftSampling {
    pub virtual_fraction: f64,
    pub margin: SoftMargin,
    /// Share of the virtual task rows whose point is drawn next to the positive's own sample
    /// ([`LOCAL_SPAN`]) instead of from the step's pool.
    pub local_fraction: f64,
    /// Smallest margin of a virtual point that lies inside another class (of the same family)
    /// but not in the skill's own (0: δ as measured). Near a shared edge δ is close to 0, so the
    /// skill would be fitted to ≈ 1 at a point the other class's skill must win.
    pub neighbour_margin: f64,
    /// Add a rival row to every positive whose sample lies within [`RIVAL_REACH`] of another
    /// class (of the family): the positive's sample scored by a skill of the nearest such class.
    pub rivals: bool,
    /// Add `batch / MIRROR_PAIRS_DIVISOR` mirror pairs: two virtual task points mirrored across a
    /// face two task classes share, each scored by a skill of either class.
    pub mirrors: bool,
    /// With mirror pairs: for each pair whose two skills share an environment class, a virtual
    /// env point of that class scored by both (a twin pair), so their env scores can be held
    /// equal and the face is decided by the task scores alone.
    pub twins: bool,
}

/// A step with mirror pairs draws `batch / MIRROR_PAIRS_DIVISOR` of them (32 at batch 256: 64
/// more distinct virtual entities to encode).
pub const MIRROR_PAIRS_DIVISOR: usize = 8;

/// A rival row is added for a positive whose sample lies closer than this margin δ to another
/// class: beyond it the rival's calibrated score 1 − δ is well below the select hinge's target.
pub const RIVAL_REACH: f64 = 0.02;

/// A rival row looks for the nearest class among at most this many of the positive's class
/// neighbours (drawn at random when it has more), so a step's cost stays linear in the batch.
pub const MAX_RIVAL_CANDIDATES: usize = 16;

/// Edge samples lie within this fraction of the class width from one face of their class.
pub const EDGE_BAND: f64 = 0.05;

/// A local virtual task point moves every numeric feature of a sample by up to this much
/// (normalised units): within and just across its class edges, where one class meets the next.
pub const LOCAL_SPAN: f64 = 0.15;

/// How far beyond the library's normalised bounds virtual soft samples are drawn.
pub const VIRTUAL_SPAN: f64 = 0.25;
/// Each step draws `batch / VIRTUAL_POOL_DIVISOR` virtual points per kind; every virtual soft row
/// pairs one of them with its skill, so few extra entities are encoded.
const VIRTUAL_POOL_DIVISOR: usize = 4;

/// One training step's rows. Entity rows index `[env rows | task rows | skills]`, where env rows are
/// the distinct real samples used followed by the virtual ones (likewise tasks); relation rows index
/// `[env relations (n_skills) | task relations (n_skills)]`.
#[derive(Clone, Debug, Default)]
pub struct StepBatch {
    pub batch: usize,
    pub env_used: Vec<u32>,
    pub task_used: Vec<u32>,
    /// Encoder inputs of the env rows (`env_used` gathered, then virtual samples), row-major.
    pub env_inputs: Vec<f32>,
    pub task_inputs: Vec<f32>,
    pub virtual_env: usize,
    pub virtual_task: usize,
    pub head: Vec<u32>,
    pub tail: Vec<u32>,
    pub rel_w: Vec<u32>,
    pub rel_d: Vec<u32>,
    /// δ of each soft row (env soft then task soft), `2 × batch`.
    pub soft_margin: Vec<f32>,
    /// 1 for soft rows that are virtual points (their δ is the distance to the skill's class and
    /// their score is fitted to 1 − δ), 0 for real samples of other classes (hinge only).
    pub soft_virtual: Vec<f32>,
    /// Rival rows follow the eight kinds (rows `8 × batch ..`): for each, the positive row whose
    /// sample it scores with a skill of a nearby other class.
    pub rival_anchor: Vec<u32>,
    /// Mirror pairs follow the rival rows: the first of each pair's four rows (below the face by
    /// the lower skill, by the upper skill, then above the face likewise).
    pub mirror: Vec<u32>,
    /// Twin pairs, among the mirror pairs' rows: the first of two rows scoring one virtual env
    /// point of the pair's shared environment class by the lower skill, then by the upper one.
    pub twin: Vec<u32>,
}

impl StepBatch {
    /// Distinct entity samples (real and virtual) encoded in this step.
    pub fn distinct_entities(&self) -> usize {
        self.env_used.len() + self.task_used.len() + self.virtual_env + self.virtual_task
    }
}

fn draw(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// One sample of a class box: uniform, or with probability `edge_fraction` uniform except for one
/// varying feature drawn within [`EDGE_BAND`] of the class width from its low or high end (no
/// extra draw when the fraction is 0, so such runs repeat the uniform ones exactly).
fn draw_sample(rng: &mut ChaCha8Rng, ranges: &[(f64, f64)], edge_fraction: f64) -> Vec<f64> {
    let mut x: Vec<f64> = ranges.iter().map(|&r| draw(rng, r)).collect();
    if edge_fraction > 0.0 && rng.random_bool(edge_fraction) {
        let varying: Vec<usize> = (0..ranges.len())
            .filter(|&j| ranges[j].1 > ranges[j].0)
            .collect();
        if !varying.is_empty() {
            let j = varying[rng.random_range(0..varying.len())];
            let (lo, hi) = ranges[j];
            let inset = rng.random_range(0.0..=EDGE_BAND) * (hi - lo);
            x[j] = if rng.random_bool(0.5) {
                lo + inset
            } else {
                hi - inset
            };
        }
    }
    x
}

/// Classes of each class, other than itself and among those `related` to it, whose box lies
/// within a margin `reach` of its box: Σ k_j·gap_j / (extra + Σ k_j) over the features, gap_j the
/// distance between the two boxes in feature j, `(k, extra)` the class's margin weights. Quadratic
/// in the classes, once per training run (≈ 10 flops per pair of classes and feature).
fn neighbours<'a>(
    boxes: &[Vec<(f64, f64)>],
    related: impl Fn(usize, usize) -> bool,
    weights: impl Fn(usize) -> (&'a [f64], f64),
    reach: f64,
) -> Vec<Vec<usize>> {
    (0..boxes.len())
        .map(|a| {
            let (k, extra) = weights(a);
            let den = extra + k.iter().sum::<f64>();
            if den <= 0.0 {
                // every margin is 0: no class is nearer than another, so there is no rival
                return Vec::new();
            }
            (0..boxes.len())
                .filter(|&b| b != a && related(a, b))
                .filter(|&b| {
                    let num: f64 = boxes[a]
                        .iter()
                        .zip(&boxes[b])
                        .zip(k)
                        .map(|((&(alo, ahi), &(blo, bhi)), w)| {
                            w * (blo - ahi).max(alo - bhi).max(0.0)
                        })
                        .sum();
                    num / den < reach
                })
                .collect()
        })
        .collect()
}

/// Skills of each class.
fn class_skills(skill_class: &[usize], n_classes: usize) -> Vec<Vec<u32>> {
    let mut out = vec![Vec::new(); n_classes];
    for (s, &c) in skill_class.iter().enumerate() {
        out[c].push(s as u32);
    }
    out
}

/// Two distinct samples for an entity-to-entity negative, drawn from a step's positives (falling
/// back to any sample); the same sample twice in a library with a single sample.
fn pair_among(pos: &[(u32, u32)], n: usize, rng: &mut ChaCha8Rng) -> (u32, u32) {
    if n < 2 {
        return (0, 0);
    }
    let draw = |rng: &mut ChaCha8Rng, k: usize| -> u32 {
        if k < 8 {
            pos[rng.random_range(0..pos.len())].0
        } else {
            rng.random_range(0..n) as u32
        }
    };
    let mut k = 0;
    loop {
        let (i, j) = (draw(rng, k), draw(rng, k));
        if i != j {
            return (i, j);
        }
        k += 1;
    }
}

/// A uniformly drawn sample of another class than `class` (rejection sampling: every class has
/// the same number of samples, so a draw is rejected with probability 1 / `n_classes`); `None` when
/// the library has a single class.
fn outside(
    class_of: &[usize],
    n_classes: usize,
    class: usize,
    rng: &mut ChaCha8Rng,
) -> Option<u32> {
    if n_classes < 2 {
        return None;
    }
    loop {
        let e = rng.random_range(0..class_of.len());
        if class_of[e] != class {
            return Some(e as u32);
        }
    }
}

/// Tracks which samples a step uses and their row in the encoded block.
struct Used {
    slot: Vec<u32>,
    list: Vec<u32>,
}

impl Used {
    fn new(n: usize) -> Used {
        Used {
            slot: vec![u32::MAX; n],
            list: Vec::new(),
        }
    }

    fn row(&mut self, sample: u32) -> u32 {
        let s = &mut self.slot[sample as usize];
        if *s == u32::MAX {
            *s = self.list.len() as u32;
            self.list.push(sample);
        }
        *s
    }

    fn finish(self) -> Vec<u32> {
        self.list
    }
}

impl SampleLibrary {
    /// Draws `sample_count` samples per class within the class ranges (seeded): uniformly, an
    /// `edge_fraction` of them next to a class face ([`draw_sample`]).
    pub fn build(
        schema: &Schema,
        resolved: &Resolved,
        sample_count: usize,
        edge_fraction: f64,
        rng: &mut ChaCha8Rng,
    ) -> SampleLibrary {
        let layout: TaskLayout = schema.task_layout();
        let n_fam = schema.families.len();
        let env_dim = schema.environment.len();
        let n_slots = layout.slots.len();

        let mut env_raw = Vec::new();
        let mut env_class = Vec::new();
        for (c, ranges) in resolved.env_classes.iter().enumerate() {
            for _ in 0..sample_count {
                env_raw.push(draw_sample(rng, ranges, edge_fraction));
                env_class.push(c);
            }
        }
        let mut task_raw = Vec::new();
        let mut task_present = Vec::new();
        let mut task_class = Vec::new();
        let mut task_family = Vec::new();
        for (c, (fam, ranges)) in resolved.task_classes.iter().enumerate() {
            for _ in 0..sample_count {
                let mut row = vec![0.0; n_slots];
                let mut present = vec![false; n_slots];
                for (j, x) in draw_sample(rng, ranges, edge_fraction)
                    .into_iter()
                    .enumerate()
                {
                    let slot = layout.family_slots[*fam][j];
                    row[slot] = x;
                    present[slot] = true;
                }
                task_raw.push(row);
                task_present.push(present);
                task_class.push(c);
                task_family.push(*fam);
            }
        }
        let env_bounds = Bounds::of(&schema.environment);
        let task_bounds = Bounds::of_tasks(schema, &layout);
        let env_norm: Vec<Vec<f64>> = env_raw
            .iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(j, &x)| env_bounds.normalise(j, x))
                    .collect()
            })
            .collect();
        let task_norm: Vec<Vec<f64>> = task_raw
            .iter()
            .zip(&task_present)
            .map(|(r, p)| {
                (0..n_slots)
                    .map(|j| {
                        if p[j] {
                            task_bounds.normalise(j, r[j])
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let env_input = env_norm
            .iter()
            .flatten()
            .map(|&x| squash(x) as f32)
            .collect();
        let task_input = task_norm
            .iter()
            .zip(&task_family)
            .flat_map(|(r, &f)| {
                (0..n_fam)
                    .map(move |k| if k == f { 1.0 } else { 0.0 })
                    .chain(r.iter().map(|&x| squash(x) as f32))
            })
            .collect();

        let slot_weights = (0..n_slots)
            .map(|slot| {
                (0..n_fam)
                    .map(|f| {
                        layout.family_slots[f]
                            .iter()
                            .position(|&s| s == slot)
                            .map(|j| schema.families[f].features[j].margin_weight)
                    })
                    .collect()
            })
            .collect();

        let env_class_norm = resolved
            .env_classes
            .iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(j, &(lo, hi))| {
                        (env_bounds.normalise(j, lo), env_bounds.normalise(j, hi))
                    })
                    .collect()
            })
            .collect();
        let task_class_norm = resolved
            .task_classes
            .iter()
            .map(|(f, r)| {
                r.iter()
                    .enumerate()
                    .map(|(j, &(lo, hi))| {
                        let slot = layout.family_slots[*f][j];
                        (
                            task_bounds.normalise(slot, lo),
                            task_bounds.normalise(slot, hi),
                        )
                    })
                    .collect()
            })
            .collect();
        let skill_env_class: Vec<usize> = resolved.skills.iter().map(|s| s.env_class).collect();
        let skill_task_class: Vec<usize> = resolved.skills.iter().map(|s| s.task_class).collect();
        // Samples of one class are contiguous, `sample_count` per class, so positives are built in
        // time linear in the library.
        let positives = |skill_class: &[usize]| -> Vec<(u32, u32)> {
            let mut out = Vec::with_capacity(skill_class.len() * sample_count);
            for (s, &c) in skill_class.iter().enumerate() {
                for e in c * sample_count..(c + 1) * sample_count {
                    out.push((e as u32, s as u32));
                }
            }
            out
        };
        let n_skills = resolved.skills.len();

        let mut lib = SampleLibrary {
            env_dim,
            task_dim: layout.input_dim(),
            n_skills,
            env_input,
            task_input,
            env_pos: positives(&skill_env_class),
            task_pos: positives(&skill_task_class),
            n_env_classes: resolved.env_classes.len(),
            n_task_classes: resolved.task_classes.len(),
            env_class,
            task_class,
            task_family,
            env_bounds,
            task_bounds,
            env_margin_weights: schema.environment.iter().map(|f| f.margin_weight).collect(),
            env_categorical: schema
                .environment
                .iter()
                .map(|f| f.categories.is_some())
                .collect(),
            family_categorical: schema
                .families
                .iter()
                .map(|f| f.features.iter().map(|x| x.categories.is_some()).collect())
                .collect(),
            family_slots: layout.family_slots.clone(),
            env_class_norm,
            task_class_norm,
            task_class_family: resolved.task_classes.iter().map(|(f, _)| *f).collect(),
            slot_weights,
            family_margin_weight: schema.family_margin_weight,
            env_norm,
            task_norm,
            env_class_skills: class_skills(&skill_env_class, resolved.env_classes.len()),
            task_class_skills: class_skills(&skill_task_class, resolved.task_classes.len()),
            skill_env_class,
            skill_task_class,
            env_neighbours: Vec::new(),
            task_neighbours: Vec::new(),
            edge_fraction,
            task_faces: Vec::new(),
        };
        let family_weights: Vec<Vec<f64>> = (0..n_fam)
            .map(|f| {
                lib.family_slots[f]
                    .iter()
                    .map(|&slot| lib.slot_weights[slot][f].unwrap_or(0.0))
                    .collect()
            })
            .collect();
        lib.env_neighbours = neighbours(
            &lib.env_class_norm,
            |_, _| true,
            |_| (&lib.env_margin_weights[..], 0.0),
            RIVAL_REACH,
        );
        lib.task_neighbours = neighbours(
            &lib.task_class_norm,
            |a, b| lib.task_class_family[a] == lib.task_class_family[b],
            |a| {
                (
                    &family_weights[lib.task_class_family[a]][..],
                    lib.family_margin_weight,
                )
            },
            RIVAL_REACH,
        );
        lib.task_faces = shared_faces(&lib.task_class_norm, &lib.task_class_family);
        // a pair is scored by a skill of each class: faces of a class without skills give none
        let (faces, skills) = (&mut lib.task_faces, &lib.task_class_skills);
        faces.retain(|f| !skills[f.lower].is_empty() && !skills[f.upper].is_empty());
        lib
    }

    pub fn n_env(&self) -> usize {
        self.env_class.len()
    }

    /// Redraws every sample uniformly within its class (seeded): training that resamples each
    /// iteration sees the whole class boxes, not only `sample_count` fixed points per class.
    pub fn resample(&mut self, rng: &mut ChaCha8Rng) {
        let n_fam = self.family_slots.len();
        for i in 0..self.n_env() {
            let c = self.env_class[i];
            let x = draw_sample(rng, &self.env_class_norm[c], self.edge_fraction);
            for (j, x) in x.into_iter().enumerate() {
                self.env_norm[i][j] = x;
                self.env_input[i * self.env_dim + j] = squash(x) as f32;
            }
        }
        for i in 0..self.n_task() {
            let c = self.task_class[i];
            let fam = self.task_family[i];
            let x = draw_sample(rng, &self.task_class_norm[c], self.edge_fraction);
            for (&slot, x) in self.family_slots[fam].iter().zip(x) {
                self.task_norm[i][slot] = x;
                self.task_input[i * self.task_dim + n_fam + slot] = squash(x) as f32;
            }
        }
    }

    pub fn n_task(&self) -> usize {
        self.task_class.len()
    }

    /// Environment margin δ(e, e') = Σ k_j |p_j − p'_j| / Σ k_j on normalised features (SPEC §3.3).
    pub fn env_margin(&self, a: usize, b: usize) -> f64 {
        self.env_margin_of(&self.env_norm[a], &self.env_norm[b])
    }

    fn env_margin_of(&self, a: &[f64], b: &[f64]) -> f64 {
        weighted_distance(a, b, &self.env_margin_weights)
    }

    /// Task margin δ(t, t'): within a family Σ k_j|Δp_j| / (k_family + Σ k_j) (the reference's
    /// weights); across families the mismatch adds k_family and every feature only one family has
    /// counts as maximally different, so unrelated families are a full margin apart.
    pub fn task_margin(&self, a: usize, b: usize) -> f64 {
        self.task_margin_of(
            &self.task_norm[a],
            self.task_family[a],
            &self.task_norm[b],
            self.task_family[b],
        )
    }

    fn task_margin_of(&self, a: &[f64], fa: usize, b: &[f64], fb: usize) -> f64 {
        let mut num = if fa == fb {
            0.0
        } else {
            self.family_margin_weight
        };
        let mut den = self.family_margin_weight;
        for (slot, weights) in self.slot_weights.iter().enumerate() {
            match (weights[fa], weights[fb]) {
                (Some(ka), Some(kb)) => {
                    let k = ka.max(kb);
                    num += k * (a[slot] - b[slot]).abs();
                    den += k;
                }
                (Some(k), None) | (None, Some(k)) => {
                    num += k;
                    den += k;
                }
                (None, None) => {}
            }
        }
        if den > 0.0 {
            (num / den).min(1.0)
        } else {
            0.0
        }
    }

    /// A virtual environment point: a random sample's categorical features with every numeric
    /// feature drawn uniformly in the normalised bounds widened by [`VIRTUAL_SPAN`].
    fn virtual_env(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let mut p = self.env_norm[rng.random_range(0..self.n_env())].clone();
        for (j, x) in p.iter_mut().enumerate() {
            if !self.env_categorical[j] {
                *x = rng.random_range(-VIRTUAL_SPAN..1.0 + VIRTUAL_SPAN);
            }
        }
        p
    }

    /// A virtual task point next to task sample `t`: each numeric feature moved uniformly by up
    /// to [`LOCAL_SPAN`].
    fn local_task(&self, t: usize, rng: &mut ChaCha8Rng) -> VirtualTask {
        let fam = self.task_family[t];
        let mut p = self.task_norm[t].clone();
        for (j, &slot) in self.family_slots[fam].iter().enumerate() {
            if !self.family_categorical[fam][j] {
                p[slot] += rng.random_range(-LOCAL_SPAN..LOCAL_SPAN);
            }
        }
        (p, fam)
    }

    /// A virtual task point of a random family (see [`Self::virtual_env`]).
    fn virtual_task(&self, rng: &mut ChaCha8Rng) -> VirtualTask {
        let src = rng.random_range(0..self.n_task());
        let fam = self.task_family[src];
        let mut p = self.task_norm[src].clone();
        for (j, &slot) in self.family_slots[fam].iter().enumerate() {
            if !self.family_categorical[fam][j] {
                p[slot] = rng.random_range(-VIRTUAL_SPAN..1.0 + VIRTUAL_SPAN);
            }
        }
        (p, fam)
    }

    /// Margin of a virtual env point from a class: the weighted distance to the class box.
    fn env_class_margin(&self, p: &[f64], class: usize) -> f64 {
        let d: Vec<f64> = p
            .iter()
            .zip(&self.env_class_norm[class])
            .map(|(&x, &r)| box_distance(x, r))
            .collect();
        weighted_distance(&d, &vec![0.0; d.len()], &self.env_margin_weights)
    }

    /// Margin of a virtual task point from a class: the task margin to the nearest point of the
    /// class box (other families: a full margin).
    fn task_class_margin(&self, p: &[f64], family: usize, class: usize) -> f64 {
        if self.task_class_family[class] != family {
            return 1.0;
        }
        let mut near = p.to_vec();
        for (&slot, &(lo, hi)) in self.family_slots[family]
            .iter()
            .zip(&self.task_class_norm[class])
        {
            near[slot] = p[slot].clamp(lo, hi);
        }
        self.task_margin_of(p, family, &near, family)
    }

    fn task_input_of(&self, norm: &[f64], family: usize, out: &mut Vec<f32>) {
        let n_fam = self.family_slots.len();
        out.extend((0..n_fam).map(|k| if k == family { 1.0 } else { 0.0 }));
        out.extend(norm.iter().map(|&x| squash(x) as f32));
    }

    /// Draws one step's rows: `batch` of each of the eight [`KINDS`]. Soft samples (and so their
    /// margins) are redrawn at every call; a `virtual_fraction` of them are virtual points between
    /// and around the classes, so the score decays with the margin distance everywhere, not only
    /// at other classes' samples.
    pub fn step_batch(&self, batch: usize, soft: SoftSampling, rng: &mut ChaCha8Rng) -> StepBatch {
        let virtual_fraction = soft.virtual_fraction;
        #[derive(Clone, Copy)]
        enum Ent {
            Env(u32),
            Task(u32),
            Skill(u32),
            VirtualEnv(u32),
            VirtualTask(u32),
        }
        let n = self.n_skills as u32;
        let mut env = Used::new(self.n_env());
        let mut task = Used::new(self.n_task());
        let rows = 8 * batch;
        let mut ents: Vec<(Ent, Ent)> = Vec::with_capacity(rows);
        let mut rel_w = Vec::with_capacity(rows);
        let mut rel_d = Vec::with_capacity(rows);
        let mut soft_margin = Vec::with_capacity(2 * batch);
        let mut soft_virtual = Vec::with_capacity(2 * batch);
        let pool = (batch / VIRTUAL_POOL_DIVISOR).max(1);
        let (mut venv, mut vtask): (Vec<Vec<f64>>, Vec<VirtualTask>) = if virtual_fraction > 0.0 {
            (
                (0..pool).map(|_| self.virtual_env(rng)).collect(),
                (0..pool).map(|_| self.virtual_task(rng)).collect(),
            )
        } else {
            (Vec::new(), Vec::new())
        };
        let mut push = |h: Ent, w: u32, d: u32, t: Ent| {
            ents.push((h, t));
            rel_w.push(w);
            rel_d.push(d);
        };

        let env_pos: Vec<(u32, u32)> = (0..batch)
            .map(|_| self.env_pos[rng.random_range(0..self.env_pos.len())])
            .collect();
        let task_pos: Vec<(u32, u32)> = (0..batch)
            .map(|_| self.task_pos[rng.random_range(0..self.task_pos.len())])
            .collect();
        for &(e, s) in &env_pos {
            push(Ent::Env(e), s, s, Ent::Skill(s));
        }
        for &(t, s) in &task_pos {
            push(Ent::Task(t), n + s, n + s, Ent::Skill(s));
        }
        for &(e, s) in &env_pos {
            let class = self.skill_env_class[s as usize];
            let virt = !venv.is_empty() && rng.random_bool(virtual_fraction);
            soft_virtual.push(if virt { 1.0 } else { 0.0 });
            if virt {
                // A pool point inside the skill's class has δ = 0: its target is a positive's.
                let k = rng.random_range(0..venv.len());
                let mut delta = self.env_class_margin(&venv[k], class);
                if soft.neighbour_margin > 0.0
                    && delta > 0.0
                    && (0..self.n_env_classes)
                        .any(|c| c != class && self.env_class_margin(&venv[k], c) == 0.0)
                {
                    delta = delta.max(soft.neighbour_margin);
                }
                soft_margin.push(delta as f32);
                push(Ent::VirtualEnv(k as u32), s, s, Ent::Skill(s));
                continue;
            }
            // A library with a single class has no outside samples: the soft row degenerates to the
            // positive itself with δ = 0, which the ranking term ignores.
            let e2 = outside(&self.env_class, self.n_env_classes, class, rng).unwrap_or(e);
            soft_margin.push(match soft.margin {
                SoftMargin::Sample => self.env_margin(e as usize, e2 as usize),
                SoftMargin::Class => self.env_class_margin(&self.env_norm[e2 as usize], class),
            } as f32);
            push(Ent::Env(e2), s, s, Ent::Skill(s));
        }
        for &(t, s) in &task_pos {
            let class = self.skill_task_class[s as usize];
            let virt = !vtask.is_empty() && rng.random_bool(virtual_fraction);
            soft_virtual.push(if virt { 1.0 } else { 0.0 });
            if virt {
                // (no draw at all when the fraction is 0, so such runs repeat earlier ones exactly)
                let local = soft.local_fraction > 0.0 && rng.random_bool(soft.local_fraction);
                let k = if local {
                    vtask.push(self.local_task(t as usize, rng));
                    vtask.len() - 1
                } else {
                    rng.random_range(0..vtask.len())
                };
                let (p, fam) = &vtask[k];
                let mut delta = self.task_class_margin(p, *fam, class);
                if soft.neighbour_margin > 0.0
                    && delta > 0.0
                    && (0..self.n_task_classes)
                        .any(|c| c != class && self.task_class_margin(p, *fam, c) == 0.0)
                {
                    delta = delta.max(soft.neighbour_margin);
                }
                soft_margin.push(delta as f32);
                push(Ent::VirtualTask(k as u32), n + s, n + s, Ent::Skill(s));
                continue;
            }
            let t2 = outside(&self.task_class, self.n_task_classes, class, rng).unwrap_or(t);
            soft_margin.push(match soft.margin {
                SoftMargin::Sample => self.task_margin(t as usize, t2 as usize),
                SoftMargin::Class => self.task_class_margin(
                    &self.task_norm[t2 as usize],
                    self.task_family[t2 as usize],
                    class,
                ),
            } as f32);
            push(Ent::Task(t2), n + s, n + s, Ent::Skill(s));
        }
        for &(e, s) in &env_pos {
            push(Ent::Env(e), n + s, n + s, Ent::Skill(s));
        }
        for &(t, s) in &task_pos {
            push(Ent::Task(t), s, s, Ent::Skill(s));
        }
        // Entity-to-entity pairs are drawn among the step's positive samples, which are uniform over
        // all samples, so their encodings are reused. The reference fixes one random (w, d) skill
        // pair per ordered sample pair when the set is built (n(n−1) entries, quadratic in the
        // library); drawing the two skills afresh with each row has the same expected loss and needs
        // no table.
        for _ in 0..batch {
            let (i, j) = pair_among(&env_pos, self.n_env(), rng);
            let (ws, ds) = (rng.random_range(0..n), rng.random_range(0..n));
            push(Ent::Env(i), ws, ds, Ent::Env(j));
        }
        for _ in 0..batch {
            let (i, j) = pair_among(&task_pos, self.n_task(), rng);
            let (ws, ds) = (rng.random_range(0..n), rng.random_range(0..n));
            push(Ent::Task(i), n + ws, n + ds, Ent::Task(j));
        }

        // Rival rows: a positive's sample next to another class, scored by that class's skill.
        let mut rival_anchor = Vec::new();
        if soft.rivals {
            for (k, &(e, s)) in env_pos.iter().enumerate() {
                let p = &self.env_norm[e as usize];
                let classes = &self.env_neighbours[self.skill_env_class[s as usize]];
                let near = nearest(classes, rng, |c| self.env_class_margin(p, c));
                if let Some((c, _)) = near {
                    let skills = &self.env_class_skills[c];
                    let b = skills[rng.random_range(0..skills.len())];
                    push(Ent::Env(e), b, b, Ent::Skill(b));
                    rival_anchor.push(k as u32);
                }
            }
            for (k, &(t, s)) in task_pos.iter().enumerate() {
                let (p, fam) = (&self.task_norm[t as usize], self.task_family[t as usize]);
                let classes = &self.task_neighbours[self.skill_task_class[s as usize]];
                let near = nearest(classes, rng, |c| self.task_class_margin(p, fam, c));
                if let Some((c, _)) = near {
                    let skills = &self.task_class_skills[c];
                    let b = skills[rng.random_range(0..skills.len())];
                    push(Ent::Task(t), n + b, n + b, Ent::Skill(b));
                    rival_anchor.push((batch + k) as u32);
                }
            }
        }

        // Mirror pairs: two virtual task points at the same distance on either side of a shared
        // face (the same fraction of each class's width), each scored by a skill of either class.
        let (mut mirror, mut twin) = (Vec::new(), Vec::new());
        if soft.mirrors && !self.task_faces.is_empty() {
            let mut row = (8 * batch + rival_anchor.len()) as u32;
            for _ in 0..(batch / MIRROR_PAIRS_DIVISOR).max(1) {
                let f = &self.task_faces[rng.random_range(0..self.task_faces.len())];
                let (lo_box, hi_box) = (
                    &self.task_class_norm[f.lower],
                    &self.task_class_norm[f.upper],
                );
                let mut p = vec![0.0; self.task_norm[0].len()];
                for (m, &slot) in self.family_slots[f.family].iter().enumerate() {
                    if m != f.feature {
                        let r = (lo_box[m].0.max(hi_box[m].0), lo_box[m].1.min(hi_box[m].1));
                        p[slot] = draw(rng, r);
                    }
                }
                let slot = self.family_slots[f.family][f.feature];
                let face = lo_box[f.feature].1;
                let u = rng.random_range(0.0..=EDGE_BAND);
                let mut above = p.clone();
                p[slot] = face - u * (face - lo_box[f.feature].0);
                above[slot] = face + u * (hi_box[f.feature].1 - face);
                let lows = &self.task_class_skills[f.lower];
                let sa = lows[rng.random_range(0..lows.len())];
                let highs: Vec<u32> = self.task_class_skills[f.upper]
                    .iter()
                    .copied()
                    .filter(|&b| {
                        self.skill_env_class[b as usize] == self.skill_env_class[sa as usize]
                    })
                    .collect();
                let highs = if highs.is_empty() {
                    self.task_class_skills[f.upper].clone()
                } else {
                    highs
                };
                let sb = highs[rng.random_range(0..highs.len())];
                let k = vtask.len() as u32;
                vtask.push((p, f.family));
                vtask.push((above, f.family));
                for (pt, sk) in [(k, sa), (k, sb), (k + 1, sa), (k + 1, sb)] {
                    push(Ent::VirtualTask(pt), n + sk, n + sk, Ent::Skill(sk));
                }
                mirror.push(row);
                row += 4;
                let class = self.skill_env_class[sa as usize];
                if soft.twins && self.skill_env_class[sb as usize] == class {
                    let k = venv.len() as u32;
                    venv.push(draw_sample(
                        rng,
                        &self.env_class_norm[class],
                        self.edge_fraction,
                    ));
                    for sk in [sa, sb] {
                        push(Ent::VirtualEnv(k), sk, sk, Ent::Skill(sk));
                    }
                    twin.push(row);
                    row += 2;
                }
            }
        }

        // Rows of the real samples in first-use order, then the virtual ones.
        let ids: Vec<((u8, u32), (u8, u32))> = ents
            .iter()
            .map(|&(h, t)| {
                let mut id = |e: Ent| match e {
                    Ent::Env(i) => (0u8, env.row(i)),
                    Ent::VirtualEnv(i) => (1, i),
                    Ent::Task(i) => (2, task.row(i)),
                    Ent::VirtualTask(i) => (3, i),
                    Ent::Skill(i) => (4, i),
                };
                (id(h), id(t))
            })
            .collect();
        let env_used = env.finish();
        let task_used = task.finish();
        let offsets = {
            let ne = env_used.len() as u32;
            let nt = task_used.len() as u32;
            let (n_venv, n_vtask) = (venv.len() as u32, vtask.len() as u32);
            [
                0,
                ne,
                ne + n_venv,
                ne + n_venv + nt,
                ne + n_venv + nt + n_vtask,
            ]
        };
        let place = |(kind, i): (u8, u32)| offsets[kind as usize] + i;
        let gather = |src: &[f32], dim: usize, rows: &[u32], extra: Vec<f32>| {
            let mut v = Vec::with_capacity(rows.len() * dim + extra.len());
            for &r in rows {
                v.extend_from_slice(&src[r as usize * dim..(r as usize + 1) * dim]);
            }
            v.extend(extra);
            v
        };
        StepBatch {
            batch,
            head: ids.iter().map(|&(h, _)| place(h)).collect(),
            tail: ids.iter().map(|&(_, t)| place(t)).collect(),
            env_inputs: gather(
                &self.env_input,
                self.env_dim,
                &env_used,
                venv.iter().flatten().map(|&x| squash(x) as f32).collect(),
            ),
            task_inputs: gather(&self.task_input, self.task_dim, &task_used, {
                let mut v = Vec::new();
                for (p, fam) in &vtask {
                    self.task_input_of(p, *fam, &mut v);
                }
                v
            }),
            virtual_env: venv.len(),
            virtual_task: vtask.len(),
            env_used,
            task_used,
            rel_w,
            rel_d,
            soft_margin,
            soft_virtual,
            rival_anchor,
            mirror,
            twin,
        }
    }
}

/// The faces two task classes of one family share ([`TaskFace`]).
fn shared_faces(boxes: &[Vec<(f64, f64)>], family: &[usize]) -> Vec<TaskFace> {
    let mut faces = Vec::new();
    for (a, ba) in boxes.iter().enumerate() {
        for (b, bb) in boxes.iter().enumerate() {
            if a == b || family[a] != family[b] {
                continue;
            }
            for k in 0..ba.len() {
                let touch = ba[k].1 > ba[k].0 && bb[k].1 > bb[k].0 && ba[k].1 == bb[k].0;
                // a range of positive length in common, or one fixed value (a corner or an
                // edge where two boxes merely meet is no face)
                let overlap = (0..ba.len()).filter(|&m| m != k).all(|m| {
                    let (lo, hi) = (ba[m].0.max(bb[m].0), ba[m].1.min(bb[m].1));
                    lo < hi || (ba[m].0 == ba[m].1 && ba[m] == bb[m])
                });
                if touch && overlap {
                    faces.push(TaskFace {
                        family: family[a],
                        lower: a,
                        upper: b,
                        feature: k,
                    });
                }
            }
        }
    }
    faces
}

/// The class among `candidates` nearest a sample by `margin`, if one is nearer than
/// [`RIVAL_REACH`] without containing it (a class that contains the sample may select it too);
/// among [`MAX_RIVAL_CANDIDATES`] random ones when there are more.
fn nearest(
    candidates: &[usize],
    rng: &mut ChaCha8Rng,
    margin: impl Fn(usize) -> f64,
) -> Option<(usize, f64)> {
    let within = |c: usize| Some((c, margin(c))).filter(|&(_, d)| d > 0.0 && d < RIVAL_REACH);
    let closer = |a: Option<(usize, f64)>, b: Option<(usize, f64)>| match (a, b) {
        (Some(x), Some(y)) if y.1 < x.1 => Some(y),
        (None, y) => y,
        (x, _) => x,
    };
    if candidates.len() <= MAX_RIVAL_CANDIDATES {
        candidates.iter().map(|&c| within(c)).fold(None, closer)
    } else {
        (0..MAX_RIVAL_CANDIDATES)
            .map(|_| within(candidates[rng.random_range(0..candidates.len())]))
            .fold(None, closer)
    }
}

/// Distance of `x` from the interval `[lo, hi]` (0 inside).
fn box_distance(x: f64, (lo, hi): (f64, f64)) -> f64 {
    (lo - x).max(x - hi).max(0.0)
}

fn weighted_distance(a: &[f64], b: &[f64], k: &[f64]) -> f64 {
    let den: f64 = k.iter().sum();
    if den <= 0.0 {
        return 0.0;
    }
    a.iter()
        .zip(b)
        .zip(k)
        .map(|((x, y), w)| w * (x - y).abs())
        .sum::<f64>()
        / den
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::library::tests::shipped;
    use rand::SeedableRng;

    fn paper_samples(count: usize) -> SampleLibrary {
        let lib = shipped();
        SampleLibrary::build(
            &lib.schema,
            &lib.resolve().unwrap(),
            count,
            0.0,
            &mut ChaCha8Rng::seed_from_u64(7),
        )
    }

    #[test]
    fn sample_counts_per_kind_follow_the_library() {
        let s = paper_samples(50);
        assert_eq!(s.n_env(), 2 * 50);
        assert_eq!(s.n_task(), 16 * 50);
        // each env class is shared by 16 skills; each task class by 2 skills
        assert_eq!(s.env_pos.len(), 32 * 50);
        assert_eq!(s.task_pos.len(), 32 * 50);
        assert_eq!(s.env_dim, 2);
        assert_eq!(s.task_dim, 9);
        let b = s.step_batch(
            64,
            SoftSampling {
                virtual_fraction: 0.5,
                margin: SoftMargin::Class,
                local_fraction: 0.5,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        assert_eq!(b.head.len(), 8 * 64);
        assert_eq!(b.soft_margin.len(), 2 * 64);
        assert!(b.distinct_entities() <= 900);
    }

    #[test]
    fn samples_stay_inside_their_class_ranges() {
        let lib = shipped();
        let resolved = lib.resolve().unwrap();
        let s = paper_samples(20);
        for (i, &c) in s.task_class.iter().enumerate() {
            let (fam, ranges) = &resolved.task_classes[c];
            let slots = &lib.schema.task_layout().family_slots[*fam];
            for (j, &(lo, hi)) in ranges.iter().enumerate() {
                let x = s.task_norm[i][slots[j]];
                let (a, b) = (
                    s.task_bounds.normalise(slots[j], lo),
                    s.task_bounds.normalise(slots[j], hi),
                );
                assert!(x >= a - 1e-9 && x <= b + 1e-9);
            }
        }
        assert!(s.env_input.iter().all(|&x| (0.0..=1.0).contains(&x)));
    }

    #[test]
    fn env_margin_weights_boundary_095_and_length_005() {
        let s = paper_samples(5);
        // samples 0..5 are the fixed class, 5..10 periodic
        let (a, b) = (0, 5);
        let expected = 0.95 * (s.env_norm[a][0] - s.env_norm[b][0]).abs() / 1.0
            + 0.05 * (s.env_norm[a][1] - s.env_norm[b][1]).abs();
        assert!((s.env_margin(a, b) - expected).abs() < 1e-12);
        assert!(s.env_margin(a, b) > 0.94);
    }

    #[test]
    fn task_margin_uses_the_library_weights_within_a_family() {
        let s = paper_samples(5);
        // floc_1 (d_ref 0.4, r_perc 2) vs floc_4 (d_ref 0.8, r_perc 3): slots d_ref = 2, r_perc = 3
        let (a, b) = (0, 3 * 5);
        let dd = (s.task_norm[a][2] - s.task_norm[b][2]).abs();
        let dr = (s.task_norm[a][3] - s.task_norm[b][3]).abs();
        // shipped weights (paper §V-B): d_ref 1, r_perc 3, velocities 0, family mismatch 0
        let expected = (1.0 * dd + 3.0 * dr) / 4.0;
        assert!((s.task_margin(a, b) - expected).abs() < 1e-12);
        assert_eq!(s.task_margin(a, a), 0.0);
        // across families every feature differs: a full margin
        assert!((s.task_margin(0, 8 * 5) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn soft_samples_come_from_outside_the_positive_class() {
        let s = paper_samples(10);
        let b = s.step_batch(
            200,
            SoftSampling {
                virtual_fraction: 0.0,
                margin: SoftMargin::Sample,
                local_fraction: 0.0,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut ChaCha8Rng::seed_from_u64(3),
        );
        let ne = b.env_used.len() as u32;
        let task_soft_rows = 3 * 200..4 * 200;
        for r in task_soft_rows {
            let sample = b.task_used[(b.head[r] - ne) as usize] as usize;
            let skill = (b.tail[r] - ne - b.task_used.len() as u32) as usize;
            assert_ne!(s.task_class[sample], s.skill_task_class[skill]);
        }
        assert!(b.soft_margin.iter().all(|&m| m > 0.0 && m <= 1.0));
    }

    #[test]
    fn resampling_keeps_every_sample_inside_its_class() {
        let mut s = paper_samples(10);
        let before = s.task_input.clone();
        s.resample(&mut ChaCha8Rng::seed_from_u64(4));
        assert_ne!(before, s.task_input);
        for i in 0..s.n_task() {
            let c = s.task_class[i];
            let fam = s.task_family[i];
            for (j, &slot) in s.family_slots[fam].iter().enumerate() {
                let (lo, hi) = s.task_class_norm[c][j];
                let x = s.task_norm[i][slot];
                assert!(x >= lo - 1e-12 && x <= hi + 1e-12);
                let input = s.task_input[i * s.task_dim + s.family_slots.len() + slot];
                assert!((input as f64 - squash(x)).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn batches_are_reproducible_by_seed() {
        let s = paper_samples(10);
        let a = s.step_batch(
            32,
            SoftSampling {
                virtual_fraction: 0.5,
                margin: SoftMargin::Class,
                local_fraction: 0.5,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut ChaCha8Rng::seed_from_u64(9),
        );
        let b = s.step_batch(
            32,
            SoftSampling {
                virtual_fraction: 0.5,
                margin: SoftMargin::Class,
                local_fraction: 0.5,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut ChaCha8Rng::seed_from_u64(9),
        );
        assert_eq!(a.head, b.head);
        assert_eq!(a.soft_margin, b.soft_margin);
    }

    #[test]
    fn local_virtual_points_stay_next_to_their_sample_in_its_family() {
        let s = paper_samples(10);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for t in (0..s.n_task()).step_by(7) {
            let (p, fam) = s.local_task(t, &mut rng);
            assert_eq!(fam, s.task_family[t]);
            for (slot, (&x, &x0)) in p.iter().zip(&s.task_norm[t]).enumerate() {
                if s.family_slots[fam].contains(&slot) {
                    assert!((x - x0).abs() <= LOCAL_SPAN, "slot {slot}: {x0} -> {x}");
                } else {
                    assert_eq!(x, x0);
                }
            }
        }
        // every virtual task row local: the margins are those of points next to the positives,
        // so most lie inside their own class (δ = 0) and none is a full margin away
        let b = s.step_batch(
            64,
            SoftSampling {
                virtual_fraction: 1.0,
                margin: SoftMargin::Class,
                local_fraction: 1.0,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            },
            &mut rng,
        );
        let task_soft = &b.soft_margin[64..];
        assert!(task_soft.iter().all(|&m| m < 0.5), "{task_soft:?}");
        assert!(task_soft.iter().filter(|&&m| m == 0.0).count() > 10);
    }

    fn face_samples() -> SampleLibrary {
        let lib = shipped();
        SampleLibrary::build(
            &lib.schema,
            &lib.resolve().unwrap(),
            50,
            1.0,
            &mut ChaCha8Rng::seed_from_u64(7),
        )
    }

    #[test]
    fn face_samples_lie_inside_their_class_with_one_feature_next_to_a_face() {
        let s = face_samples();
        let near_face = |x: &[f64], ranges: &[(f64, f64)]| {
            x.iter().zip(ranges).any(|(&v, &(lo, hi))| {
                hi > lo && (v - lo).min(hi - v) <= EDGE_BAND * (hi - lo) + 1e-12
            })
        };
        let inside = |x: &[f64], ranges: &[(f64, f64)]| {
            x.iter()
                .zip(ranges)
                .all(|(&v, &(lo, hi))| v >= lo - 1e-12 && v <= hi + 1e-12)
        };
        for i in 0..s.n_env() {
            let box_ = &s.env_class_norm[s.env_class[i]];
            assert!(inside(&s.env_norm[i], box_) && near_face(&s.env_norm[i], box_));
        }
        for i in 0..s.n_task() {
            let fam = s.task_family[i];
            let x: Vec<f64> = s.family_slots[fam]
                .iter()
                .map(|&slot| s.task_norm[i][slot])
                .collect();
            let box_ = &s.task_class_norm[s.task_class[i]];
            assert!(inside(&x, box_) && near_face(&x, box_), "sample {i}: {x:?}");
        }
        // uniform draws (fraction 0) are the reference's: most lie away from every face
        let uniform = paper_samples(50);
        let away = (0..uniform.n_task())
            .filter(|&i| {
                let fam = uniform.task_family[i];
                let x: Vec<f64> = uniform.family_slots[fam]
                    .iter()
                    .map(|&slot| uniform.task_norm[i][slot])
                    .collect();
                !near_face(&x, &uniform.task_class_norm[uniform.task_class[i]])
            })
            .count();
        assert!(away > uniform.n_task() / 4, "{away}");
    }

    #[test]
    fn flocking_classes_that_share_an_r_perc_edge_are_neighbours_and_no_others() {
        // task classes in library order: floc_1..floc_8, adve_1..adve_8; floc_1 [0.35, 0.45] ×
        // r_perc [1.5, 2.5] touches floc_3 (same d_ref, r_perc [2.5, 3.5]); floc_2 is 0.3 m of
        // d_ref away (δ = 1 · 0.6 / 4 = 0.15 > RIVAL_REACH)
        let s = face_samples();
        let want: Vec<Vec<usize>> = vec![
            vec![2],
            vec![3],
            vec![0, 4],
            vec![1, 5],
            vec![2, 6],
            vec![3, 7],
            vec![4],
            vec![5],
        ];
        assert_eq!(&s.task_neighbours[..8], &want[..]);
        assert!(s.task_neighbours[8..].iter().all(Vec::is_empty));
        assert!(s.env_neighbours.iter().all(Vec::is_empty));
    }

    #[test]
    fn shared_faces_are_touching_ranges_in_one_feature_with_the_others_overlapping() {
        let boxes = vec![
            vec![(0.0, 0.5), (0.0, 1.0)], // 0
            vec![(0.5, 1.0), (0.2, 0.8)], // 1: above 0 in feature 0
            vec![(0.5, 1.0), (1.0, 1.5)], // 2: meets 0 at a corner only
            vec![(0.6, 1.0), (0.0, 1.0)], // 3: a gap from 0; below 2 in feature 1
            vec![(0.5, 1.0), (0.0, 1.0)], // 4: another family
            vec![(0.5, 0.5), (0.0, 1.0)], // 5: a single value in feature 0 has no face there
            vec![(0.0, 0.5), (0.3, 0.3)], // 6: family 2, feature 1 fixed at 0.3
            vec![(0.5, 1.0), (0.3, 0.3)], // 7: above 6 in feature 0, the same fixed value
        ];
        let family = [0, 0, 0, 0, 1, 0, 2, 2];
        let faces: Vec<(usize, usize, usize)> = shared_faces(&boxes, &family)
            .iter()
            .map(|f| (f.lower, f.upper, f.feature))
            .collect();
        assert_eq!(faces, vec![(0, 1, 0), (3, 2, 1), (6, 7, 0)]);
    }

    /// Every soft sample a virtual point with its class margin; no rival, mirror or twin rows.
    fn face_sampling() -> SoftSampling {
        SoftSampling {
            virtual_fraction: 1.0,
            margin: SoftMargin::Class,
            local_fraction: 0.0,
            neighbour_margin: 0.0,
            rivals: false,
            mirrors: false,
            twins: false,
        }
    }

    #[test]
    fn mirror_pairs_lie_on_either_side_of_a_shared_face_at_the_same_fraction_of_each_class() {
        let s = face_samples();
        // the flocking classes of the paper library meet at six r_perc faces (r_perc is feature 3)
        assert_eq!(s.task_faces.len(), 6);
        assert!(s.task_faces.iter().all(|f| f.feature == 3));
        for f in &s.task_faces {
            let (lo, hi) = (&s.task_class_norm[f.lower], &s.task_class_norm[f.upper]);
            assert_eq!(lo[f.feature].1, hi[f.feature].0);
        }
        let soft = SoftSampling {
            mirrors: true,
            ..face_sampling()
        };
        let batch = 256;
        let b = s.step_batch(batch, soft, &mut ChaCha8Rng::seed_from_u64(4));
        assert_eq!(b.mirror.len(), batch / MIRROR_PAIRS_DIVISOR);
        assert_eq!(b.head.len(), 8 * batch + 4 * b.mirror.len());
        let n = s.n_skills as u32;
        let first_virtual_task = (b.env_used.len() + b.virtual_env + b.task_used.len()) as u32;
        let task_from = (b.env_used.len() + b.virtual_env) as usize;
        let n_fam = s.family_slots.len();
        let point = |head: u32| -> Vec<f64> {
            let row = head as usize - task_from;
            b.task_inputs[row * s.task_dim + n_fam..(row + 1) * s.task_dim]
                .iter()
                .map(|&x| x as f64)
                .collect()
        };
        for &r in &b.mirror {
            let r = r as usize;
            assert!(b.head[r..r + 4].iter().all(|&h| h >= first_virtual_task));
            assert_eq!(
                b.head[r],
                b.head[r + 1],
                "one point below the face, two skills"
            );
            assert_eq!(
                b.head[r + 2],
                b.head[r + 3],
                "one point above the face, two skills"
            );
            assert_eq!(
                (b.rel_w[r], b.rel_w[r + 1]),
                (b.rel_w[r + 2], b.rel_w[r + 3])
            );
            let (a, c) = (b.rel_w[r] - n, b.rel_w[r + 1] - n);
            let (ca, cc) = (
                s.skill_task_class[a as usize],
                s.skill_task_class[c as usize],
            );
            let f = s
                .task_faces
                .iter()
                .find(|f| f.lower == ca && f.upper == cc)
                .expect("the two skills' classes share a face");
            assert_eq!(s.skill_env_class[a as usize], s.skill_env_class[c as usize]);
            let slot = s.family_slots[f.family][f.feature];
            let (below, above) = (point(b.head[r]), point(b.head[r + 2]));
            assert!(
                s.task_class_margin(&below, f.family, ca) < 1e-6,
                "below is in the lower class"
            );
            assert!(
                s.task_class_margin(&above, f.family, cc) < 1e-6,
                "above is in the upper class"
            );
            let (lo, hi) = (
                &s.task_class_norm[ca][f.feature],
                &s.task_class_norm[cc][f.feature],
            );
            let face = lo.1;
            let (u_below, u_above) = (
                (face - below[slot]) / (lo.1 - lo.0),
                (above[slot] - face) / (hi.1 - hi.0),
            );
            assert!((u_below - u_above).abs() < 1e-5 && u_below <= EDGE_BAND + 1e-6);
            for (j, (x, y)) in below.iter().zip(&above).enumerate() {
                if j != slot {
                    assert_eq!(x, y, "the pair differs in the face's feature only");
                }
            }
        }
    }

    #[test]
    fn twin_rows_score_one_env_point_of_a_mirror_pairs_shared_class_by_both_skills() {
        let s = face_samples();
        let soft = SoftSampling {
            mirrors: true,
            twins: true,
            ..face_sampling()
        };
        let batch = 256;
        let b = s.step_batch(batch, soft, &mut ChaCha8Rng::seed_from_u64(4));
        // every mirror pair of the paper library has two skills of one environment class
        assert_eq!(b.twin.len(), b.mirror.len());
        assert_eq!(
            b.head.len(),
            8 * batch + 4 * b.mirror.len() + 2 * b.twin.len()
        );
        let n = s.n_skills as u32;
        let (first_virtual, end_virtual) = (b.env_used.len(), b.env_used.len() + b.virtual_env);
        for (&m, &t) in b.mirror.iter().zip(&b.twin) {
            let (m, t) = (m as usize, t as usize);
            assert_eq!(t, m + 4, "a pair's twin rows follow its mirror rows");
            assert_eq!(b.head[t], b.head[t + 1], "one env point, two skills");
            let h = b.head[t] as usize;
            assert!(
                (first_virtual..end_virtual).contains(&h),
                "a virtual env point"
            );
            let (a, c) = (b.rel_w[t], b.rel_w[t + 1]);
            assert!(a < n && c < n, "env relations");
            assert_eq!((b.rel_d[t], b.rel_d[t + 1]), (a, c));
            assert_eq!((b.tail[t], b.tail[t + 1]), (b.tail[m], b.tail[m + 1]));
            assert_eq!((a + n, c + n), (b.rel_w[m], b.rel_w[m + 1]));
            let class = s.skill_env_class[a as usize];
            assert_eq!(class, s.skill_env_class[c as usize]);
            let point: Vec<f64> = b.env_inputs[h * s.env_dim..(h + 1) * s.env_dim]
                .iter()
                .map(|&x| x as f64)
                .collect();
            assert!(
                s.env_class_margin(&point, class) < 1e-6,
                "the point lies in the shared class"
            );
        }
        // without the twin loss no twin rows are drawn
        let b = s.step_batch(
            batch,
            SoftSampling {
                twins: false,
                ..soft
            },
            &mut ChaCha8Rng::seed_from_u64(4),
        );
        assert!(b.twin.is_empty());
        assert_eq!(b.head.len(), 8 * batch + 4 * b.mirror.len());
    }

    #[test]
    fn rival_rows_score_a_positive_next_to_another_class_with_that_classs_skill() {
        let s = face_samples();
        let soft = SoftSampling {
            rivals: true,
            ..face_sampling()
        };
        let batch = 256;
        let b = s.step_batch(batch, soft, &mut ChaCha8Rng::seed_from_u64(3));
        assert!(b.rival_anchor.len() > 20, "{}", b.rival_anchor.len());
        assert_eq!(b.head.len(), 8 * batch + b.rival_anchor.len());
        let n = s.n_skills as u32;
        let task_from = (b.env_used.len() + b.virtual_env) as u32;
        for (k, &a) in b.rival_anchor.iter().enumerate() {
            let (r, a) = (8 * batch + k, a as usize);
            // env positives have no neighbour class in the paper library
            assert!((batch..2 * batch).contains(&a), "anchor {a}");
            assert_eq!(
                b.head[r], b.head[a],
                "the rival scores the positive's own sample"
            );
            let (own, rival) = (b.rel_w[a] - n, b.rel_w[r] - n);
            let sample = b.task_used[(b.head[a] - task_from) as usize] as usize;
            let own_class = s.skill_task_class[own as usize];
            let rival_class = s.skill_task_class[rival as usize];
            assert_eq!(s.task_class[sample], own_class);
            assert!(s.task_neighbours[own_class].contains(&rival_class));
            let d = s.task_class_margin(&s.task_norm[sample], s.task_family[sample], rival_class);
            assert!(d > 0.0 && d < RIVAL_REACH, "δ {d}");
        }
        let none = s.step_batch(
            batch,
            SoftSampling {
                rivals: false,
                mirrors: false,
                twins: false,
                ..soft
            },
            &mut ChaCha8Rng::seed_from_u64(3),
        );
        assert!(none.rival_anchor.is_empty() && none.head.len() == 8 * batch);
    }
}
