//! The library lifecycle: upload → retrain → the new skill is selected at its class centre, with
//! every query during the retrain answered; retire → gone after the next retrain; retrain
//! policies; activation of an older version; new families; listing.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use skillgraph::config::RetrainPolicy;
use skillgraph::graph::TrainProtocol;

use crate::helpers::{
    flocking_skill, skill_weights, spawn_app, spawn_app_with, tiny_protocol, TestApp, WAIT,
};

/// The class centre of the uploaded skill `floc_mid_fixed`: d_ref 0.6, r_perc 3 on the fixed
/// environment, between the library's d_ref 0.4 and 0.8 classes.
fn mid_query() -> Value {
    json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.6, 3]})
}

fn skills_in_ranking(r: &Value) -> Vec<String> {
    r["ranking"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["skill"].as_str().unwrap().to_string())
        .collect()
}

fn tiny() -> Value {
    serde_json::to_value(tiny_protocol()).unwrap()
}

async fn runs_with_trigger(app: &TestApp, trigger: &str) -> Vec<Value> {
    let page: Value = app
        .get("/v1/graph/runs?limit=500")
        .await
        .json()
        .await
        .unwrap();
    page["items"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["trigger"] == trigger)
        .cloned()
        .collect()
}

#[tokio::test]
async fn uploaded_skill_is_selected_after_retrain_and_gone_after_retire() {
    let app = Arc::new(spawn_app_with(|c| c.graph.train = TrainProtocol::default()).await);
    let weights = skill_weights(28, 2);
    let r = app
        .upload_skill(&flocking_skill("floc_mid_fixed", 0.6, 3.0), weights.clone())
        .await;
    assert_eq!(r.status(), 201);
    assert_eq!(r.headers()["location"], "/v1/skills/floc_mid_fixed");
    let skill: Value = r.json().await.unwrap();
    assert_eq!(skill["family"], "flocking");
    assert_eq!(skill["weights"]["size"], weights.len());
    let download = app.get("/v1/skills/floc_mid_fixed/weights").await;
    assert_eq!(
        download.headers()["etag"],
        format!("\"{}\"", skill["weights"]["sha256"].as_str().unwrap())
    );
    assert_eq!(download.bytes().await.unwrap().as_ref(), weights.as_slice());
    let status: Value = app.get("/v1/graph").await.json().await.unwrap();
    assert_eq!(status["stale"], true);
    let before = status["active_version"].clone();

    let done = Arc::new(AtomicBool::new(false));
    let (ok, failed) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let querying = {
        let (app, done, ok, failed) = (
            Arc::clone(&app),
            Arc::clone(&done),
            Arc::clone(&ok),
            Arc::clone(&failed),
        );
        tokio::spawn(async move {
            let mut versions = Vec::new();
            while !done.load(Ordering::Relaxed) {
                let r = app.query(&mid_query()).await;
                if r.status() == 200 {
                    ok.fetch_add(1, Ordering::Relaxed);
                    let v = r.json::<Value>().await.unwrap()["model_version"].clone();
                    if versions.last() != Some(&v) {
                        versions.push(v);
                    }
                } else {
                    failed.fetch_add(1, Ordering::Relaxed);
                }
            }
            versions
        })
    };
    let id = app.train(json!({})).await;
    let run = app.wait_run(id).await;
    done.store(true, Ordering::Relaxed);
    let versions = querying.await.unwrap();
    assert_eq!(run["status"], "succeeded", "{run}");
    assert_eq!(
        failed.load(Ordering::Relaxed),
        0,
        "queries failed during the retrain"
    );
    assert!(ok.load(Ordering::Relaxed) > 0);
    assert_eq!(
        versions.first(),
        Some(&before),
        "queries during training use the previous version"
    );
    eprintln!(
        "{} queries answered during the retrain, versions {versions:?}",
        ok.load(Ordering::Relaxed)
    );
    let iterations = run["iteration"].as_u64().unwrap();
    assert!(iterations > 0 && run["curve"].as_array().unwrap().len() as u64 == iterations);
    assert!(run["losses"]["total"].as_f64().unwrap() > 0.0);

    let r: Value = app.query(&mid_query()).await.json().await.unwrap();
    assert_eq!(r["model_version"], run["model_version"]);
    assert_eq!(r["decision"]["kind"], "select", "{}", r["decision"]);
    assert_eq!(r["ranking"][0]["skill"], "floc_mid_fixed");

    let operator = app.operator.clone();
    let r = app
        .post_json(
            "/v1/skills/floc_mid_fixed/retire",
            &json!({}),
            Some(&operator),
        )
        .await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.json::<Value>().await.unwrap()["status"], "retired");
    let again = app
        .post_json(
            "/v1/skills/floc_mid_fixed/retire",
            &json!({}),
            Some(&operator),
        )
        .await;
    assert_eq!(again.status(), 200, "retiring twice changes nothing");
    let id = app.train(tiny()).await;
    assert_eq!(app.wait_run(id).await["status"], "succeeded");
    let r: Value = app.query(&mid_query()).await.json().await.unwrap();
    assert!(!skills_in_ranking(&r).contains(&"floc_mid_fixed".to_string()));
    let listed: Value = app
        .get("/v1/skills?status=retired")
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(listed["items"][0]["name"], "floc_mid_fixed");
    Arc::try_unwrap(app).ok().unwrap().stop().await;
}

