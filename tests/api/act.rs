//! `POST /v1/act`: a blend's actions are the weighted sum of its members' actor outputs where they
//! agree (the heavier member's where they oppose), a query acts with its decision, and bad
//! observations or weights are 4xx problems.

use serde_json::{json, Value};
use skillgraph::marl::policy::Policy;

use crate::helpers::{skills_dir, small_default_model, small_library_dir, spawn_app, spawn_server};

/// Deterministic observation rows of width 28 (values in [−1, 1]).
fn observations(rows: usize) -> Vec<Vec<f64>> {
    (0..rows)
        .map(|r| {
            (0..28)
                .map(|c| (((r * 31 + c * 17) % 41) as f64 / 20.0) - 1.0)
                .collect()
        })
        .collect()
}

fn local_actions(skill: &str, obs: &[Vec<f64>]) -> Vec<f32> {
    let bytes = std::fs::read(skills_dir().join(format!("{skill}.safetensors"))).unwrap();
    let flat: Vec<f32> = obs.iter().flatten().map(|v| *v as f32).collect();
    Policy::from_safetensors(&bytes)
        .unwrap()
        .act(&flat)
        .unwrap()
}

#[tokio::test]
async fn a_blend_acts_with_the_weighted_sum_of_its_agreeing_members() {
    let app = spawn_app().await;
    let obs = observations(50);
    let body = json!({
        "observations": obs,
        "decision": {"skills": [{"skill": "floc_3_fixed", "weight": 0.6}, {"skill": "floc_4_fixed", "weight": 0.4}]}
    });
    let r = app.post_json("/v1/act", &body, None).await;
    assert_eq!(r.status(), 200);
    let got: Value = r.json().await.unwrap();
    assert_eq!(got["obs_dim"], 28);
    assert_eq!(got["act_dim"], 2);
    let (a, b) = (
        local_actions("floc_3_fixed", &obs),
        local_actions("floc_4_fixed", &obs),
    );
    let actions = got["actions"].as_array().unwrap();
    assert_eq!(actions.len(), 50);
    for (i, row) in actions.iter().enumerate() {
        let (ra, rb) = (&a[i * 2..i * 2 + 2], &b[i * 2..i * 2 + 2]);
        let dot: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
        for j in 0..2 {
            // opposed actions (negative dot product): the heavier member, floc_3 at 0.6
            let want = if dot < 0.0 {
                ra[j] as f64
            } else {
                0.6 * ra[j] as f64 + 0.4 * rb[j] as f64
            };
            let v = row[j].as_f64().unwrap();
            assert!((v - want).abs() < 1e-6, "row {i} col {j}: {v} vs {want}");
        }
    }
    assert_ne!(a, b, "the two members act differently");
    // One member with weight 1 is that skill's actor.
    let single = json!({"observations": obs, "decision": {"skills": [{"skill": "floc_3_fixed", "weight": 1.0}]}});
    let got: Value = app
        .post_json("/v1/act", &single, None)
        .await
        .json()
        .await
        .unwrap();
    let first = got["actions"][0].as_array().unwrap();
    assert!((first[0].as_f64().unwrap() - a[0] as f64).abs() < 1e-7);
    app.stop().await;
}

#[tokio::test]
async fn a_query_acts_with_its_decision() {
    let app = spawn_server(&small_library_dir(), &small_default_model().await, |_| {}).await;
    let query = json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3]});
    let r = app
        .post_json(
            "/v1/act",
            &json!({"observations": observations(3), "query": query}),
            None,
        )
        .await;
    assert_eq!(r.status(), 200);
    assert!(r.headers().contains_key("x-model-version"));
    let got: Value = r.json().await.unwrap();
    let decided = &got["query"]["decision"];
    assert_eq!(decided["kind"], "select", "{decided}");
    assert_eq!(
        decided["skills"],
        json!([{"skill": "floc_3_fixed", "weight": 1.0}])
    );
    assert_eq!(got["skills"], decided["skills"]);
    assert_eq!(got["actions"].as_array().unwrap().len(), 3);
    app.stop().await;
}

