//! Refine jobs over HTTP: a refine decision queues one job per query (up to rounding), the
//! worker protocol's leases (expiry, take-over, idempotent completion), cancellation, a worker
//! killed mid-job, the refined skill judged beside its base at the target (one that does not
//! beat it is not admitted), and the whole loop: refine → worker → new skill → retrain → select.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use reqwest::multipart::{Form, Part};
use reqwest::StatusCode;
use serde_json::{json, Value};
use skillgraph::config::RetrainPolicy;
use skillgraph::graph::TrainProtocol;
use skillgraph::store::tokens::Role;
use skillgraph::worker::{Admission, JobOutcome, WorkerOptions};
use tokio::sync::watch;

use crate::helpers::{
    skill_weights, small_default_model, small_library_dir, spawn_server, TestApp, WAIT,
};

/// Outside the small library's d_ref range (0.8 at most): the graph refines it.
fn unfamiliar_query() -> Value {
    json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 1, 3]})
}

async fn spawn_jobs_app(adjust: impl FnOnce(&mut skillgraph::config::Config)) -> TestApp {
    let model = small_default_model().await;
    spawn_server(&small_library_dir(), &model, adjust).await
}

/// A query with a `query` token (anonymous refine answers queue no job) answered refine.
async fn refine(app: &TestApp, query: &Value) -> Value {
    let r = app.query_with_token(query).await;
    assert_eq!(r.status(), 200);
    let body: Value = r.json().await.unwrap();
    assert_eq!(body["decision"]["kind"], "refine", "{body}");
    body
}

async fn claim(app: &TestApp, token: &str, worker: &str) -> Option<Value> {
    let r = app
        .post_json("/v1/jobs/claim", &json!({ "worker": worker }), Some(token))
        .await;
    match r.status() {
        StatusCode::NO_CONTENT => None,
        StatusCode::OK => Some(r.json().await.unwrap()),
        other => panic!("claim answered {other}: {}", r.text().await.unwrap()),
    }
}

async fn job(app: &TestApp, id: i64) -> Value {
    app.get(&format!("/v1/jobs/{id}"))
        .await
        .json()
        .await
        .unwrap()
}

async fn complete(
    app: &TestApp,
    token: &str,
    id: i64,
    lease: &str,
    weights: Vec<u8>,
) -> reqwest::Response {
    let form = Form::new()
        .text(
            "result",
            json!({"lease_token": lease, "metrics": {"note": "test"}}).to_string(),
        )
        .part("weights", Part::bytes(weights).file_name("w.safetensors"));
    app.client
        .post(app.url(&format!("/v1/jobs/{id}/complete")))
        .bearer_auth(token)
        .multipart(form)
        .send()
        .await
        .unwrap()
}

async fn weights_of(app: &TestApp, skill: &str) -> Vec<u8> {
    let r = app.get(&format!("/v1/skills/{skill}/weights")).await;
    assert_eq!(r.status(), 200);
    r.bytes().await.unwrap().to_vec()
}

async fn active_skills(app: &TestApp) -> usize {
    let page: Value = app.get("/v1/skills?limit=500").await.json().await.unwrap();
    page["total"].as_u64().unwrap() as usize
}

/// A worker with a tiny simulator (4 agents, 20-step episodes, 1 evaluation episode) that
/// uploads every finished run: these budgets are too small to learn, and the tests using it are
/// about the job's life cycle, not the skill it makes (the judgement has a test of its own).
fn tiny_worker(app: &TestApp, token: String, name: &str) -> WorkerOptions {
    let mut o = WorkerOptions::new(app.base.clone(), Some(token), name);
    o.poll = Duration::from_millis(100);
    o.agents = Some(4);
    o.steps = Some(20);
    o.eval_episodes = Some(1);
    o.admit = Admission::Always;
    o
}

