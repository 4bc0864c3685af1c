//! Several `serve` replicas and an external worker fleet on one PostgreSQL (`TEST_POSTGRES_URL`;
//! ignored unless asked for with `--ignored`, as `.ci/run` does): queries answered by
//! every replica, an activation reaching all of them, a refine job queued on one replica, worked by
//! a worker of another and selected on a third, and SIGKILLs of a replica during a retrain and of a
//! worker during a job that lose or double nothing.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use sqlx::Connection;

use crate::helpers::{
    database_for, flocking_skill, postgres_base, skill_weights, small_default_model,
    small_library_dir, spawn_child, wait_ready, ChildServer, WAIT,
};

/// Replica settings: one-second leases so a killed worker's job is taken over quickly, refine
/// jobs of a few tiny episodes, a retrain after each completed job.
const REPLICA_SETTINGS: [&str; 6] = [
    "--set",
    "jobs.lease_seconds=1.0",
    "--set",
    "jobs.episodes=150",
    "--set",
    "jobs.retrain_on_complete=true",
];

/// Outside the small library's d_ref range (0.8 at most): the graph refines it.
fn unfamiliar_query() -> Value {
    json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 1, 3]})
}

/// The centre of a new class the small library does not have (d_ref 0.6, r_perc 5).
fn new_class_query() -> Value {
    json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.6, 5]})
}

