//! `skillgraph bench soak --minutes N`: mixed load on a spawned `serve` for N minutes — queries
//! and actions from 32 connections (anonymous callers behind a trusted proxy, each with its own
//! address, and token callers), a share of invalid requests, skill uploads, refine jobs run by
//! the embedded worker, one explicit retrain — then one line per figure: requests, 5xx (must be
//! 0), RSS growth from the end of the warm-up (which includes one refine job), p50/p99 per route.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Args;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reqwest::multipart::{Form, Part};
use serde_json::{json, Value};

use super::http::{rss_mib, spawn_server, wait_ready};

/// Query tokens the token callers share out.
const QUERY_TOKENS: usize = 4;
/// How often the upload task adds a skill.
const UPLOAD_EVERY: Duration = Duration::from_secs(30);
/// Longest the warm-up waits for its refine job beyond `--warm-up-seconds`.
const WARM_UP_JOB_TIMEOUT: Duration = Duration::from_secs(600);

#[derive(Debug, Args)]
pub struct SoakArgs {
    /// Minutes of load after the warm-up.
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// Concurrent connections sending queries, actions, reads and invalid requests.
    #[arg(long, default_value_t = 32)]
    pub connections: usize,
    /// Seconds of load before the RSS baseline is taken (the warm-up also waits for one refine
    /// job to succeed).
    #[arg(long, default_value_t = 60.0)]
    pub warm_up_seconds: f64,
    /// Skill library the server imports.
    #[arg(long, default_value = "skills")]
    pub library: PathBuf,
    /// A trained model file to import instead of training one at start.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Iterations of the start-up training and of every retrain.
    #[arg(long, default_value_t = 30)]
    pub iterations: usize,
    /// Episodes of each refine job.
    #[arg(long, default_value_t = 20)]
    pub job_episodes: usize,
}

/// Latencies (µs) and status counts per route.
#[derive(Default)]
struct Stats {
    latencies: BTreeMap<&'static str, Vec<f64>>,
    statuses: BTreeMap<u16, usize>,
    failures: Vec<String>,
}

impl Stats {
    fn record(
        &mut self,
        route: &'static str,
        status: u16,
        micros: f64,
        detail: impl FnOnce() -> String,
    ) {
        self.latencies.entry(route).or_default().push(micros);
        *self.statuses.entry(status).or_default() += 1;
        if (status >= 500 || status == 0) && self.failures.len() < 20 {
            self.failures
                .push(format!("{route} {status}: {}", detail()));
        }
    }
}

fn percentile_ms(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize] / 1e3
}

/// One request of the mix: route label, method + path, body.
enum Body {
    None,
    Json(Value),
    Raw(&'static str),
}

struct Request {
    route: &'static str,
    path: String,
    body: Body,
    token: Option<String>,
}

fn observations(rng: &mut ChaCha8Rng, rows: usize) -> Vec<Vec<f64>> {
    (0..rows)
        .map(|_| (0..28).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect()
}

fn flocking_query(rng: &mut ChaCha8Rng) -> Value {
    let d_ref: f64 = rng.random_range(0.2..0.8);
    json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, d_ref, 3]})
}

/// Draws the next request of a connection; `token` is the caller's (`None`: anonymous).
fn next_request(rng: &mut ChaCha8Rng, token: Option<&str>) -> Request {
    let token = token.map(str::to_string);
    let p: f64 = rng.random();
    let req = |route, path: &str, body| Request {
        route,
        path: path.to_string(),
        body,
        token: token.clone(),
    };
    if p < 0.45 {
        req("query", "/v1/query", Body::Json(flocking_query(rng)))
    } else if p < 0.70 {
        let obs = observations(rng, 8);
        req(
            "act",
            "/v1/act",
            Body::Json(json!({"observations": obs,
                "decision": {"skills": [{"skill": "floc_3_fixed", "weight": 0.5},
                                        {"skill": "floc_4_fixed", "weight": 0.5}]}})),
        )
    } else if p < 0.75 {
        let obs = observations(rng, 4);
        req(
            "act",
            "/v1/act",
            Body::Json(json!({"observations": obs, "query": flocking_query(rng)})),
        )
    } else if p < 0.80 {
        let queries: Vec<Value> = (0..8).map(|_| flocking_query(rng)).collect();
        req(
            "query_batch",
            "/v1/query/batch",
            Body::Json(json!({"queries": queries})),
        )
    } else if p < 0.88 {
        match rng.random_range(0..5) {
            0 => req("invalid", "/v1/query", Body::Raw("{\"environment\": [1, 6")),
            1 => req(
                "invalid",
                "/v1/query",
                Body::Json(json!({"environment": [1, 6], "family": "flocking", "task": [1, 0]})),
            ),
            2 => req(
                "invalid",
                "/v1/query",
                Body::Json(json!({"environment": [1, 6], "family": "juggling", "task": [1]})),
            ),
            3 => req(
                "invalid",
                "/v1/act",
                Body::Json(json!({"observations": [[0.0]],
                    "decision": {"skills": [{"skill": "no_such_skill", "weight": 1.0}]}})),
            ),
            _ => Request {
                route: "invalid",
                path: "/v1/query".into(),
                body: Body::Json(flocking_query(rng)),
                token: Some("sg_not_a_token".into()),
            },
        }
    } else if p < 0.93 {
        let path = if rng.random_bool(0.5) {
            "/v1/skills?limit=50"
        } else {
            "/v1/jobs"
        };
        req("read", path, Body::None)
    } else {
        // A target outside the library, thresholds no score reaches: a refine answer (token
        // callers queue a job, up to the quotas; anonymous ones are told why not).
        let d_ref = (rng.random_range(1.0..2.0f64) * 20.0).round() / 20.0;
        req(
            "refine",
            "/v1/query",
            Body::Json(json!({"environment": [1, 6], "family": "flocking",
                "task": [1, 0, d_ref, 3], "alpha_high": 0.999999, "alpha_low": 0.999999})),
        )
    }
}