async fn wait_job(app: &TestApp, id: i64, until: impl Fn(&Value) -> bool) -> Value {
    let started = Instant::now();
    loop {
        let j = job(app, id).await;
        if until(&j) {
            return j;
        }
        assert!(started.elapsed() < WAIT, "job {id}: {j}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[tokio::test]
async fn the_same_refine_query_twice_queues_one_job() {
    let app = spawn_jobs_app(|_| {}).await;
    let first = refine(&app, &unfamiliar_query()).await;
    let job_ref = &first["job"];
    let id = job_ref["id"].as_i64().unwrap();
    assert_eq!(job_ref["status"], "queued");
    assert_eq!(job_ref["href"], format!("/v1/jobs/{id}"));
    // What to use meanwhile: the base skill.
    let base = first["decision"]["base"].as_str().unwrap();
    assert_eq!(
        first["decision"]["skills"],
        json!([{"skill": base, "weight": 1.0}])
    );
    let again = refine(&app, &unfamiliar_query()).await;
    assert_eq!(again["job"]["id"], id);
    let rounded =
        json!({"environment": [1, 6.001], "family": "flocking", "task": [1, 0, 1.0004, 3]});
    assert_eq!(refine(&app, &rounded).await["job"]["id"], id);
    let j = job(&app, id).await;
    assert_eq!(j["base_skill"], base);
    assert_eq!(j["environment"], json!([1.0, 6.0]));
    assert_eq!(j["task"], json!([1.0, 0.0, 1.0, 3.0]));
    assert_eq!(j["episodes"], 450, "25 % of 1 800 flocking episodes");
    let list: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(list["total"], 1);
    // A select decision queues nothing.
    let select = app
        .query(&json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 1, 3], "alpha_high": 0.01, "alpha_low": 0.005}))
        .await
        .json::<Value>()
        .await
        .unwrap();
    assert_eq!(select["decision"]["kind"], "select");
    assert!(select["job"].is_null());
    app.stop().await;
}

#[tokio::test]
async fn an_expired_lease_requeues_the_job_and_the_old_lease_is_refused() {
    let app = spawn_jobs_app(|c| c.jobs.lease_seconds = 0.5).await;
    let id = refine(&app, &unfamiliar_query()).await["job"]["id"]
        .as_i64()
        .unwrap();
    let worker = app.token(Role::Worker).await;
    let first = claim(&app, &worker, "w1").await.unwrap();
    assert_eq!(first["job"]["id"], id);
    assert_eq!(first["job"]["status"], "running");
    assert_eq!(first["job"]["lease_owner"], "w1");
    let old = first["lease_token"].as_str().unwrap().to_string();
    tokio::time::sleep(Duration::from_millis(1200)).await;
    let j = job(&app, id).await;
    assert_eq!(j["status"], "queued", "{j}");
    assert!(j["lease_owner"].is_null());
    let hb = app
        .post_json(
            &format!("/v1/jobs/{id}/heartbeat"),
            &json!({"lease_token": old, "progress": {}}),
            Some(&worker),
        )
        .await;
    assert_eq!(hb.status(), 409);
    let second = claim(&app, &worker, "w2").await.unwrap();
    assert_eq!(second["job"]["attempts"], 2);
    let new = second["lease_token"].as_str().unwrap().to_string();
    let base = second["job"]["base_skill"].as_str().unwrap().to_string();
    let weights = weights_of(&app, &base).await;
    let before = active_skills(&app).await;
    let late = complete(&app, &worker, id, &old, weights.clone()).await;
    assert_eq!(
        late.status(),
        409,
        "a completion under a lease that was taken over"
    );
    let problem: Value = late.json().await.unwrap();
    assert_eq!(problem["field"], "lease_token");
    let done = complete(&app, &worker, id, &new, weights.clone()).await;
    assert_eq!(done.status(), 200);
    let done: Value = done.json().await.unwrap();
    assert_eq!(done["job"]["status"], "succeeded");
    let skill = done["skill"]["name"].as_str().unwrap().to_string();
    assert_eq!(skill, format!("{base}_r{id}"));
    assert_eq!(done["job"]["result_skill"], skill.as_str());
    // The new skill's classes are the queried point with the schema tolerance.
    let again = complete(&app, &worker, id, &new, weights).await;
    assert_eq!(again.status(), 200, "completing twice is harmless");
    let again: Value = again.json().await.unwrap();
    assert_eq!(again["skill"]["name"], skill.as_str());
    assert_eq!(
        active_skills(&app).await,
        before + 1,
        "exactly one new skill"
    );
    assert_eq!(app.service.skills_from_job(id).await.unwrap(), 1);
    app.stop().await;
}

