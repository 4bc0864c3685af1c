//! The loss presets: each names the loss it runs, and that loss is the one the curve shows.

use skillgraph_graph::encoder::{Activation, EncoderConfig};
use skillgraph_graph::presets::{
    CALIBRATED_EDGE_SAMPLE_FRACTION, CALIBRATED_MIRROR_WEIGHT, CALIBRATED_RIVAL_WEIGHT,
    CALIBRATED_SELECT_WEIGHT, CALIBRATED_TWIN_WEIGHT,
};
use skillgraph_graph::samples::SoftMargin;
use skillgraph_graph::train::train;
use skillgraph_graph::{Library, LossPreset, LossWeights, TrainProtocol};

fn library() -> Library {
    Library::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills")).unwrap()
}

#[test]
fn presets_set_their_loss_and_are_recognised() {
    assert_eq!(
        TrainProtocol::default().loss_preset(),
        Some(LossPreset::Calibrated)
    );
    for p in LossPreset::ALL {
        let cfg = TrainProtocol::with_loss(p);
        assert_eq!(cfg.loss_preset(), Some(p));
        assert_eq!(LossPreset::parse(p.name()), Some(p));
    }
    let paper = TrainProtocol::with_loss(LossPreset::Paper);
    assert_eq!(
        paper.loss_weights,
        LossWeights {
            ranking: 1.0,
            score: 1.0,
            regular: 0.0,
            select: 0.0,
            rival: 0.0,
            mirror: 0.0,
            twin: 0.0,
        }
    );
    assert_eq!(
        (paper.virtual_soft_fraction, paper.soft_margin),
        (0.0, SoftMargin::Sample)
    );
    let reference = TrainProtocol::with_loss(LossPreset::Reference);
    assert_eq!(reference.loss_weights, LossWeights::default());
    let calibrated = TrainProtocol::default();
    assert_eq!(
        calibrated.loss_weights,
        LossWeights {
            select: CALIBRATED_SELECT_WEIGHT,
            rival: CALIBRATED_RIVAL_WEIGHT,
            mirror: CALIBRATED_MIRROR_WEIGHT,
            twin: CALIBRATED_TWIN_WEIGHT,
            ..LossWeights::default()
        }
    );
    assert_eq!(reference.virtual_soft_fraction, 0.0);
    // only the calibrated preset draws its samples next to the class faces
    assert_eq!(
        calibrated.edge_sample_fraction,
        CALIBRATED_EDGE_SAMPLE_FRACTION
    );
    assert_eq!(
        (reference.edge_sample_fraction, paper.edge_sample_fraction),
        (0.0, 0.0)
    );
    let mut custom = TrainProtocol::default();
    custom.virtual_soft_fraction = 0.3;
    assert_eq!(custom.loss_preset(), None);
    assert_eq!(LossPreset::parse("mse"), None);
}

#[test]
fn the_hinge_acts_under_the_reference_and_paper_presets_and_calibration_under_the_default() {
    let lib = library();
    for p in LossPreset::ALL {
        let cfg = TrainProtocol {
            iterations: 3,
            batch: 64,
            encoder: EncoderConfig {
                hidden: vec![32],
                dim: 16,
                activation: Activation::Tanh,
            },
            early_stop: None,
            ..TrainProtocol::with_loss(p)
        };
        let model = train(&lib, &cfg, &mut |_| {}).unwrap();
        let curve = &model.meta().curve;
        let ranking: f64 = curve.iter().map(|c| c.losses.ranking).sum();
        let calibration: f64 = curve.iter().map(|c| c.losses.calibration).sum();
        let regular: f64 = curve.iter().map(|c| c.losses.entity + c.losses.orth).sum();
        let select: f64 = curve.iter().map(|c| c.losses.select).sum();
        let rival: f64 = curve.iter().map(|c| c.losses.rival).sum();
        let mirror: f64 = curve.iter().map(|c| c.losses.mirror).sum();
        let twin: f64 = curve.iter().map(|c| c.losses.twin).sum();
        match p {
            LossPreset::Calibrated => {
                assert!(
                    calibration > 0.0 && select > 0.0 && rival > 0.0 && mirror > 0.0 && twin > 0.0,
                    "{p:?}: {curve:?}"
                );
            }
            LossPreset::Reference | LossPreset::Paper => {
                assert!(
                    ranking > 0.0
                        && calibration == 0.0
                        && select == 0.0
                        && rival == 0.0
                        && mirror == 0.0
                        && twin == 0.0,
                    "{p:?}: {curve:?}"
                );
            }
        }
        if p == LossPreset::Paper {
            // the regularisers are measured but weigh 0 in the total
            let first = &curve[0].losses;
            let want = first.ranking + first.score;
            assert!(
                (first.total - want).abs() < 1e-9 * want.max(1.0),
                "{first:?}"
            );
            assert!(regular >= 0.0);
        }
    }
}
