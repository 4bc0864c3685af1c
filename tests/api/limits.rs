//! What no client may do to the service (docs/security.md): anonymous callers cannot queue
//! refine jobs, quotas cap the queue, the query routes are rate limited (429 with
//! `Retry-After`), a revoked token is refused on its next request, reads never write, and
//! model versions and finished jobs do not pile up.

use std::time::{Duration, Instant};

use reqwest::StatusCode;
use serde_json::{json, Value};
use skillgraph::config::{EnqueuePolicy, RateLimitConfig};
use skillgraph::store::tokens::Role;

use crate::helpers::{spawn_app_with, TestApp};

/// A query every model answers refine (no score reaches these thresholds); `d_ref` picks the
/// target.
fn refine_query(d_ref: f64) -> Value {
    json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, d_ref, 3],
           "alpha_high": 0.999999, "alpha_low": 0.999999})
}

async fn ask(app: &TestApp, body: &Value, token: Option<&str>) -> Value {
    let r = app.post_json("/v1/query", body, token).await;
    assert_eq!(r.status(), 200);
    let body: Value = r.json().await.unwrap();
    assert_eq!(body["decision"]["kind"], "refine", "{body}");
    body
}

async fn job_total(app: &TestApp) -> u64 {
    let page: Value = app.get("/v1/jobs").await.json().await.unwrap();
    page["total"].as_u64().unwrap()
}

#[tokio::test]
async fn anonymous_refine_answers_carry_the_decision_and_say_why_no_job_was_queued() {
    let app = spawn_app_with(|_| {}).await;
    let anonymous = ask(&app, &refine_query(1.0), None).await;
    assert!(anonymous["job"].is_null(), "{anonymous}");
    assert!(!anonymous["decision"]["base"].as_str().unwrap().is_empty());
    let note = anonymous["job_note"].as_str().unwrap();
    assert!(
        note.contains("anonymous") && note.contains("token"),
        "{note}"
    );
    assert_eq!(job_total(&app).await, 0);
    // Through /v1/act as well, with observations as wide as the base skill reads.
    let base = anonymous["decision"]["base"].as_str().unwrap();
    let skill: Value = app
        .get(&format!("/v1/skills/{base}"))
        .await
        .json()
        .await
        .unwrap();
    let obs_dim = skill["obs_dim"].as_u64().unwrap() as usize;
    let act = app
        .post_json(
            "/v1/act",
            &json!({"observations": [vec![0.0; obs_dim]], "query": refine_query(1.0)}),
            None,
        )
        .await;
    assert_eq!(act.status(), 200, "{}", act.text().await.unwrap());
    assert_eq!(job_total(&app).await, 0);
    // A query token may.
    let with_token = ask(&app, &refine_query(1.0), Some(&app.querier)).await;
    assert_eq!(with_token["job"]["status"], "queued", "{with_token}");
    assert!(with_token["job_note"].is_null());
    assert_eq!(job_total(&app).await, 1);
    app.stop().await;
}

#[tokio::test]
async fn enqueue_never_queues_nothing_and_anyone_lets_anonymous_callers_queue() {
    let never = spawn_app_with(|c| c.jobs.enqueue = EnqueuePolicy::Never).await;
    let a = ask(&never, &refine_query(1.0), Some(&never.operator)).await;
    assert!(a["job"].is_null());
    assert!(a["job_note"].as_str().unwrap().contains("never"), "{a}");
    assert_eq!(job_total(&never).await, 0);
    never.stop().await;
    let anyone = spawn_app_with(|c| c.jobs.enqueue = EnqueuePolicy::Anyone).await;
    let a = ask(&anyone, &refine_query(1.0), None).await;
    assert_eq!(a["job"]["status"], "queued", "{a}");
    anyone.stop().await;
}

