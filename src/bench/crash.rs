//! `skillgraph bench crash --kills N`: crash safety at random points. Runs `serve` on one data
//! directory, kills it with SIGKILL at N random moments while uploads, a retrain and a refine
//! job completion are in flight, and after each kill checks the database before restarting:
//! `PRAGMA integrity_check`, every skill whole (its weights present, hashing to their address
//! and loading) or absent, every acknowledged upload and job present, no target with two open
//! jobs, and exactly one `<base>_r<id>` skill per succeeded job and none without one.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{bail, Context};
use clap::Args;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reqwest::multipart::{Form, Part};
use serde_json::{json, Value};
use sha2::{Digest, Sha256};

use super::http::{spawn_server, wait_ready, ChildServer};
use crate::marl::skill::Skill;
use crate::store::jobs::{self as job_rows, JobStatus};
use crate::store::skills::{self as skill_rows, SkillFilter};
use crate::store::Store;

#[derive(Debug, Args)]
pub struct CrashArgs {
    /// Kills (each followed by a check and a restart).
    #[arg(long, default_value_t = 20)]
    pub kills: usize,
    /// Seed of the kill moments.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Longest wait after starting the work before the kill, in seconds.
    #[arg(long, default_value_t = 2.0)]
    pub max_delay: f64,
    /// Skill library the server imports.
    #[arg(long, default_value = "skills")]
    pub library: PathBuf,
    /// Iterations of the start-up training and of the retrains.
    #[arg(long, default_value_t = 30)]
    pub iterations: usize,
}

/// What the server acknowledged: it must survive every later kill.
#[derive(Default)]
struct Acknowledged {
    uploads: BTreeSet<String>,
    jobs: BTreeSet<i64>,
    completed: BTreeMap<i64, String>,
}

fn start(args: &CrashArgs, data_dir: &Path) -> anyhow::Result<ChildServer> {
    let iterations = format!("graph.train.iterations={}", args.iterations);
    spawn_server(
        Some(data_dir),
        &args.library,
        None,
        args.iterations,
        &[&iterations, "jobs.workers=0", "rate_limit.enabled=false"],
    )
}

/// Uploads, a retrain and a refine job's claim + completion, all at once; records what the
/// server acknowledged.
async fn work(
    base: String,
    round: usize,
    operator: String,
    query: String,
    worker: String,
    weights: Vec<u8>,
    acked: Arc<Mutex<Acknowledged>>,
) {
    let client = reqwest::Client::new();
    let uploads = (0..3).map(|k| {
        let (client, base, operator, weights, acked) = (
            client.clone(),
            base.clone(),
            operator.clone(),
            weights.clone(),
            Arc::clone(&acked),
        );
        async move {
            let name = format!("crash_{round}_{k}");
            let meta = json!({"name": name, "environment": "fixed",
                "task": {"family": "flocking", "features": {"v_max": 1, "v_min": 0,
                         "d_ref": 0.21 + 0.001 * (round * 3 + k) as f64, "r_perc": 3}},
                "obs_dim": 28, "act_dim": 2, "provenance": "crash test"});
            let form = Form::new()
                .text("metadata", meta.to_string())
                .part("weights", Part::bytes(weights).file_name("w.safetensors"));
            if let Ok(r) = client
                .post(format!("{base}/v1/skills"))
                .bearer_auth(&operator)
                .multipart(form)
                .send()
                .await
            {
                if r.status().as_u16() == 201 {
                    acked.lock().unwrap().uploads.insert(name);
                }
            }
        }
    });
    let train = {
        let (client, base, operator) = (client.clone(), base.clone(), operator.clone());
        async move {
            let _ = client
                .post(format!("{base}/v1/graph/train"))
                .bearer_auth(&operator)
                .json(&json!({}))
                .send()
                .await;
        }
    };
    let job = async {
        let body = json!({"environment": [1, 6], "family": "flocking",
            "task": [1, 0, 1.0 + 0.05 * round as f64, 3],
            "alpha_high": 0.999999, "alpha_low": 0.999999});
        let Ok(r) = client
            .post(format!("{base}/v1/query"))
            .bearer_auth(&query)
            .json(&body)
            .send()
            .await
        else {
            return;
        };
        let Ok(answer) = r.json::<Value>().await else {
            return;
        };
        let Some(id) = answer["job"]["id"].as_i64() else {
            return;
        };
        acked.lock().unwrap().jobs.insert(id);
        let Ok(r) = client
            .post(format!("{base}/v1/jobs/claim"))
            .bearer_auth(&worker)
            .json(&json!({"worker": "crash"}))
            .send()
            .await
        else {
            return;
        };
        let Ok(claim) = r.json::<Value>().await else {
            return;
        };
        let (Some(id), Some(lease)) = (claim["job"]["id"].as_i64(), claim["lease_token"].as_str())
        else {
            return;
        };
        let form = Form::new()
            .text("result", json!({"lease_token": lease}).to_string())
            .part(
                "weights",
                Part::bytes(weights.clone()).file_name("w.safetensors"),
            );
        if let Ok(r) = client
            .post(format!("{base}/v1/jobs/{id}/complete"))
            .bearer_auth(&worker)
            .multipart(form)
            .send()
            .await
        {
            if r.status().is_success() {
                if let Ok(done) = r.json::<Value>().await {
                    if let Some(skill) = done["skill"]["name"].as_str() {
                        acked
                            .lock()
                            .unwrap()
                            .completed
                            .insert(id, skill.to_string());
                    }
                }
            }
        }
    };
    futures_join(uploads.collect(), train, job).await;
}

async fn futures_join(
    uploads: Vec<impl std::future::Future<Output = ()>>,
    train: impl std::future::Future<Output = ()>,
    job: impl std::future::Future<Output = ()>,
) {
    let uploads = async {
        for u in uploads {
            u.await;
        }
    };
    tokio::join!(uploads, train, job);
}

