//! Probes, metrics, request ids, compression, problem bodies outside the handlers, the
//! not-ready phase before the first model, and the shipped model on a fresh server.

use std::time::{Duration, Instant};

use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{
    paper_model, skills_dir, small_library_dir, small_model, spawn_app, spawn_app_with,
    spawn_server, tiny_protocol, wait_ready, WAIT,
};

fn centre_query() -> Value {
    json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3]})
}

#[tokio::test]
async fn healthz_and_readyz_answer_with_the_active_version() {
    let app = spawn_app().await;
    let r = app.get("/healthz").await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.json::<Value>().await.unwrap(), json!({"status": "ok"}));
    let ready: Value = app.get("/readyz").await.json().await.unwrap();
    assert_eq!(ready["ready"], true);
    let status: Value = app.get("/v1/graph").await.json().await.unwrap();
    assert_eq!(ready["model_version"], status["active_version"]);
    assert_eq!(status["stale"], false);
    app.stop().await;
}

#[tokio::test]
async fn queries_answer_503_with_retry_after_until_the_first_model_is_active() {
    let model = small_model().await;
    let app = spawn_server(&small_library_dir(), &model, |c| {
        c.graph.import_model = None;
        c.graph.train = skillgraph::graph::TrainProtocol {
            iterations: 300,
            ..tiny_protocol()
        };
    })
    .await;
    for path in ["/readyz", "/v1/query"] {
        let r = if path == "/readyz" {
            app.get(path).await
        } else {
            app.query(&centre_query()).await
        };
        assert_eq!(r.status(), StatusCode::SERVICE_UNAVAILABLE, "{path}");
        assert_eq!(r.headers()["retry-after"], "5");
        assert_eq!(r.headers()["content-type"], "application/problem+json");
        let p: Value = r.json().await.unwrap();
        assert_eq!(p["type"], "urn:skillgraph:problem:not-ready");
        assert!(
            p["detail"].as_str().unwrap().contains("being trained"),
            "{p}"
        );
    }
    let status: Value = app.get("/v1/graph").await.json().await.unwrap();
    assert_eq!(status["ready"], false);
    assert_eq!(status["training"]["trigger"], "startup");
    let started = Instant::now();
    while app.get("/readyz").await.status() != 200 {
        assert!(started.elapsed() < WAIT);
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(app.query(&centre_query()).await.status(), 200);
    app.stop().await;
}

#[tokio::test]
async fn metrics_count_requests_per_route_and_decisions_by_kind() {
    let app = spawn_app().await;
    assert_eq!(app.query(&centre_query()).await.status(), 200);
    app.get("/v1/skills/floc_1_fixed").await;
    let text = app.get("/metrics").await.text().await.unwrap();
    assert!(
        text.contains("http_requests_total{method=\"POST\",route=\"/v1/query\",status=\"200\"}"),
        "{text}"
    );
    assert!(text.contains("route=\"/v1/skills/{name}\""), "{text}");
    assert!(
        text.contains("http_request_duration_seconds_bucket"),
        "{text}"
    );
    assert!(
        text.contains("skillgraph_query_decisions_total{kind="),
        "{text}"
    );
    assert!(
        text.contains("skillgraph_active_model_info{version="),
        "{text}"
    );
    app.stop().await;
}

#[tokio::test]
async fn request_ids_are_generated_or_echoed() {
    let app = spawn_app().await;
    let r = app.get("/healthz").await;
    let id = r.headers()["x-request-id"].to_str().unwrap();
    assert_eq!(id.len(), 36, "a UUID: {id}");
    let r = app
        .client
        .get(app.url("/healthz"))
        .header("x-request-id", "abc-123")
        .send()
        .await
        .unwrap();
    assert_eq!(r.headers()["x-request-id"], "abc-123");
    app.stop().await;
}

#[tokio::test]
async fn unknown_routes_and_methods_answer_problem_json() {
    let app = spawn_app().await;
    let r = app.get("/v1/nothing").await;
    assert_eq!(r.status(), 404);
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    assert_eq!(
        r.json::<Value>().await.unwrap()["type"],
        "urn:skillgraph:problem:no-route"
    );
    let r = app
        .client
        .delete(app.url("/v1/query"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 405);
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["status"], 405);
    assert_eq!(p["title"], "Method Not Allowed");
    app.stop().await;
}

#[tokio::test]
async fn responses_are_compressed_when_the_client_accepts_gzip() {
    let app = spawn_app().await;
    let r = app
        .client
        .get(app.url("/openapi.yaml"))
        .header("accept-encoding", "gzip")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-encoding"], "gzip");
    app.stop().await;
}

#[tokio::test]
async fn queries_by_feature_name_answer_like_vectors() {
    let app = spawn_app_with(|_| {}).await;
    let by_vector: Value = app.query(&centre_query()).await.json().await.unwrap();
    let named = json!({
        "environment": {"boundary": "fixed", "length": 6},
        "family": "flocking",
        "task": {"v_max": 1, "v_min": 0, "d_ref": 0.4, "r_perc": 3}
    });
    let by_name: Value = app.query(&named).await.json().await.unwrap();
    assert_eq!(by_vector, by_name);
    let r: Value = app.query(&json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3], "top_k": 2})).await.json().await.unwrap();
    assert_eq!(r["ranking"].as_array().unwrap().len(), 2);
    app.stop().await;
}

/// The version of the library's shipped model (`skills/graph.safetensors`).
fn shipped_version() -> String {
    let bytes = std::fs::read(skills_dir().join("graph.safetensors")).unwrap();
    skillgraph::graph::GraphModel::from_bytes(&bytes)
        .unwrap()
        .version()
        .to_string()
}

#[tokio::test]
async fn a_fresh_server_imports_the_shipped_model_when_it_matches_the_library() {
    let model = paper_model().await;
    let app = spawn_server(&skills_dir(), &model, |c| c.graph.import_model = None).await;
    // ready at once: nothing was trained
    let ready: Value = app.get("/readyz").await.json().await.unwrap();
    assert_eq!(ready["ready"], true, "{ready}");
    assert_eq!(ready["model_version"], shipped_version());
    app.stop().await;
}

#[tokio::test]
async fn a_shipped_model_of_another_library_is_ignored_and_the_first_training_runs() {
    // the small library beside a copy of the full library's shipped model
    let dir = tempfile::tempdir().unwrap();
    let small = small_library_dir();
    for entry in std::fs::read_dir(&small).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, dir.path().join(path.file_name().unwrap())).unwrap();
    }
    std::fs::copy(
        skills_dir().join("graph.safetensors"),
        dir.path().join("graph.safetensors"),
    )
    .unwrap();
    let model = small_model().await;
    let app = spawn_server(dir.path(), &model, |c| c.graph.import_model = None).await;
    let ready = wait_ready(&app.client, &app.base).await;
    let version = ready["model_version"].as_str().unwrap().to_string();
    assert_ne!(version, shipped_version());
    let status: Value = app.get("/v1/graph").await.json().await.unwrap();
    assert_eq!(status["active_version"], version);
    let runs: Value = app
        .get_as_operator("/v1/graph/runs")
        .await
        .json()
        .await
        .unwrap();
    assert!(runs.to_string().contains("startup"), "{runs}");
    app.stop().await;
}
