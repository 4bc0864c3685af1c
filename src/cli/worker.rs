//! `skillgraph worker`: a refine worker process that claims jobs from a running service,
//! fine-tunes their base skills and uploads the results (see `crate::worker`).

use std::time::Duration;

use clap::Args;
use tokio::sync::watch;

use super::InputError;
use crate::worker::{self, Admission, JobOutcome, WorkerOptions};

#[derive(Debug, Args)]
pub struct WorkerArgs {
    /// Base URL of the service.
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    pub server: String,
    /// Bearer token with the `worker` role (`skillgraph token create --role worker`).
    #[arg(long, env = "SKILLGRAPH_WORKER_TOKEN")]
    pub token: Option<String>,
    /// Name shown as the lease owner (default: host name and process id).
    #[arg(long)]
    pub name: Option<String>,
    /// Seconds between claims while the queue is empty.
    #[arg(long, default_value_t = 2.0)]
    pub poll_seconds: f64,
    /// Exit after this many jobs.
    #[arg(long)]
    pub max_jobs: Option<usize>,
    /// Agents per team in the fine-tuning simulator (default: the simulator's 50).
    #[arg(long)]
    pub agents: Option<usize>,
    /// Steps per fine-tuning episode (default 200).
    #[arg(long)]
    pub steps: Option<u32>,
    /// Deterministic evaluation episodes after fine-tuning (default 20).
    #[arg(long)]
    pub eval_episodes: Option<usize>,
    /// Which refined skills to upload: `beats-base`, only one that beats its base on the
    /// evaluation episodes at the target (otherwise the job fails with both skills' figures);
    /// `always`, every finished run.
    #[arg(long, value_enum, default_value_t = AdmitArg::BeatsBase)]
    pub admit: AdmitArg,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AdmitArg {
    BeatsBase,
    Always,
}

fn default_name() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "worker".into());
    format!("{host}/{}", std::process::id())
}

pub fn run(args: WorkerArgs) -> anyhow::Result<()> {
    if !(args.poll_seconds.is_finite() && args.poll_seconds > 0.0) {
        return Err(InputError::new("--poll-seconds: must be a positive number").into());
    }
    if !(args.server.starts_with("http://") || args.server.starts_with("https://")) {
        return Err(InputError::new("--server: must be an http:// or https:// URL").into());
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .try_init()
        .ok();
    let mut options = WorkerOptions::new(
        args.server,
        args.token,
        args.name.unwrap_or_else(default_name),
    );
    options.poll = Duration::from_secs_f64(args.poll_seconds);
    options.max_jobs = args.max_jobs;
    options.agents = args.agents;
    options.steps = args.steps;
    options.eval_episodes = args.eval_episodes;
    options.admit = match args.admit {
        AdmitArg::BeatsBase => Admission::BeatsBase,
        AdmitArg::Always => Admission::Always,
    };
    let runtime = tokio::runtime::Runtime::new()?;
    let outcomes = runtime.block_on(async move {
        let (stop, stopped) = watch::channel(false);
        tokio::spawn(async move {
            let _ = tokio::signal::ctrl_c().await;
            let _ = stop.send(true);
        });
        worker::run(options, stopped).await
    })?;
    for o in outcomes {
        match o {
            JobOutcome::Completed(skill) => println!("completed {skill}"),
            JobOutcome::Failed(reason) => println!("failed: {reason}"),
            JobOutcome::Abandoned(why) => println!("abandoned: {why}"),
        }
    }
    Ok(())
}