/// The checks of a killed server's database; returns what it holds, for the report.
async fn check(db: &Path, acked: &Acknowledged) -> anyhow::Result<(usize, usize)> {
    let store = Store::open(db).await?;
    if !store.integrity_ok().await? {
        bail!("PRAGMA integrity_check is not ok");
    }
    let mut conn = store.read().await?;
    let filter = SkillFilter {
        limit: 100_000,
        ..SkillFilter::default()
    };
    let (skills, _) = skill_rows::list(&mut conn, &filter).await?;
    for s in &skills {
        let Some(w) = &s.weights else { continue };
        let bytes = skill_rows::weights(&mut conn, &w.sha256)
            .await?
            .with_context(|| format!("skill {} names weights that are not stored", s.name))?;
        if hex::encode(Sha256::digest(&bytes)) != w.sha256 || bytes.len() != w.size {
            bail!("skill {}: stored weights do not match their hash", s.name);
        }
        Skill::from_bytes(&bytes).with_context(|| format!("skill {} does not load", s.name))?;
    }
    let names: BTreeSet<&str> = skills.iter().map(|s| s.name.as_str()).collect();
    for name in &acked.uploads {
        if !names.contains(name.as_str()) {
            bail!("acknowledged upload {name} is lost");
        }
    }
    let (jobs, _) = job_rows::list(&mut conn, None, 100_000, 0, u32::MAX).await?;
    let ids: BTreeSet<i64> = jobs.iter().map(|j| j.id).collect();
    for id in &acked.jobs {
        if !ids.contains(id) {
            bail!("acknowledged job {id} is lost");
        }
    }
    let mut open_targets = BTreeSet::new();
    for j in &jobs {
        let target = format!("{}|{:?}|{:?}", j.family, j.environment, j.task);
        if j.status.is_open() && !open_targets.insert(target.clone()) {
            bail!("two open jobs for the target {target}");
        }
        let refined = format!("{}_r{}", j.base_skill, j.id);
        let has_skill = names.contains(refined.as_str());
        match (j.status, has_skill) {
            (JobStatus::Succeeded, false) => bail!("job {} succeeded without its skill", j.id),
            (s, true) if s != JobStatus::Succeeded => {
                bail!("skill {refined} exists but job {} is {}", j.id, s.as_str())
            }
            _ => {}
        }
    }
    for (id, skill) in &acked.completed {
        if !names.contains(skill.as_str())
            || !jobs
                .iter()
                .any(|j| j.id == *id && j.status == JobStatus::Succeeded)
        {
            bail!("acknowledged completion of job {id} ({skill}) is lost");
        }
    }
    drop(conn);
    store.close().await;
    Ok((skills.len(), jobs.len()))
}

pub fn run(args: CrashArgs) -> anyhow::Result<()> {
    if args.kills == 0 || !(args.max_delay.is_finite() && args.max_delay > 0.0) {
        bail!("--kills must be at least 1 and --max-delay positive");
    }
    let dir = tempfile::tempdir()?;
    let data_dir = dir.path().to_path_buf();
    let db = data_dir.join("skillgraph.sqlite");
    let weights = std::fs::read(args.library.join("floc_3_fixed.safetensors"))
        .context("reading floc_3_fixed.safetensors of the library")?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let acked = Arc::new(Mutex::new(Acknowledged::default()));
    let mut tokens: Option<(String, String, String)> = None;
    for round in 0..args.kills {
        let server = start(&args, &data_dir)?;
        runtime.block_on(wait_ready(&server.base))?;
        let (operator, query, worker) = match &tokens {
            Some(t) => t.clone(),
            None => {
                let operator = std::fs::read_to_string(data_dir.join("operator.token"))?
                    .trim()
                    .to_string();
                let t = (
                    operator,
                    super::create_token(&data_dir, None, "query", "crash")?,
                    super::create_token(&data_dir, None, "worker", "crash")?,
                );
                tokens = Some(t.clone());
                t
            }
        };
        let delay = Duration::from_secs_f64(rng.random_range(0.0..args.max_delay));
        let pid = server.child.id();
        runtime.block_on(async {
            let work = tokio::spawn(work(
                server.base.clone(),
                round,
                operator,
                query,
                worker,
                weights.clone(),
                Arc::clone(&acked),
            ));
            tokio::time::sleep(delay).await;
            let status = Command::new("kill")
                .args(["-KILL", &pid.to_string()])
                .status()?;
            if !status.success() {
                bail!("kill -KILL {pid} failed");
            }
            // The requests in flight now fail; what was acknowledged before counts.
            let _ = work.await;
            anyhow::Ok(())
        })?;
        drop(server);
        let (skills, jobs) = {
            let acked = acked.lock().unwrap();
            runtime.block_on(check(&db, &acked)).with_context(|| {
                format!("after kill {} ({:.2} s in)", round + 1, delay.as_secs_f64())
            })?
        };
        println!(
            "crash_kill_{} ok after {:.2} s: {skills} skills, {jobs} jobs",
            round + 1,
            delay.as_secs_f64()
        );
    }
    // The last restart must come up ready on what the kills left.
    let server = start(&args, &data_dir)?;
    runtime.block_on(wait_ready(&server.base))?;
    let acked = acked.lock().unwrap();
    println!("crash_kills {} kills", args.kills);
    println!("crash_checks_passed {} checks", args.kills);
    println!("crash_uploads_acknowledged {} uploads", acked.uploads.len());
    println!("crash_jobs_acknowledged {} jobs", acked.jobs.len());
    println!(
        "crash_completions_acknowledged {} completions",
        acked.completed.len()
    );
    Ok(())
}