#[tokio::test]
async fn quotas_cap_open_jobs_per_caller_and_in_all_without_an_error() {
    let app = spawn_app_with(|c| {
        c.jobs.max_open = 3;
        c.jobs.max_open_per_token = 2;
    })
    .await;
    let other = app.token(Role::Query).await;
    for d_ref in [1.0, 1.1] {
        let a = ask(&app, &refine_query(d_ref), Some(&app.querier)).await;
        assert_eq!(a["job"]["status"], "queued", "{a}");
    }
    // A repeat reuses the open job; it does not count again.
    let again = ask(&app, &refine_query(1.0), Some(&app.querier)).await;
    assert_eq!(again["job"]["status"], "queued");
    let over = ask(&app, &refine_query(1.2), Some(&app.querier)).await;
    assert!(over["job"].is_null(), "{over}");
    let note = over["job_note"].as_str().unwrap();
    assert!(note.contains("max_open_per_token = 2"), "{note}");
    let a = ask(&app, &refine_query(1.2), Some(&other)).await;
    assert_eq!(a["job"]["status"], "queued", "{a}");
    let full = ask(&app, &refine_query(1.3), Some(&other)).await;
    assert!(full["job"].is_null());
    let note = full["job_note"].as_str().unwrap();
    assert!(note.contains("max_open = 3"), "{note}");
    assert_eq!(job_total(&app).await, 3);
    app.stop().await;
}

/// Sends cheap act requests until the first 429; returns the 200s before it, the elapsed time
/// and the 429.
async fn until_limited(
    app: &TestApp,
    headers: &[(&str, &str)],
    token: Option<&str>,
) -> (usize, f64, reqwest::Response) {
    let body = json!({"observations": [vec![0.0; 28]],
                      "decision": {"skills": [{"skill": "floc_2_fixed", "weight": 1.0}]}});
    let started = Instant::now();
    let mut ok = 0;
    loop {
        let mut req = app.client.post(app.url("/v1/act")).json(&body);
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        if let Some(t) = token {
            req = req.bearer_auth(t);
        }
        let r = req.send().await.unwrap();
        match r.status() {
            StatusCode::OK => ok += 1,
            StatusCode::TOO_MANY_REQUESTS => return (ok, started.elapsed().as_secs_f64(), r),
            other => panic!("act answered {other}"),
        }
        assert!(ok < 10_000, "never rate limited");
    }
}

#[tokio::test]
async fn the_default_rate_limit_answers_429_with_retry_after_after_the_burst() {
    let defaults = RateLimitConfig::default();
    let app = spawn_app_with(|c| c.rate_limit = RateLimitConfig::default()).await;
    let (ok, seconds, r) = until_limited(&app, &[], None).await;
    // The burst passes at once; the sustained rate adds what the elapsed time refilled.
    let refilled = (seconds * defaults.per_second).ceil() as usize;
    assert!(
        ok >= defaults.burst as usize && ok <= defaults.burst as usize + refilled,
        "{ok} requests passed in {seconds:.3} s"
    );
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    let retry: u64 = r.headers()["retry-after"]
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!(retry >= 1);
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["type"], "urn:skillgraph:problem:rate-limited");
    assert_eq!(p["status"], 429);
    // Another caller has its own bucket.
    let r = app
        .post_json("/v1/query", &refine_query(1.0), Some(&app.querier))
        .await;
    assert_eq!(r.status(), 200);
    // Reads are not rate limited.
    assert_eq!(app.get("/v1/skills").await.status(), 200);
    app.stop().await;
}

#[tokio::test]
async fn request_n_plus_one_is_refused_and_forwarded_addresses_count_only_behind_trusted_proxies() {
    let limit = |trusted: Vec<std::net::IpAddr>| RateLimitConfig {
        enabled: true,
        per_second: 1.0 / 600.0,
        burst: 5,
        trusted_proxies: trusted,
    };
    let app = spawn_app_with(|c| c.rate_limit = limit(vec![])).await;
    let (ok, _, r) = until_limited(&app, &[("x-forwarded-for", "198.51.100.1")], None).await;
    assert_eq!(ok, 5, "request 6 is the first refused");
    assert!(
        r.headers()["retry-after"]
            .to_str()
            .unwrap()
            .parse::<u64>()
            .unwrap()
            > 60
    );
    // The peer is no trusted proxy: another forwarded address does not get a fresh bucket.
    let (ok, _, _) = until_limited(&app, &[("x-forwarded-for", "198.51.100.2")], None).await;
    assert_eq!(ok, 0);
    app.stop().await;
    let proxied =
        spawn_app_with(|c| c.rate_limit = limit(vec!["127.0.0.1".parse().unwrap()])).await;
    for client in ["198.51.100.1", "198.51.100.2"] {
        let (ok, _, _) = until_limited(&proxied, &[("x-forwarded-for", client)], None).await;
        assert_eq!(ok, 5, "{client} has its own bucket behind a trusted proxy");
    }
    proxied.stop().await;
}

