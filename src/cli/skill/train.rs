//! `skill train`: one skill trained with local-MADDPG (or fine-tuned with `--init`) or MAPPO,
//! evaluated, its weights, curve and metrics written.

use std::path::PathBuf;

use anyhow::Context;
use indicatif::ProgressBar;

use super::flags::{LearningFlags, ScenarioFlags};
use super::load_skill;
use super::report::{describe, progress_bar, round_message, write_outputs};
use crate::cli::InputError;
use crate::marl::bars;
use crate::marl::evaluate::{EvalConfig, EVAL_EPISODES};
use crate::marl::mappo::train::MappoTrainer;
use crate::marl::mappo::MappoConfig;
use crate::marl::mlp::NetShape;
use crate::marl::refine::refine_episodes;
use crate::marl::run::{self, Probe, RunOptions, TrainingRun};
use crate::marl::train::{TrainConfig, Trainer, PAPER_SEED};
use crate::sim::{Family, SimConfig};

/// Episodes of each probe evaluation during training.
const PROBE_EPISODES: usize = 5;

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub scenario: ScenarioFlags,
    /// Learning algorithm: `maddpg` (local-MADDPG) or `mappo` (docs/training.md#mappo:
    /// default 2000 flocking / 2400 adversarial episodes; docs/hrl.md).
    #[arg(long, default_value = "maddpg", value_parser = ["maddpg", "mappo"])]
    pub algo: String,
    /// MAPPO: PPO epochs per update (default 20).
    #[arg(long)]
    pub ppo_epochs: Option<usize>,
    /// Episodes (default: the paper table, 1800 flocking / 1200 adversarial; with --init 25 %).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Training seed.
    #[arg(long, default_value_t = PAPER_SEED)]
    pub seed: u64,
    /// Fine-tune: start from this skill's actor and critic (docs/training.md#fine-tuning-refine).
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Environments stepped in parallel per round (updates scale with them).
    #[arg(long, default_value_t = 1)]
    pub envs: usize,
    /// Update iterations per episode (default 20).
    #[arg(long)]
    pub updates_per_episode: Option<usize>,
    /// Hidden width of actor and critic (default: the paper table, 64 flocking / 128 adversarial).
    #[arg(long)]
    pub hidden: Option<usize>,
    /// Hidden layers of actor and critic (default: 3 flocking / 2 adversarial).
    #[arg(long)]
    pub layers: Option<usize>,
    /// Evaluation episodes after training.
    #[arg(long, default_value_t = EVAL_EPISODES)]
    pub eval_episodes: usize,
    /// Evaluate 5 probe episodes (seeds 100…) every this many episodes (0: never).
    #[arg(long, default_value_t = 0)]
    pub probe_every: usize,
    /// Ship the probed policy with the best score (needs --probe-every).
    #[arg(long, requires = "probe_every")]
    pub keep_best: bool,
    /// Probe episodes (default 5).
    #[arg(long, default_value_t = PROBE_EPISODES)]
    pub probe_episodes: usize,
    /// Seed of the first final-evaluation episode (default 200; experiments that choose a recipe
    /// use other seeds, so the choice never sees 200…).
    #[arg(long, default_value_t = crate::marl::evaluate::EVAL_FIRST_SEED)]
    pub eval_first_seed: u64,
    #[command(flatten)]
    pub learning: LearningFlags,
    /// Output directory: skill.safetensors, skill.curve.csv/png, checkpoint.safetensors, metrics.json.
    #[arg(long)]
    pub out: PathBuf,
}

/// The training configuration from the flags on top of the paper table.
pub fn train_config(args: &TrainArgs, family: Family) -> Result<TrainConfig, InputError> {
    let mut config = TrainConfig::paper(family);
    config.seed = args.seed;
    if args.init.is_some() {
        config.episodes = refine_episodes(family);
    }
    if let Some(episodes) = args.episodes {
        if episodes == 0 {
            return Err(InputError::new("--episodes: must be at least 1"));
        }
        config.episodes = episodes;
    }
    if args.envs == 0 {
        return Err(InputError::new("--envs: must be at least 1"));
    }
    config.n_envs = args.envs;
    if let Some(u) = args.updates_per_episode {
        config.updates_per_episode = u;
    }
    if args.hidden == Some(0) {
        return Err(InputError::new("--hidden: must be at least 1"));
    }
    let shape = NetShape {
        hidden: args.hidden.unwrap_or(config.maddpg.actor.hidden),
        layers: args.layers.unwrap_or(config.maddpg.actor.layers),
    };
    config.maddpg.actor = shape;
    config.maddpg.critic = shape;
    if args.eval_episodes == 0 {
        return Err(InputError::new("--eval-episodes: must be at least 1"));
    }
    Ok(config)
}

