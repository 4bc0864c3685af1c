//! `skillgraph bench http`: a bounded load run against `skillgraph serve` started as a child
//! process on 127.0.0.1 — `/healthz` and `/v1/query` at several connection counts for a fixed time:
//! requests/s, p50/p99 latency, errors, and the server's RSS before and after.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Args;

/// The paper's first worked query (docs/model.md#decision-rule): the body every `/v1/query` request sends.
pub(super) const QUERY: &str =
    r#"{"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3]}"#;
/// Unmeasured requests per connection count before the timed runs, so connection set-up and
/// allocator growth of the first requests do not count.
const WARM_UP: Duration = Duration::from_millis(500);
/// Length of one timed slice; the endpoints alternate slice by slice.
const SLICE: Duration = Duration::from_millis(250);
/// How long to wait for the server to become ready (it trains a model first).
const READY_TIMEOUT: Duration = Duration::from_secs(900);

#[derive(Debug, Args)]
pub struct HttpBenchArgs {
    /// Measured seconds per endpoint and connection count.
    #[arg(long, default_value_t = 3.0)]
    pub seconds: f64,
    /// Concurrent connections, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [1, 8, 64])]
    pub connections: Vec<usize>,
    /// Skill library the server imports.
    #[arg(long, default_value = "skills")]
    pub library: PathBuf,
    /// A trained model file to import; without one the server trains the default architecture
    /// for a few iterations (query cost depends on the architecture, not on the training length).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Training iterations when no model is given.
    #[arg(long, default_value_t = 5)]
    pub iterations: usize,
    /// CPUs the server runs on (`taskset -c` list, e.g. `0`); default: any.
    #[arg(long)]
    pub server_cpus: Option<String>,
    /// CPUs the load generator (this process) runs on (e.g. `1`), so the two do not share a core.
    #[arg(long)]
    pub client_cpus: Option<String>,
}

/// Pins process `pid` and its threads to `cpus` (a `taskset -c` list).
fn pin(pid: u32, cpus: &str) -> anyhow::Result<()> {
    let status = Command::new("taskset")
        .args(["-a", "-p", "-c", cpus, &pid.to_string()])
        .stdout(Stdio::null())
        .status()
        .context("cannot run taskset (util-linux)")?;
    if !status.success() {
        bail!("taskset could not pin process {pid} to CPUs `{cpus}`");
    }
    Ok(())
}

/// Resident set size of a process in MiB, from /proc.
pub(super) fn rss_mib(pid: u32) -> anyhow::Result<f64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status"))?;
    let kib: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .context("no VmRSS in /proc status")?;
    Ok(kib / 1024.0)
}

pub(super) struct ChildServer {
    pub child: Child,
    pub base: String,
    pub data_dir: PathBuf,
    _temporary: Option<tempfile::TempDir>,
}

impl Drop for ChildServer {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let _ = self.child.wait();
    }
}

fn start_server(args: &HttpBenchArgs) -> anyhow::Result<ChildServer> {
    spawn_server(
        None,
        &args.library,
        args.model.as_deref(),
        args.iterations,
        &[
            // Query serving only: no refine worker fine-tuning beside the load.
            "jobs.workers=0",
            // Every connection comes from 127.0.0.1: the per-address limit would measure itself.
            "rate_limit.enabled=false",
        ],
    )
}

