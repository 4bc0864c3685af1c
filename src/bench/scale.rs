//! `skillgraph bench scale`: the PostgreSQL backend under replicas. On a fresh database made on
//! the given server (dropped afterwards): `/v1/query` throughput of one replica and of N
//! replicas sharing the load, the time from an activation to the new version on every replica,
//! and the latency of the paths that touch the database (a refine query that enqueues a job, an
//! unknown token, an upload) on PostgreSQL and on SQLite, side by side in the same run.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Args;
use reqwest::multipart::{Form, Part};
use serde_json::{json, Value};
use sqlx::{Connection, PgConnection};

use super::http::{load, spawn_server, wait_ready, ChildServer, Run, QUERY};

/// Unmeasured load before each timed run.
const WARM_UP: Duration = Duration::from_millis(500);
/// Activations timed for the spread figure (its median and maximum are printed).
const ACTIVATIONS: usize = 5;
/// The retrain each activation runs: two iterations, no stop rule, its own seed (training is
/// deterministic: the same protocol on the same library would give the same version again).
fn quick_retrain(seed: u64) -> Value {
    json!({"config": {"iterations": 2, "early_stop": null, "seed": seed}, "cold": true})
}

#[derive(Debug, Args)]
pub struct ScaleArgs {
    /// A PostgreSQL server (`postgres://USER:PASSWORD@HOST/DB`) whose role may create databases;
    /// the bench makes its own database there and drops it at the end.
    #[arg(long, env = "SKILLGRAPH_DATABASE_URL")]
    pub database_url: String,
    /// Replicas in the spread run.
    #[arg(long, default_value_t = 3)]
    pub replicas: usize,
    /// Concurrent connections of the query load.
    #[arg(long, default_value_t = 64)]
    pub connections: usize,
    /// Measured seconds of each query load run.
    #[arg(long, default_value_t = 3.0)]
    pub seconds: f64,
    /// Sequential requests per database path and backend.
    #[arg(long, default_value_t = 40)]
    pub requests: usize,
    /// Skill library the servers import.
    #[arg(long, default_value = "skills")]
    pub library: PathBuf,
    /// A trained model file to import; without one the first replica trains a few iterations.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Training iterations when no model is given.
    #[arg(long, default_value_t = 5)]
    pub iterations: usize,
}

/// A database of its own on the server of `base_url`, dropped when this is dropped.
struct Database {
    base_url: String,
    name: String,
    url: String,
}

impl Database {
    async fn create(base_url: &str) -> anyhow::Result<Self> {
        let name = format!("sgbench_{}", std::process::id());
        let (server, _) = base_url
            .rsplit_once('/')
            .context("the database URL names no database")?;
        let mut admin = PgConnection::connect(base_url).await?;
        sqlx::query(&format!("DROP DATABASE IF EXISTS {name}"))
            .execute(&mut admin)
            .await?;
        sqlx::query(&format!("CREATE DATABASE {name}"))
            .execute(&mut admin)
            .await?;
        admin.close().await?;
        Ok(Self {
            base_url: base_url.to_string(),
            url: format!("{server}/{name}"),
            name,
        })
    }

    async fn drop_now(self) -> anyhow::Result<()> {
        let mut admin = PgConnection::connect(&self.base_url).await?;
        sqlx::query(&format!(
            "DROP DATABASE IF EXISTS {} WITH (FORCE)",
            self.name
        ))
        .execute(&mut admin)
        .await?;
        admin.close().await?;
        Ok(())
    }
}

