//! Durability with the binary as a child process: kill -9 during a loop of uploads and during
//! training, restart, and check the database (integrity, every skill whole or absent, every
//! acknowledged upload present) and that the active model still loads. Plus SIGTERM.

use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::time::{Duration, Instant};

use reqwest::multipart::{Form, Part};
use serde_json::Value;
use sha2::{Digest, Sha256};
use skillgraph::service::weights;
use tokio::sync::Mutex;

use crate::helpers::{
    db_digest, flocking_skill, open_store, skill_weights, small_library_dir, small_model,
    spawn_child, wait_ready, WAIT,
};

/// name, obs_dim, act_dim, weights_sha256, weight bytes
type SkillWeights = (String, i64, i64, Option<String>, Option<Vec<u8>>);

/// Opens the database of a stopped server and checks it: integrity, and every skill whole.
async fn check_database(data_dir: &Path) -> usize {
    let store = open_store(data_dir).await;
    assert!(store.integrity_ok().await.unwrap(), "integrity check");
    let mut conn = store.read().await.unwrap();
    let rows: Vec<SkillWeights> = crate::on_backend!(conn, |c| {
        sqlx::query_as(
            "SELECT s.name, s.obs_dim, s.act_dim, s.weights_sha256, w.bytes FROM skills s
             LEFT JOIN weights w ON w.sha256 = s.weights_sha256 ORDER BY s.id",
        )
        .fetch_all(&mut *c)
        .await
        .unwrap()
    });
    for (name, obs, act, sha, bytes) in &rows {
        if let Some(sha) = sha {
            let bytes = bytes
                .as_ref()
                .unwrap_or_else(|| panic!("{name}: weights row missing"));
            assert_eq!(
                &hex::encode(Sha256::digest(bytes)),
                sha,
                "{name}: weights bytes"
            );
            weights::check(bytes, *obs as usize, *act as usize, usize::MAX).unwrap();
        }
    }
    let (orphans,): (i64,) = crate::on_backend!(conn, |c| {
        sqlx::query_as(
            "SELECT COUNT(*) FROM skills s WHERE NOT EXISTS (SELECT 1 FROM task_classes t WHERE t.name = s.task)
                 OR NOT EXISTS (SELECT 1 FROM env_classes e WHERE e.name = s.environment)",
        )
        .fetch_one(&mut *c)
        .await
        .unwrap()
    });
    assert_eq!(orphans, 0);
    drop(conn);
    store.close().await;
    rows.len()
}

fn kill_hard(child: &mut std::process::Child) {
    child.kill().unwrap();
    child.wait().unwrap();
}

#[tokio::test]
async fn kill_during_uploads_leaves_every_skill_whole_or_absent() {
    let model = small_model().await;
    let dir = tempfile::tempdir().unwrap();
    let mut server = spawn_child(dir.path(), &small_library_dir(), &model, &[]);
    let client = reqwest::Client::new();
    wait_ready(&client, &server.base).await;
    let token = std::fs::read_to_string(dir.path().join("operator.token"))
        .unwrap()
        .trim()
        .to_string();
    let acknowledged = Arc::new(Mutex::new(Vec::<String>::new()));
    let uploads = {
        let (client, base, acknowledged) = (
            client.clone(),
            server.base.clone(),
            Arc::clone(&acknowledged),
        );
        tokio::spawn(async move {
            for i in 0.. {
                let name = format!("up_{i}");
                let form = Form::new()
                    .text(
                        "metadata",
                        flocking_skill(&name, 0.5, 3.0 + i as f64 * 0.01).to_string(),
                    )
                    .part("weights", Part::bytes(skill_weights(28, 2)));
                match client
                    .post(format!("{base}/v1/skills"))
                    .bearer_auth(&token)
                    .multipart(form)
                    .send()
                    .await
                {
                    Ok(r) if r.status() == 201 => acknowledged.lock().await.push(name),
                    Ok(r) => panic!("upload {name}: {}", r.status()),
                    Err(_) => break,
                }
            }
        })
    };
    while acknowledged.lock().await.len() < 5 {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    tokio::time::sleep(Duration::from_millis(37)).await;
    kill_hard(&mut server.child);
    uploads.await.unwrap();
    let acknowledged = acknowledged.lock().await.clone();
    let skills = check_database(dir.path()).await;
    assert!(
        skills >= 6 + acknowledged.len(),
        "{skills} skills, {} acknowledged",
        acknowledged.len()
    );

    let mut server = spawn_child(dir.path(), &small_library_dir(), &model, &[]);
    wait_ready(&client, &server.base).await;
    for name in &acknowledged {
        let r = client
            .get(format!("{}/v1/skills/{name}/weights", server.base))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "acknowledged upload {name} is lost");
    }
    kill_hard(&mut server.child);
}

