//! `skillgraph experiment …`: the flags of the paper's experiments and what they print; the
//! experiments themselves are `skillgraph_lab` (`refine`: Fig. 7 h and j, `rho-succ`: Table III,
//! `answers`: answers judged by outcome).

use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;
use indicatif::MultiProgress;

use crate::cli::graph::query::QueryArgs;
use crate::cli::graph::{model_for, Paths};
use crate::cli::skill::report::{describe, progress_bar, round_message};
use crate::cli::InputError;
use crate::graph::query::ParsedQuery;
use crate::graph::schema::Feature;
use crate::graph::{DecisionConfig, Library};
use crate::lab::graph_error;
use crate::lab::refine::{self, top_skill, Experiment, DEFAULT_WINDOW};
use crate::marl::evaluate::EVAL_EPISODES;
use crate::marl::refine::RefineSpec;
use crate::marl::train::{TrainConfig, PAPER_SEED};
use crate::sim::Family;

#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// Refine vs from scratch (paper Fig. 7 h and j): train the top-scoring skill further and a
    /// fresh policy with the same budget and seed, and compare the episodes each needs to reach
    /// the from-scratch run's final reward.
    Refine(RefineArgs),
    /// Table III (paper §V-C): ρ_succ of high-level MAPPO for several numbers of available skills
    /// and five test cases, beside the skill graph under the same decision protocol (docs/hrl.md).
    RhoSucc(crate::cli::rho_succ::RhoSuccArgs),
    /// Answers judged by outcome (docs/answers.md): seeded random queries over each family's
    /// box and both arenas, the graph's answer, the nearest-class lookup and the designed
    /// similarity's answer run in the simulator beside every library skill of that family and
    /// arena; figures, a CSV of every query, decision maps and the atlas's calibration.
    Answers(AnswersArgs),
}

#[derive(Debug, clap::Args)]
pub struct AnswersArgs {
    /// Library directory (manifest, skill files, `atlas.json`).
    #[arg(long, default_value = "skills")]
    pub library: PathBuf,
    /// The graph model file (default `<library>/graph.safetensors`, the shipped model).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The outcome atlas (default `<library>/atlas.json`; `library atlas` writes it).
    #[arg(long)]
    pub atlas: Option<PathBuf>,
    /// Random queries.
    #[arg(long, default_value_t = 500)]
    pub queries: usize,
    /// Seed of the queries (their episodes are seeded from it too).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Episodes per policy at a flocking query (500 steps each).
    #[arg(long, default_value_t = 1)]
    pub flocking_episodes: usize,
    /// Episodes per policy at an adversarial query.
    #[arg(long, default_value_t = 2)]
    pub adversarial_episodes: usize,
    /// Output directory of the CSV and the decision maps.
    #[arg(long, default_value = "runs/answers")]
    pub out: PathBuf,
    /// Also judge the outcome layer: the graph's answer revised by the atlas's expected outcome
    /// (a select or blend expected to miss the bar becomes the best expected skill or a refine).
    #[arg(long)]
    pub outcome: bool,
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
        ExperimentCommand::Answers(args) => answers(args),
    }
}

fn answers(args: AnswersArgs) -> anyhow::Result<()> {
    use crate::lab::answers::{self, deciders::Deciders, maps, Options};
    use crate::marl::atlas::{Atlas, ATLAS_FILE};
    if args.queries == 0 {
        return Err(InputError::new("--queries: must be at least 1").into());
    }
    let library =
        Library::load(&args.library).map_err(|e| InputError::new(format!("--library: {e}")))?;
    let model_path = args
        .model
        .unwrap_or_else(|| args.library.join("graph.safetensors"));
    let model = crate::graph::GraphModel::load(&model_path, &library)
        .map_err(|e| InputError::new(format!("--model: {e}")))?;
    let atlas_path = args.atlas.unwrap_or_else(|| args.library.join(ATLAS_FILE));
    let atlas = Atlas::load(&atlas_path)
        .map_err(|e| InputError::new(format!("--atlas: {e} (`library atlas` writes it)")))?;
    let policies = crate::lab::atlas::load_policies(&library, &args.library)?;
    let options = Options {
        queries: args.queries,
        seed: args.seed,
        flocking_episodes: args.flocking_episodes,
        adversarial_episodes: args.adversarial_episodes,
        out: args.out.clone(),
        outcome: args.outcome,
    };
    let mut stdout = std::io::stdout();
    answers::run(&library, &model, &policies, &atlas, &options, &mut stdout)?;
    for path in maps::draw(&Deciders::new(&library, &model, None)?, &atlas, &args.out)? {
        println!("wrote {}", path.display());
    }
    Ok(())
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
    let model = model_for(&args.paths, &library)?;
    let base = top_skill(&model, &library, &args.paths.library, &query.to_query())?;
    let base_bytes =
        std::fs::read(&base.path).with_context(|| format!("reading {}", base.path.display()))?;
    let out = args.out.clone().unwrap_or_else(|| {
        args.paths
            .data
            .join("experiments")
            .join(format!("refine-{family}"))
    });
    let experiment = Experiment {
        env: args.env.clone(),
        family,
        task: args.task.clone(),
        spec: RefineSpec {
            episodes: Some(episodes),
            seed: args.seed,
            eval_episodes: args.eval_episodes,
            n_agents: args.agents,
            steps: args.steps,
            ..RefineSpec::new(environment, family.name(), task)
        },
        window: args.window,
        out,
    };
    println!(
        "base {} (S {:.4}, {})",
        base.skill,
        base.score,
        base.path.display()
    );
    let bars = MultiProgress::new();
    let bar = |prefix: &str| {
        let bar = bars.add(progress_bar(episodes, prefix));
        move |log: &crate::marl::train::RoundLog| {
            bar.set_position(log.episode as u64);
            bar.set_message(round_message(log));
            if log.episode >= episodes {
                bar.finish_and_clear();
            }
        }
    };
    let c = refine::run(
        &experiment,
        &base,
        &base_bytes,
        bar("refine "),
        bar("scratch"),
    )?;
    bars.clear()?;

    let count = |n: Option<usize>| n.map_or("none".to_string(), |n| n.to_string());
    println!("refine: {}", describe(&c.refined.evaluation));
    println!("scratch: {}", describe(&c.scratch.evaluation));
    println!("threshold {:.6} reward", c.threshold);
    println!("refine_episodes_to_threshold {}", count(c.refine_episodes));
    println!(
        "scratch_episodes_to_threshold {}",
        count(c.scratch_episodes)
    );
    println!(
        "ratio {}",
        c.ratio.map_or("none".to_string(), |r| format!("{r:.4}"))
    );
    println!("wrote {}", c.png.display());
    Ok(())
}
