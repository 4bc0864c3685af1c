//! `skill eval`: a skill file's deterministic evaluation on the scenario it was trained on (or
//! another one), with a snapshot of episode 0.

use std::path::{Path, PathBuf};

use anyhow::Context;

use super::flags::ScenarioFlags;
use super::load_skill;
use super::report::describe;
use crate::cli::sim::flags::parse_red;
use crate::cli::InputError;
use crate::marl::bars;
use crate::marl::evaluate::{evaluate, EvalConfig, EVAL_EPISODES};

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// The skill file (safetensors).
    pub skill: PathBuf,
    /// Evaluation episodes (seeds 200, 201, …).
    #[arg(long, default_value_t = EVAL_EPISODES)]
    pub episodes: usize,
    /// Snapshot PNG of episode 0's final state (default: `runs/eval/<name>.png`, never beside
    /// the skill, so evaluating the shipped library leaves `skills/` clean).
    #[arg(long)]
    pub snapshot: Option<PathBuf>,
    /// Evaluate on another scenario than the one the skill was trained on.
    #[arg(long, requires_all = ["family", "task"])]
    pub env: Option<String>,
    #[arg(long, requires_all = ["env", "task"])]
    pub family: Option<String>,
    #[arg(long, requires_all = ["env", "family"], allow_hyphen_values = true)]
    pub task: Option<String>,
    /// Print the metrics as JSON (adversarial: `win_rate`, `red_alive`, `exchange_ratio`,
    /// `red_model`, …).
    #[arg(long)]
    pub json: bool,
    /// Adversarial: the scripted red team's rule, `paper` (default) or `reference`.
    #[arg(long, default_value = "paper")]
    pub red: String,
    /// Seed of the first episode (default 200, the evaluation seeds).
    #[arg(long, default_value_t = crate::marl::evaluate::EVAL_FIRST_SEED)]
    pub first_seed: u64,
}

pub fn eval(args: EvalArgs) -> anyhow::Result<()> {
    let skill = load_skill(&args.skill, "skill")?;
    let sim = match (&args.env, &args.family, &args.task) {
        (Some(env), Some(family), Some(task)) => ScenarioFlags {
            env: env.clone(),
            family: family.clone(),
            task: task.clone(),
            agents: None,
            steps: None,
            leaders: None,
            red: args.red.clone(),
        }
        .sim_config()?,
        _ => skill.meta.sim_config().map_err(|e| {
            InputError::new(format!(
                "skill metadata (family/env/task): {e}; pass --env/--family/--task"
            ))
        })?,
    };
    let mut sim = sim;
    sim.set_red_model(parse_red(&args.red)?);
    let _ = sim.match_obs_dim(skill.obs_dim());
    if skill.obs_dim() != sim.obs_dim() {
        return Err(InputError::new(format!(
            "skill: its actor reads {} observations, the scenario gives {}",
            skill.obs_dim(),
            sim.obs_dim()
        ))
        .into());
    }
    if args.episodes == 0 {
        return Err(InputError::new("--episodes: must be at least 1").into());
    }
    let snapshot = match args.snapshot.clone() {
        Some(path) => path,
        None => {
            let dir = Path::new("runs").join("eval");
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            let name = args.skill.file_stem().unwrap_or_default();
            dir.join(name).with_extension("png")
        }
    };
    let cfg = EvalConfig {
        episodes: args.episodes,
        first_seed: args.first_seed,
        ..EvalConfig::default()
    };
    let evaluation = evaluate(&skill.actor, &sim, &cfg, Some(&snapshot))?;
    if args.json {
        println!("{}", serde_json::to_string(&evaluation)?);
    } else {
        println!("{}", describe(&evaluation));
        println!("bar {}", bars::check(&evaluation, sim.boundary));
        println!("wrote {}", snapshot.display());
    }
    Ok(())
}