#[tokio::test]
async fn immediate_retrain_follows_an_upload() {
    let app = spawn_app_with(|c| c.graph.retrain = RetrainPolicy::Immediate).await;
    let before: Value = app.get("/v1/graph").await.json().await.unwrap();
    assert_eq!(
        app.upload_skill(&flocking_skill("floc_a", 0.6, 3.0), skill_weights(28, 2))
            .await
            .status(),
        201
    );
    let started = Instant::now();
    loop {
        let status: Value = app.get("/v1/graph").await.json().await.unwrap();
        if status["stale"] == false && status["training"].is_null() {
            assert_ne!(status["active_version"], before["active_version"]);
            break;
        }
        assert!(started.elapsed() < WAIT);
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let runs = runs_with_trigger(&app, "library_change").await;
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0]["status"], "succeeded");
    app.stop().await;
}

#[tokio::test]
async fn debounced_retrain_coalesces_changes_into_one_run() {
    let app = spawn_app_with(|c| {
        c.graph.retrain = RetrainPolicy::Debounced;
        c.graph.retrain_debounce_seconds = 0.5;
    })
    .await;
    for (name, d_ref) in [("floc_b", 0.5), ("floc_c", 0.7)] {
        assert_eq!(
            app.upload_skill(&flocking_skill(name, d_ref, 3.0), skill_weights(28, 2))
                .await
                .status(),
            201
        );
    }
    assert!(
        runs_with_trigger(&app, "library_change").await.is_empty(),
        "nothing before the quiet period"
    );
    let started = Instant::now();
    while runs_with_trigger(&app, "library_change")
        .await
        .iter()
        .all(|r| r["status"] != "succeeded")
    {
        assert!(started.elapsed() < WAIT);
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(800)).await;
    let runs = runs_with_trigger(&app, "library_change").await;
    assert_eq!(runs.len(), 1, "{runs:?}");
    assert_eq!(runs[0]["skills"], 8);
    app.stop().await;
}

