//! Training the skill graph (SPEC §3.4): the loss presets (reference, paper, calibrated), AdamW,
//! seeded batches, per-step encoding of distinct samples, the hand-written step of
//! [`crate::step`], a quality stop rule, and warm starts from an active model.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skillgraph_nn::optim::Adam;

use crate::encoder::{init_layers, EncoderConfig};
use crate::library::Library;
use crate::model::{GraphModel, ModelParts};
use crate::samples::{SampleLibrary, SoftMargin, SoftSampling, DEFAULT_SAMPLE_COUNT};
use crate::schema::Bounds;
use crate::step::{loss_and_grad, LossSpec, Params, Workspace};
use crate::transh::Tables;
use crate::GraphError;

/// Loss weights. The default is the reference's 1.5·ranking + 1.5·score + 0.5·(entity terms +
/// orth) (SPEC §3.4) with the select hinge off; the `calibrated` preset adds the hinge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LossWeights {
    pub ranking: f64,
    pub score: f64,
    pub regular: f64,
    /// Weight of the select hinge (0 in models stored before it existed).
    #[serde(default)]
    pub select: f64,
    /// Weight of the rival hinge ReLU(S_rival − S_pos + RIVAL_MARGIN)² (0: no rival rows; 0 in
    /// models stored before it existed).
    #[serde(default)]
    pub rival: f64,
    /// Weight of the mirror loss (D(below) + D(above))², D the difference of two skills' task
    /// scores at points mirrored across a face their classes share (0: no mirror pairs; 0 in
    /// models stored before it existed).
    #[serde(default)]
    pub mirror: f64,
    /// Weight of the twin loss (S_e,lower − S_e,upper)²: a mirror pair's two skills, where they
    /// share an environment class, scored at an env point of it (0: no twin rows; 0 in models
    /// stored before it existed).
    #[serde(default)]
    pub twin: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights {
            ranking: 1.5,
            score: 1.5,
            regular: 0.5,
            select: 0.0,
            rival: 0.0,
            mirror: 0.0,
            twin: 0.0,
        }
    }
}

/// Iterations of a cold run (× 10 steps of batch 256). The reference runs 500 at 3e-4; at
/// [`DEFAULT_LEARNING_RATE`] with the cosine decay 200 reach the same quality (docs/decisions.md).
pub const DEFAULT_ITERATIONS: usize = 200;
/// Initial AdamW learning rate (the reference: 3e-4, constant).
pub const DEFAULT_LEARNING_RATE: f64 = 1e-3;
/// The cosine decay ends at this fraction of the initial rate. With the face samples and the
/// rival hinge, 0.02 selected 98.3–99.3 % of in-class points over five seeds, against 97.3–98.7 %
/// at 0.1, the earlier default (docs/decisions.md, "The select hinge").
pub const DEFAULT_FINAL_LR_FRACTION: f64 = 0.02;

/// The select hinge pushes the score of every in-class row (positives, virtual points inside
/// their skill's class) to at least this: a query is selected at S_e·S_t > α_high = 0.95, and
/// with each factor at 0.995 the product keeps a margin of 0.04 for what the fit misses between
/// the samples.
pub const SELECT_TARGET: f64 = 0.995;
/// Weight of the select hinge in the `calibrated` preset, measured on the paper library (200
/// iterations, 64 in-class points per skill): 0 → 72.8 % of in-class points selected, 20 → 95.6 %,
/// 60 → 98.5 %; from 40 on the blend at d_ref 0.6 turns into a refine after a retrain with an
/// extreme skill (tests/paper_library.rs), the calibration between classes giving way
/// (docs/decisions.md, "The select hinge"). With the mirror and twin losses it is 45: they pull
/// the scores next to a shared face and in the corners of a class a little below α_high (at 30
/// with twin 300, 17–38 level misses at seeds 1 and 228), and 45 lifts them back without the
/// refine at d_ref 0.6.
pub const CALIBRATED_SELECT_WEIGHT: f64 = 45.0;
/// The rival hinge asks a positive's own score to exceed the score of a nearby other class's
/// skill by this much (docs/decisions.md, "The select hinge").
pub const RIVAL_MARGIN: f64 = 0.005;
/// Weight of the rival hinge in the `calibrated` preset (docs/decisions.md, "The select hinge").
pub const CALIBRATED_RIVAL_WEIGHT: f64 = 5.0;
/// Weight of the mirror loss in the `calibrated` preset. Two skills' task scores differ by a
/// shallow ramp across the face their classes share (the calibration fits both to ≈ 1 there), so
/// the ramp's zero, where the answer switches, wandered up to 4 % of a class width off the face;
/// the mirror loss asks the ramp to be odd about the face. 10 with select 30, and 30 with the twin
/// loss and select 45; at 100 most points next to a face fall below α_high (docs/decisions.md,
/// "Mirror pairs across shared faces").
pub const CALIBRATED_MIRROR_WEIGHT: f64 = 30.0;
/// Weight of the twin loss in the `calibrated` preset. Two skills of one environment class whose
/// task classes share a face scored that class's env points up to 0.0014 apart, more than their
/// task scores differ within 1 % of a class width of the face, so the env score decided such
/// points. Measured over five seeds × three sets of 2 048 in-class points (mirror 30, select 45):
/// 24 misses in all, against 106 without the twin loss and its weights (mirror 10, select 30);
/// at 10 000 the env scores collapse (docs/decisions.md, "Twin pairs: one env score per
/// environment class").
pub const CALIBRATED_TWIN_WEIGHT: f64 = 300.0;
/// Share of entity samples drawn next to a class face in the `calibrated` preset: all of them
/// (one feature within `samples::EDGE_BAND` of a face, the others uniform), so the class edges,
/// where two classes meet, are as well covered as the interior.
pub const CALIBRATED_EDGE_SAMPLE_FRACTION: f64 = 1.0;
/// The encoders' first layers learn at this multiple of the learning rate. Adam moves a weight
/// by about the learning rate per step, so over a 2 000-step run a first-layer weight changes by
/// ~2 at 1e-3: too little for a score that turns from one skill to the next within a few percent
/// of a class width (docs/decisions.md, "The select hinge").
pub const DEFAULT_FIRST_LAYER_LR_SCALE: f64 = 20.0;