fn toml_string(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

fn start(
    args: &ScaleArgs,
    data_dir: Option<&std::path::Path>,
    database_url: Option<&str>,
) -> anyhow::Result<ChildServer> {
    let mut settings = vec![
        // Queries and database paths only: no embedded worker, no per-address limit (every
        // connection comes from 127.0.0.1), room for every enqueued job of the latency runs.
        "jobs.workers=0".to_string(),
        "rate_limit.enabled=false".to_string(),
        format!("jobs.max_open={}", args.requests + 1),
        format!("jobs.max_open_per_token={}", args.requests + 1),
    ];
    if let Some(url) = database_url {
        settings.push(format!("database_url={}", toml_string(url)));
    }
    let settings: Vec<&str> = settings.iter().map(String::as_str).collect();
    spawn_server(
        data_dir,
        &args.library,
        args.model.as_deref(),
        args.iterations,
        &settings,
    )
}

fn clients(n: usize) -> anyhow::Result<Vec<reqwest::Client>> {
    Ok((0..n)
        .map(|_| reqwest::Client::builder().pool_max_idle_per_host(1).build())
        .collect::<Result<Vec<_>, _>>()?)
}

/// Query throughput with the load spread over `bases` (client `i` on server `i % n`).
async fn query_load(args: &ScaleArgs, bases: &[&str]) -> anyhow::Result<Run> {
    let urls: Vec<String> = bases.iter().map(|b| format!("{b}/v1/query")).collect();
    let pool = clients(args.connections)?;
    load(&pool, &urls, Some(QUERY), WARM_UP).await?;
    let mut run = load(
        &pool,
        &urls,
        Some(QUERY),
        Duration::from_secs_f64(args.seconds),
    )
    .await?;
    run.latencies_us.sort_by(f64::total_cmp);
    Ok(run)
}

async fn version(client: &reqwest::Client, base: &str) -> anyhow::Result<String> {
    let ready: Value = client
        .get(format!("{base}/readyz"))
        .send()
        .await?
        .json()
        .await?;
    Ok(ready["model_version"]
        .as_str()
        .unwrap_or_default()
        .to_string())
}

/// One activation: a quick retrain on the first replica; every replica is polled until it
/// answers with a version other than `old`. Returns the new version and the time between the
/// first and the last replica seen on it.
async fn activation_spread(
    client: &reqwest::Client,
    bases: &[&str],
    operator: &str,
    old: &str,
    seed: u64,
) -> anyhow::Result<(String, Duration)> {
    let r = client
        .post(format!("{}/v1/graph/train", bases[0]))
        .bearer_auth(operator)
        .json(&quick_retrain(seed))
        .send()
        .await?;
    if r.status() != 202 {
        bail!("the retrain was refused: {}", r.text().await?);
    }
    let polls = bases.iter().map(|base| {
        let (client, base, old) = (client.clone(), base.to_string(), old.to_string());
        tokio::spawn(async move {
            loop {
                let v = version(&client, &base).await?;
                if v != old {
                    return anyhow::Ok((Instant::now(), v));
                }
                tokio::time::sleep(Duration::from_millis(2)).await;
            }
        })
    });
    let mut seen = Vec::new();
    for p in polls.collect::<Vec<_>>() {
        seen.push(
            tokio::time::timeout(Duration::from_secs(120), p)
                .await
                .context("no new version within 120 s")???,
        );
    }
    let first = seen.iter().map(|s| s.0).min().context("no replica")?;
    let last = seen.iter().map(|s| s.0).max().context("no replica")?;
    if seen.iter().any(|s| s.1 != seen[0].1) {
        bail!("the replicas switched to different versions: {seen:?}");
    }
    Ok((seen[0].1.clone(), last - first))
}

/// Medians (ms) of the three database paths on the server at `base`.
async fn database_paths(
    args: &ScaleArgs,
    base: &str,
    operator: &str,
    query_token: &str,
    label: &str,
) -> anyhow::Result<[f64; 3]> {
    let client = reqwest::Client::new();
    let weights = std::fs::read(args.library.join("floc_1_fixed.safetensors"))
        .context("the library has no floc_1_fixed weights to upload")?;
    let (mut refine, mut unknown, mut upload) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..args.requests {
        // Distinct targets outside every class, thresholds forcing refine: each one enqueues.
        let body = json!({"environment": [1, 6], "family": "flocking",
            "task": [1, 0, 1.0 + 0.05 * i as f64, 3],
            "alpha_high": 0.999999, "alpha_low": 0.999999});
        let t = Instant::now();
        let answer: Value = client
            .post(format!("{base}/v1/query"))
            .bearer_auth(query_token)
            .json(&body)
            .send()
            .await?
            .json()
            .await?;
        refine.push(t.elapsed().as_secs_f64() * 1e3);
        if answer["job"]["status"] != "queued" {
            bail!("the refine query {i} queued no job: {answer}");
        }

        let t = Instant::now();
        let r = client
            .get(format!("{base}/v1/jobs"))
            .bearer_auth(format!("sg_unknown{i:054}"))
            .send()
            .await?;
        let status = r.status();
        r.bytes().await?;
        unknown.push(t.elapsed().as_secs_f64() * 1e3);
        if status != 401 {
            bail!("an unknown token was answered {status}");
        }

        let meta = json!({"name": format!("bench_scale_{i}"), "environment": "fixed",
            "task": {"family": "flocking", "features": {"v_max": 1, "v_min": 0,
                     "d_ref": 0.36 + 0.001 * i as f64, "r_perc": 5.4}},
            "obs_dim": 28, "act_dim": 2, "provenance": "bench scale"});
        let form = Form::new().text("metadata", meta.to_string()).part(
            "weights",
            Part::bytes(weights.clone()).file_name("w.safetensors"),
        );
        let t = Instant::now();
        let r = client
            .post(format!("{base}/v1/skills"))
            .bearer_auth(operator)
            .multipart(form)
            .send()
            .await?;
        let status = r.status();
        let text = r.text().await?;
        upload.push(t.elapsed().as_secs_f64() * 1e3);
        if status != 201 {
            bail!("upload {i} was answered {status}: {text}");
        }
    }
    let mut medians = [0.0; 3];
    for (k, (name, mut v)) in [
        ("refine_enqueue", refine),
        ("unknown_token", unknown),
        ("upload", upload),
    ]
    .into_iter()
    .enumerate()
    {
        v.sort_by(f64::total_cmp);
        medians[k] = v[v.len() / 2];
        println!("scale_{label}_{name}_p50 {:.3} ms", medians[k]);
        println!(
            "scale_{label}_{name}_p90 {:.3} ms",
            v[(v.len() - 1) * 9 / 10]
        );
    }
    Ok(medians)
}

fn read_operator(server: &ChildServer) -> anyhow::Result<String> {
    Ok(
        std::fs::read_to_string(server.data_dir.join("operator.token"))?
            .trim()
            .to_string(),
    )
}

pub fn run(args: ScaleArgs) -> anyhow::Result<()> {
    if !args.database_url.starts_with("postgres") {
        bail!("--database-url must be a postgres:// URL");
    }
    if args.replicas < 2 || args.connections == 0 || args.requests == 0 {
        bail!("--replicas must be at least 2, --connections and --requests at least 1");
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds must be positive");
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let db = Database::create(&args.database_url).await?;
        let result = measure(&args, &db.url).await;
        db.drop_now().await?;
        result
    })
}