#[tokio::test]
async fn activating_an_older_version_swaps_it_back_in() {
    let app = spawn_app().await;
    let first: Value = app.get("/readyz").await.json().await.unwrap();
    let id = app.train(json!({"seed": 7})).await;
    let run = app.wait_run(id).await;
    let second = run["model_version"].clone();
    assert_ne!(second, first["model_version"]);
    let r: Value = app.query(&mid_query()).await.json().await.unwrap();
    assert_eq!(r["model_version"], second);
    let path = format!(
        "/v1/graph/versions/{}/activate",
        first["model_version"].as_str().unwrap()
    );
    let r = app.post_json(&path, &json!({}), Some(&app.operator)).await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.json::<Value>().await.unwrap()["active"], true);
    let r: Value = app.query(&mid_query()).await.json().await.unwrap();
    assert_eq!(r["model_version"], first["model_version"]);
    let versions: Value = app.get("/v1/graph/versions").await.json().await.unwrap();
    assert_eq!(versions["total"], 2);
    assert_eq!(versions["items"][0]["version"], second, "newest first");
    assert_eq!(versions["items"][0]["run_id"], id);
    app.stop().await;
}

#[tokio::test]
async fn a_second_training_request_while_one_runs_is_refused() {
    let app = spawn_app().await;
    let id = app.train(json!({"iterations": 300})).await;
    let r = app
        .post_json("/v1/graph/train", &json!({}), Some(&app.operator))
        .await;
    assert_eq!(r.status(), 409);
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["type"], "urn:skillgraph:problem:training-in-progress");
    assert!(p["detail"].as_str().unwrap().contains(&id.to_string()));
    let live: Value = app
        .get(&format!("/v1/graph/runs/{id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(live["status"], "running");
    assert_eq!(app.wait_run(id).await["status"], "succeeded");
    app.stop().await;
}

#[tokio::test]
async fn a_new_family_is_queryable_after_the_retrain() {
    let app = spawn_app().await;
    let family = json!({"name": "formation", "features": [
        {"name": "v_max", "unit": "m/s", "min": 0, "max": 10, "tolerance": 0.05, "margin_weight": 0.0},
        {"name": "spacing", "unit": "m", "min": 0, "max": 5, "min_exclusive": true, "norm": [0.2, 1.0],
         "tolerance": 0.05, "margin_weight": 5.0}
    ]});
    let r = app
        .post_json("/v1/schema/families", &family, Some(&app.operator))
        .await;
    assert_eq!(r.status(), 201);
    let schema: Value = app.get("/v1/schema").await.json().await.unwrap();
    assert_eq!(schema["families"][2]["name"], "formation");
    let q = json!({"environment": [1, 6], "family": "formation", "task": [1, 0.5]});
    assert_eq!(
        app.query(&q).await.status(),
        422,
        "the active model predates the family"
    );
    let meta = json!({"name": "form_1", "environment": "fixed",
        "task": {"family": "formation", "features": {"v_max": 1, "spacing": 0.5}}, "obs_dim": 28, "act_dim": 2});
    assert_eq!(
        app.upload_skill(&meta, skill_weights(28, 2)).await.status(),
        201
    );
    let id = app.train(tiny()).await;
    assert_eq!(app.wait_run(id).await["status"], "succeeded");
    assert_eq!(app.query(&q).await.status(), 200);
    let tasks: Value = app.get("/v1/tasks").await.json().await.unwrap();
    assert!(tasks
        .as_array()
        .unwrap()
        .iter()
        .any(|t| t["name"] == "form_1" && t["family"] == "formation"));
    app.stop().await;
}

#[tokio::test]
async fn skills_list_filters_and_pages() {
    let app = spawn_app().await;
    let page: Value = app.get("/v1/skills").await.json().await.unwrap();
    assert_eq!(page["total"], 6);
    let adversarial: Value = app
        .get("/v1/skills?family=adversarial")
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(adversarial["total"], 2);
    let paged: Value = app
        .get("/v1/skills?limit=2&offset=1")
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(paged["items"].as_array().unwrap().len(), 2);
    assert_eq!(paged["items"][0]["name"], "floc_2_fixed");
    let unweighted: Value = app
        .get("/v1/skills?has_weights=false&task=floc_1")
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(unweighted["total"], 1);
    let envs: Value = app.get("/v1/environments").await.json().await.unwrap();
    assert_eq!(envs[0]["features"]["length"], json!([5.5, 6.5]));
    app.stop().await;
}