fn one() -> f64 {
    1.0
}

/// The stop rule: every `check_every` iterations from `min_iterations` on, the model is measured
/// on its in-class points ([`crate::quality`]) and training stops once every one is answered
/// `select` with its skill at S ≥ α_high + [`EARLY_STOP_MARGIN`] (quality holds, with room).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EarlyStop {
    pub check_every: usize,
    pub min_iterations: usize,
}

impl Default for EarlyStop {
    fn default() -> Self {
        EarlyStop {
            check_every: 5,
            min_iterations: 10,
        }
    }
}

/// Most iterations of a warm start ([`TrainConfig::warm`]); one that has not met its bar
/// ([`crate::model::Quality::holds_against`]) by then is given up for a cold run.
pub const WARM_MAX_ITERATIONS: usize = 60;
/// Iterations at the start of a warm run that fit only the new skills (the encoders and the
/// other skills frozen, at the cold run's initial learning rate): a new skill starts from the
/// reference initialisation far from its class, and while it does its loss would pull the shared
/// encoders away from every other skill.
pub const WARM_NEW_SKILL_ITERATIONS: usize = 20;
/// The joint part of a warm run trains everything at this fraction of the cold run's initial
/// learning rate (1e-5 by default). A warm run's optimiser starts with empty moments, so its first
/// joint steps move every encoder weight by about the learning rate in one direction: measured
/// after an upload to the paper library, at 1e-4 the in-class points selected fell from 710 to 0
/// of 759 in the first joint iteration (recovering to 584 by the 60th), at 1e-5 to 648, back
/// above the starting model's fraction within 9 iterations. (Those runs shared one Adam step
/// count across parameters, which made the encoders' first joint steps 1.4–2.8 times the rate;
/// with per-parameter counts the first iteration falls from 698 to 661 of 736 old-skill points
/// and the bar is met after 4 joint iterations, docs/decisions.md.)
pub const WARM_LEARNING_RATE_FRACTION: f64 = 0.01;

/// Score margin above α_high that every in-class point needs before training may stop early.
pub const EARLY_STOP_MARGIN: f64 = 0.005;

/// Named loss and soft-sampling settings (docs/decisions.md, "Loss presets").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossPreset {
    /// The project's default: the reference's weights, soft samples drawn as virtual points
    /// between and around the classes and fitted to 1 − δ_class (the `calibration` term), the
    /// select hinge, entity samples next to the class faces and the rival hinge there.
    Calibrated,
    /// The authors' reference: 1.5·ranking + 1.5·score + 0.5·(entity + orth), soft samples from
    /// other classes with the hinge ReLU(S_soft − 1 + δ(e, e')), samples uniform in the classes.
    Reference,
    /// The paper's loss as written: (S_pos − 1)² + S_neg² + ReLU(S_soft − 1 + δ), no regularisers,
    /// the reference's sampling.
    Paper,
}

impl LossPreset {
    pub const ALL: [LossPreset; 3] = [
        LossPreset::Calibrated,
        LossPreset::Reference,
        LossPreset::Paper,
    ];

    pub fn name(self) -> &'static str {
        match self {
            LossPreset::Calibrated => "calibrated",
            LossPreset::Reference => "reference",
            LossPreset::Paper => "paper",
        }
    }

    pub fn parse(name: &str) -> Option<LossPreset> {
        LossPreset::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Sets the loss weights and soft sampling of `cfg` to this preset.
    pub fn apply(self, cfg: &mut TrainConfig) {
        let (weights, virtual_fraction, margin, edge) = match self {
            LossPreset::Calibrated => (
                LossWeights {
                    select: CALIBRATED_SELECT_WEIGHT,
                    rival: CALIBRATED_RIVAL_WEIGHT,
                    mirror: CALIBRATED_MIRROR_WEIGHT,
                    twin: CALIBRATED_TWIN_WEIGHT,
                    ..LossWeights::default()
                },
                DEFAULT_VIRTUAL_SOFT_FRACTION,
                SoftMargin::Class,
                CALIBRATED_EDGE_SAMPLE_FRACTION,
            ),
            LossPreset::Reference => (LossWeights::default(), 0.0, SoftMargin::Sample, 0.0),
            LossPreset::Paper => (
                LossWeights {
                    ranking: 1.0,
                    score: 1.0,
                    regular: 0.0,
                    ..LossWeights::default()
                },
                0.0,
                SoftMargin::Sample,
                0.0,
            ),
        };
        cfg.loss_weights = weights;
        cfg.virtual_soft_fraction = virtual_fraction;
        cfg.soft_margin = margin;
        cfg.edge_sample_fraction = edge;
    }
}

/// Share of soft samples drawn as virtual points by the `calibrated` preset.
pub const DEFAULT_VIRTUAL_SOFT_FRACTION: f64 = 1.0;