fn worker(server: &str, token: &str, name: &str) -> Child {
    Command::new(env!("CARGO_BIN_EXE_skillgraph"))
        .args([
            "worker", "--server", server, "--token", token, "--name", name,
        ])
        .args(["--agents", "4", "--steps", "20", "--eval-episodes", "1"])
        .args(["--poll-seconds", "0.1", "--admit", "always"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn create_token(data_dir: &Path, url: &str, role: &str) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_skillgraph"))
        .args(["token", "create", "--role", role, "--name", "replicas"])
        .arg("--data-dir")
        .arg(data_dir)
        .args(["--database-url", url])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap().trim().to_string()
}

fn kill_hard(child: &mut Child) {
    child.kill().unwrap();
    child.wait().unwrap();
}

async fn get(client: &reqwest::Client, url: String) -> Value {
    let r = client.get(&url).send().await.unwrap();
    assert_eq!(r.status(), 200, "{url}");
    r.json().await.unwrap()
}

async fn query(client: &reqwest::Client, base: &str, token: &str, body: &Value) -> Value {
    let r = client
        .post(format!("{base}/v1/query"))
        .bearer_auth(token)
        .json(body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200, "{base}");
    r.json().await.unwrap()
}

async fn active_version(client: &reqwest::Client, base: &str) -> String {
    get(client, format!("{base}/readyz")).await["model_version"]
        .as_str()
        .unwrap()
        .to_string()
}

/// Polls until `until` holds for the run `id` as `base` reports it.
async fn wait_run(
    client: &reqwest::Client,
    base: &str,
    id: i64,
    until: impl Fn(&Value) -> bool,
) -> Value {
    let started = Instant::now();
    loop {
        let run = get(client, format!("{base}/v1/graph/runs/{id}")).await;
        if until(&run) {
            return run;
        }
        assert!(started.elapsed() < WAIT, "run {id}: {run}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn start_run(client: &reqwest::Client, base: &str, operator: &str, body: Value) -> i64 {
    let r = client
        .post(format!("{base}/v1/graph/train"))
        .bearer_auth(operator)
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202, "{}", r.text().await.unwrap());
    r.json::<Value>().await.unwrap()["run_id"].as_i64().unwrap()
}

/// Waits until every replica in `bases` answers with `version`; returns how long that took.
async fn wait_all_on(client: &reqwest::Client, bases: &[&str], version: &str) -> Duration {
    let started = Instant::now();
    for base in bases {
        while active_version(client, base).await != version {
            assert!(
                started.elapsed() < WAIT,
                "{base} never switched to {version}"
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
    started.elapsed()
}

async fn count(db: &mut sqlx::PgConnection, sql: &str) -> i64 {
    let (n,): (i64,) = sqlx::query_as(sql).fetch_one(db).await.unwrap();
    n
}

#[tokio::test]
#[ignore = "needs PostgreSQL: `TEST_POSTGRES_URL=postgres://... cargo test --test api -- --ignored` \
            (docs/testing.md)"]
async fn three_replicas_and_two_workers_on_one_postgres_lose_and_double_nothing() {
    assert!(
        postgres_base().is_some(),
        "TEST_POSTGRES_URL is not set: this test needs a PostgreSQL server (docs/testing.md)"
    );
    let model = small_default_model().await;
    let dir = tempfile::tempdir().unwrap();
    let url = database_for(dir.path()).await.unwrap();
    let library = small_library_dir();
    let client = reqwest::Client::new();
    // The first replica imports the model; the others find it active and load it.
    let mut replicas: Vec<ChildServer> = Vec::new();
    replicas.push(spawn_child(dir.path(), &library, &model, &REPLICA_SETTINGS));
    let first_version = wait_ready(&client, &replicas[0].base).await["model_version"].clone();
    for _ in 1..3 {
        replicas.push(spawn_child(dir.path(), &library, &model, &REPLICA_SETTINGS));
    }
    for r in &replicas {
        assert_eq!(
            wait_ready(&client, &r.base).await["model_version"],
            first_version
        );
    }
    let operator = std::fs::read_to_string(dir.path().join("operator.token"))
        .unwrap()
        .trim()
        .to_string();
    let query_token = create_token(dir.path(), &url, "query");
    let worker_token = create_token(dir.path(), &url, "worker");
    let bases: Vec<String> = replicas.iter().map(|r| r.base.clone()).collect();
    let all: Vec<&str> = bases.iter().map(String::as_str).collect();
    let mut db = sqlx::PgConnection::connect(&url).await.unwrap();
    let skills_before = count(&mut db, "SELECT COUNT(*) FROM skills").await;

    // Queries spread over the replicas: every one answers from the same active model.
    let centre = json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3]});
    let mut answered = [0usize; 3];
    for i in 0..30 {
        let a = query(&client, all[i % 3], &query_token, &centre).await;
        assert_eq!(a["model_version"], first_version, "{a}");
        assert_eq!(a["decision"]["kind"], "select", "{a}");
        answered[i % 3] += 1;
    }
    assert_eq!(answered, [10, 10, 10]);

    // An upload on replica 1 and its retrain: every replica then answers with the new version.
    let meta = flocking_skill("floc_new_replicas", 0.6, 5.0);
    let form = reqwest::multipart::Form::new()
        .text("metadata", meta.to_string())
        .part(
            "weights",
            reqwest::multipart::Part::bytes(skill_weights(28, 2)),
        );
    let r = client
        .post(format!("{}/v1/skills", all[0]))
        .bearer_auth(&operator)
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    let run = start_run(&client, all[0], &operator, json!({})).await;
    let done = wait_run(&client, all[0], run, |r| r["status"] != "running").await;
    assert_eq!(done["status"], "succeeded", "{done}");
    let upload_version = done["model_version"].as_str().unwrap().to_string();
    let spread = wait_all_on(&client, &all, &upload_version).await;
    println!(
        "activation_to_all_replicas_seconds {:.3}",
        spread.as_secs_f64()
    );
    assert!(spread < Duration::from_secs(2), "{spread:?}");
    for base in &all {
        let a = query(&client, base, &query_token, &new_class_query()).await;
        assert_eq!(a["model_version"], upload_version.as_str());
        assert_eq!(a["ranking"][0]["skill"], "floc_new_replicas", "{base}: {a}");
    }

    // A refine query on replica 2; two workers on replicas 1 and 3. The one that claims the job is
    // killed once it has reported progress; the other takes the job over when the lease expires.
    let refine = query(&client, all[1], &query_token, &unfamiliar_query()).await;
    assert_eq!(refine["decision"]["kind"], "refine", "{refine}");
    let job_id = refine["job"]["id"].as_i64().unwrap();
    let base_skill = refine["decision"]["base"].as_str().unwrap().to_string();
    let mut workers = vec![
        worker(all[0], &worker_token, "worker-a"),
        worker(all[2], &worker_token, "worker-b"),
    ];
    let started = Instant::now();
    let owner = loop {
        let j = get(&client, format!("{}/v1/jobs/{job_id}", all[1])).await;
        if j["status"] == "running" && !j["progress"].is_null() {
            break j["lease_owner"].as_str().unwrap().to_string();
        }
        assert!(started.elapsed() < WAIT, "{j}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let doomed = if owner == "worker-a" { 0 } else { 1 };
    kill_hard(&mut workers[doomed]);
    let refined = format!("{base_skill}_r{job_id}");
    let started = Instant::now();
    let job = loop {
        let j = get(&client, format!("{}/v1/jobs/{job_id}", all[2])).await;
        if j["status"] != "queued" && j["status"] != "running" {
            break j;
        }
        assert!(started.elapsed() < WAIT, "{j}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["attempts"], 2, "{job}");
    assert_ne!(job["lease_owner"], owner.as_str(), "{job}");
    assert_eq!(job["result_skill"], refined.as_str(), "{job}");
    // The completion retrains (on whichever replica took it); replica 3 then selects the skill.
    let started = Instant::now();
    loop {
        let a = query(&client, all[2], &query_token, &unfamiliar_query()).await;
        if a["decision"]["kind"] == "select" {
            assert_eq!(a["decision"]["skills"][0]["skill"], refined.as_str(), "{a}");
            assert!(a["job"].is_null(), "{a}");
            break;
        }
        assert_eq!(a["job"]["id"], job_id, "a second job was queued: {a}");
        assert!(started.elapsed() < WAIT, "{a}");
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    for w in &mut workers {
        if w.try_wait().unwrap().is_none() {
            kill_hard(w);
        }
    }

    // A replica killed during a (cold, long) retrain: another replica finds the run orphaned,
    // marks it interrupted, and the next retrain runs to the end.
    let killed = start_run(&client, all[2], &operator, json!({"cold": true})).await;
    wait_run(&client, all[0], killed, |r| {
        r["status"] == "running" && r["iteration"].as_u64().unwrap_or(0) > 0
    })
    .await;
    kill_hard(&mut replicas[2].child);
    let interrupted = wait_run(&client, all[0], killed, |r| r["status"] != "running").await;
    assert_eq!(interrupted["status"], "failed", "{interrupted}");
    assert!(
        interrupted["error"]
            .as_str()
            .unwrap_or_default()
            .contains("interrupted"),
        "{interrupted}"
    );
    let rerun = start_run(&client, all[1], &operator, json!({})).await;
    let rerun = wait_run(&client, all[1], rerun, |r| r["status"] != "running").await;
    assert_eq!(rerun["status"], "succeeded", "{rerun}");
    let last = rerun["model_version"].as_str().unwrap();
    wait_all_on(&client, &all[..2], last).await;

    // Nothing lost, nothing doubled: one skill uploaded and one refined, one job, one model per
    // succeeded run, no run left running.
    for r in &mut replicas {
        if r.child.try_wait().unwrap().is_none() {
            kill_hard(&mut r.child);
        }
    }
    assert_eq!(
        count(&mut db, "SELECT COUNT(*) FROM skills").await,
        skills_before + 2
    );
    assert_eq!(count(&mut db, "SELECT COUNT(*) FROM jobs").await, 1);
    let refined_rows = format!("SELECT COUNT(*) FROM skills WHERE name LIKE '{base_skill}\\_r%'");
    assert_eq!(count(&mut db, &refined_rows).await, 1);
    assert_eq!(
        count(
            &mut db,
            "SELECT COUNT(*) FROM training_runs WHERE status = 'running'"
        )
        .await,
        0
    );
    assert_eq!(
        count(
            &mut db,
            "SELECT COUNT(*) FROM training_runs r WHERE r.status = 'succeeded' AND \
             (SELECT COUNT(*) FROM graph_models m WHERE m.run_id = r.id) <> 1"
        )
        .await,
        0
    );
    assert_eq!(
        count(
            &mut db,
            "SELECT COUNT(*) FROM graph_models m WHERE m.run_id IS NOT NULL AND NOT EXISTS \
             (SELECT 1 FROM training_runs r WHERE r.id = m.run_id AND r.status = 'succeeded')"
        )
        .await,
        0
    );
    db.close().await.unwrap();
}