#[tokio::test]
async fn cancelled_jobs_are_not_claimed_and_heartbeats_say_stop() {
    let app = spawn_jobs_app(|_| {}).await;
    let worker = app.token(Role::Worker).await;
    let id = refine(&app, &unfamiliar_query()).await["job"]["id"]
        .as_i64()
        .unwrap();
    let claimed = claim(&app, &worker, "w").await.unwrap();
    let lease = claimed["lease_token"].as_str().unwrap().to_string();
    let hb = app
        .post_json(
            &format!("/v1/jobs/{id}/heartbeat"),
            &json!({"lease_token": lease, "progress": {"episode": 3}}),
            Some(&worker),
        )
        .await;
    assert_eq!(hb.status(), 200);
    let hb: Value = hb.json().await.unwrap();
    assert_eq!(hb["continue"], true);
    assert_eq!(hb["job"]["progress"]["episode"], 3);
    // Workers may not cancel; operators may, twice.
    let forbidden = app
        .post_json(&format!("/v1/jobs/{id}/cancel"), &json!({}), Some(&worker))
        .await;
    assert_eq!(forbidden.status(), 403);
    for _ in 0..2 {
        let r = app
            .post_json(
                &format!("/v1/jobs/{id}/cancel"),
                &json!({}),
                Some(&app.operator),
            )
            .await;
        assert_eq!(r.status(), 200);
        assert_eq!(r.json::<Value>().await.unwrap()["status"], "cancelled");
    }
    let hb = app
        .post_json(
            &format!("/v1/jobs/{id}/heartbeat"),
            &json!({"lease_token": lease, "progress": {}}),
            Some(&worker),
        )
        .await;
    let hb: Value = hb.json().await.unwrap();
    assert_eq!(hb["continue"], false);
    assert!(
        claim(&app, &worker, "w").await.is_none(),
        "nothing left to claim"
    );
    // Query tokens may not use the worker protocol.
    let query = app.token(Role::Query).await;
    let r = app
        .post_json("/v1/jobs/claim", &json!({"worker": "q"}), Some(&query))
        .await;
    assert_eq!(r.status(), 403);
    let r = app
        .post_json("/v1/jobs/claim", &json!({"worker": "anon"}), None)
        .await;
    assert_eq!(r.status(), 401);
    // A failure report needs the lease; with it, it is recorded once.
    let id2 = refine(
        &app,
        &json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 1.2, 3]}),
    )
    .await["job"]["id"]
        .as_i64()
        .unwrap();
    let c = claim(&app, &worker, "w").await.unwrap();
    assert_eq!(c["job"]["id"], id2);
    let lease2 = c["lease_token"].as_str().unwrap();
    let bad = app
        .post_json(
            &format!("/v1/jobs/{id2}/fail"),
            &json!({"lease_token": "sg_wrong", "reason": "x"}),
            Some(&worker),
        )
        .await;
    assert_eq!(bad.status(), 409);
    for _ in 0..2 {
        let r = app
            .post_json(
                &format!("/v1/jobs/{id2}/fail"),
                &json!({"lease_token": lease2, "reason": "out of memory"}),
                Some(&worker),
            )
            .await;
        assert_eq!(r.status(), 200);
        let j: Value = r.json().await.unwrap();
        assert_eq!(j["status"], "failed");
        assert_eq!(j["error"], "out of memory");
    }
    let missing = app.get("/v1/jobs/999999").await;
    assert_eq!(missing.status(), 404);
    app.stop().await;
}

#[tokio::test]
async fn a_family_the_simulator_cannot_run_fails_its_job_with_the_reason() {
    let app = spawn_jobs_app(|_| {}).await;
    let job = app
        .service
        .enqueue_refine(
            "floc_1_fixed",
            "formation",
            &[1.0, 6.0],
            &[1.0, 2.0],
            "test",
        )
        .await
        .unwrap()
        .job
        .unwrap();
    let j = job_json(&app, job.id).await;
    assert_eq!(j["status"], "failed");
    assert!(j["error"].as_str().unwrap().contains("formation"), "{j}");
    let again = app
        .service
        .enqueue_refine(
            "floc_1_fixed",
            "formation",
            &[1.0, 6.0],
            &[1.0, 2.0],
            "test",
        )
        .await
        .unwrap()
        .job
        .unwrap();
    assert_eq!(again.id, job.id, "asking again reuses the failed job");
    app.stop().await;
}

async fn job_json(app: &TestApp, id: i64) -> Value {
    job(app, id).await
}

