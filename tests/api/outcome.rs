//! Every answer says what to expect: `/v1/query` carries the acting skill's (or blend's)
//! expected figures from the outcome atlas shipped beside the library, the cells they came from,
//! and whether they miss the library's bar; without an atlas, `expected` is null.

use serde_json::{json, Value};
use skillgraph::marl::atlas::{self, Atlas, ATLAS_FILE};

use crate::helpers::{skills_dir, spawn_app, spawn_paper_app};

/// The acting members of an answer: the selected skill, the blend, or a refine's base.
fn acting(answer: &Value) -> Vec<(String, f64)> {
    let d = &answer["decision"];
    if d["kind"] == "refine" {
        return vec![(d["base"].as_str().unwrap().to_string(), 1.0)];
    }
    d["skills"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m["skill"].as_str().unwrap().to_string(),
                m["weight"].as_f64().unwrap(),
            )
        })
        .collect()
}

#[tokio::test]
async fn the_expected_outcome_is_the_atlas_lookup_of_the_acting_skills() {
    let app = spawn_paper_app().await;
    let shipped = Atlas::load(&skills_dir().join(ATLAS_FILE)).unwrap();
    let queries = [
        json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3]}),
        json!({"environment": [0, 6], "family": "flocking", "task": [1, 0, 0.6, 3]}),
        json!({"environment": [1, 6], "family": "adversarial", "task": [1, 0, 1, 3, 0.3]}),
    ];
    for q in &queries {
        let answer: Value = app.query(q).await.json().await.unwrap();
        let members = acting(&answer);
        let refs: Vec<(&str, f64)> = members.iter().map(|(s, w)| (s.as_str(), *w)).collect();
        let env: Vec<f64> = serde_json::from_value(q["environment"].clone()).unwrap();
        let task: Vec<f64> = serde_json::from_value(q["task"].clone()).unwrap();
        let want = atlas::expected(&shipped, &refs, &env, &task)
            .unwrap_or_else(|| panic!("the shipped atlas covers {members:?}: {answer}"));
        let got = &answer["expected"];
        assert_eq!(got["metrics"], json!(want.metrics), "{answer}");
        assert_eq!(got["misses_bar"], want.misses_bar, "{answer}");
        let cells: Vec<(Vec<f64>, f64)> = got["cells"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    serde_json::from_value(c["task"].clone()).unwrap(),
                    c["weight"].as_f64().unwrap(),
                )
            })
            .collect();
        assert!(!cells.is_empty(), "{answer}");
        assert!(
            (cells.iter().map(|(_, w)| w).sum::<f64>() - 1.0).abs() < 1e-9,
            "{answer}"
        );
        for ((task, w), used) in cells.iter().zip(&want.cells) {
            assert_eq!((task, *w), (&used.task, used.weight), "{answer}");
        }
    }
    app.stop().await;
}

#[tokio::test]
async fn without_an_atlas_the_expected_outcome_is_null() {
    // The small test library is written without the atlas file.
    let app = spawn_app().await;
    let q = json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3]});
    let answer: Value = app.query(&q).await.json().await.unwrap();
    assert!(answer["expected"].is_null(), "{answer}");
    assert!(answer["decision"]["kind"].is_string(), "{answer}");
    app.stop().await;
}