/// Everything that defines a training run; stored with the model it produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    /// Seed of every random draw (ref: 226).
    pub seed: u64,
    /// Samples per class (ref: 50).
    pub sample_count: usize,
    pub encoder: EncoderConfig,
    /// Outer iterations M (paper and ref: 500).
    pub iterations: usize,
    /// Optimisation steps per iteration (ref: 10).
    pub steps_per_iteration: usize,
    /// Rows per sample kind and step (paper: 256; ref: 1028).
    pub batch: usize,
    /// AdamW learning rate and weight decay (default 1e-3 and 0.01; ref: 3e-4, PyTorch default 0.01).
    pub learning_rate: f64,
    /// The first layer of each encoder learns at this multiple of the learning rate (default
    /// [`DEFAULT_FIRST_LAYER_LR_SCALE`]; models stored before it existed were trained at 1).
    #[serde(default = "one")]
    pub first_layer_lr_scale: f64,
    /// The learning rate decays along a half cosine to this fraction of `learning_rate` over
    /// `iterations × steps_per_iteration` steps (1 = constant, the reference).
    pub final_lr_fraction: f64,
    pub weight_decay: f64,
    pub loss_weights: LossWeights,
    /// ε of the orthogonality term ReLU((ŵ·d/‖d‖)² − ε²) (ref: 1e-4).
    pub orth_epsilon: f64,
    /// Fraction of soft samples drawn as virtual points between and around the classes instead of
    /// other classes' samples (project choice, docs/decisions.md; 0 = the reference).
    pub virtual_soft_fraction: f64,
    /// Margin of real soft samples: per sample pair (reference) or to the skill's class.
    pub soft_margin: SoftMargin,
    /// Redraw every entity sample within its class at the start of each iteration (default off:
    /// the reference draws `sample_count` per class once).
    pub resample_every_iteration: bool,
    /// Share of the virtual task soft samples drawn next to the positive's own sample (within
    /// `samples::LOCAL_SPAN`, so near its class edges) rather than anywhere. Default 0: more
    /// in-class points selected, but a narrower blend region between classes (docs/decisions.md,
    /// "The select hinge").
    pub local_virtual_fraction: f64,
    /// Smallest margin δ of a virtual point inside another class of the family (not in the
    /// skill's own); 0, the default: δ as measured (docs/decisions.md, "The select hinge").
    /// Models stored before it existed were trained without it: missing reads as 0.
    #[serde(default)]
    pub neighbour_margin: f64,
    /// Share of each class's entity samples drawn next to one of its faces (within
    /// `samples::EDGE_BAND` of the class width), the rest uniformly; 0: all uniform (the
    /// reference). Models stored before it existed read as 0.
    #[serde(default)]
    pub edge_sample_fraction: f64,
    pub early_stop: Option<EarlyStop>,
    /// Warm runs: the first this many iterations train only the new skills' embedding and
    /// relation vectors (encoders and the other skills frozen), at `new_skill_learning_rate`
    /// (0 in cold runs).
    pub new_skill_iterations: usize,
    pub new_skill_learning_rate: f64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 226,
            sample_count: DEFAULT_SAMPLE_COUNT,
            encoder: EncoderConfig::default(),
            iterations: DEFAULT_ITERATIONS,
            steps_per_iteration: 10,
            batch: 256,
            learning_rate: DEFAULT_LEARNING_RATE,
            first_layer_lr_scale: DEFAULT_FIRST_LAYER_LR_SCALE,
            final_lr_fraction: DEFAULT_FINAL_LR_FRACTION,
            weight_decay: 0.01,
            loss_weights: LossWeights {
                select: CALIBRATED_SELECT_WEIGHT,
                rival: CALIBRATED_RIVAL_WEIGHT,
                mirror: CALIBRATED_MIRROR_WEIGHT,
                twin: CALIBRATED_TWIN_WEIGHT,
                ..LossWeights::default()
            },
            orth_epsilon: 1e-4,
            virtual_soft_fraction: DEFAULT_VIRTUAL_SOFT_FRACTION,
            soft_margin: SoftMargin::Class,
            resample_every_iteration: false,
            local_virtual_fraction: 0.0,
            neighbour_margin: 0.0,
            edge_sample_fraction: CALIBRATED_EDGE_SAMPLE_FRACTION,
            early_stop: Some(EarlyStop::default()),
            new_skill_iterations: 0,
            new_skill_learning_rate: DEFAULT_LEARNING_RATE,
        }
    }
}

impl TrainConfig {
    /// The default protocol with the loss of `preset`.
    pub fn with_loss(preset: LossPreset) -> TrainConfig {
        let mut cfg = TrainConfig::default();
        preset.apply(&mut cfg);
        cfg
    }

    /// The protocol of a warm start from this one: at most [`WARM_MAX_ITERATIONS`] iterations,
    /// the first [`WARM_NEW_SKILL_ITERATIONS`] fitting only the new skills at this protocol's
    /// initial learning rate, the rest everything at [`WARM_LEARNING_RATE_FRACTION`] of it (a
    /// warm start continues a finished run; a larger rate shakes the trained skills loose), the
    /// warm bar ([`crate::model::Quality::holds_against`] the starting model) checked after every
    /// iteration. The first layers learn at the same rate as the rest (`first_layer_lr_scale` 1):
    /// they hold the sharp turns between neighbouring classes, and at the cold run's 20 × the warm
    /// run after the benchmark's upload missed the bar of the time (an in-class fraction at least
    /// the starting model's) in all 60 iterations (98.0 % against 98.3 %); at 1 it met it after 41.
    pub fn warm(&self) -> TrainConfig {
        TrainConfig {
            iterations: self.iterations.min(WARM_MAX_ITERATIONS),
            first_layer_lr_scale: 1.0,
            new_skill_iterations: WARM_NEW_SKILL_ITERATIONS,
            new_skill_learning_rate: self.learning_rate,
            learning_rate: self.learning_rate * WARM_LEARNING_RATE_FRACTION,
            final_lr_fraction: 1.0,
            early_stop: Some(EarlyStop {
                check_every: 1,
                min_iterations: 1,
            }),
            ..self.clone()
        }
    }

    /// The preset whose loss settings this configuration has, if any.
    pub fn loss_preset(&self) -> Option<LossPreset> {
        LossPreset::ALL.into_iter().find(|p| {
            let mut c = self.clone();
            p.apply(&mut c);
            &c == self
        })
    }

