//! `skillgraph bench …`: benchmarks printing one line per figure, `name value unit`.

pub mod crash;
pub mod graph;
pub mod http;
pub mod marl;
pub mod peer;
pub mod retrain;
pub mod scale;
pub mod sim;
pub mod soak;
pub mod table;

use std::path::Path;
use std::process::Command;

use anyhow::bail;
use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Graph training time and quality, query latency and batch throughput.
    Graph(graph::GraphBenchArgs),
    /// Simulator steps/s (single environment, batch, scaling in N).
    Sim(sim::SimBenchArgs),
    /// local-MADDPG episode time, env-steps/s and updates/s.
    Marl(marl::MarlBenchArgs),
    /// HTTP load on a spawned server: requests/s, p50/p99 latency, errors, server RSS.
    Http(http::HttpBenchArgs),
    /// `serve` with its defaults: seconds to ready, and from a skill upload to its selection.
    Retrain(retrain::RetrainBenchArgs),
    /// Mixed load for N minutes (queries, actions, uploads, refine jobs, a retrain, invalid
    /// requests): requests, 5xx, RSS growth after the warm-up, p50/p99 per route.
    Soak(soak::SoakArgs),
    /// Crash safety: SIGKILL `serve` at random moments during uploads, a retrain and a job
    /// completion, check the database after each kill and restart (not part of the test suite).
    Crash(crash::CrashArgs),
    /// Replicas on one PostgreSQL: query throughput of 1 vs N replicas, time from an activation
    /// to every replica, latency of the database paths on SQLite vs PostgreSQL.
    Scale(scale::ScaleArgs),
    /// Writes the table of measured figures in docs/performance.md from the recorded bench
    /// output (docs/performance/records, saved by scripts/record-bench.sh); --check compares.
    Table(table::TableArgs),
}

pub fn run(command: BenchCommand) -> anyhow::Result<()> {
    match command {
        BenchCommand::Graph(args) => graph::run(args),
        BenchCommand::Sim(args) => sim::run(args),
        BenchCommand::Marl(args) => marl::run(args),
        BenchCommand::Http(args) => http::run(args),
        BenchCommand::Retrain(args) => retrain::run(args),
        BenchCommand::Soak(args) => soak::run(args),
        BenchCommand::Crash(args) => crash::run(args),
        BenchCommand::Scale(args) => scale::run(args),
        BenchCommand::Table(args) => table::run(args),
    }
}

/// A new API token of `role` in the service database of `data_dir` (or `database_url`), made
/// with `skillgraph token create`, as an operator would.
fn create_token(
    data_dir: &Path,
    database_url: Option<&str>,
    role: &str,
    name: &str,
) -> anyhow::Result<String> {
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args([
        "token",
        "create",
        "--role",
        role,
        "--name",
        name,
        "--data-dir",
    ])
    .arg(data_dir);
    if let Some(url) = database_url {
        cmd.args(["--database-url", url]);
    }
    let out = cmd.output()?;
    if !out.status.success() {
        bail!(
            "token create failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(String::from_utf8(out.stdout)?.trim().to_string())
}
