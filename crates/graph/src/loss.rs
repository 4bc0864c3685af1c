//! The loss of the skill graph (docs/model.md#loss-and-training): its weights, the targets of the select and rival
//! hinges, the weights and constants one step needs, and the terms a step reports.

use serde::{Deserialize, Serialize};

/// Loss weights. The default is the reference's 1.5·ranking + 1.5·score + 0.5·(entity terms +
/// orth) (docs/model.md#loss-and-training) with the select hinge off; the `calibrated` preset adds the hinge.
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

/// The select hinge pushes the score of every in-class row (positives, virtual points inside
/// their skill's class) to at least this: a query is selected at S_e·S_t > α_high = 0.95, and
/// with each factor at 0.995 the product keeps a margin of 0.04 for what the fit misses between
/// the samples.
pub const SELECT_TARGET: f64 = 0.995;
/// The rival hinge asks a positive's own score to exceed the score of a nearby other class's
/// skill by this much (docs/decisions/006-select-hinge.md).
pub const RIVAL_MARGIN: f64 = 0.005;

/// The loss weights and constants a step needs.
#[derive(Clone, Copy, Debug)]
pub struct LossSpec {
    pub ranking: f32,
    pub score: f32,
    pub regular: f32,
    /// Weight of the select hinge on in-class rows (0: off).
    pub select: f32,
    /// Weight of the rival hinge on the batch's rival rows.
    pub rival: f32,
    /// Weight of the mirror loss on the batch's mirror pairs.
    pub mirror: f32,
    /// Weight of the twin loss on the batch's twin pairs.
    pub twin: f32,
    pub orth_epsilon: f32,
    /// Backpropagate into the encoders (false: their gradients stay 0, for steps that update
    /// only the skill tables; the backward pass through the encoders is skipped).
    pub encoder_grads: bool,
}

impl LossSpec {
    /// The spec of `weights` with the orthogonality ε `orth_epsilon`, backpropagating into the
    /// encoders.
    pub fn new(weights: &LossWeights, orth_epsilon: f64) -> LossSpec {
        let k = weights;
        LossSpec {
            ranking: k.ranking as f32,
            score: k.score as f32,
            regular: k.regular as f32,
            select: k.select as f32,
            rival: k.rival as f32,
            mirror: k.mirror as f32,
            twin: k.twin as f32,
            orth_epsilon: orth_epsilon as f32,
            encoder_grads: true,
        }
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
