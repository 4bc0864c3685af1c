//! Uploads admitted by behaviour: an uploaded skill is pending — listed, never answered — until
//! a worker's qualification in the simulator shows it passes the library's bar at its class; one
//! that fails stays pending with its figures until an operator forces it.

use std::time::Duration;

use reqwest::StatusCode;
use safetensors::tensor::{Dtype, TensorView};
use serde_json::{json, Value};
use skillgraph::store::tokens::Role;
use skillgraph::worker::{JobOutcome, WorkerOptions};
use tokio::sync::watch;

use crate::helpers::{skills_dir, spawn_app_with, tiny_protocol, TestApp};

/// A flocking skill that does nothing useful: every weight and bias of its actor and critic is
/// 0.01, so every agent drifts the same way whatever it sees.
fn do_nothing_weights() -> Vec<u8> {
    let layers = [
        ("actor.fc1", 16, 28),
        ("actor.fc2", 2, 16),
        ("critic.fc1", 16, 30),
        ("critic.fc2", 1, 16),
    ];
    let data: Vec<(String, Vec<usize>, Vec<u8>)> = layers
        .iter()
        .flat_map(|&(name, out, inp)| {
            let value = |n: usize| (0..n).flat_map(|_| 0.01f32.to_le_bytes()).collect();
            [
                (format!("{name}.weight"), vec![out, inp], value(out * inp)),
                (format!("{name}.bias"), vec![out], value(out)),
            ]
        })
        .collect();
    let views: Vec<(String, TensorView<'_>)> = data
        .iter()
        .map(|(n, s, d)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, s.clone(), d).unwrap(),
            )
        })
        .collect();
    safetensors::serialize(views, None).unwrap()
}

/// Upload metadata for a new flocking class in the fixed arena, not forced.
fn upload_meta(name: &str, d_ref: [f64; 2], r_perc: [f64; 2]) -> Value {
    json!({
        "name": name,
        "environment": "fixed",
        "task": {"name": name, "family": "flocking",
                 "features": {"v_max": 1, "v_min": 0, "d_ref": d_ref, "r_perc": r_perc}},
        "obs_dim": 28,
        "act_dim": 2,
        "provenance": "admission test"
    })
}

/// Runs one worker job with the full swarm and two evaluation episodes.
async fn qualify_one(app: &TestApp) -> Vec<JobOutcome> {
    let token = app.token(Role::Worker).await;
    let mut o = WorkerOptions::new(app.base.clone(), Some(token), "qualifier");
    o.poll = Duration::from_millis(100);
    o.eval_episodes = Some(2);
    o.max_jobs = Some(1);
    let (_stop, stopped) = watch::channel(false);
    skillgraph::worker::run(o, stopped).await.unwrap()
}

async fn skill(app: &TestApp, name: &str) -> Value {
    app.get(&format!("/v1/skills/{name}"))
        .await
        .json()
        .await
        .unwrap()
}

/// The skills a query at d_ref 0.6 ranks (all of the active model's flocking skills).
async fn ranked_at_0_6(app: &TestApp) -> Vec<String> {
    let q = json!({"environment": ["fixed", 6], "family": "flocking",
                   "task": [1, 0, 0.6, 3], "top_k": 100});
    let r: Value = app.query(&q).await.json().await.unwrap();
    r["ranking"]
        .as_array()
        .unwrap_or_else(|| panic!("{r}"))
        .iter()
        .map(|s| s["skill"].as_str().unwrap().to_string())
        .collect()
}

async fn retrain(app: &TestApp) {
    let id = app.train(json!({})).await;
    let run = app.wait_run(id).await;
    assert_eq!(run["status"], "succeeded", "{run}");
}