    /// The learning rate of step `step` of `total`.
    pub fn lr_at(&self, step: usize, total: usize) -> f64 {
        let progress = step as f64 / total.max(1) as f64;
        let k = self.final_lr_fraction;
        self.learning_rate * (k + (1.0 - k) * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos()))
    }

    pub fn validate(&self) -> Result<(), GraphError> {
        let positive = [
            ("sample_count", self.sample_count),
            ("iterations", self.iterations),
            ("steps_per_iteration", self.steps_per_iteration),
            ("batch", self.batch),
            ("encoder.dim", self.encoder.dim),
        ];
        for (field, v) in positive {
            if v == 0 {
                return Err(GraphError::input(field, "must be positive"));
            }
        }
        if self.encoder.hidden.contains(&0) {
            return Err(GraphError::input(
                "encoder.hidden",
                "widths must be positive",
            ));
        }
        if let Some(es) = &self.early_stop {
            if es.check_every == 0 {
                return Err(GraphError::input(
                    "early_stop.check_every",
                    "must be positive",
                ));
            }
        }
        for (field, v) in [
            ("final_lr_fraction", self.final_lr_fraction),
            ("local_virtual_fraction", self.local_virtual_fraction),
            ("edge_sample_fraction", self.edge_sample_fraction),
            ("virtual_soft_fraction", self.virtual_soft_fraction),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(GraphError::input(field, "must be within [0, 1]"));
            }
        }
        if !(0.0..1.0).contains(&self.neighbour_margin) {
            return Err(GraphError::input(
                "neighbour_margin",
                "must be within [0, 1)",
            ));
        }
        if !(self.first_layer_lr_scale.is_finite() && self.first_layer_lr_scale > 0.0) {
            return Err(GraphError::input(
                "first_layer_lr_scale",
                "must be a finite number > 0",
            ));
        }
        for (field, v) in [
            ("learning_rate", self.learning_rate),
            ("new_skill_learning_rate", self.new_skill_learning_rate),
            ("weight_decay", self.weight_decay),
            ("loss_weights.rival", self.loss_weights.rival),
            ("loss_weights.mirror", self.loss_weights.mirror),
            ("loss_weights.twin", self.loss_weights.twin),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(GraphError::input(field, "must be a finite number ≥ 0"));
            }
        }
        Ok(())
    }
}

/// The loss terms of one step (or their mean over an iteration).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Losses {
    pub total: f64,
    pub ranking: f64,
    pub score: f64,
    /// Fit of virtual soft samples to S = 1 − δ (0 without virtual samples).
    pub calibration: f64,
    /// The select hinge ReLU(SELECT_TARGET − S)² on in-class rows (0 when its weight is 0).
    #[serde(default)]
    pub select: f64,
    pub entity: f64,
    pub orth: f64,
    /// The rival hinge ReLU(S_rival − S_pos + RIVAL_MARGIN)² (0 when its weight is 0).
    #[serde(default)]
    pub rival: f64,
    /// The mirror loss (D(below) + D(above))² over mirror pairs (0 when its weight is 0).
    #[serde(default)]
    pub mirror: f64,
    /// The twin loss (S_e,lower − S_e,upper)² over twin pairs (0 when its weight is 0).
    #[serde(default)]
    pub twin: f64,
}

impl Losses {
    pub(crate) fn add(&mut self, o: &Losses, k: f64) {
        self.total += k * o.total;
        self.ranking += k * o.ranking;
        self.score += k * o.score;
        self.calibration += k * o.calibration;
        self.select += k * o.select;
        self.rival += k * o.rival;
        self.mirror += k * o.mirror;
        self.twin += k * o.twin;
        self.entity += k * o.entity;
        self.orth += k * o.orth;
    }
}

/// Reported after every iteration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainProgress {
    pub iteration: usize,
    pub iterations: usize,
    pub losses: Losses,
    pub distinct_entities: usize,
}

/// Loss curve point: the mean losses of one iteration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub iteration: usize,
    pub losses: Losses,
}

/// Summary numbers of a finished run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunStats {
    pub iterations_run: usize,
    pub steps: usize,
    pub seconds: f64,
    pub mean_step_ms: f64,
    pub mean_distinct_entities: f64,
    pub stopped_early: bool,
    pub final_losses: Losses,
    /// Set when the run started from an earlier model ([`train_warm`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<WarmStart>,
}

/// What a warm start took over from the model it started from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    pub from_version: String,
    /// Skills whose classes are unchanged: their relation vectors and embeddings are reused.
    pub reused_skills: usize,
    /// Skills new to (or changed in) the library: reference initialisation.
    pub new_skills: usize,
}

/// Why a warm start from `from` is not possible for `library` and `cfg`, if it is not: the
/// schema (and so the encoder inputs and normalisation) or the encoder shape differ.
pub fn warm_start_blocker(
    library: &Library,
    cfg: &TrainConfig,
    from: &GraphModel,
) -> Option<String> {
    if from.schema() != &library.schema {
        return Some(
            "the schema changed (features, domains or normalisation ranges): the encoders' \
             inputs differ"
                .into(),
        );
    }
    if from.meta().config.encoder != cfg.encoder {
        return Some("the encoder shape differs from the active model's".into());
    }
    None
}

