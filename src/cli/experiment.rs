//! `skillgraph experiment …`: the paper's experiments on this implementation. `refine` (Fig. 7 h
//! and j) refines the graph's top-scoring skill and trains from scratch with the same budget.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Subcommand;
use indicatif::MultiProgress;
use serde_json::json;
use skillgraph_plot::{line_chart, Series};

use crate::cli::graph::{model_for, Paths, QueryArgs};
use crate::cli::skill::{describe, progress_bar, round_message};
use crate::cli::InputError;
use crate::graph::query::ParsedQuery;
use crate::graph::schema::Feature;
use crate::graph::{DecisionConfig, GraphError, Library};
use crate::marl::evaluate::EVAL_EPISODES;
use crate::marl::refine::{fine_tune, train_from_scratch, RefineSpec, Refined};
use crate::marl::train::{TrainConfig, PAPER_SEED};
use crate::marl::MarlError;
use crate::sim::Family;

/// Moving-average window of the episodes-to-threshold comparison, episodes: long enough that
/// one lucky episode does not count as reaching the threshold (docs/refine.md).
pub const DEFAULT_WINDOW: usize = 50;

#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// Refine vs from scratch (paper Fig. 7 h and j): train the top-scoring skill further and a
    /// fresh policy with the same budget and seed, and compare the episodes each needs to reach
    /// the from-scratch run's final reward.
    Refine(RefineArgs),
    /// Table III (paper §V-C): ρ_succ of high-level MAPPO for several numbers of available skills
    /// and five test cases, beside the skill graph under the same decision protocol (docs/hrl.md).
    RhoSucc(crate::cli::rho_succ::RhoSuccArgs),
}

#[derive(Debug, clap::Args)]
pub struct RefineArgs {
    /// Environment features in schema order, e.g. `1,6` or `fixed,6`.
    #[arg(long = "env", allow_hyphen_values = true)]
    pub env: String,
    /// Task family: `flocking` or `adversarial`.
    #[arg(long)]
    pub family: String,
    /// Task features in the family's paper order, e.g. `1,0,1,3` or `1,0,1,3,0.8`.
    #[arg(long, allow_hyphen_values = true)]
    pub task: String,
    #[command(flatten)]
    pub paths: Paths,
    /// Episodes of each run (default: the paper's from-scratch count, 1800 flocking / 1200
    /// adversarial).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Training seed of both runs.
    #[arg(long, default_value_t = PAPER_SEED)]
    pub seed: u64,
    /// Moving-average window of the threshold comparison, episodes.
    #[arg(long, default_value_t = DEFAULT_WINDOW)]
    pub window: usize,
    /// Final evaluation episodes of each run.
    #[arg(long, default_value_t = EVAL_EPISODES)]
    pub eval_episodes: usize,
    /// Agents per team (default 50).
    #[arg(long)]
    pub agents: Option<usize>,
    /// Training episode length in steps (default 200).
    #[arg(long)]
    pub steps: Option<u32>,
    /// Output directory (default `<data>/experiments/refine-<family>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(command: ExperimentCommand) -> anyhow::Result<()> {
    match command {
        ExperimentCommand::Refine(args) => refine(args),
        ExperimentCommand::RhoSucc(args) => crate::cli::rho_succ::run(args),
    }
}

/// Trailing mean over `window` rounds, from the first full window on: `(episode, mean)`.
pub fn moving_average(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    if window == 0 {
        return Vec::new();
    }
    points
        .windows(window)
        .map(|w| {
            let mean = w.iter().map(|p| p.1).sum::<f64>() / window as f64;
            (w[window - 1].0, mean)
        })
        .collect()
}

/// The first episode whose smoothed reward is at least `threshold`.
pub fn episodes_to_threshold(smoothed: &[(f64, f64)], threshold: f64) -> Option<usize> {
    smoothed
        .iter()
        .find(|p| p.1 >= threshold)
        .map(|p| p.0 as usize)
}

/// Input errors of the graph name their field (`task[2]: …`): exit code 2.
fn graph_error(err: GraphError) -> anyhow::Error {
    match err {
        GraphError::Input { .. } => InputError::new(err.to_string()).into(),
        other => other.into(),
    }
}