#[tokio::test]
async fn an_upload_with_do_nothing_weights_stays_pending_and_is_not_selected_until_forced() {
    let app = spawn_app_with(|c| c.graph.train = tiny_protocol()).await;
    let r = app
        .upload_skill(
            &upload_meta("floc_idle", [0.55, 0.65], [2.5, 3.5]),
            do_nothing_weights(),
        )
        .await;
    assert_eq!(r.status(), StatusCode::CREATED);
    let stored: Value = r.json().await.unwrap();
    assert_eq!(stored["admission"]["state"], "pending", "{stored}");
    assert!(stored["admission"]["qualification"].is_null());
    // Its qualify job is queued, and the library the graph trains on has not changed.
    let jobs: Value = app.get("/v1/jobs").await.json().await.unwrap();
    let job = &jobs["items"][0];
    assert_eq!(
        (&job["kind"], &job["status"], &job["base_skill"]),
        (&json!("qualify"), &json!("queued"), &json!("floc_idle")),
        "{jobs}"
    );
    let target: Vec<f64> = serde_json::from_value(job["task"].clone()).unwrap();
    let centre = [1.0, 0.0, 0.6, 3.0];
    assert!(
        target.iter().zip(centre).all(|(a, b)| (a - b).abs() < 1e-9),
        "the class centre is the target: {target:?}"
    );
    let graph: Value = app.get("/v1/graph").await.json().await.unwrap();
    assert_eq!(graph["stale"], false, "{graph}");

    let outcomes = qualify_one(&app).await;
    assert_eq!(outcomes, [JobOutcome::Completed("floc_idle".into())]);
    let judged = skill(&app, "floc_idle").await;
    let q = &judged["admission"]["qualification"];
    assert_eq!(judged["admission"]["state"], "pending", "{judged}");
    assert_eq!(q["bar"]["passed"], false, "{q}");
    assert_eq!(
        (&q["first_seed"], &q["episodes"]),
        (&json!(200), &json!(2)),
        "{q}"
    );
    let id = job["id"].as_i64().unwrap();
    let finished: Value = app
        .get(&format!("/v1/jobs/{id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(finished["status"], "succeeded", "{finished}");
    assert_eq!(finished["progress"]["qualification"]["bar"], q["bar"]);

    // Retrained, the graph still does not know it.
    retrain(&app).await;
    assert!(!ranked_at_0_6(&app).await.contains(&"floc_idle".to_string()));

    // Only an operator can force it; then it joins the library and the next model.
    let worker = app.token(Role::Worker).await;
    let denied = app
        .post_json("/v1/skills/floc_idle/force", &json!({}), Some(&worker))
        .await;
    assert_eq!(denied.status(), StatusCode::FORBIDDEN);
    let forced = app
        .post_json(
            "/v1/skills/floc_idle/force",
            &json!({}),
            Some(&app.operator),
        )
        .await;
    assert_eq!(forced.status(), StatusCode::OK);
    let forced: Value = forced.json().await.unwrap();
    assert_eq!(forced["admission"]["state"], "forced", "{forced}");
    assert!(
        forced["admission"]["forced_by"]
            .as_str()
            .unwrap()
            .starts_with("token "),
        "{forced}"
    );
    assert_eq!(forced["admission"]["qualification"], *q, "the figures stay");
    let again = app
        .post_json(
            "/v1/skills/floc_idle/force",
            &json!({}),
            Some(&app.operator),
        )
        .await;
    assert_eq!(again.status(), StatusCode::CONFLICT);
    let graph: Value = app.get("/v1/graph").await.json().await.unwrap();
    assert_eq!(graph["stale"], true, "{graph}");
    retrain(&app).await;
    assert!(ranked_at_0_6(&app).await.contains(&"floc_idle".to_string()));
    // The console shows the skill's admission.
    let page = app.get("/ui/skills/floc_idle").await.text().await.unwrap();
    assert!(
        page.contains("forced") && page.contains("Qualification"),
        "{page}"
    );
    app.stop().await;
}

#[tokio::test]
async fn a_skill_that_passes_the_bar_at_its_class_is_admitted() {
    let app = spawn_app_with(|_| {}).await;
    // floc_5_fixed's trained weights, uploaded for its own class (not in the small library).
    let weights = std::fs::read(skills_dir().join("floc_5_fixed.safetensors")).unwrap();
    let r = app
        .upload_skill(
            &upload_meta("floc_5_upload", [0.35, 0.45], [3.5, 4.5]),
            weights,
        )
        .await;
    assert_eq!(r.status(), StatusCode::CREATED);
    let outcomes = qualify_one(&app).await;
    assert_eq!(outcomes, [JobOutcome::Completed("floc_5_upload".into())]);
    let judged = skill(&app, "floc_5_upload").await;
    assert_eq!(judged["admission"]["state"], "admitted", "{judged}");
    let q = &judged["admission"]["qualification"];
    assert_eq!(q["bar"]["passed"], true, "{q}");
    assert_eq!(q["evaluation"]["family"], "flocking", "{q}");
    let graph: Value = app.get("/v1/graph").await.json().await.unwrap();
    assert_eq!(graph["stale"], true, "the library changed: {graph}");
    app.stop().await;
}

#[tokio::test]
async fn a_forced_upload_is_admitted_at_once_and_queues_no_qualification() {
    let app = spawn_app_with(|_| {}).await;
    let mut meta = upload_meta("floc_forced", [0.55, 0.65], [2.5, 3.5]);
    meta["force"] = json!(true);
    let r = app.upload_skill(&meta, do_nothing_weights()).await;
    assert_eq!(r.status(), StatusCode::CREATED);
    let stored: Value = r.json().await.unwrap();
    assert_eq!(stored["admission"]["state"], "forced", "{stored}");
    assert!(
        stored["admission"]["forced_by"]
            .as_str()
            .unwrap()
            .contains(" at "),
        "{stored}"
    );
    let jobs: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(jobs["total"], 0, "{jobs}");
    let graph: Value = app.get("/v1/graph").await.json().await.unwrap();
    assert_eq!(graph["stale"], true, "{graph}");
    app.stop().await;
}