/// `skillgraph serve` as a child on a free port with `data_dir` (default: a temporary one),
/// retraining off, importing `model` (or training `iterations` iterations), with `settings`
/// (`--set`).
pub(super) fn spawn_server(
    data_dir: Option<&std::path::Path>,
    library: &std::path::Path,
    model: Option<&std::path::Path>,
    iterations: usize,
    settings: &[&str],
) -> anyhow::Result<ChildServer> {
    let temporary = match data_dir {
        Some(_) => None,
        None => Some(tempfile::tempdir()?),
    };
    let data_dir = match (&temporary, data_dir) {
        (Some(t), _) => t.path().to_path_buf(),
        (None, Some(d)) => d.to_path_buf(),
        (None, None) => unreachable!("one of them is set"),
    };
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args(["serve", "--listen", "127.0.0.1:0", "--library"])
        .arg(library)
        .arg("--data-dir")
        .arg(&data_dir)
        .args([
            "--set",
            "graph.retrain=\"off\"",
            "--set",
            "log.filter=\"warn\"",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    for setting in settings {
        cmd.args(["--set", setting]);
    }
    match model {
        Some(model) => {
            let path = std::fs::canonicalize(model)?
                .display()
                .to_string()
                .replace('\\', "\\\\")
                .replace('"', "\\\"");
            cmd.arg("--set")
                .arg(format!("graph.import_model=\"{path}\""));
        }
        None => {
            cmd.arg("--set")
                .arg(format!("graph.train.iterations={iterations}"));
        }
    }
    let mut child = cmd.spawn()?;
    let mut line = String::new();
    BufReader::new(child.stdout.take().context("no stdout")?).read_line(&mut line)?;
    let Some(base) = line.trim().strip_prefix("listening on ") else {
        let _ = child.kill();
        bail!("the server did not start: {line:?}");
    };
    Ok(ChildServer {
        base: base.to_string(),
        child,
        data_dir,
        _temporary: temporary,
    })
}

pub(super) async fn wait_ready(base: &str) -> anyhow::Result<()> {
    let client = reqwest::Client::new();
    let started = Instant::now();
    loop {
        if let Ok(r) = client.get(format!("{base}/readyz")).send().await {
            if r.status().is_success() {
                return Ok(());
            }
        }
        if started.elapsed() > READY_TIMEOUT {
            bail!("the server was not ready after {READY_TIMEOUT:?}");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Sum (seconds) and count of the server's own latency histogram for `route`, from `/metrics`.
async fn server_latency(base: &str, route: &str) -> anyhow::Result<(f64, f64)> {
    let text = reqwest::get(format!("{base}/metrics"))
        .await?
        .text()
        .await?;
    let label = format!("route=\"{route}\"");
    let value = |suffix: &str| {
        let prefix = format!("http_request_duration_seconds_{suffix}{{");
        text.lines()
            .filter(|l| l.starts_with(&prefix) && l.contains(&label))
            .filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
            .sum::<f64>()
    };
    Ok((value("sum"), value("count")))
}

/// What the timed slices of one endpoint at one connection count measured.
#[derive(Default)]
pub(super) struct Run {
    pub errors: usize,
    pub seconds: f64,
    pub latencies_us: Vec<f64>,
}

impl Run {
    /// The `q` quantile of the latencies in ms (sort them first).
    pub fn percentile_ms(&self, q: f64) -> f64 {
        if self.latencies_us.is_empty() {
            return f64::NAN;
        }
        let i = ((self.latencies_us.len() - 1) as f64 * q).round() as usize;
        self.latencies_us[i] / 1e3
    }

    pub fn rps(&self) -> f64 {
        self.latencies_us.len() as f64 / self.seconds
    }

    fn add(&mut self, other: Run) {
        self.errors += other.errors;
        self.seconds += other.seconds;
        self.latencies_us.extend(other.latencies_us);
    }
}

/// One endpoint under test.
struct Endpoint {
    name: &'static str,
    route: &'static str,
    body: Option<&'static str>,
}

const ENDPOINTS: [Endpoint; 2] = [
    Endpoint {
        name: "healthz",
        route: "/healthz",
        body: None,
    },
    Endpoint {
        name: "query",
        route: "/v1/query",
        body: Some(QUERY),
    },
];

/// Every client sends requests back to back on its own keep-alive connection for `duration`;
/// client `i` sends to `urls[i % urls.len()]` (one URL per server when several share the load).
pub(super) async fn load(
    clients: &[reqwest::Client],
    urls: &[String],
    body: Option<&'static str>,
    duration: Duration,
) -> anyhow::Result<Run> {
    let urls: Vec<Arc<str>> = urls.iter().map(|u| Arc::from(u.as_str())).collect();
    let started = Instant::now();
    let deadline = started + duration;
    let tasks: Vec<_> = clients
        .iter()
        .enumerate()
        .map(|(i, client)| {
            let (client, url) = (client.clone(), Arc::clone(&urls[i % urls.len()]));
            tokio::spawn(async move {
                let (mut latencies, mut errors) = (Vec::new(), 0usize);
                while Instant::now() < deadline {
                    let t = Instant::now();
                    let request = match body {
                        Some(b) => client
                            .post(&*url)
                            .header("content-type", "application/json")
                            .body(b),
                        None => client.get(&*url),
                    };
                    let ok = match request.send().await {
                        Ok(r) => r.status().is_success() && r.bytes().await.is_ok(),
                        Err(_) => false,
                    };
                    latencies.push(t.elapsed().as_secs_f64() * 1e6);
                    errors += usize::from(!ok);
                }
                (latencies, errors)
            })
        })
        .collect();
    let mut run = Run::default();
    for task in tasks {
        let (latencies, errors) = task.await?;
        run.errors += errors;
        run.latencies_us.extend(latencies);
    }
    run.seconds = started.elapsed().as_secs_f64();
    Ok(run)
}

pub fn run(args: HttpBenchArgs) -> anyhow::Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) || args.connections.contains(&0) {
        bail!("--seconds must be positive and every connection count at least 1");
    }
    let server = start_server(&args)?;
    let pid = server.child.id();
    if let Some(cpus) = &args.server_cpus {
        pin(pid, cpus)?;
    }
    // Before the runtime starts its threads, which inherit the mask.
    if let Some(cpus) = &args.client_cpus {
        pin(std::process::id(), cpus)?;
    }
    println!(
        "http_server_cpus {} cpus",
        args.server_cpus.as_deref().unwrap_or("any")
    );
    println!(
        "http_client_cpus {} cpus",
        args.client_cpus.as_deref().unwrap_or("any")
    );
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        wait_ready(&server.base).await?;
        println!("http_server_rss_ready {:.1} MiB", rss_mib(pid)?);
        // Which path the load takes: a select answers from memory, a refine also looks up its
        // job in the database (and queues it on the first request).
        let answer: serde_json::Value = reqwest::Client::new()
            .post(format!("{}/v1/query", server.base))
            .header("content-type", "application/json")
            .body(QUERY)
            .send()
            .await?
            .json()
            .await?;
        println!(
            "http_query_decision {} kind",
            answer["decision"]["kind"].as_str().unwrap_or("none")
        );
        let pools = args
            .connections
            .iter()
            .map(|&c| {
                (0..c)
                    .map(|_| reqwest::Client::builder().pool_max_idle_per_host(1).build())
                    .collect::<Result<Vec<_>, _>>()
            })
            .collect::<Result<Vec<_>, _>>()?;
        for clients in &pools {
            for e in &ENDPOINTS {
                load(
                    clients,
                    &[format!("{}{}", server.base, e.route)],
                    e.body,
                    WARM_UP,
                )
                .await?;
            }
        }
        let before = rss_mib(pid)?;
        println!("http_server_rss_before {before:.1} MiB");
        let mut ratio = None;
        for (&c, clients) in args.connections.iter().zip(&pools) {
            // The endpoints take turns in short slices, so both see the same load from the rest
            // of the machine and their ratio is fair.
            let mut runs: Vec<Run> = ENDPOINTS.iter().map(|_| Run::default()).collect();
            let mut server_time = vec![(0.0, 0.0); ENDPOINTS.len()];
            let slices = (args.seconds / SLICE.as_secs_f64()).ceil().max(1.0) as usize;
            for _ in 0..slices {
                for (i, e) in ENDPOINTS.iter().enumerate() {
                    let (sum0, count0) = server_latency(&server.base, e.route).await?;
                    runs[i].add(
                        load(
                            clients,
                            &[format!("{}{}", server.base, e.route)],
                            e.body,
                            SLICE,
                        )
                        .await?,
                    );
                    let (sum1, count1) = server_latency(&server.base, e.route).await?;
                    server_time[i].0 += sum1 - sum0;
                    server_time[i].1 += count1 - count0;
                }
            }
            for ((e, run), (sum, count)) in ENDPOINTS.iter().zip(&mut runs).zip(&server_time) {
                run.latencies_us.sort_by(f64::total_cmp);
                let name = e.name;
                println!("http_{name}_c{c}_rps {:.0} req/s", run.rps());
                println!("http_{name}_c{c}_p50 {:.3} ms", run.percentile_ms(0.50));
                println!("http_{name}_c{c}_p99 {:.3} ms", run.percentile_ms(0.99));
                println!("http_{name}_c{c}_errors {} errors", run.errors);
                println!(
                    "http_{name}_c{c}_server_mean {:.3} ms",
                    1e3 * sum / count.max(1.0)
                );
            }
            ratio = Some((c, runs[1].rps() / runs[0].rps()));
        }
        let after = rss_mib(pid)?;
        println!("http_server_rss_after {after:.1} MiB");
        println!(
            "http_server_rss_growth {:.1} %",
            100.0 * (after - before) / before
        );
        if let Some((c, ratio)) = ratio {
            println!("http_query_over_healthz_c{c} {ratio:.2} ratio");
        }
        anyhow::Ok(())
    })
}
