//! The training protocol (docs/model.md#loss-and-training): everything that defines a training run and is stored with
//! the model it produced: samples, encoder shape, iterations, the learning-rate schedule, the
//! loss and its sampling, the stop rule, and the protocol of a warm start.

use serde::{Deserialize, Serialize};

use crate::encoder::EncoderConfig;
use crate::error::GraphError;
use crate::loss::LossWeights;
use crate::presets::{
    LossPreset, CALIBRATED_EDGE_SAMPLE_FRACTION, CALIBRATED_MIRROR_WEIGHT, CALIBRATED_RIVAL_WEIGHT,
    CALIBRATED_SELECT_WEIGHT, CALIBRATED_TWIN_WEIGHT, DEFAULT_VIRTUAL_SOFT_FRACTION,
};
use crate::samples::{SoftMargin, DEFAULT_SAMPLE_COUNT};

/// Iterations of a cold run (× 10 steps of batch 256). The reference runs 500 at 3e-4; at
/// [`DEFAULT_LEARNING_RATE`] with the cosine decay 200 reach the same quality (docs/decisions/README.md).
pub const DEFAULT_ITERATIONS: usize = 200;
/// Initial AdamW learning rate (the reference: 3e-4, constant).
pub const DEFAULT_LEARNING_RATE: f64 = 1e-3;
/// The cosine decay ends at this fraction of the initial rate. With the face samples and the
/// rival hinge, 0.02 selected 98.3–99.3 % of in-class points over five seeds, against 97.3–98.7 %
/// at 0.1, the earlier default (docs/decisions/006-select-hinge.md).
pub const DEFAULT_FINAL_LR_FRACTION: f64 = 0.02;
/// The encoders' first layers learn at this multiple of the learning rate. Adam moves a weight
/// by about the learning rate per step, so over a 2 000-step run a first-layer weight changes by
/// ~2 at 1e-3: too little for a score that turns from one skill to the next within a few percent
/// of a class width (docs/decisions/006-select-hinge.md).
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

/// Most iterations of a warm start ([`TrainProtocol::warm`]); one that has not met its bar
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
/// and the bar is met after 4 joint iterations, docs/decisions/README.md.)
pub const WARM_LEARNING_RATE_FRACTION: f64 = 0.01;

/// Score margin above α_high that every in-class point needs before training may stop early.
pub const EARLY_STOP_MARGIN: f64 = 0.005;

/// Everything that defines a training run; stored with the model it produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainProtocol {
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
    /// other classes' samples (project choice, docs/decisions/README.md; 0 = the reference).
    pub virtual_soft_fraction: f64,
    /// Margin of real soft samples: per sample pair (reference) or to the skill's class.
    pub soft_margin: SoftMargin,
    /// Redraw every entity sample within its class at the start of each iteration (default off:
    /// the reference draws `sample_count` per class once).
    pub resample_every_iteration: bool,
    /// Share of the virtual task soft samples drawn next to the positive's own sample (within
    /// `samples::LOCAL_SPAN`, so near its class edges) rather than anywhere. Default 0: more
    /// in-class points selected, but a narrower blend region between classes (docs/decisions/README.md,
    /// "The select hinge").
    pub local_virtual_fraction: f64,
    /// Smallest margin δ of a virtual point inside another class of the family (not in the
    /// skill's own); 0, the default: δ as measured (docs/decisions/006-select-hinge.md).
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

impl Default for TrainProtocol {
    fn default() -> Self {
        TrainProtocol {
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

impl TrainProtocol {
    /// The default protocol with the loss of `preset`.
    pub fn with_loss(preset: LossPreset) -> TrainProtocol {
        let mut cfg = TrainProtocol::default();
        cfg.set_loss(preset);
        cfg
    }

    /// Sets the loss weights and soft sampling to those of `preset`.
    pub fn set_loss(&mut self, preset: LossPreset) {
        let s = preset.settings();
        self.loss_weights = s.weights;
        self.virtual_soft_fraction = s.virtual_soft_fraction;
        self.soft_margin = s.soft_margin;
        self.edge_sample_fraction = s.edge_sample_fraction;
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
    pub fn warm(&self) -> TrainProtocol {
        TrainProtocol {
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
            c.set_loss(*p);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_domain_settings_are_refused_naming_the_field() {
        let bad: [(&str, fn(&mut TrainProtocol)); 7] = [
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
            let mut c = TrainProtocol::default();
            set(&mut c);
            let e = c.validate().unwrap_err();
            assert_eq!(e.field(), Some(field), "{e}");
        }
        assert!(TrainProtocol::default().validate().is_ok());
    }
}