/// `values` (in the order of `features`) picked by `names`.
fn by_name(features: &[Feature], values: &[f64], names: &[&str]) -> anyhow::Result<Vec<f64>> {
    names
        .iter()
        .map(|n| {
            features
                .iter()
                .position(|f| f.name == *n)
                .map(|i| values[i])
                .with_context(|| format!("the library schema has no feature `{n}`"))
        })
        .collect()
}

/// The skill the graph ranks first for the query, its score and its weights file.
struct Base {
    skill: String,
    score: f64,
    path: PathBuf,
}

fn top_skill(library: &Library, paths: &Paths, query: &QueryArgs) -> anyhow::Result<Base> {
    let model = model_for(paths, library)?;
    let result = model
        .query(&query.to_query(), &DecisionConfig::default())
        .map_err(graph_error)?;
    let top = result.ranking.first().context("the graph ranks no skill")?;
    let weights = library
        .skill(&top.skill)
        .and_then(|s| s.weights.as_ref())
        .map(|w| paths.library.join(w))
        .filter(|p| p.is_file())
        .ok_or_else(|| {
            InputError::new(format!(
                "--library: the top-scoring skill {} has no trained weights in {} (train it with \
                 `skillgraph library train --dir {} --only {}`)",
                top.skill,
                paths.library.display(),
                paths.library.display(),
                top.skill
            ))
        })?;
    Ok(Base {
        skill: top.skill.to_string(),
        score: top.score,
        path: weights,
    })
}

/// A finished run and its reward per episode.
type Run = (Refined, Vec<(f64, f64)>);

/// Both runs' rewards per episode, trained side by side (one core each).
fn train_both(base: &[u8], spec: &RefineSpec) -> anyhow::Result<[Run; 2]> {
    let bars = MultiProgress::new();
    let episodes = spec.episodes.unwrap_or(0);
    let run = |refine: bool| -> Result<Run, MarlError> {
        let bar = bars.add(progress_bar(
            episodes,
            if refine { "refine " } else { "scratch" },
        ));
        let mut rewards = Vec::new();
        let on_round = |log: &crate::marl::train::RoundLog| {
            bar.set_position(log.episode as u64);
            bar.set_message(round_message(log));
            rewards.push((log.episode as f64, log.reward));
            true
        };
        let refined = if refine {
            fine_tune(base, spec, on_round)?
        } else {
            train_from_scratch(spec, on_round)?
        };
        bar.finish_and_clear();
        Ok((refined, rewards))
    };
    let (refined, scratch) = std::thread::scope(|s| {
        let refined = s.spawn(|| run(true));
        let scratch = run(false);
        (refined.join().expect("refine thread"), scratch)
    });
    Ok([refined.context("refine")?, scratch.context("from scratch")?])
}

fn write(path: &Path, bytes: impl AsRef<[u8]>) -> anyhow::Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