#[tokio::test]
async fn kill_during_training_keeps_the_active_model() {
    let model = small_model().await;
    let dir = tempfile::tempdir().unwrap();
    // The child trains with the default protocol, a minute or more: long enough to be killed mid-run.
    let mut server = spawn_child(dir.path(), &small_library_dir(), &model, &[]);
    let client = reqwest::Client::new();
    let before = wait_ready(&client, &server.base).await["model_version"].clone();
    let token = std::fs::read_to_string(dir.path().join("operator.token"))
        .unwrap()
        .trim()
        .to_string();
    let r = client
        .post(format!("{}/v1/graph/train", server.base))
        .bearer_auth(&token)
        .json(&serde_json::json!({}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let id = r.json::<Value>().await.unwrap()["run_id"].as_i64().unwrap();
    let started = Instant::now();
    loop {
        let run: Value = client
            .get(format!("{}/v1/graph/runs/{id}", server.base))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        assert_eq!(
            run["status"], "running",
            "the run must still be going: {run}"
        );
        if run["iteration"].as_u64().unwrap() >= 2 {
            break;
        }
        assert!(started.elapsed() < WAIT);
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    kill_hard(&mut server.child);
    check_database(dir.path()).await;
    let store = open_store(dir.path()).await;
    let digest = db_digest(&store).await;
    assert!(digest.contains("graph_models=1;"), "{digest}");
    store.close().await;

    let mut server = spawn_child(dir.path(), &small_library_dir(), &model, &[]);
    let ready = wait_ready(&client, &server.base).await;
    assert_eq!(
        ready["model_version"], before,
        "the active model loads after the kill"
    );
    let run: Value = client
        .get(format!("{}/v1/graph/runs/{id}", server.base))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(run["status"], "failed");
    assert!(
        run["error"].as_str().unwrap().contains("interrupted"),
        "{run}"
    );
    assert!(
        run["iteration"].as_u64().unwrap() >= 1,
        "progress was persisted: {run}"
    );
    kill_hard(&mut server.child);
}

#[tokio::test]
async fn sigterm_stops_the_server_promptly_even_during_training() {
    let model = small_model().await;
    let dir = tempfile::tempdir().unwrap();
    let mut server = spawn_child(dir.path(), &small_library_dir(), &model, &[]);
    let client = reqwest::Client::new();
    wait_ready(&client, &server.base).await;
    let token = std::fs::read_to_string(dir.path().join("operator.token"))
        .unwrap()
        .trim()
        .to_string();
    let r = client
        .post(format!("{}/v1/graph/train", server.base))
        .bearer_auth(&token)
        .json(&serde_json::json!({}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let id = r.json::<Value>().await.unwrap()["run_id"].as_i64().unwrap();
    let pid = server.child.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let started = Instant::now();
    let status = loop {
        if let Some(status) = server.child.try_wait().unwrap() {
            break status;
        }
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "no exit after SIGTERM"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert!(status.success(), "{status}");
    check_database(dir.path()).await;
    let store = open_store(dir.path()).await;
    let mut conn = store.read().await.unwrap();
    let (run_status, error): (String, Option<String>) = crate::on_backend!(conn, |c| {
        sqlx::query_as("SELECT status, error FROM training_runs WHERE id = $1")
            .bind(id)
            .fetch_one(&mut *c)
            .await
            .unwrap()
    });
    drop(conn);
    assert_eq!(run_status, "failed");
    assert!(error.unwrap().contains("shut down"));
    store.close().await;
}
