//! Families are data: a library with a third family (`formation`) trains and answers queries with
//! no code change; training is reproducible by seed.

use std::collections::BTreeMap;

use skillgraph_graph::encoder::{Activation, EncoderConfig};
use skillgraph_graph::manifest::{ClassValue, SkillEntry, TaskClass};
use skillgraph_graph::schema::{Family, Feature};
use skillgraph_graph::train::train;
use skillgraph_graph::{DecisionConfig, FeatureInput, Library, Query, TrainProtocol};

/// A feature with domain [0, 10], normalised over `norm`.
fn feature(name: &str, norm: [f64; 2], tolerance: f64, margin_weight: f64) -> Feature {
    Feature {
        norm: Some(norm),
        ..Feature::numeric(name, 0.0, 10.0, tolerance, margin_weight)
    }
}

/// The shipped schema plus `formation` (v_max, spacing, rows), two flocking and three formation tasks.
fn library_with_formation() -> Library {
    let shipped =
        Library::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills"))
            .unwrap();
    let mut lib = Library::new(shipped.schema.clone());
    lib.schema.families.push(Family {
        name: "formation".into(),
        features: vec![
            feature("v_max", [0.95, 1.05], 0.05, 0.0),
            feature("spacing", [0.25, 0.65], 0.05, 2.0),
            feature("rows", [1.9, 4.1], 0.1, 2.0),
        ],
    });
    lib.environments = shipped.environments.clone();
    let class = |pairs: &[(&str, ClassValue)]| -> BTreeMap<String, ClassValue> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect()
    };
    use ClassValue::{Number as N, Range as R};
    lib.tasks = shipped
        .tasks
        .iter()
        .filter(|t| t.name == "floc_3" || t.name == "floc_4")
        .cloned()
        .collect();
    for (i, (spacing, rows)) in [(0.3, 2.0), (0.6, 2.0), (0.3, 4.0)].iter().enumerate() {
        lib.tasks.push(TaskClass {
            name: format!("form_{}", i + 1),
            family: "formation".into(),
            features: class(&[
                ("v_max", N(1.0)),
                ("spacing", R([spacing - 0.05, spacing + 0.05])),
                ("rows", R([rows - 0.1, rows + 0.1])),
            ]),
        });
    }
    for t in &lib.tasks {
        for e in ["fixed", "periodic"] {
            lib.skills.push(SkillEntry {
                name: format!("{}_{e}", t.name),
                environment: e.into(),
                task: t.name.clone(),
                obs_dim: 28,
                act_dim: 2,
                weights: None,
                metrics: None,
                curve: None,
                provenance: None,
            });
        }
    }
    lib
}

fn small_protocol(seed: u64) -> TrainProtocol {
    TrainProtocol {
        seed,
        iterations: 80,
        batch: 128,
        encoder: EncoderConfig {
            hidden: vec![64, 64],
            dim: 32,
            activation: Activation::Tanh,
        },
        early_stop: None,
        ..TrainProtocol::default()
    }
}

#[test]
fn a_third_family_added_as_data_trains_and_queries() {
    let lib = library_with_formation();
    let model = train(&lib, &small_protocol(11), &mut |_| {}).unwrap();
    let cfg = DecisionConfig::default();
    for (name, spacing, rows) in [
        ("form_1_fixed", 0.3, 2.0),
        ("form_2_fixed", 0.6, 2.0),
        ("form_3_fixed", 0.3, 4.0),
    ] {
        let q = Query::vectors(&[1.0, 6.0], "formation", &[1.0, spacing, rows]);
        let r = model.query(&q, &cfg).unwrap();
        assert_eq!(&*r.ranking[0].skill, name, "{:?}", &r.ranking[..3]);
    }
    // features by name work for the new family too, and its feature list is enforced
    let named = Query {
        task: FeatureInput::Named(
            [("v_max", 1.0), ("spacing", 0.6), ("rows", 2.0)]
                .iter()
                .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
                .collect(),
        ),
        ..Query::vectors(&[0.0, 6.0], "formation", &[])
    };
    assert_eq!(
        &*model.query(&named, &cfg).unwrap().ranking[0].skill,
        "form_2_periodic"
    );
    let bad = Query::vectors(&[1.0, 6.0], "formation", &[1.0, 0.3]);
    assert_eq!(model.query(&bad, &cfg).unwrap_err().field(), Some("task"));
}

#[test]
fn two_runs_with_the_same_seed_give_the_same_model() {
    let lib = library_with_formation();
    let cfg = TrainProtocol {
        iterations: 15,
        ..small_protocol(5)
    };
    let a = train(&lib, &cfg, &mut |_| {}).unwrap();
    let b = train(&lib, &cfg, &mut |_| {}).unwrap();
    assert_eq!(a.version(), b.version());
    assert_eq!(a.meta().curve, b.meta().curve);
    let c = train(&lib, &TrainProtocol { seed: 6, ..cfg }, &mut |_| {}).unwrap();
    assert_ne!(a.version(), c.version());
}