#[tokio::test]
async fn a_revoked_token_is_refused_on_its_next_request() {
    let app = spawn_app_with(|_| {}).await;
    let token = app.token(Role::Query).await;
    assert_eq!(
        app.post_json("/v1/query", &refine_query(1.0), Some(&token))
            .await
            .status(),
        200
    );
    let r = app.get_as_operator("/v1/tokens").await;
    assert_eq!(r.status(), 200);
    let list: Value = r.json().await.unwrap();
    let items = list["items"].as_array().unwrap();
    assert!(
        !list.to_string().contains(&token),
        "secrets are never listed"
    );
    let id = items.last().unwrap()["id"].as_i64().unwrap();
    assert_eq!(items.last().unwrap()["role"], "query");
    // Query tokens may not list or revoke.
    let r = app
        .client
        .get(app.url("/v1/tokens"))
        .bearer_auth(&token)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 403);
    let r = app
        .post_json(
            &format!("/v1/tokens/{id}/revoke"),
            &json!({}),
            Some(&app.operator),
        )
        .await;
    assert_eq!(r.status(), 200);
    let revoked: Value = r.json().await.unwrap();
    assert!(revoked["revoked_at"].is_string(), "{revoked}");
    let r = app
        .post_json("/v1/query", &refine_query(1.0), Some(&token))
        .await;
    assert_eq!(r.status(), 401);
    let r = app
        .post_json("/v1/tokens/999999/revoke", &json!({}), Some(&app.operator))
        .await;
    assert_eq!(r.status(), 404);
    // `skillgraph token revoke` on the database of the running server holds at once too.
    let cli = app.token(Role::Worker).await;
    assert_eq!(
        app.client
            .get(app.url("/v1/skills"))
            .bearer_auth(&cli)
            .send()
            .await
            .unwrap()
            .status(),
        200
    );
    let list: Value = app
        .get_as_operator("/v1/tokens")
        .await
        .json()
        .await
        .unwrap();
    let cli_id = list["items"].as_array().unwrap().last().unwrap()["id"]
        .as_i64()
        .unwrap();
    let out = tokio::process::Command::new(env!("CARGO_BIN_EXE_skillgraph"))
        .args(["token", "revoke", &cli_id.to_string(), "--data-dir"])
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
    let out = tokio::process::Command::new(env!("CARGO_BIN_EXE_skillgraph"))
        .args(["token", "list", "--data-dir"])
        .arg(app.data_dir.path())
        .args(crate::helpers::database_args(app.data_dir.path()))
        .output()
        .await
        .unwrap();
    let listing = String::from_utf8(out.stdout).unwrap();
    assert!(
        listing
            .lines()
            .any(|l| l.starts_with(&format!("{cli_id}\tworker")) && !l.ends_with("\t-")),
        "{listing}"
    );
    assert_eq!(
        app.client
            .get(app.url("/v1/skills"))
            .bearer_auth(&cli)
            .send()
            .await
            .unwrap()
            .status(),
        401
    );
    app.stop().await;
}

/// Raw status of job `id` as stored.
async fn stored_status(app: &TestApp, id: i64) -> String {
    let mut conn = app.service.store().read().await.unwrap();
    let (s,): (String,) = crate::on_backend!(conn, |c| {
        sqlx::query_as("SELECT status FROM jobs WHERE id = $1")
            .bind(id)
            .fetch_one(c)
            .await
            .unwrap()
    });
    s
}

async fn claim(app: &TestApp, worker: &str) -> Value {
    let r = app
        .post_json("/v1/jobs/claim", &json!({"worker": "w"}), Some(worker))
        .await;
    assert_eq!(r.status(), 200);
    r.json().await.unwrap()
}

