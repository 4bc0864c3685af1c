//! `skillgraph graph train|plot` and `skillgraph query`: train the skill graph on the stored
//! library, activate it in the same database `serve` uses, and answer queries from the command line.

pub mod query;

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::graph::curve::plot_curve;
use crate::graph::encoder::Activation;
use crate::graph::model::SHIPPED_MODEL_FILE;
use crate::graph::{DecisionConfig, LossPreset, TrainProtocol};
use crate::registry::Registry;
pub use crate::registry::{model_for, Paths};
use query::{cli_error, QueryArgs};

#[derive(Debug, Subcommand)]
pub enum GraphCommand {
    /// Train a new graph model version on the library (progress on stderr).
    Train {
        #[command(flatten)]
        paths: Paths,
        #[command(flatten)]
        protocol: Protocol,
        /// Also write the model as the library's shipped model (`<library>/graph.safetensors`),
        /// which `serve` imports on first start when it matches the library.
        #[arg(long)]
        ship: bool,
        /// Also write the model to this safetensors file (the export format `bench http --model`
        /// and `graph.import_model` read).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Plot a model's loss curve, and the top-16 scores of a query if one is given.
    Plot {
        #[command(flatten)]
        paths: Paths,
        /// Output directory for the PNG files.
        #[arg(long, default_value = ".")]
        out: PathBuf,
        /// Query to chart (with --family and --task): environment features, e.g. `1,6`.
        #[arg(long = "env", allow_hyphen_values = true, requires_all = ["family", "task"])]
        env: Option<String>,
        #[arg(long)]
        family: Option<String>,
        #[arg(long, allow_hyphen_values = true)]
        task: Option<String>,
    },
}

/// Overrides of the default training protocol.
#[derive(Debug, Clone, Args)]
pub struct Protocol {
    #[arg(long)]
    pub seed: Option<u64>,
    #[arg(long)]
    pub iterations: Option<usize>,
    #[arg(long)]
    pub batch: Option<usize>,
    /// Initial AdamW learning rate (default 1e-3).
    #[arg(long)]
    pub learning_rate: Option<f64>,
    /// The learning rate at the end of the cosine decay, as a fraction of the initial one (default
    /// 0.02; 1 keeps it constant).
    #[arg(long)]
    pub final_lr_fraction: Option<f64>,
    /// Hidden-layer activation of the encoders: tanh (reference), leaky_relu (paper) or relu.
    #[arg(long, value_parser = parse_activation)]
    pub activation: Option<Activation>,
    /// Loss and soft sampling: calibrated (default), reference (the authors' code) or paper.
    #[arg(long, value_parser = parse_loss)]
    pub loss: Option<LossPreset>,
    /// Run every iteration even when the quality stop rule holds.
    #[arg(long)]
    pub no_early_stop: bool,
}

pub(crate) fn parse_loss(s: &str) -> Result<LossPreset, String> {
    LossPreset::parse(s).ok_or_else(|| format!("`{s}` is not one of calibrated, reference, paper"))
}

fn parse_activation(s: &str) -> Result<Activation, String> {
    serde_json::from_value(serde_json::json!(s))
        .map_err(|_| format!("`{s}` is not one of tanh, leaky_relu, relu"))
}

impl Protocol {
    pub fn config(&self) -> TrainProtocol {
        let mut cfg = TrainProtocol::default();
        if let Some(p) = self.loss {
            cfg.set_loss(p);
        }
        if let Some(s) = self.seed {
            cfg.seed = s;
        }
        if let Some(i) = self.iterations {
            cfg.iterations = i;
        }
        if let Some(b) = self.batch {
            cfg.batch = b;
        }
        if let Some(lr) = self.learning_rate {
            cfg.learning_rate = lr;
        }
        if let Some(k) = self.final_lr_fraction {
            cfg.final_lr_fraction = k;
        }
        if let Some(a) = self.activation {
            cfg.encoder.activation = a;
        }
        if self.no_early_stop {
            cfg.early_stop = None;
        }
        cfg
    }
}

pub fn run(command: GraphCommand) -> anyhow::Result<()> {
    match command {
        GraphCommand::Train {
            paths,
            protocol,
            ship,
            out,
        } => {
            let shipped = ship.then(|| paths.library.join(SHIPPED_MODEL_FILE));
            let exports: Vec<PathBuf> = shipped.into_iter().chain(out).collect();
            let model = Registry::open(&paths)?.train(&protocol.config(), &exports)?;
            println!("{}", model.version());
            Ok(())
        }
        GraphCommand::Plot {
            paths,
            out,
            env,
            family,
            task,
        } => {
            let query = match (env, family, task) {
                (Some(env), Some(family), Some(task)) => Some(QueryArgs {
                    env,
                    family,
                    task,
                    alpha_high: None,
                    alpha_low: None,
                    max_blend: None,
                    no_span_guard: false,
                    top_k: None,
                }),
                _ => None,
            };
            let registry = Registry::open(&paths)?;
            let model = registry.model_for(&registry.library()?)?;
            std::fs::create_dir_all(&out)?;
            let curve = out.join(format!("loss-{}.png", model.version()));
            plot_curve(&model.meta().curve, &curve)?;
            println!("{}", curve.display());
            if let Some(q) = query {
                let mut query = q.to_query();
                query.top_k = Some(16);
                let result = model
                    .query(&query, &DecisionConfig::default())
                    .map_err(cli_error)?;
                let path = out.join("scores.png");
                let labels: Vec<String> =
                    result.ranking.iter().map(|r| r.skill.to_string()).collect();
                let values: Vec<f64> = result.ranking.iter().map(|r| r.score).collect();
                let title = format!("top-16 scores: env {} / {} {}", q.env, q.family, q.task);
                skillgraph_plot::bar_chart(&path, &title, &labels, &values, 0.95)?;
                println!("{}", path.display());
            }
            Ok(())
        }
    }
}