async fn measure(args: &ScaleArgs, url: &str) -> anyhow::Result<()> {
    let client = reqwest::Client::new();
    // All replicas share one data directory: on PostgreSQL it holds only the operator token the
    // first start writes.
    let shared = tempfile::tempdir()?;
    let mut replicas = vec![start(args, Some(shared.path()), Some(url))?];
    wait_ready(&replicas[0].base).await?;
    for _ in 1..args.replicas {
        replicas.push(start(args, Some(shared.path()), Some(url))?);
    }
    for r in &replicas {
        wait_ready(&r.base).await?;
    }
    let operator = read_operator(&replicas[0])?;
    let bases: Vec<&str> = replicas.iter().map(|r| r.base.as_str()).collect();
    let n = bases.len();
    let c = args.connections;

    let one = query_load(args, &bases[..1]).await?;
    let spread = query_load(args, &bases).await?;
    for (label, run) in [("r1".to_string(), &one), (format!("r{n}"), &spread)] {
        println!("scale_query_{label}_c{c}_rps {:.0} req/s", run.rps());
        println!(
            "scale_query_{label}_c{c}_p50 {:.3} ms",
            run.percentile_ms(0.5)
        );
        println!(
            "scale_query_{label}_c{c}_p99 {:.3} ms",
            run.percentile_ms(0.99)
        );
        println!("scale_query_{label}_c{c}_errors {} errors", run.errors);
    }
    println!(
        "scale_query_r{n}_over_r1 {:.2} ratio",
        spread.rps() / one.rps()
    );

    let mut old = version(&client, bases[0]).await?;
    let mut spreads = Vec::new();
    for k in 0..ACTIVATIONS {
        let (new, took) =
            activation_spread(&client, &bases, &operator, &old, 1000 + k as u64).await?;
        spreads.push(took.as_secs_f64() * 1e3);
        old = new;
    }
    spreads.sort_by(f64::total_cmp);
    println!(
        "scale_activation_to_all_p50 {:.1} ms",
        spreads[spreads.len() / 2]
    );
    println!(
        "scale_activation_to_all_max {:.1} ms",
        spreads[spreads.len() - 1]
    );
    let first = bases[0].to_string();
    drop(replicas.split_off(1));

    let query_token = super::create_token(shared.path(), Some(url), "query", "bench-scale")?;
    let pg = database_paths(args, &first, &operator, &query_token, "postgres").await?;
    drop(replicas);

    let sqlite = start(args, None, None)?;
    wait_ready(&sqlite.base).await?;
    let operator = read_operator(&sqlite)?;
    let query_token = super::create_token(&sqlite.data_dir, None, "query", "bench-scale")?;
    let lite = database_paths(args, &sqlite.base, &operator, &query_token, "sqlite").await?;
    for (k, name) in ["refine_enqueue", "unknown_token", "upload"]
        .iter()
        .enumerate()
    {
        println!(
            "scale_{name}_postgres_over_sqlite {:.2} ratio",
            pg[k] / lite[k]
        );
    }
    Ok(())
}
