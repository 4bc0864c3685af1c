//! `skillgraph query` and the query flags the experiments share: an environment + task typed on
//! the command line, answered by the active model and printed as a ranking table or JSON.

use clap::Args;

use crate::cli::InputError;
use crate::graph::decision::DecisionKind;
use crate::graph::{DecisionConfig, FeatureInput, GraphError, Query, QueryResult};
use crate::registry::{Paths, Registry};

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
pub(super) fn cli_error(err: GraphError) -> anyhow::Error {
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