/// Trains a graph model on `library` from scratch; `progress` is called after every iteration.
pub fn train(
    library: &Library,
    cfg: &TrainConfig,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<GraphModel, GraphError> {
    run(library, cfg, None, progress)
}

/// Trains from `from`: its encoders, and the embedding and relation vectors of every skill whose
/// classes are unchanged; new skills start from the reference initialisation. Fails with
/// [`GraphError::Model`] naming the reason when [`warm_start_blocker`] finds one.
pub fn train_warm(
    library: &Library,
    cfg: &TrainConfig,
    from: &GraphModel,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<GraphModel, GraphError> {
    if let Some(why) = warm_start_blocker(library, cfg, from) {
        return Err(GraphError::Model(format!("no warm start: {why}")));
    }
    let mut model = run(library, cfg, Some(from), progress)?;
    model.descend_from(from.quality());
    Ok(model)
}

fn copy_row(dst: &mut [f32], i: usize, src: &[f32], j: usize, dim: usize) {
    dst[i * dim..(i + 1) * dim].copy_from_slice(&src[j * dim..(j + 1) * dim]);
}

fn run(
    library: &Library,
    cfg: &TrainConfig,
    warm: Option<&GraphModel>,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<GraphModel, GraphError> {
    cfg.validate()?;
    let resolved = library.resolve()?;
    let started = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut samples = SampleLibrary::build(
        &library.schema,
        &resolved,
        cfg.sample_count,
        cfg.edge_sample_fraction,
        &mut rng,
    );
    let n = samples.n_skills;
    let dim = cfg.encoder.dim;
    let mut env_layers = init_layers(samples.env_dim, &cfg.encoder, &mut rng);
    let mut task_layers = init_layers(samples.task_dim, &cfg.encoder, &mut rng);
    let mut tables = Tables::init(n, dim, &mut rng);
    let mut warm_start = None;
    let mut new_skills = Vec::new();
    if let Some(from) = warm {
        env_layers = from.env_encoder.layers().to_vec();
        task_layers = from.task_encoder.layers().to_vec();
        let old = from.tables();
        let mut reused = 0;
        for (i, s) in resolved.skills.iter().enumerate() {
            let Some(j) = from.skills().iter().position(|o| o == s) else {
                new_skills.push(i);
                continue;
            };
            {
                copy_row(&mut tables.skills, i, &old.skills, j, dim);
                copy_row(&mut tables.w_env, i, &old.w_env, j, dim);
                copy_row(&mut tables.d_env, i, &old.d_env, j, dim);
                copy_row(&mut tables.w_task, i, &old.w_task, j, dim);
                copy_row(&mut tables.d_task, i, &old.d_task, j, dim);
                reused += 1;
            }
        }
        warm_start = Some(WarmStart {
            from_version: from.version().to_string(),
            reused_skills: reused,
            new_skills: n - reused,
        });
    }
    let mut params = Params::new(&env_layers, &task_layers, &tables, cfg.encoder.activation);
    let new_skill_params: Vec<std::ops::Range<usize>> = new_skills
        .iter()
        .flat_map(|&i| params.skill_ranges(i))
        .collect();
    let fit_new_only = if new_skills.is_empty() {
        0
    } else {
        cfg.new_skill_iterations
    };
    let mut opt = Adam::new([params.len()], cfg.learning_rate as f32)
        .with_weight_decay(cfg.weight_decay as f32);
    let mut ws = Workspace::default();
    let k = &cfg.loss_weights;
    let spec = LossSpec {
        ranking: k.ranking as f32,
        score: k.score as f32,
        regular: k.regular as f32,
        select: k.select as f32,
        rival: k.rival as f32,
        mirror: k.mirror as f32,
        twin: k.twin as f32,
        orth_epsilon: cfg.orth_epsilon as f32,
        encoder_grads: true,
    };
    let env_bounds = Bounds::of(&library.schema.environment);
    let task_bounds = Bounds::of_tasks(&library.schema, &library.schema.task_layout());
    let build = |params: &Params,
                 curve: Vec<CurvePoint>,
                 stats: RunStats|
     -> Result<GraphModel, GraphError> {
        GraphModel::from_parts(ModelParts {
            library,
            config: cfg.clone(),
            env_layers: params.env_layers(),
            task_layers: params.task_layers(),
            tables: params.tables(),
            env_bounds: env_bounds.clone(),
            task_bounds: task_bounds.clone(),
            curve,
            stats,
        })
    };

    let soft = SoftSampling {
        virtual_fraction: cfg.virtual_soft_fraction,
        margin: cfg.soft_margin,
        local_fraction: cfg.local_virtual_fraction,
        neighbour_margin: cfg.neighbour_margin,
        rivals: cfg.loss_weights.rival > 0.0,
        mirrors: cfg.loss_weights.mirror > 0.0,
        twins: cfg.loss_weights.mirror > 0.0 && cfg.loss_weights.twin > 0.0,
    };
    let first_lr = cfg.first_layer_lr_scale as f32;
    let first = params.first_layer_ranges().to_vec();
    let rest = vec![
        first[0].end..first[1].start,
        first[1].end..params.data.len(),
    ];
    let mut curve: Vec<CurvePoint> = Vec::with_capacity(cfg.iterations);
    let mut distinct_total = 0usize;
    let mut steps = 0usize;
    let mut step_seconds = 0.0;
    let mut stopped_early = false;
    let total_steps = cfg.iterations * cfg.steps_per_iteration;
    for iteration in 1..=cfg.iterations {
        if cfg.resample_every_iteration && iteration > 1 {
            samples.resample(&mut rng);
        }
        let mut mean = Losses::default();
        let mut distinct = 0;
        for _ in 0..cfg.steps_per_iteration {
            let t = Instant::now();
            let new_only = iteration <= fit_new_only;
            opt.lr = if new_only {
                cfg.new_skill_learning_rate
            } else {
                cfg.lr_at(steps, total_steps)
            } as f32;
            let batch = samples.step_batch(cfg.batch, soft, &mut rng);
            distinct = batch.distinct_entities();
            distinct_total += distinct;
            let l = loss_and_grad(
                &params,
                &batch,
                samples.env_dim,
                samples.task_dim,
                &LossSpec {
                    encoder_grads: !new_only,
                    ..spec
                },
                &mut ws,
            );
            if !l.total.is_finite() {
                return Err(GraphError::Model(format!(
                    "loss became {} at iteration {iteration}",
                    l.total
                )));
            }
            if new_only {
                opt.step_ranges(&mut params.data, &ws.grads, &new_skill_params);
            } else if first_lr != 1.0 {
                let lr = opt.lr;
                opt.lr = lr * first_lr;
                opt.step_ranges(&mut params.data, &ws.grads, &first);
                opt.lr = lr;
                opt.step_ranges(&mut params.data, &ws.grads, &rest);
            } else {
                opt.step(&mut params.data, &ws.grads);
            }
            mean.add(&l, 1.0 / cfg.steps_per_iteration as f64);
            steps += 1;
            step_seconds += t.elapsed().as_secs_f64();
        }
        curve.push(CurvePoint {
            iteration,
            losses: mean,
        });
        progress(&TrainProgress {
            iteration,
            iterations: cfg.iterations,
            losses: mean,
            distinct_entities: distinct,
        });
        if let Some(es) = &cfg.early_stop {
            let w = es.check_every;
            if iteration % w == 0 && iteration >= es.min_iterations && iteration < cfg.iterations {
                let probe = build(&params, Vec::new(), RunStats::placeholder())?;
                if probe.quality().holds_against(warm.map(GraphModel::quality)) {
                    stopped_early = true;
                    break;
                }
            }
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let stats = RunStats {
        iterations_run: curve.len(),
        steps,
        seconds,
        mean_step_ms: 1e3 * step_seconds / steps.max(1) as f64,
        mean_distinct_entities: distinct_total as f64 / steps.max(1) as f64,
        stopped_early,
        final_losses: curve.last().map(|c| c.losses).unwrap_or_default(),
        warm_start,
    };
    build(&params, curve, stats)
}

impl RunStats {
    fn placeholder() -> RunStats {
        RunStats {
            iterations_run: 0,
            steps: 0,
            seconds: 0.0,
            mean_step_ms: 0.0,
            mean_distinct_entities: 0.0,
            stopped_early: false,
            final_losses: Losses::default(),
            warm_start: None,
        }
    }
}

/// Writes the loss curve as CSV
/// (`iteration,total,ranking,score,calibration,select,entity,orth,rival,mirror,twin`).
pub fn curve_csv(curve: &[CurvePoint]) -> String {
    let mut s = String::from(
        "iteration,total,ranking,score,calibration,select,entity,orth,rival,mirror,twin\n",
    );
    for c in curve {
        let l = &c.losses;
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{}\n",
            c.iteration,
            l.total,
            l.ranking,
            l.score,
            l.calibration,
            l.select,
            l.entity,
            l.orth,
            l.rival,
            l.mirror,
            l.twin
        ));
    }
    s
}

/// Plots the loss curve (log scale) into a PNG.
pub fn plot_curve(curve: &[CurvePoint], path: &std::path::Path) -> Result<(), GraphError> {
    use skillgraph_plot::{line_chart, Series};
    let pick = |f: fn(&Losses) -> f64| -> Vec<(f64, f64)> {
        curve
            .iter()
            .map(|c| (c.iteration as f64, f(&c.losses)))
            .collect()
    };
    let (total, ranking, score) = (pick(|l| l.total), pick(|l| l.ranking), pick(|l| l.score));
    let (calibration, entity) = (pick(|l| l.calibration), pick(|l| l.entity));
    let (select, rival) = (pick(|l| l.select), pick(|l| l.rival));
    let (mirror, twin) = (pick(|l| l.mirror), pick(|l| l.twin));
    let named = [
        ("total", &total),
        ("ranking", &ranking),
        ("score", &score),
        ("calibration", &calibration),
        ("select", &select),
        ("rival", &rival),
        ("mirror", &mirror),
        ("twin", &twin),
        ("entity", &entity),
    ];
    let series: Vec<Series> = named
        .iter()
        .map(|(name, points)| Series { name, points })
        .collect();
    line_chart(
        path,
        "skill-graph training loss",
        "iteration",
        "loss",
        &series,
        true,
    )
    .map_err(|e| GraphError::Model(e.to_string()))
}

/// The loss of one step written with candle tensors, differentiated by candle's autograd: the
/// oracle the hand-written gradients of [`crate::step`] are checked against.
#[cfg(test)]
pub(crate) mod oracle {
    use candle_core::{Device, Tensor, Var};

    use super::{Losses, TrainConfig};
    use crate::encoder::TrainableEncoder;
    use crate::samples::{SampleLibrary, StepBatch};
    use crate::transh::score_rows;

    /// All trainable parameters of a graph, as candle variables.
    pub struct Params {
        env: TrainableEncoder,
        task: TrainableEncoder,
        skills: Var,
        w_env: Var,
        d_env: Var,
        w_task: Var,
        d_task: Var,
    }

    fn row_norms(x: &Tensor) -> candle_core::Result<Tensor> {
        (x.sqr()?.sum(1)? + 1e-12)?.sqrt()
    }

    /// The reference loss of one step; returns the differentiable total and its terms.
    fn step_loss(
        p: &Params,
        samples: &SampleLibrary,
        b: &StepBatch,
        cfg: &TrainConfig,
        dev: &Device,
    ) -> candle_core::Result<(Tensor, Losses)> {
        // Each distinct sample of the step is encoded once; rows below gather from these blocks.
        let block =
            |inputs: &[f32], dim: usize| Tensor::from_slice(inputs, (inputs.len() / dim, dim), dev);
        let env_enc = p.env.forward(&block(&b.env_inputs, samples.env_dim)?)?;
        let task_enc = p.task.forward(&block(&b.task_inputs, samples.task_dim)?)?;
        let entities = Tensor::cat(&[&env_enc, &task_enc, p.skills.as_tensor()], 0)?;
        let w_all = Tensor::cat(&[p.w_env.as_tensor(), p.w_task.as_tensor()], 0)?;
        let d_all = Tensor::cat(&[p.d_env.as_tensor(), p.d_task.as_tensor()], 0)?;
        let idx = |v: &[u32]| Tensor::from_slice(v, v.len(), dev);
        let s = score_rows(
            &entities.index_select(&idx(&b.head)?, 0)?,
            &w_all.index_select(&idx(&b.rel_w)?, 0)?,
            &d_all.index_select(&idx(&b.rel_d)?, 0)?,
            &entities.index_select(&idx(&b.tail)?, 0)?,
        )?;
        let n = b.batch;
        let pos = s.narrow(0, 0, 2 * n)?;
        let soft = s.narrow(0, 2 * n, 2 * n)?;
        let neg = s.narrow(0, 4 * n, 4 * n)?;
        let score = ((&pos - 1.0)?.sqr()?.mean_all()? + neg.sqr()?.mean_all()?)?;
        let delta = Tensor::from_slice(&b.soft_margin, 2 * n, dev)?;
        let virt = Tensor::from_slice(&b.soft_virtual, 2 * n, dev)?;
        let n_virt: f32 = b.soft_virtual.iter().sum();
        let gap = (&soft - (1.0 - delta)?)?;
        // The hinge of the reference on real soft samples; virtual ones are fitted to 1 − δ instead.
        let n_real = (2.0 * n as f64 - n_virt as f64).max(1.0);
        let ranking = ((gap.relu()? * (1.0 - &virt)?)?.sum_all()? / n_real)?;
        let calibration = ((gap.sqr()? * &virt)?.sum_all()? / (n_virt as f64).max(1.0))?;
        // The select hinge over the positives and the virtual points inside their class.
        let in_class: Vec<f32> = b
            .soft_virtual
            .iter()
            .zip(&b.soft_margin)
            .map(|(&v, &m)| if v != 0.0 && m == 0.0 { 1.0 } else { 0.0 })
            .collect();
        let n_in = 2.0 * n as f64 + in_class.iter().sum::<f32>() as f64;
        let in_class = Tensor::from_slice(&in_class, 2 * n, dev)?;
        let short = |x: &Tensor| (super::SELECT_TARGET - x)?.relu()?.sqr();
        let select = ((short(&pos)?.sum_all()? + (short(&soft)? * &in_class)?.sum_all()?)? / n_in)?;
        // The rival hinge: each rival row against the positive row it names.
        let rival = if b.rival_anchor.is_empty() {
            Tensor::zeros((), candle_core::DType::F32, dev)?
        } else {
            let m = b.rival_anchor.len();
            let rivals = s.narrow(0, 8 * n, m)?;
            let anchors = s.index_select(&idx(&b.rival_anchor)?, 0)?;
            ((rivals - anchors)? + super::RIVAL_MARGIN)?
                .relu()?
                .sqr()?
                .mean_all()?
        };
        // The mirror loss: per pair, rows (below, lower), (below, upper), (above, lower),
        // (above, upper); the sum of the two differences squared.
        let mirror = if b.mirror.is_empty() {
            Tensor::zeros((), candle_core::DType::F32, dev)?
        } else {
            let row = |k: u32| -> Vec<u32> { b.mirror.iter().map(|&r| r + k).collect() };
            let at = |k: u32| s.index_select(&idx(&row(k))?, 0);
            ((at(0)? - at(1)?)? + (at(2)? - at(3)?)?)?
                .sqr()?
                .mean_all()?
        };
        // The twin loss: per pair, an env point of the shared class by the lower, then the upper
        // skill; the difference squared.
        let twin = if b.twin.is_empty() {
            Tensor::zeros((), candle_core::DType::F32, dev)?
        } else {
            let row = |k: u32| -> Vec<u32> { b.twin.iter().map(|&r| r + k).collect() };
            let at = |k: u32| s.index_select(&idx(&row(k))?, 0);
            (at(0)? - at(1)?)?.sqr()?.mean_all()?
        };
        let ent = |x: &Tensor| (row_norms(x)? - 1.0)?.relu()?.mean_all();
        let entity = ((ent(&env_enc)? + ent(&task_enc)?)? + ent(p.skills.as_tensor())?)?;
        let w_hat = w_all.broadcast_div(&row_norms(&w_all)?.unsqueeze(1)?)?;
        let d_hat = d_all.broadcast_div(&row_norms(&d_all)?.unsqueeze(1)?)?;
        let eps2 = cfg.orth_epsilon * cfg.orth_epsilon;
        let orth = ((w_hat * d_hat)?.sum(1)?.sqr()? - eps2)?
            .relu()?
            .mean_all()?;
        let k = &cfg.loss_weights;
        let total = (((((((&ranking * k.ranking)?
            + ((&score + &calibration)? * k.score)?)?
            + (&select * k.select)?)?
            + (&rival * k.rival)?)?
            + (&mirror * k.mirror)?)?
            + (&twin * k.twin)?)?
            + ((&entity + &orth)? * k.regular)?)?;
        let scalar = |t: &Tensor| t.to_scalar::<f32>().map(f64::from);
        let losses = Losses {
            total: scalar(&total)?,
            ranking: scalar(&ranking)?,
            score: scalar(&score)?,
            calibration: scalar(&calibration)?,
            select: scalar(&select)?,
            entity: scalar(&entity)?,
            orth: scalar(&orth)?,
            rival: scalar(&rival)?,
            mirror: scalar(&mirror)?,
            twin: scalar(&twin)?,
        };
        Ok((total, losses))
    }

    #[cfg(test)]
    mod tests {
        use candle_core::{Device, Tensor, Var};
        use rand::SeedableRng;
        use rand_chacha::ChaCha8Rng;

        use super::{step_loss, Params as Oracle};
        use crate::encoder::{init_layers, Activation, EncoderConfig, TrainableEncoder};
        use crate::library::tests::shipped;
        use crate::samples::{SampleLibrary, SoftMargin, SoftSampling};
        use crate::step::{loss_and_grad, LossSpec, Params, Workspace};
        use crate::train::TrainConfig;
        use crate::transh::Tables;

        /// `soft.rivals` also turns the rival hinge on (weight 5, half the samples at a face).
        fn check(activation: Activation, soft: SoftSampling) {
            let lib = shipped();
            let resolved = lib.resolve().unwrap();
            let mut cfg = TrainConfig {
                encoder: EncoderConfig {
                    hidden: vec![24, 24],
                    dim: 16,
                    activation,
                },
                ..TrainConfig::default()
            };
            let edge = if soft.rivals {
                cfg.loss_weights.rival = 5.0;
                0.5
            } else {
                0.0
            };
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let samples = SampleLibrary::build(&lib.schema, &resolved, 6, edge, &mut rng);
            let env = init_layers(samples.env_dim, &cfg.encoder, &mut rng);
            let task = init_layers(samples.task_dim, &cfg.encoder, &mut rng);
            let tables = Tables::init(samples.n_skills, 16, &mut rng);
            let batch = samples.step_batch(24, soft, &mut rng);
            assert_eq!(soft.mirrors, !batch.mirror.is_empty());
            assert_eq!(soft.twins, !batch.twin.is_empty());

            let hand = Params::new(&env, &task, &tables, activation);
            let mut ws = Workspace::default();
            let k = &cfg.loss_weights;
            let spec = LossSpec {
                ranking: k.ranking as f32,
                score: k.score as f32,
                regular: k.regular as f32,
                select: k.select as f32,
                rival: k.rival as f32,
                mirror: k.mirror as f32,
                twin: k.twin as f32,
                orth_epsilon: cfg.orth_epsilon as f32,
                encoder_grads: true,
            };
            let got = loss_and_grad(
                &hand,
                &batch,
                samples.env_dim,
                samples.task_dim,
                &spec,
                &mut ws,
            );

            let dev = Device::Cpu;
            let n = samples.n_skills;
            let var = |v: &[f32]| {
                Var::from_tensor(&Tensor::from_slice(v, (n, 16), &dev).unwrap()).unwrap()
            };
            let oracle = Oracle {
                env: TrainableEncoder::new(&env, activation, &dev).unwrap(),
                task: TrainableEncoder::new(&task, activation, &dev).unwrap(),
                skills: var(&tables.skills),
                w_env: var(&tables.w_env),
                d_env: var(&tables.d_env),
                w_task: var(&tables.w_task),
                d_task: var(&tables.d_task),
            };
            let (total, want) = step_loss(&oracle, &samples, &batch, &cfg, &dev).unwrap();
            for (name, a, b) in [
                ("total", got.total, want.total),
                ("ranking", got.ranking, want.ranking),
                ("score", got.score, want.score),
                ("calibration", got.calibration, want.calibration),
                ("select", got.select, want.select),
                ("entity", got.entity, want.entity),
                ("orth", got.orth, want.orth),
                ("rival", got.rival, want.rival),
                ("mirror", got.mirror, want.mirror),
                ("twin", got.twin, want.twin),
            ] {
                assert!(
                    (a - b).abs() <= 1e-5 * (1.0 + b.abs()),
                    "{name}: {a} vs {b}"
                );
            }
            assert!(
                want.entity > 0.0 && want.orth > 0.0 && want.select > 0.0,
                "every term is active: {want:?}"
            );
            assert_eq!(soft.rivals, want.rival > 0.0, "{want:?}");
            let grads = total.backward().unwrap();
            let mut flat = Vec::new();
            for (w, b) in oracle.env.layers.iter().chain(&oracle.task.layers) {
                for v in [w, b] {
                    let g = grads.get(v.as_tensor()).unwrap();
                    flat.extend(g.flatten_all().unwrap().to_vec1::<f32>().unwrap());
                }
            }
            for v in [
                &oracle.skills,
                &oracle.w_env,
                &oracle.w_task,
                &oracle.d_env,
                &oracle.d_task,
            ] {
                let g = grads.get(v.as_tensor()).unwrap();
                flat.extend(g.flatten_all().unwrap().to_vec1::<f32>().unwrap());
            }
            assert_eq!(flat.len(), ws.grads.len());
            let scale = flat.iter().fold(0.0f32, |m, x| m.max(x.abs()));
            let worst = flat
                .iter()
                .zip(&ws.grads)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(
                worst <= 2e-5 * scale.max(1e-3),
                "worst gradient error {worst} (scale {scale})"
            );
        }

        #[test]
        fn hand_written_gradients_equal_candle_autograd() {
            let calibrated = SoftSampling {
                virtual_fraction: 0.5,
                margin: SoftMargin::Class,
                local_fraction: 0.5,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            };
            let reference = SoftSampling {
                virtual_fraction: 0.0,
                margin: SoftMargin::Sample,
                local_fraction: 0.0,
                neighbour_margin: 0.0,
                rivals: false,
                mirrors: false,
                twins: false,
            };
            check(Activation::Tanh, calibrated);
            check(Activation::LeakyRelu, reference);
            check(Activation::Relu, calibrated);
            check(
                Activation::Tanh,
                SoftSampling {
                    rivals: true,
                    ..calibrated
                },
            );
            // the mirror loss (weight 10 in the default), on the mirror pairs' rows
            check(
                Activation::Tanh,
                SoftSampling {
                    rivals: true,
                    mirrors: true,
                    ..calibrated
                },
            );
            // with the twin loss (weight 10 in the default) on the twin pairs' rows
            check(
                Activation::Tanh,
                SoftSampling {
                    rivals: true,
                    mirrors: true,
                    twins: true,
                    ..calibrated
                },
            );
        }
    }
}

#[cfg(test)]
mod config_tests {
    use super::*;

    #[test]
    fn out_of_domain_settings_are_refused_naming_the_field() {
        let bad: [(&str, fn(&mut TrainConfig)); 7] = [
            ("first_layer_lr_scale", |c| c.first_layer_lr_scale = 0.0),
            ("first_layer_lr_scale", |c| {
                c.first_layer_lr_scale = f64::NAN
            }),
            ("edge_sample_fraction", |c| c.edge_sample_fraction = 1.5),
            ("edge_sample_fraction", |c| {
                c.edge_sample_fraction = f64::NAN
            }),
            ("loss_weights.rival", |c| c.loss_weights.rival = -1.0),
            ("loss_weights.rival", |c| {
                c.loss_weights.rival = f64::INFINITY
            }),
            ("final_lr_fraction", |c| c.final_lr_fraction = -0.1),
        ];
        for (field, set) in bad {
            let mut c = TrainConfig::default();
            set(&mut c);
            let e = c.validate().unwrap_err();
            assert_eq!(e.field(), Some(field), "{e}");
        }
        assert!(TrainConfig::default().validate().is_ok());
    }
}

#[cfg(test)]
mod warm_tests {
    use super::*;
    use crate::encoder::{Activation, EncoderConfig};
    use crate::library::tests::shipped;

    fn tiny(iterations: usize) -> TrainConfig {
        TrainConfig {
            iterations,
            batch: 32,
            encoder: EncoderConfig {
                hidden: vec![24],
                dim: 16,
                activation: Activation::Tanh,
            },
            early_stop: None,
            ..TrainConfig::default()
        }
    }

    #[test]
    fn the_new_skill_phase_of_a_warm_run_changes_only_the_new_skills() {
        let full = shipped();
        let mut smaller = full.clone();
        let new = smaller.skills.pop().unwrap().name;
        let from = train(&smaller, &tiny(3), &mut |_| {}).unwrap();
        let dim = 16;
        let rows = |t: &Tables, i: usize| {
            [&t.skills, &t.w_env, &t.d_env, &t.w_task, &t.d_task]
                .map(|v| v[i * dim..(i + 1) * dim].to_vec())
        };

        let mut cfg = tiny(3).warm();
        cfg.new_skill_iterations = 2;
        cfg.iterations = 2;
        let warm = train_warm(&full, &cfg, &from, &mut |_| {}).unwrap();
        assert!(warm.env_encoder.layers() == from.env_encoder.layers());
        assert!(warm.task_encoder.layers() == from.task_encoder.layers());
        for (i, s) in warm.skills().iter().enumerate() {
            match from.skills().iter().position(|o| o == s) {
                Some(j) => assert_eq!(rows(warm.tables(), i), rows(from.tables(), j), "{}", s.name),
                None => assert_eq!(s.name, new),
            }
        }

        // One joint iteration after the new-skill phase moves the encoders too.
        cfg.iterations += 1;
        let joint = train_warm(&full, &cfg, &from, &mut |_| {}).unwrap();
        assert!(joint.env_encoder.layers() != from.env_encoder.layers());
    }
}