#[tokio::test]
async fn bad_observations_and_decisions_are_problems_that_name_the_field() {
    let app = spawn_app().await;
    let blend = json!({"skills": [{"skill": "floc_3_fixed", "weight": 0.5}, {"skill": "floc_4_fixed", "weight": 0.5}]});
    let mut short = observations(3);
    short[1].pop();
    let cases = [
        (
            json!({"observations": short, "decision": blend}),
            422,
            "observations[1]",
        ),
        (
            json!({"observations": [], "decision": blend}),
            422,
            "observations",
        ),
        (
            json!({"observations": [vec![1e300; 28]], "decision": blend}),
            422,
            "observations[0][0]",
        ),
        (
            json!({"observations": observations(1), "decision": {"skills": [{"skill": "floc_3_fixed", "weight": 0.5}, {"skill": "floc_4_fixed", "weight": 0.4}]}}),
            422,
            "decision.skills",
        ),
        (
            json!({"observations": observations(1), "decision": {"skills": [{"skill": "floc_3_fixed", "weight": -1.0}, {"skill": "floc_4_fixed", "weight": 2.0}]}}),
            422,
            "decision.skills[0].weight",
        ),
        (json!({"observations": observations(1)}), 422, "decision"),
        (
            json!({"observations": observations(1), "decision": {"skills": [{"skill": "no_such_skill", "weight": 1.0}]}}),
            404,
            "",
        ),
    ];
    for (body, status, field) in cases {
        let r = app.post_json("/v1/act", &body, None).await;
        assert_eq!(r.status().as_u16(), status, "{body}");
        assert_eq!(r.headers()["content-type"], "application/problem+json");
        let p: Value = r.json().await.unwrap();
        if !field.is_empty() {
            assert_eq!(p["field"], field, "{p}");
        }
    }
    // A listed skill without a trained policy cannot act (while the library has one).
    let untrained: Value = app
        .get("/v1/skills?has_weights=false")
        .await
        .json()
        .await
        .unwrap();
    if let Some(name) = untrained["items"][0]["name"].as_str() {
        let body = json!({"observations": observations(1), "decision": {"skills": [{"skill": name, "weight": 1.0}]}});
        let r = app.post_json("/v1/act", &body, None).await;
        assert_eq!(r.status(), 404);
        let p: Value = r.json().await.unwrap();
        assert!(p["detail"].as_str().unwrap().contains("no weights"), "{p}");
    }
    app.stop().await;
}

/// Deterministic observation rows of any width.
fn observations_of(rows: usize, width: usize) -> Vec<Vec<f64>> {
    (0..rows)
        .map(|r| {
            (0..width)
                .map(|c| (((r * 29 + c * 13) % 37) as f64 / 18.0) - 1.0)
                .collect()
        })
        .collect()
}

/// The shipped adversarial skills observe health (32 values, docs/library.md): `/v1/act` takes
/// the width from the skill, acts like the local actor, and names the field for a 28-wide row.
#[tokio::test]
async fn an_adversarial_skill_acts_on_its_own_observation_width() {
    let app = spawn_app().await;
    let width = Policy::from_safetensors(
        &std::fs::read(skills_dir().join("adve_2_fixed.safetensors")).unwrap(),
    )
    .unwrap()
    .obs_dim();
    assert_eq!(width, 32, "the shipped adversarial skills observe health");
    let obs = observations_of(4, width);
    let decision = json!({"skills": [{"skill": "adve_2_fixed", "weight": 1.0}]});
    let r = app
        .post_json(
            "/v1/act",
            &json!({"observations": obs, "decision": decision}),
            None,
        )
        .await;
    let status = r.status();
    let got: Value = r.json().await.unwrap();
    assert_eq!(status, 200, "{got}");
    assert_eq!(got["obs_dim"], 32);
    let want = local_actions("adve_2_fixed", &obs);
    for (i, row) in got["actions"].as_array().unwrap().iter().enumerate() {
        for j in 0..2 {
            let v = row[j].as_f64().unwrap();
            assert!((v - f64::from(want[i * 2 + j])).abs() < 1e-6);
        }
    }
    let r = app
        .post_json(
            "/v1/act",
            &json!({"observations": observations_of(2, 28), "decision": decision}),
            None,
        )
        .await;
    assert_eq!(r.status(), 422);
    let problem: Value = r.json().await.unwrap();
    assert!(problem.to_string().contains("observations[0]"), "{problem}");
    app.stop().await;
}
