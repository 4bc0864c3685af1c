//! The named loss presets (docs/decisions/010-loss-presets.md): the loss weights and the soft and
//! entity sampling each one fixes in a training protocol, and the `calibrated` preset's weights.

use serde::{Deserialize, Serialize};

use crate::loss::LossWeights;
use crate::samples::SoftMargin;

/// Weight of the select hinge in the `calibrated` preset, measured on the paper library (200
/// iterations, 64 in-class points per skill): 0 → 72.8 % of in-class points selected, 20 → 95.6 %,
/// 60 → 98.5 %; from 40 on the blend at d_ref 0.6 turns into a refine after a retrain with an
/// extreme skill (tests/paper_library.rs), the calibration between classes giving way
/// (docs/decisions/006-select-hinge.md). With the mirror and twin losses it is 45: they pull
/// the scores next to a shared face and in the corners of a class a little below α_high (at 30
/// with twin 300, 17–38 level misses at seeds 1 and 228), and 45 lifts them back without the
/// refine at d_ref 0.6.
pub const CALIBRATED_SELECT_WEIGHT: f64 = 45.0;
/// Weight of the rival hinge in the `calibrated` preset (docs/decisions/006-select-hinge.md).
pub const CALIBRATED_RIVAL_WEIGHT: f64 = 5.0;
/// Weight of the mirror loss in the `calibrated` preset. Two skills' task scores differ by a
/// shallow ramp across the face their classes share (the calibration fits both to ≈ 1 there), so
/// the ramp's zero, where the answer switches, wandered up to 4 % of a class width off the face;
/// the mirror loss asks the ramp to be odd about the face. 10 with select 30, and 30 with the twin
/// loss and select 45; at 100 most points next to a face fall below α_high (docs/decisions/README.md,
/// "Mirror pairs across shared faces").
pub const CALIBRATED_MIRROR_WEIGHT: f64 = 30.0;
/// Weight of the twin loss in the `calibrated` preset. Two skills of one environment class whose
/// task classes share a face scored that class's env points up to 0.0014 apart, more than their
/// task scores differ within 1 % of a class width of the face, so the env score decided such
/// points. Measured over five seeds × three sets of 2 048 in-class points (mirror 30, select 45):
/// 24 misses in all, against 106 without the twin loss and its weights (mirror 10, select 30);
/// at 10 000 the env scores collapse (docs/decisions/README.md, "Twin pairs: one env score per
/// environment class").
pub const CALIBRATED_TWIN_WEIGHT: f64 = 300.0;
/// Share of entity samples drawn next to a class face in the `calibrated` preset: all of them
/// (one feature within `samples::EDGE_BAND` of a face, the others uniform), so the class edges,
/// where two classes meet, are as well covered as the interior.
pub const CALIBRATED_EDGE_SAMPLE_FRACTION: f64 = 1.0;
/// Share of soft samples drawn as virtual points by the `calibrated` preset.
pub const DEFAULT_VIRTUAL_SOFT_FRACTION: f64 = 1.0;

/// The settings of a training protocol that a loss preset fixes.
#[derive(Clone, Debug, PartialEq)]
pub struct LossSettings {
    pub weights: LossWeights,
    /// Share of soft samples drawn as virtual points.
    pub virtual_soft_fraction: f64,
    pub soft_margin: SoftMargin,
    /// Share of entity samples drawn next to a class face.
    pub edge_sample_fraction: f64,
}

/// Named loss and soft-sampling settings (docs/decisions/010-loss-presets.md).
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

    /// The loss weights and sampling this preset fixes.
    pub fn settings(self) -> LossSettings {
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
        LossSettings {
            weights,
            virtual_soft_fraction: virtual_fraction,
            soft_margin: margin,
            edge_sample_fraction: edge,
        }
    }
}