#[tokio::test]
async fn a_worker_killed_mid_job_is_replaced_and_exactly_one_skill_results() {
    let app = spawn_jobs_app(|c| {
        c.jobs.lease_seconds = 1.0;
        c.jobs.episodes = Some(150);
        c.jobs.retrain_on_complete = false;
    })
    .await;
    let id = refine(&app, &unfamiliar_query()).await["job"]["id"]
        .as_i64()
        .unwrap();
    let token = app.token(Role::Worker).await;
    let before = active_skills(&app).await;
    let mut child = Command::new(env!("CARGO_BIN_EXE_skillgraph"))
        .args([
            "worker", "--server", &app.base, "--token", &token, "--name", "doomed",
        ])
        .args([
            "--agents",
            "4",
            "--steps",
            "20",
            "--eval-episodes",
            "1",
            "--poll-seconds",
            "0.1",
            "--admit",
            "always",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Killed once it has reported progress.
    wait_job(&app, id, |j| {
        j["lease_owner"] == "doomed" && !j["progress"].is_null()
    })
    .await;
    child.kill().unwrap();
    child.wait().unwrap();
    let (_stop, stopped) = watch::channel(false);
    let mut options = tiny_worker(&app, token, "rescuer");
    options.max_jobs = Some(1);
    let outcomes = skillgraph::worker::run(options, stopped).await.unwrap();
    let skill = format!(
        "{}_r{id}",
        job(&app, id).await["base_skill"].as_str().unwrap()
    );
    assert_eq!(outcomes, vec![JobOutcome::Completed(skill.clone())]);
    let j = job(&app, id).await;
    assert_eq!(j["status"], "succeeded");
    assert_eq!(j["attempts"], 2);
    assert_eq!(j["lease_owner"], "rescuer");
    assert_eq!(active_skills(&app).await, before + 1);
    let s: Value = app
        .get(&format!("/v1/skills/{skill}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(s["obs_dim"], 28);
    assert!(s["has_curve"].as_bool().unwrap());
    assert!(s["metrics"]["evaluation"].is_object(), "{s}");
    app.stop().await;
}

#[tokio::test]
async fn refine_then_worker_then_retrain_makes_the_same_query_select_the_new_skill() {
    let app = spawn_jobs_app(|c| {
        c.graph.train = TrainProtocol::default();
        c.graph.retrain = RetrainPolicy::Off;
        c.jobs.episodes = Some(3);
        c.jobs.retrain_on_complete = true;
    })
    .await;
    let query = unfamiliar_query();
    let first = refine(&app, &query).await;
    let old_version = first["model_version"].as_str().unwrap().to_string();
    let id = first["job"]["id"].as_i64().unwrap();
    let skills_before = active_skills(&app).await;
    let token = app.token(Role::Worker).await;
    let (_stop, stopped) = watch::channel(false);
    let mut options = tiny_worker(&app, token, "w");
    options.max_jobs = Some(1);
    let outcomes = skillgraph::worker::run(options, stopped).await.unwrap();
    let base = first["decision"]["base"].as_str().unwrap();
    let skill = format!("{base}_r{id}");
    assert_eq!(outcomes, vec![JobOutcome::Completed(skill.clone())]);
    // The completion started a retrain; until its model is active the old one still answers
    // refine, and every repeat of the query must reuse the succeeded job, not queue another.
    let started = Instant::now();
    let mut reused = 0;
    let answer = loop {
        let r: Value = app.query_with_token(&query).await.json().await.unwrap();
        if r["model_version"] != old_version.as_str() {
            break r;
        }
        assert_eq!(r["decision"]["kind"], "refine", "{r}");
        assert_eq!(r["job"]["id"], id, "{r}");
        assert_eq!(r["job"]["status"], "succeeded", "{r}");
        assert_eq!(r["job"]["result_skill"], skill.as_str(), "{r}");
        assert!(r["job_note"].as_str().unwrap().contains(&skill), "{r}");
        reused += 1;
        assert!(started.elapsed() < WAIT, "no retrain after the completion");
        tokio::time::sleep(Duration::from_millis(500)).await;
    };
    assert_eq!(answer["decision"]["kind"], "select", "{answer}");
    assert_eq!(answer["ranking"][0]["skill"], skill.as_str());
    assert_eq!(
        answer["decision"]["skills"],
        json!([{"skill": skill, "weight": 1.0}])
    );
    assert!(answer["job"].is_null());
    // Exactly one job and one refined skill, however often the query was repeated meanwhile.
    let jobs: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(
        jobs["total"], 1,
        "{jobs} ({reused} repeats during the retrain)"
    );
    assert_eq!(active_skills(&app).await, skills_before + 1);
    let page: Value = app.get("/v1/skills?limit=500").await.json().await.unwrap();
    let refined: Vec<&str> = page["items"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|s| s["name"].as_str())
        .filter(|n| n.starts_with(&format!("{base}_r")))
        .collect();
    assert_eq!(refined, vec![skill.as_str()]);
    app.stop().await;
}

#[tokio::test]
async fn a_refined_skill_the_new_model_still_does_not_select_gets_no_second_job() {
    // The retrain is started below, by hand, so it is known when it has finished.
    let app = spawn_jobs_app(|c| c.jobs.retrain_on_complete = false).await;
    // Thresholds no score reaches: every answer for this target is refine.
    let forced = json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 1, 3],
                        "alpha_high": 0.999999, "alpha_low": 0.999999});
    let id = refine(&app, &forced).await["job"]["id"].as_i64().unwrap();
    let worker = app.token(Role::Worker).await;
    let lease = claim(&app, &worker, "w").await.unwrap()["lease_token"]
        .as_str()
        .unwrap()
        .to_string();
    let done = complete(&app, &worker, id, &lease, skill_weights(28, 2)).await;
    assert_eq!(done.status(), 200);
    let skill = done.json::<Value>().await.unwrap()["skill"]["name"]
        .as_str()
        .unwrap()
        .to_string();
    // Until a model trained with the skill is active, the succeeded job is reused.
    let waiting = refine(&app, &forced).await;
    assert_eq!(waiting["job"]["id"], id);
    assert_eq!(waiting["job"]["result_skill"], skill.as_str());
    assert!(
        waiting["job_note"].as_str().unwrap().contains("retrained"),
        "{waiting}"
    );
    let run = app.train(json!({})).await;
    assert_eq!(app.wait_run(run).await["status"], "succeeded");
    // The active model knows the skill and still answers refine: say so, queue nothing.
    let after = refine(&app, &forced).await;
    assert_eq!(after["job"]["id"], id, "{after}");
    assert!(
        after["job_note"]
            .as_str()
            .unwrap()
            .contains("still does not select"),
        "{after}"
    );
    let jobs: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(jobs["total"], 1, "{jobs}");
    app.stop().await;
}

#[tokio::test]
async fn a_refined_skill_that_does_not_beat_its_base_is_not_admitted() {
    // 3 episodes of 20 steps with 4 agents are 240 transitions, less than one batch: no update
    // runs, the refined actor is its base's, and a tie is not a win.
    let app = spawn_jobs_app(|c| {
        c.jobs.episodes = Some(3);
        c.jobs.retrain_on_complete = true;
    })
    .await;
    let query = unfamiliar_query();
    let first = refine(&app, &query).await;
    let id = first["job"]["id"].as_i64().unwrap();
    let base = first["decision"]["base"].as_str().unwrap().to_string();
    let skills_before = active_skills(&app).await;
    let token = app.token(Role::Worker).await;
    let (_stop, stopped) = watch::channel(false);
    let mut options = tiny_worker(&app, token, "judge");
    options.admit = Admission::BeatsBase;
    options.max_jobs = Some(1);
    let outcomes = skillgraph::worker::run(options, stopped).await.unwrap();
    let [JobOutcome::Failed(reason)] = &outcomes[..] else {
        panic!("{outcomes:?}");
    };
    assert!(
        reason.contains("not admitted") && reason.contains(&base),
        "{reason}"
    );
    let j = job(&app, id).await;
    assert_eq!(j["status"], "failed", "{j}");
    assert!(j["result_skill"].is_null(), "{j}");
    assert!(j["error"].as_str().unwrap().contains("refined: "), "{j}");
    // Both skills' figures on the same episodes stay with the job.
    let judgement = &j["progress"]["judgement"];
    assert_eq!(judgement["admitted"], false, "{j}");
    assert_eq!(judgement["refined"], judgement["base"], "{j}");
    assert_eq!(judgement["first_seed"], 200);
    assert!(judgement["refined_bar"]["criteria"].is_array(), "{j}");
    // No skill was added, and the base is still what the service answers meanwhile.
    assert_eq!(active_skills(&app).await, skills_before);
    let again = refine(&app, &query).await;
    assert_eq!(again["decision"]["base"], base.as_str());
    assert_eq!(
        again["decision"]["skills"],
        json!([{"skill": base, "weight": 1.0}])
    );
    // The console's job page shows the judgement.
    let page = app
        .get(&format!("/ui/jobs/{id}"))
        .await
        .text()
        .await
        .unwrap();
    assert!(
        page.contains("Judged at the target") && page.contains("not admitted"),
        "{page}"
    );
    app.stop().await;
}
