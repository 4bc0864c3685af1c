//! `skillgraph serve`: the HTTP service. With no flags it keeps its data under `./data/`,
//! imports `./skills/` on first start and listens on 127.0.0.1:8080.

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tracing_subscriber::EnvFilter;

use super::InputError;
use crate::api::Server;
use crate::config::{Config, LogConfig, ENV_CONFIG_FILE};
use crate::store::tokens::Role;
use crate::worker::WorkerOptions;

/// How long a stopping server waits for blocking work (a training run) before it exits.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);

/// Where the configuration comes from: a file, `SKILLGRAPH_*` variables and these flags, in
/// increasing precedence.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// TOML configuration file.
    #[arg(long, env = ENV_CONFIG_FILE)]
    pub config: Option<PathBuf>,
    /// Directory of the database and the generated operator token.
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// The database (`database_url`): `postgres://USER:PASSWORD@HOST/DB` or `sqlite:PATH`;
    /// default: SQLite under the data directory.
    #[arg(long, value_name = "URL")]
    pub database_url: Option<String>,
    /// Any setting as KEY=VALUE with a TOML value, e.g. `--set graph.retrain=off`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_setting)]
    pub set: Vec<(String, String)>,
}

fn parse_setting(s: &str) -> Result<(String, String), String> {
    let (key, value) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}` is not KEY=VALUE"))?;
    Ok((key.trim().to_string(), value.to_string()))
}

fn quoted(s: impl ToString) -> String {
    toml::Value::String(s.to_string()).to_string()
}

impl ConfigArgs {
    /// Loads the configuration with `extra` flag settings applied before `--set`.
    pub fn load(&self, extra: Vec<(String, String)>) -> Result<Config, InputError> {
        let mut flags = extra;
        if let Some(dir) = &self.data_dir {
            flags.push(("data_dir".into(), quoted(dir.display())));
        }
        if let Some(url) = &self.database_url {
            flags.push(("database_url".into(), quoted(url)));
        }
        flags.extend(self.set.iter().cloned());
        Config::load(self.config.as_deref(), std::env::vars(), &flags)
            .map_err(|e| InputError::new(e.to_string()))
    }
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Address to listen on (port 0 picks a free one; the address is printed on stdout).
    #[arg(long)]
    pub listen: Option<SocketAddr>,
    /// Skill library imported on first start.
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// Log one JSON object per line.
    #[arg(long)]
    pub log_json: bool,
}

fn init_tracing(log: &LogConfig) {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(&log.filter));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    // A subscriber installed earlier in this process stays; that is not an error.
    let _ = if log.json {
        builder.json().try_init()
    } else {
        builder.try_init()
    };
}

/// Resolves on SIGTERM or Ctrl-C.
async fn shutdown_signal() {
    let ctrl_c = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
    tracing::info!("shutting down");
}

/// Starts the configured number of embedded workers (`jobs.workers`), which use the HTTP API
/// like external ones, with a token that lives as long as the process.
fn spawn_embedded_workers(server: &Server, stop: watch::Receiver<bool>) -> Vec<JoinHandle<()>> {
    let service = server.service();
    let poll = Duration::from_secs_f64(service.config().jobs.poll_seconds);
    (0..service.config().jobs.workers)
        .map(|i| {
            let token = service.ephemeral_token(Role::Worker);
            let mut options =
                WorkerOptions::new(server.local_url(), Some(token), format!("embedded-{i}"));
            options.poll = poll;
            options.admit = service.config().jobs.admit;
            let stop = stop.clone();
            tokio::spawn(async move {
                if let Err(e) = crate::worker::run(options, stop).await {
                    tracing::error!(error = %e, "embedded worker stopped");
                }
            })
        })
        .collect()
}

pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    let mut extra = Vec::new();
    if let Some(addr) = args.listen {
        extra.push(("listen".into(), quoted(addr)));
    }
    if let Some(dir) = &args.library {
        extra.push(("library_dir".into(), quoted(dir.display())));
    }
    if args.log_json {
        extra.push(("log.json".into(), "true".into()));
    }
    let config = args.config.load(extra)?;
    // Process-wide, so decided once here, before the runtime's threads allocate.
    if config.tune_allocator {
        crate::marl::malloc::tune_for_training();
    }
    init_tracing(&config.log);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let (stop_workers, stop_workers_rx) = watch::channel(false);
        let server = Server::build(config).await?;
        let addr = server.local_addr();
        tracing::info!(%addr, "listening");
        println!("listening on http://{addr}");
        std::io::stdout().flush()?;
        let workers = spawn_embedded_workers(&server, stop_workers_rx);
        let shutdown = async move {
            shutdown_signal().await;
            let _ = stop_workers.send(true);
        };
        let drain = async move {
            for w in workers {
                let _ = w.await;
            }
        };
        server.run(shutdown, drain).await?;
        anyhow::Ok(())
    })?;
    // A training run still going has been recorded as interrupted; do not wait for it.
    runtime.shutdown_timeout(SHUTDOWN_GRACE);
    Ok(())
}