async fn send(
    client: &reqwest::Client,
    base: &str,
    r: Request,
    forwarded: Option<&str>,
) -> (u16, String) {
    let url = format!("{base}{}", r.path);
    let mut builder = match &r.body {
        Body::None => client.get(&url),
        Body::Json(v) => client.post(&url).json(v),
        Body::Raw(text) => client
            .post(&url)
            .header("content-type", "application/json")
            .body(*text),
    };
    if let Some(t) = &r.token {
        builder = builder.bearer_auth(t);
    }
    if let Some(addr) = forwarded {
        builder = builder.header("x-forwarded-for", addr);
    }
    match builder.send().await {
        Ok(resp) => {
            let status = resp.status().as_u16();
            let text = resp.text().await.unwrap_or_default();
            (status, text)
        }
        Err(e) => (0, e.to_string()),
    }
}

async fn succeeded_jobs(client: &reqwest::Client, base: &str) -> anyhow::Result<u64> {
    let page: Value = client
        .get(format!("{base}/v1/jobs?status=succeeded&limit=1"))
        .send()
        .await?
        .json()
        .await?;
    page["total"].as_u64().context("no job total")
}

pub fn run(args: SoakArgs) -> anyhow::Result<()> {
    if !(args.minutes.is_finite() && args.minutes > 0.0) || args.connections == 0 {
        bail!("--minutes must be positive and --connections at least 1");
    }
    let iterations = format!("graph.train.iterations={}", args.iterations);
    let episodes = format!("jobs.episodes={}", args.job_episodes);
    let server = spawn_server(
        None,
        &args.library,
        args.model.as_deref(),
        args.iterations,
        &[
            "jobs.workers=1",
            // The soak measures the service under load, not whether 20-episode jobs learn.
            "jobs.admit=\"always\"",
            &episodes,
            &iterations,
            // Anonymous connections come through 127.0.0.1 as a trusted proxy, each with its own
            // forwarded address; the limits are high enough that the soak measures the service,
            // not the limiter (the limiter's own tests are in tests/api/limits.rs).
            "rate_limit.trusted_proxies=[\"127.0.0.1\"]",
            "rate_limit.per_second=100000.0",
            "rate_limit.burst=100000",
        ],
    )?;
    let pid = server.child.id();
    let base = server.base.clone();
    let operator = std::fs::read_to_string(server.data_dir.join("operator.token"))
        .context("reading the operator token")?
        .trim()
        .to_string();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        wait_ready(&base).await?;
        let tokens = (0..QUERY_TOKENS)
            .map(|_| super::create_token(server.data_dir.as_path(), None, "query", "soak"))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let weights = std::fs::read(args.library.join("floc_3_fixed.safetensors"))
            .context("reading floc_3_fixed.safetensors of the library")?;
        let stats = Arc::new(Mutex::new(Stats::default()));
        let started = Instant::now();
        let warm_up = Duration::from_secs_f64(args.warm_up_seconds);
        let load_time = Duration::from_secs_f64(args.minutes * 60.0);
        // The deadline is set once the warm-up (with its refine job) is over.
        let deadline = Arc::new(Mutex::new(None::<Instant>));
        let over = {
            let deadline = Arc::clone(&deadline);
            move || deadline.lock().unwrap().is_some_and(|d| Instant::now() >= d)
        };
        let mut tasks = Vec::new();
        for i in 0..args.connections {
            let (base, stats, over) = (base.clone(), Arc::clone(&stats), over.clone());
            let token = (i % 2 == 1).then(|| tokens[i % QUERY_TOKENS].clone());
            let forwarded = format!("10.1.{}.{}", i / 250, i % 250 + 1);
            tasks.push(tokio::spawn(async move {
                let client = reqwest::Client::builder().pool_max_idle_per_host(1).build()?;
                let mut rng = ChaCha8Rng::seed_from_u64(i as u64);
                while !over() {
                    let r = next_request(&mut rng, token.as_deref());
                    let route = r.route;
                    let t = Instant::now();
                    let fwd = token.is_none().then_some(forwarded.as_str());
                    let (status, text) = send(&client, &base, r, fwd).await;
                    let micros = t.elapsed().as_secs_f64() * 1e6;
                    stats.lock().unwrap().record(route, status, micros, || text);
                }
                anyhow::Ok(())
            }));
        }
        // Uploads (operator), every UPLOAD_EVERY, each a skill of its own task class.
        {
            let (base, stats, over, operator) = (base.clone(), Arc::clone(&stats), over.clone(), operator.clone());
            tasks.push(tokio::spawn(async move {
                let client = reqwest::Client::new();
                let mut k = 0;
                while !over() {
                    tokio::time::sleep(UPLOAD_EVERY).await;
                    k += 1;
                    let meta = json!({"name": format!("soak_upload_{k}"), "environment": "fixed",
                        "task": {"family": "flocking",
                                 "features": {"v_max": 1, "v_min": 0, "d_ref": 0.25 + 0.01 * k as f64, "r_perc": 3}},
                        "obs_dim": 28, "act_dim": 2, "provenance": "soak"});
                    let form = Form::new()
                        .text("metadata", meta.to_string())
                        .part("weights", Part::bytes(weights.clone()).file_name("w.safetensors"));
                    let t = Instant::now();
                    let (status, text) = match client
                        .post(format!("{base}/v1/skills"))
                        .bearer_auth(&operator)
                        .multipart(form)
                        .send()
                        .await
                    {
                        Ok(r) => (r.status().as_u16(), r.text().await.unwrap_or_default()),
                        Err(e) => (0, e.to_string()),
                    };
                    stats.lock().unwrap().record("upload", status, t.elapsed().as_secs_f64() * 1e6, || text);
                }
                anyhow::Ok(())
            }));
        }
        // Warm-up: the given time and one succeeded refine job.
        let client = reqwest::Client::new();
        tokio::time::sleep(warm_up).await;
        while succeeded_jobs(&client, &base).await? == 0 {
            if started.elapsed() > warm_up + WARM_UP_JOB_TIMEOUT {
                bail!("no refine job succeeded during the warm-up");
            }
            tokio::time::sleep(Duration::from_secs(2)).await;
        }
        let warm_seconds = started.elapsed().as_secs_f64();
        let baseline = rss_mib(pid)?;
        let warm_requests: usize = stats.lock().unwrap().statuses.values().sum();
        *deadline.lock().unwrap() = Some(Instant::now() + load_time);
        // The one explicit retrain, once the load runs.
        let t = Instant::now();
        let r = client
            .post(format!("{base}/v1/graph/train"))
            .bearer_auth(&operator)
            .json(&json!({}))
            .send()
            .await?;
        let status = r.status().as_u16();
        let text = r.text().await.unwrap_or_default();
        stats.lock().unwrap().record("train", status, t.elapsed().as_secs_f64() * 1e6, || text);
        let mut peak = baseline;
        while !over() {
            tokio::time::sleep(Duration::from_secs(1)).await;
            peak = peak.max(rss_mib(pid)?);
        }
        for task in tasks {
            task.await??;
        }
        let end = rss_mib(pid)?;
        let jobs = succeeded_jobs(&client, &base).await?;
        let stats = stats.lock().unwrap();
        let requests: usize = stats.statuses.values().sum();
        let count = |f: &dyn Fn(u16) -> bool| -> usize {
            stats.statuses.iter().filter(|(s, _)| f(**s)).map(|(_, n)| n).sum()
        };
        println!("soak_minutes {:.1} min", args.minutes);
        println!("soak_warm_up {warm_seconds:.0} s");
        println!("soak_requests {requests} requests");
        println!("soak_requests_after_warm_up {} requests", requests - warm_requests);
        println!("soak_2xx {} responses", count(&|s| (200..300).contains(&s)));
        println!("soak_4xx {} responses", count(&|s| (400..500).contains(&s)));
        println!("soak_429 {} responses", count(&|s| s == 429));
        println!("soak_5xx {} responses", count(&|s| s >= 500));
        println!("soak_transport_errors {} requests", count(&|s| s == 0));
        println!("soak_jobs_succeeded {jobs} jobs");
        println!("soak_rss_after_warm_up {baseline:.1} MiB");
        println!("soak_rss_end {end:.1} MiB");
        println!("soak_rss_peak {peak:.1} MiB");
        println!(
            "soak_rss_growth_percent {:.1} %",
            100.0 * (end - baseline) / baseline
        );
        for (route, latencies) in &stats.latencies {
            let mut sorted = latencies.clone();
            sorted.sort_by(f64::total_cmp);
            println!("soak_{route}_requests {} requests", sorted.len());
            println!("soak_{route}_p50 {:.3} ms", percentile_ms(&sorted, 0.5));
            println!("soak_{route}_p99 {:.3} ms", percentile_ms(&sorted, 0.99));
        }
        for failure in &stats.failures {
            eprintln!("soak failure: {failure}");
        }
        drop(server);
        anyhow::Ok(())
    })
}
