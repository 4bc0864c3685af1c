//! A large library is answered through the half-precision screen (`skillgraph_graph::screen`):
//! every answer — ranking, scores and decision — equals the full-precision pass over all skills.
//! The library is the shipped model's 32 trained skills followed by synthetic ones, so the paper
//! cases still select, blend and refine among them.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skillgraph_graph::{paper, DecisionConfig, GraphModel, Library, Query};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn shipped() -> (GraphModel, Vec<paper::PaperCase>) {
    let skills = root().join("skills");
    let library = Library::load(&skills).unwrap();
    let path = skills.join(skillgraph_graph::model::SHIPPED_MODEL_FILE);
    (
        GraphModel::load(&path, &library).unwrap(),
        paper::load(&skills).unwrap(),
    )
}

/// The paper cases, then the same points moved by up to ±10 % per numeric feature, each with the
/// default settings, a low `alpha_low` (a wide blend band) and several `top_k`.
fn queries(cases: &[paper::PaperCase]) -> Vec<Query> {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut out = Vec::new();
    for c in cases {
        for moved in 0..4 {
            // The leading codes (environment type; v_max, v_min) stay as they are.
            let mut jitter = |v: &[f64], codes: usize| -> Vec<f64> {
                v.iter()
                    .enumerate()
                    .map(|(i, x)| {
                        if moved == 0 || i < codes {
                            *x
                        } else {
                            x * (1.0 + rng.random_range(-0.1..0.1))
                        }
                    })
                    .collect()
            };
            let q = Query::vectors(&jitter(&c.environment, 1), &c.family, &jitter(&c.task, 2));
            for (alpha_low, top_k) in [(None, None), (Some(0.2), Some(5)), (None, Some(1))] {
                let mut q = q.clone();
                q.alpha_low = alpha_low;
                q.top_k = top_k;
                out.push(q);
            }
            let mut wide = q.clone();
            wide.top_k = Some(300);
            out.push(wide);
        }
    }
    out
}

#[test]
fn a_screened_library_answers_exactly_as_the_full_pass() {
    let (model, cases) = shipped();
    let screened = model.with_synthetic_skills(20_000, 3);
    let full = screened.clone().unscreened();
    assert!(screened.is_screened() && !full.is_screened());
    let defaults = DecisionConfig::default();
    let qs = queries(&cases);
    for q in &qs {
        let (got, want) = (
            screened.query(q, &defaults).unwrap(),
            full.query(q, &defaults).unwrap(),
        );
        assert_eq!(got, want, "{q:?}");
    }
    // The paper cases keep their decisions among 20 000 skills.
    for c in &cases {
        let got = screened.query(&c.query(), &defaults).unwrap();
        c.check(&got).unwrap_or_else(|e| panic!("{}: {e}", c.name));
    }
    // A batch goes through the same screen (a batch encodes through the matrix product, so
    // it is compared with a full-pass batch, not with single queries).
    let got = screened.query_batch(&qs, &defaults);
    let want = full.query_batch(&qs, &defaults);
    for ((q, got), want) in qs.iter().zip(got).zip(want) {
        assert_eq!(got.unwrap(), want.unwrap(), "{q:?}");
    }
}

#[test]
fn small_libraries_are_not_screened() {
    let (model, _) = shipped();
    assert!(!model.is_screened());
    assert!(!model.with_synthetic_skills(8_000, 3).is_screened());
}
