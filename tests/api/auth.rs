//! The auth matrix (anonymous / bad token / query / worker / operator × route kinds), the
//! generated operator token file, closed reads, and `skillgraph token create`.

use std::os::unix::fs::PermissionsExt;

use reqwest::{Method, StatusCode};
use serde_json::json;
use skillgraph::store::tokens::Role;

use crate::helpers::{spawn_app, spawn_app_with, TestApp};

/// One request per route kind; the operate request touches nothing (unknown version).
async fn status_of(app: &TestApp, kind: &str, token: Option<&str>) -> StatusCode {
    let (method, path, body) = match kind {
        "public" => (Method::GET, "/healthz", None),
        "read" => (Method::GET, "/v1/skills", None),
        "query" => (
            Method::POST,
            "/v1/query",
            Some(json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3]})),
        ),
        "operate" => (
            Method::POST,
            "/v1/graph/versions/g000000000000/activate",
            None,
        ),
        other => unreachable!("{other}"),
    };
    let mut req = app.client.request(method, app.url(path));
    if let Some(body) = body {
        req = req.json(&body);
    }
    if let Some(t) = token {
        req = req.bearer_auth(t);
    }
    req.send().await.unwrap().status()
}

#[tokio::test]
async fn each_role_reaches_exactly_its_route_kinds() {
    let app = spawn_app().await;
    let query = app.token(Role::Query).await;
    let worker = app.token(Role::Worker).await;
    let operator = app.operator.clone();
    let bad = "sg_0000000000000000000000000000000000000000000000000000000000000000".to_string();
    let callers: [(&str, Option<&str>); 5] = [
        ("anonymous", None),
        ("bad token", Some(&bad)),
        ("query", Some(&query)),
        ("worker", Some(&worker)),
        ("operator", Some(&operator)),
    ];
    let expected = [
        // public, read, query, operate (404: the version does not exist, the call got through)
        [200, 200, 200, 401],
        [200, 401, 401, 401],
        [200, 200, 200, 403],
        [200, 200, 200, 403],
        [200, 200, 200, 404],
    ];
    for ((caller, token), want) in callers.iter().zip(expected) {
        for (kind, want) in ["public", "read", "query", "operate"].iter().zip(want) {
            let got = status_of(&app, kind, *token).await;
            assert_eq!(got.as_u16(), want, "{caller} on {kind}");
        }
    }
    let r = app
        .client
        .get(app.url("/v1/skills"))
        .bearer_auth(&bad)
        .send()
        .await
        .unwrap();
    assert_eq!(r.headers()["www-authenticate"], "Bearer");
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    let r = app
        .client
        .get(app.url("/v1/skills"))
        .header("authorization", "Basic eDp5")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    app.stop().await;
}

#[tokio::test]
async fn closed_reads_need_a_token_for_every_v1_route() {
    let app = spawn_app_with(|c| c.auth.anonymous_reads = false).await;
    let query = app.token(Role::Query).await;
    assert_eq!(status_of(&app, "public", None).await, 200);
    assert_eq!(status_of(&app, "read", None).await, 401);
    assert_eq!(status_of(&app, "query", None).await, 401);
    assert_eq!(status_of(&app, "read", Some(&query)).await, 200);
    assert_eq!(status_of(&app, "query", Some(&query)).await, 200);
    app.stop().await;
}

#[tokio::test]
async fn first_start_writes_an_operator_token_readable_only_by_the_owner() {
    let app = spawn_app().await;
    let path = app.data_dir.path().join("operator.token");
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    assert!(app.operator.starts_with("sg_") && app.operator.len() == 67);
    assert_eq!(
        app.service
            .authenticate(&app.operator)
            .await
            .unwrap()
            .and_then(|c| c.role),
        Some(Role::Operator)
    );
    let mut conn = app.service.store().read().await.unwrap();
    let (stored,): (String,) = crate::on_backend!(conn, |c| {
        sqlx::query_as("SELECT token_sha256 FROM api_tokens WHERE role = 'operator'")
            .fetch_one(c)
            .await
            .unwrap()
    });
    assert_ne!(stored, app.operator, "tokens are stored hashed");
    app.stop().await;
}

#[tokio::test]
async fn configured_operator_token_is_accepted() {
    let app =
        spawn_app_with(|c| c.auth.operator_token = Some("configured-secret-token".into())).await;
    assert_eq!(
        status_of(&app, "operate", Some("configured-secret-token")).await,
        404
    );
    app.stop().await;
}

#[tokio::test]
async fn token_create_prints_a_working_token_once() {
    let app = spawn_app().await;
    // An async child: the server runs on this test's one runtime thread, and a blocking wait
    // would freeze it, with a write transaction it had just begun holding the lock the child
    // needs (PostgreSQL: until the child's 30 s lock timeout).
    let out = tokio::process::Command::new(env!("CARGO_BIN_EXE_skillgraph"))
        .args(["token", "create", "--role", "worker", "--data-dir"])
        .arg(app.data_dir.path())
        .args(crate::helpers::database_args(app.data_dir.path()))
        .output()
        .await
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let token = String::from_utf8(out.stdout).unwrap().trim().to_string();
    assert!(token.starts_with("sg_"));
    assert_eq!(status_of(&app, "read", Some(&token)).await, 200);
    assert_eq!(status_of(&app, "operate", Some(&token)).await, 403);
    app.stop().await;
}