#[tokio::test]
async fn job_reads_compute_the_expired_status_without_writing_or_waiting_for_the_writer() {
    // Long leases: the upkeep task will not run during the test; the expiry is made by hand.
    let app = spawn_app_with(|c| c.jobs.lease_seconds = 3600.0).await;
    let id = ask(&app, &refine_query(1.0), Some(&app.querier)).await["job"]["id"]
        .as_i64()
        .unwrap();
    let worker = app.token(Role::Worker).await;
    claim(&app, &worker).await;
    crate::helpers::execute(
        app.service.store(),
        "UPDATE jobs SET lease_expires_at = '2000-01-01T00:00:00.000Z' WHERE id = $1",
        &[id],
    )
    .await;
    // Hold the single writer: reads must not need it.
    let held = app.service.store().begin().await.unwrap();
    let started = Instant::now();
    let j: Value = app
        .get(&format!("/v1/jobs/{id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(j["status"], "queued", "{j}");
    assert!(j["lease_owner"].is_null());
    let page: Value = app
        .get("/v1/jobs?status=queued")
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(page["total"], 1);
    let running: Value = app
        .get("/v1/jobs?status=running")
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(running["total"], 0);
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "reads waited for the writer"
    );
    drop(held);
    assert_eq!(
        stored_status(&app, id).await,
        "running",
        "the reads wrote nothing"
    );
    // The next claim expires it and takes it over.
    let c = claim(&app, &worker).await;
    assert_eq!(c["job"]["id"], id);
    assert_eq!(c["job"]["attempts"], 2);
    app.stop().await;
}

#[tokio::test]
async fn the_upkeep_task_expires_leases_when_nobody_asks() {
    let app = spawn_app_with(|c| c.jobs.lease_seconds = 1.0).await;
    let id = ask(&app, &refine_query(1.0), Some(&app.querier)).await["job"]["id"]
        .as_i64()
        .unwrap();
    let worker = app.token(Role::Worker).await;
    claim(&app, &worker).await;
    let started = Instant::now();
    while stored_status(&app, id).await == "running" {
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "the lease never expired"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(stored_status(&app, id).await, "queued");
    app.stop().await;
}

#[tokio::test]
async fn old_model_versions_are_deleted_and_metrics_name_only_the_active_one() {
    let app = spawn_app_with(|c| c.graph.keep_versions = 2).await;
    let first = app.get("/v1/graph").await.json::<Value>().await.unwrap()["active_version"].clone();
    for seed in 1..=4 {
        let id = app.train(json!({"seed": seed})).await;
        assert_eq!(app.wait_run(id).await["status"], "succeeded");
    }
    let versions: Value = app.get("/v1/graph/versions").await.json().await.unwrap();
    assert_eq!(
        versions["total"], 3,
        "the active one and the 2 newest others: {versions}"
    );
    let items = versions["items"].as_array().unwrap();
    assert_eq!(items.iter().filter(|v| v["active"] == true).count(), 1);
    assert!(
        items.iter().all(|v| v["version"] != first),
        "the oldest went first"
    );
    let metrics = app.get("/metrics").await.text().await.unwrap();
    let series: Vec<&str> = metrics
        .lines()
        .filter(|l| l.starts_with("skillgraph_active_model_info{"))
        .collect();
    assert_eq!(series.len(), 1, "{series:?}");
    app.stop().await;
}

#[tokio::test]
async fn finished_jobs_are_pruned_by_age_except_the_record_of_a_library_skill() {
    let app = spawn_app_with(|c| c.jobs.keep_finished_days = 1.0).await;
    let id = ask(&app, &refine_query(1.0), Some(&app.querier)).await["job"]["id"]
        .as_i64()
        .unwrap();
    let r = app
        .post_json(
            &format!("/v1/jobs/{id}/cancel"),
            &json!({}),
            Some(&app.operator),
        )
        .await;
    assert_eq!(r.status(), 200);
    assert_eq!(
        app.service.prune_finished_jobs().await.unwrap(),
        0,
        "too young"
    );
    crate::helpers::execute(
        app.service.store(),
        "UPDATE jobs SET updated_at = '2000-01-01T00:00:00.000Z'",
        &[],
    )
    .await;
    assert_eq!(app.service.prune_finished_jobs().await.unwrap(), 1);
    assert_eq!(app.get(&format!("/v1/jobs/{id}")).await.status(), 404);
    app.stop().await;
}