pub fn train(args: TrainArgs) -> anyhow::Result<()> {
    let mut sim = args.scenario.sim_config()?;
    if args.algo == "mappo" {
        return train_mappo(args, sim);
    }
    if args.ppo_epochs.is_some() {
        return Err(InputError::new("--ppo-epochs: only with --algo mappo").into());
    }
    args.learning.apply_sim(&mut sim)?;
    let mut config = train_config(&args, sim.family())?;
    args.learning.apply_train(&mut config)?;
    let init = args
        .init
        .as_deref()
        .map(|p| load_skill(p, "--init"))
        .transpose()?;
    let provenance = args
        .init
        .as_ref()
        .map(|p| serde_json::json!({ "refined_from": p.display().to_string() }));
    let trainer = match init {
        Some(skill) => Trainer::from_skill(sim.clone(), config, skill)
            .map_err(|e| InputError::new(format!("--init: {e}")))?,
        None => Trainer::new(sim.clone(), config)?,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let opts = RunOptions {
        checkpoint: Some(args.out.join("checkpoint.safetensors")),
        eval: EvalConfig {
            episodes: args.eval_episodes,
            first_seed: args.eval_first_seed,
            ..EvalConfig::default()
        },
        probe: (args.probe_every > 0)
            .then(|| Probe::new(args.probe_every, args.probe_episodes.max(1), args.keep_best)),
        provenance,
    };
    let title = format!(
        "{} {} task {}",
        sim.family(),
        args.scenario.env,
        args.scenario.task
    );
    let bar = progress_bar(config.episodes, "train");
    train_and_report(trainer, &opts, bar, &args, &sim, &title, None)
}

/// The MAPPO configuration from the flags on top of the MAPPO column (docs/training.md#mappo).
pub fn mappo_config(args: &TrainArgs, family: Family) -> Result<MappoConfig, InputError> {
    let mut config = MappoConfig::paper(family);
    config.seed = args.seed;
    if let Some(episodes) = args.episodes {
        if episodes == 0 {
            return Err(InputError::new("--episodes: must be at least 1"));
        }
        config.episodes = episodes;
    }
    if let Some(steps) = args.scenario.steps {
        config.episode_len = steps;
    }
    if let Some(e) = args.ppo_epochs {
        if e == 0 {
            return Err(InputError::new("--ppo-epochs: must be at least 1"));
        }
        config.ppo_epochs = e;
    }
    if args.hidden == Some(0) {
        return Err(InputError::new("--hidden: must be at least 1"));
    }
    let shape = NetShape {
        hidden: args.hidden.unwrap_or(config.actor.hidden),
        layers: args.layers.unwrap_or(config.actor.layers),
    };
    config.actor = shape;
    config.critic = shape;
    if args.updates_per_episode.is_some() {
        return Err(InputError::new(
            "--updates-per-episode: local-MADDPG only (MAPPO runs --ppo-epochs per round)",
        ));
    }
    if args.eval_episodes == 0 {
        return Err(InputError::new("--eval-episodes: must be at least 1"));
    }
    if args.envs == 0 {
        return Err(InputError::new("--envs: must be at least 1"));
    }
    Ok(config)
}

/// `skill train --algo mappo`: a low-level MAPPO skill (docs/hrl.md).
fn train_mappo(args: TrainArgs, sim: SimConfig) -> anyhow::Result<()> {
    if args.init.is_some() {
        return Err(InputError::new("--init: fine-tuning is local-MADDPG only").into());
    }
    let config = mappo_config(&args, sim.family())?;
    let trainer = MappoTrainer::new(sim.clone(), config, args.envs)
        .map_err(|e| InputError::new(e.to_string()))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let opts = RunOptions {
        checkpoint: Some(args.out.join("checkpoint.safetensors")),
        eval: EvalConfig {
            episodes: args.eval_episodes,
            ..EvalConfig::default()
        },
        probe: (args.probe_every > 0)
            .then(|| Probe::new(args.probe_every, PROBE_EPISODES, args.keep_best)),
        provenance: None,
    };
    let title = format!(
        "MAPPO {} {} task {}",
        sim.family(),
        args.scenario.env,
        args.scenario.task
    );
    let bar = progress_bar(config.episodes, "mappo");
    train_and_report(trainer, &opts, bar, &args, &sim, &title, Some("mappo"))
}

/// Runs `trainer` under `bar`, then writes the skill, its curve and `metrics.json` (with the
/// `algorithm` when it is not local-MADDPG) into `--out` and prints the evaluation and its bar.
fn train_and_report<R: TrainingRun>(
    trainer: R,
    opts: &RunOptions,
    bar: ProgressBar,
    args: &TrainArgs,
    sim: &SimConfig,
    title: &str,
    algorithm: Option<&str>,
) -> anyhow::Result<()> {
    let trained = run::run(trainer, opts, |log| {
        bar.set_position(log.episode as u64);
        bar.set_message(round_message(log));
    })?;
    bar.finish();
    write_outputs(&trained, &args.out, "skill", title)?;
    let check = bars::check(&trained.evaluation, sim.boundary);
    let mut metrics = serde_json::json!({
        "episodes": trained.episodes,
        "selected_episode": trained.selected_episode,
        "train_seconds": trained.train_s,
        "evaluation": trained.evaluation,
        "bar": check,
        "probes": trained.probes,
    });
    if let Some(algorithm) = algorithm {
        metrics["algorithm"] = algorithm.into();
    }
    std::fs::write(
        args.out.join("metrics.json"),
        serde_json::to_string_pretty(&metrics)? + "\n",
    )?;
    println!(
        "trained {} episodes in {:.1} s",
        trained.episodes, trained.train_s
    );
    println!("{}", describe(&trained.evaluation));
    println!("bar {check}");
    println!("wrote {}", args.out.join("skill.safetensors").display());
    Ok(())
}
