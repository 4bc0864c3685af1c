//! The blend `/v1/act` serves, at the paper's stage-3 query (fixed arena, d_ref 0.6, r_perc 3:
//! `floc_4_fixed` 0.502 + `floc_3_fixed` 0.498, the shipped model's decision), does at least as
//! well as its better member on the library's bar, on a pinned evaluation seed
//! (docs/answers.md#blends).

use std::path::Path;

use skillgraph_marl::atlas::measure_at;
use skillgraph_marl::bars::{BarMetrics, FLOCKING_FIXED_MIN_ORDER};
use skillgraph_marl::evaluate::EvalConfig;
use skillgraph_marl::policy::Policy;
use skillgraph_sim::{Boundary, Family};

fn skill(name: &str) -> Policy {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../skills/{name}.safetensors"));
    Policy::from_safetensors(&std::fs::read(path).unwrap()).unwrap()
}

fn figures(m: BarMetrics) -> (f64, f64) {
    match m {
        BarMetrics::Flocking {
            distance_error_ratio,
            order,
        } => (distance_error_ratio, order),
        BarMetrics::Adversarial { .. } => panic!("flocking expected"),
    }
}

#[test]
fn the_stage3_blend_does_at_least_as_well_as_its_better_member() {
    let (a, b) = (skill("floc_3_fixed"), skill("floc_4_fixed"));
    let eval = EvalConfig {
        episodes: 1,
        first_seed: 200,
        ..EvalConfig::default()
    };
    let (env, task) = ([1.0, 6.0], [1.0, 0.0, 0.6, 3.0]);
    let at = |members: &[(&Policy, f64)]| {
        measure_at(members, Family::Flocking, &env, &task, &eval)
            .unwrap()
            .0
    };
    let members = [at(&[(&a, 1.0)]), at(&[(&b, 1.0)])];
    let better = members
        .iter()
        .max_by(|x, y| {
            x.score(Boundary::Fixed)
                .total_cmp(&y.score(Boundary::Fixed))
        })
        .copied()
        .unwrap();
    let blend = at(&[(&b, 0.502), (&a, 0.498)]);
    let ((ratio, order), (better_ratio, better_order)) = (figures(blend), figures(better));
    // The bar's criteria: distance at least as close as the better member's, order on the same side
    // of its bar (the leading member sets the heading, so the order itself lies a few hundredths
    // below the better member's), and the bar score at least as high.
    let bar = FLOCKING_FIXED_MIN_ORDER;
    assert!(
        ratio <= better_ratio
            && (order >= bar) == (better_order >= bar)
            && blend.score(Boundary::Fixed) >= better.score(Boundary::Fixed),
        "blend {blend:?} vs better member {better:?}"
    );
}
