//! `skillgraph graph train|plot` and `skillgraph query`: train the skill graph on the stored
//! library, activate it in the same database `serve` uses, and answer queries from the command line.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::cli::InputError;
use crate::graph::curve::plot_curve;
use crate::graph::decision::DecisionKind;
use crate::graph::encoder::Activation;
use crate::graph::model::SHIPPED_MODEL_FILE;
use crate::graph::{
    DecisionConfig, FeatureInput, GraphError, LossPreset, Query, QueryResult, TrainProtocol,
};
use crate::registry::Registry;
pub use crate::registry::{model_for, Paths};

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

/// An environment + task query as typed on the command line.
#[derive(Debug, Clone, Args)]
pub struct QueryArgs {
    /// Environment features in schema order, e.g. `1,6` or `fixed,6`, or by name `boundary=fixed,length=6`.
    #[arg(long = "env", allow_hyphen_values = true)]
    pub env: String,
    /// Task family, e.g. `flocking` or `adversarial`.
    #[arg(long)]
    pub family: String,
    /// Task features in the family's paper order, e.g. `1,0,0.4,3`, or by name `d_ref=0.4,…`.
    #[arg(long, allow_hyphen_values = true)]
    pub task: String,
    #[arg(long)]
    pub alpha_high: Option<f64>,
    #[arg(long)]
    pub alpha_low: Option<f64>,
    /// Most skills blended (default 2).
    #[arg(long)]
    pub max_blend: Option<usize>,
    /// Blend even when the query lies outside the members' class span.
    #[arg(long)]
    pub no_span_guard: bool,
    /// Ranking rows to show (default 32).
    #[arg(long)]
    pub top_k: Option<usize>,
}

/// `skillgraph query`.
#[derive(Debug, Args)]
pub struct QueryCommand {
    #[command(flatten)]
    pub query: QueryArgs,
    #[command(flatten)]
    pub paths: Paths,
    /// Print the JSON body the HTTP query returns.
    #[arg(long)]
    pub json: bool,
}

/// Splits `a,b,c` (or `name=value,…`) into feature values; non-numbers stay labels.
fn features(text: &str) -> FeatureInput {
    let value = |s: &str| match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => serde_json::json!(x),
        _ => serde_json::json!(s.trim()),
    };
    let items: Vec<&str> = text.split(',').filter(|s| !s.trim().is_empty()).collect();
    if items.iter().any(|s| s.contains('=')) {
        FeatureInput::Named(
            items
                .iter()
                .map(|s| {
                    let (k, v) = s.split_once('=').unwrap_or((s, ""));
                    (k.trim().to_string(), value(v))
                })
                .collect(),
        )
    } else {
        FeatureInput::Vector(items.iter().map(|s| value(s)).collect())
    }
}

impl QueryArgs {
    pub fn to_query(&self) -> Query {
        Query {
            environment: features(&self.env),
            family: self.family.clone(),
            task: features(&self.task),
            alpha_high: self.alpha_high,
            alpha_low: self.alpha_low,
            max_blend: self.max_blend,
            span_guard: self.no_span_guard.then_some(false),
            top_k: self.top_k,
        }
    }
}

/// Input errors of the graph become exit-code-2 errors naming the field (`--task[2]: …`).
fn cli_error(err: GraphError) -> anyhow::Error {
    match err {
        GraphError::Input { field, message } => {
            let flag = if field.starts_with("environment") {
                field.replacen("environment", "--env", 1)
            } else if field.starts_with("task") || field == "family" {
                format!("--{field}")
            } else {
                format!("--{}", field.replace('_', "-"))
            };
            InputError::new(format!("{flag}: {message}")).into()
        }
        other => other.into(),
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

fn print_table(r: &QueryResult) {
    println!("model {}", r.model_version);
    println!(
        "{:>4}  {:<22} {:>8} {:>8} {:>8}",
        "rank", "skill", "S", "S_e", "S_t"
    );
    for (i, row) in r.ranking.iter().enumerate() {
        println!(
            "{:>4}  {:<22} {:>8.4} {:>8.4} {:>8.4}",
            i + 1,
            row.skill,
            row.score,
            row.env_score,
            row.task_score
        );
    }
    let d = &r.decision;
    let kind = match d.kind {
        DecisionKind::Select => "select",
        DecisionKind::Blend => "blend",
        DecisionKind::Refine => "refine",
    };
    let members: Vec<String> = d
        .skills
        .iter()
        .map(|m| format!("{} (w {:.3})", m.skill, m.weight))
        .collect();
    println!("decision: {kind} {} — {}", members.join(" + "), d.reason);
    if d.kind == DecisionKind::Refine {
        println!("base for fine-tuning: {} (use it meanwhile)", d.base);
    }
    for e in &d.excluded {
        println!(
            "  not blended: {} (S {:.4}): {}",
            e.skill, e.score, e.reason
        );
    }
}

pub fn run_query(cmd: QueryCommand) -> anyhow::Result<()> {
    let registry = Registry::open(&cmd.paths)?;
    let library = registry.library()?;
    let query = cmd.query.to_query();
    // Validate before a possibly long training run.
    crate::graph::query::ParsedQuery::parse(&library.schema, &query, &DecisionConfig::default())
        .map_err(cli_error)?;
    let model = registry.model_for(&library)?;
    let result = model
        .query(&query, &DecisionConfig::default())
        .map_err(cli_error)?;
    if cmd.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        print_table(&result);
    }
    Ok(())
}