fn refine(args: RefineArgs) -> anyhow::Result<()> {
    let family =
        Family::parse(&args.family).map_err(|e| InputError::new(format!("--family: {e}")))?;
    let episodes = args
        .episodes
        .unwrap_or_else(|| TrainConfig::paper(family).episodes);
    if episodes == 0 {
        return Err(InputError::new("--episodes: must be at least 1").into());
    }
    if args.window == 0 || args.window > episodes {
        return Err(InputError::new(format!(
            "--window: must be between 1 and the episodes ({episodes})"
        ))
        .into());
    }
    if args.eval_episodes == 0 {
        return Err(InputError::new("--eval-episodes: must be at least 1").into());
    }
    if args.agents == Some(0) || args.steps == Some(0) {
        return Err(InputError::new("--agents, --steps: must be at least 1").into());
    }
    let library = Library::load(&args.paths.library)
        .map_err(|e| InputError::new(format!("--library: {e}")))?;
    let query = QueryArgs {
        env: args.env.clone(),
        family: args.family.clone(),
        task: args.task.clone(),
        alpha_high: None,
        alpha_low: None,
        max_blend: None,
        no_span_guard: false,
        top_k: None,
    };
    // Validate before a possibly long graph training run.
    let parsed = ParsedQuery::parse(
        &library.schema,
        &query.to_query(),
        &DecisionConfig::default(),
    )
    .map_err(graph_error)?;
    let environment = by_name(
        &library.schema.environment,
        &parsed.env,
        &["boundary", "length"],
    )?;
    let features = &library.schema.families[parsed.family].features;
    let task = by_name(features, &parsed.task, family.feature_names())?;
    let base = top_skill(&library, &args.paths, &query)?;
    let base_bytes =
        std::fs::read(&base.path).with_context(|| format!("reading {}", base.path.display()))?;
    let spec = RefineSpec {
        episodes: Some(episodes),
        seed: args.seed,
        eval_episodes: args.eval_episodes,
        n_agents: args.agents,
        steps: args.steps,
        ..RefineSpec::new(environment, family.name(), task)
    };
    let out = args.out.clone().unwrap_or_else(|| {
        args.paths
            .data
            .join("experiments")
            .join(format!("refine-{family}"))
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    println!(
        "base {} (S {:.4}, {})",
        base.skill,
        base.score,
        base.path.display()
    );
    let [(refined, refine_rewards), (scratch, scratch_rewards)] =
        train_both(&base_bytes, &spec).with_context(|| format!("training from {}", base.skill))?;

    let refine_smooth = moving_average(&refine_rewards, args.window);
    let scratch_smooth = moving_average(&scratch_rewards, args.window);
    let threshold = scratch_smooth.last().expect("window ≤ episodes").1;
    let refine_n = episodes_to_threshold(&refine_smooth, threshold);
    let scratch_n = episodes_to_threshold(&scratch_smooth, threshold);
    let ratio = match (refine_n, scratch_n) {
        (Some(r), Some(s)) => Some(r as f64 / s as f64),
        _ => None,
    };

    for (stem, run) in [("refine", &refined), ("scratch", &scratch)] {
        write(&out.join(format!("{stem}.curve.csv")), &run.curve_csv)?;
        write(&out.join(format!("{stem}.safetensors")), &run.skill_bytes)?;
    }
    let png = out.join("refine_vs_scratch.png");
    let last = episodes as f64;
    let line = [(args.window as f64, threshold), (last, threshold)];
    let refine_name = format!(
        "refined from {} (moving average {})",
        base.skill, args.window
    );
    let scratch_name = format!("from scratch (moving average {})", args.window);
    let series = [
        Series {
            name: &refine_name,
            points: &refine_smooth,
        },
        Series {
            name: &scratch_name,
            points: &scratch_smooth,
        },
        Series {
            name: "threshold: final from-scratch reward",
            points: &line,
        },
    ];
    let title = format!(
        "refine vs scratch: env {} / {} {}",
        args.env, family, args.task
    );
    line_chart(
        &png,
        &title,
        "episode",
        "episode reward (per-step mean)",
        &series,
        false,
    )?;
    let summary = json!({
        "query": { "env": args.env, "family": family.name(), "task": args.task },
        "base": { "skill": base.skill, "score": base.score, "weights": base.path },
        "episodes": episodes,
        "seed": args.seed,
        "window": args.window,
        "threshold": threshold,
        "refine": { "episodes_to_threshold": refine_n, "metrics": refined.metrics },
        "scratch": { "episodes_to_threshold": scratch_n, "metrics": scratch.metrics },
        "ratio": ratio,
    });
    write(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;

    let count = |n: Option<usize>| n.map_or("none".to_string(), |n| n.to_string());
    println!("refine: {}", describe(&refined.evaluation));
    println!("scratch: {}", describe(&scratch.evaluation));
    println!("threshold {threshold:.6} reward");
    println!("refine_episodes_to_threshold {}", count(refine_n));
    println!("scratch_episodes_to_threshold {}", count(scratch_n));
    println!(
        "ratio {}",
        ratio.map_or("none".to_string(), |r| format!("{r:.4}"))
    );
    println!("wrote {}", png.display());
    Ok(())
}
