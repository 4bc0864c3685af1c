//! `skillgraph skill …`: train (or fine-tune) one skill with local-MADDPG and evaluate a skill
//! file deterministically, writing weights, reward curve, metrics and a snapshot.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Subcommand;
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::sim::{scenario_config, ScenarioArgs};
use crate::cli::InputError;
use crate::marl::bars;
use crate::marl::evaluate::{evaluate, EvalConfig, Evaluation, EVAL_EPISODES};
use crate::marl::mappo::train::MappoTrainer;
use crate::marl::mappo::MappoConfig;
use crate::marl::mlp::NetShape;
use crate::marl::refine::refine_episodes;
use crate::marl::run::{self, Probe, RunOptions, TrainedSkill};
use crate::marl::skill::Skill;
use crate::marl::train::{
    Curriculum, Imitation, RoundLog, TrainConfig, Trainer, IMITATION_LR, PAPER_SEED,
};
use crate::sim::{Family, SimConfig, Task};

/// Episodes of each probe evaluation during training.
const PROBE_EPISODES: usize = 5;

#[derive(Debug, Subcommand)]
pub enum SkillCommand {
    /// Train a skill from scratch (local-MADDPG, or MAPPO with --algo mappo; fine-tune a
    /// local-MADDPG skill with --init) and evaluate it.
    Train(TrainArgs),
    /// Evaluate a skill file: deterministic seeded episodes, metrics and a snapshot PNG.
    Eval(EvalArgs),
}

/// The scenario a skill is trained or evaluated on.
#[derive(Debug, Clone, clap::Args)]
pub struct ScenarioFlags {
    /// Environment `boundary,L`: `fixed,6`, `periodic,6`, or numerically `1,6` / `0,6`.
    #[arg(long)]
    pub env: String,
    /// Task family: `flocking` or `adversarial`.
    #[arg(long)]
    pub family: String,
    /// Task features, comma-separated: flocking `v_max,v_min,d_ref,r_perc`; adversarial
    /// `v_max,v_min,delta_h,n_o,r_atta`.
    #[arg(long, allow_hyphen_values = true)]
    pub task: String,
    /// Agents (flocking N; adversarial per team). Default 50.
    #[arg(long)]
    pub agents: Option<usize>,
    /// Training episode length in steps (default 200).
    #[arg(long)]
    pub steps: Option<u32>,
    /// Flocking leaders (default 1; 0 = the reference's training configuration).
    #[arg(long)]
    pub leaders: Option<usize>,
    /// Adversarial: the scripted red team's rule, `paper` (default) or `reference`.
    #[arg(long, default_value = "paper")]
    pub red: String,
}

/// The adversarial learning switches (docs/library.md "Learning that can win"); each default is
/// the paper's / reference's behaviour.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct LearningFlags {
    /// Observe health: own and the observed enemies' (÷ hp_max), 32 values instead of 28.
    #[arg(long)]
    pub observe_health: bool,
    /// Damage-taken reward: −K per health point lost to attacks (default 0).
    #[arg(long)]
    pub k_damage: Option<f64>,
    /// Team reward sharing s ∈ [0, 1]: (1 − s)·own + s·team mean (default 0).
    #[arg(long)]
    pub reward_sharing: Option<f64>,
    /// Mark a dying agent's last transition terminal (no bootstrapping past death).
    #[arg(long)]
    pub terminal_on_death: bool,
    /// Curriculum `START,FRACTION`: red's force scaled by START at first, ramped to full
    /// strength over the first FRACTION of the episodes.
    #[arg(long)]
    pub curriculum: Option<String>,
    /// Warm start `EPISODES,ITERATIONS`: behaviour-clone red's own rule (the `scripted` policy)
    /// from EPISODES demonstration episodes with ITERATIONS Adam steps (lr 1e-3).
    #[arg(long)]
    pub imitation: Option<String>,
    /// Critic-only updates for this many episodes before the actor moves (default 0).
    #[arg(long)]
    pub critic_warmup: Option<usize>,
}

impl LearningFlags {
    /// Applies the simulator-side switches to an adversarial `sim`.
    pub fn apply_sim(&self, sim: &mut SimConfig) -> Result<(), InputError> {
        let any = self.observe_health || self.k_damage.is_some() || self.reward_sharing.is_some();
        match &mut sim.task {
            Task::Adversarial(a) => {
                a.observe_health = self.observe_health;
                if let Some(k) = self.k_damage {
                    a.k_damage = k;
                }
                if let Some(s) = self.reward_sharing {
                    a.reward_sharing = s;
                }
            }
            Task::Flocking(_) if any => {
                return Err(InputError::new(
                    "--observe-health, --k-damage and --reward-sharing are adversarial switches",
                ))
            }
            Task::Flocking(_) => {}
        }
        sim.validate()
            .map_err(|e| InputError::new(format!("learning switches: {e}")))
    }

    /// Applies the trainer-side switches.
    pub fn apply_train(&self, config: &mut TrainConfig) -> Result<(), InputError> {
        config.terminal_on_death = config.terminal_on_death || self.terminal_on_death;
        if let Some(text) = &self.curriculum {
            let parts: Vec<f64> = text
                .split(',')
                .map(|p| p.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| InputError::new("--curriculum: expected START,FRACTION numbers"))?;
            let [start, fraction] = parts[..] else {
                return Err(InputError::new("--curriculum: expected START,FRACTION"));
            };
            if !(0.0..=1.0).contains(&start) || !(0.0..=1.0).contains(&fraction) {
                return Err(InputError::new(
                    "--curriculum: START and FRACTION must be in [0, 1]",
                ));
            }
            config.curriculum = Some(Curriculum { start, fraction });
        }
        if let Some(text) = &self.imitation {
            let parts: Vec<usize> = text
                .split(',')
                .map(|p| p.trim().parse::<usize>())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    InputError::new("--imitation: expected EPISODES,ITERATIONS integers")
                })?;
            let [episodes, iterations] = parts[..] else {
                return Err(InputError::new("--imitation: expected EPISODES,ITERATIONS"));
            };
            if episodes == 0 {
                return Err(InputError::new("--imitation: EPISODES must be at least 1"));
            }
            config.imitation = Some(Imitation {
                episodes,
                iterations,
                lr: IMITATION_LR,
            });
        }
        if let Some(n) = self.critic_warmup {
            config.critic_warmup_episodes = n;
        }
        Ok(())
    }
}

impl ScenarioFlags {
    pub fn sim_config(&self) -> Result<SimConfig, InputError> {
        let mut sim = scenario_config(&ScenarioArgs {
            env: self.env.clone(),
            family: self.family.clone(),
            task: self.task.clone(),
            policy: String::new(),
            steps: self.steps,
            agents: self.agents,
            seed: 0,
            red: self.red.clone(),
        })?;
        if let Some(n) = self.leaders {
            match &mut sim.task {
                Task::Flocking(f) if n <= sim.n_agents => f.n_leaders = n,
                Task::Flocking(_) => {
                    return Err(InputError::new("--leaders: at most the number of agents"))
                }
                Task::Adversarial(_) => {
                    return Err(InputError::new("--leaders: only flocking has leaders"))
                }
            }
        }
        Ok(sim)
    }
}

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

pub fn run(command: SkillCommand) -> anyhow::Result<()> {
    match command {
        SkillCommand::Train(args) => train(args),
        SkillCommand::Eval(args) => eval(args),
    }
}

/// Reads a skill file; an unreadable or malformed file is an input error naming `flag`.
pub fn load_skill(path: &Path, flag: &str) -> Result<Skill, InputError> {
    Skill::load(path).map_err(|e| InputError::new(format!("{flag}: {e}")))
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

/// A progress bar over `episodes` showing the latest round's figures.
pub fn progress_bar(episodes: usize, prefix: &str) -> ProgressBar {
    let bar = ProgressBar::new(episodes as u64);
    let style = ProgressStyle::with_template(
        "{prefix} {elapsed_precise} [{bar:30}] {pos}/{len} episodes  {msg}",
    )
    .expect("valid template")
    .progress_chars("=> ");
    bar.set_style(style);
    bar.set_prefix(prefix.to_string());
    bar
}

/// One short line describing a round.
pub fn round_message(log: &RoundLog) -> String {
    let mut msg = format!("reward {:.3}", log.reward);
    if let (Some(e), Some(o)) = (log.distance_error, log.order) {
        msg.push_str(&format!("  |d-d_ref| {e:.3}  order {o:.3}"));
    }
    if let (Some(g), Some(r)) = (log.green_alive, log.red_alive) {
        msg.push_str(&format!("  green {g:.0}  red {r:.0}"));
    }
    if log.critic_loss.is_finite() {
        msg.push_str(&format!("  L_Q {:.3}", log.critic_loss));
    }
    msg
}

/// One line of evaluation figures.
pub fn describe(evaluation: &Evaluation) -> String {
    match evaluation {
        Evaluation::Flocking(f) => format!(
            "flocking, {} episodes × {} steps, last {}: |d-d_ref| {} m ({} d_ref), order {}, distance metric {}, reward {}",
            f.episodes, f.steps, f.window, f.distance_error, f.distance_error_ratio, f.order, f.distance_metric, f.reward
        ),
        Evaluation::Adversarial(a) => format!(
            "adversarial, {} episodes ≤ {} steps vs {} red: win rate {:.2} ({} wins), red alive {}, green alive {}, kills {}, exchange ratio {}, reward {}",
            a.episodes,
            a.steps.unwrap_or(0),
            a.red_model.map_or("?", |m| m.name()),
            a.win_rate,
            a.wins,
            a.red_alive,
            a.green_alive,
            a.kills,
            a.exchange_ratio.map_or("–".to_string(), |x| format!("{x:.3}")),
            a.reward
        ),
    }
}

/// Writes a finished run's files into `dir` as `<stem>.safetensors`, `<stem>.curve.csv` / `.png`.
pub fn write_outputs(
    trained: &TrainedSkill,
    dir: &Path,
    stem: &str,
    title: &str,
) -> anyhow::Result<()> {
    trained
        .skill
        .save(&dir.join(format!("{stem}.safetensors")))?;
    trained
        .curve
        .write_csv(&dir.join(format!("{stem}.curve.csv")))?;
    trained
        .curve
        .plot(&dir.join(format!("{stem}.curve.png")), title)?;
    Ok(())
}

fn train(args: TrainArgs) -> anyhow::Result<()> {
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
    let bar = progress_bar(config.episodes, "train");
    let trained = run::run(trainer, &opts, |log| {
        bar.set_position(log.episode as u64);
        bar.set_message(round_message(log));
    })?;
    bar.finish();
    let title = format!(
        "{} {} task {}",
        sim.family(),
        args.scenario.env,
        args.scenario.task
    );
    write_outputs(&trained, &args.out, "skill", &title)?;
    let check = bars::check(&trained.evaluation, sim.boundary);
    let metrics = serde_json::json!({
        "episodes": trained.episodes,
        "selected_episode": trained.selected_episode,
        "train_seconds": trained.train_s,
        "evaluation": trained.evaluation,
        "bar": check,
        "probes": trained.probes,
    });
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
    let bar = progress_bar(config.episodes, "mappo");
    let trained = run::run(trainer, &opts, |log| {
        bar.set_position(log.episode as u64);
        bar.set_message(round_message(log));
    })?;
    bar.finish();
    let title = format!(
        "MAPPO {} {} task {}",
        sim.family(),
        args.scenario.env,
        args.scenario.task
    );
    write_outputs(&trained, &args.out, "skill", &title)?;
    let check = bars::check(&trained.evaluation, sim.boundary);
    let metrics = serde_json::json!({
        "algorithm": "mappo",
        "episodes": trained.episodes,
        "selected_episode": trained.selected_episode,
        "train_seconds": trained.train_s,
        "evaluation": trained.evaluation,
        "bar": check,
        "probes": trained.probes,
    });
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

/// The simulator a skill file was trained on: the recorded configuration if present, else its
/// env/task feature vectors.
pub fn skill_sim_config(skill: &Skill) -> Result<SimConfig, InputError> {
    if let Some(sim) = skill.meta.training.get("sim") {
        if let Ok(cfg) = serde_json::from_value::<SimConfig>(sim.clone()) {
            return Ok(cfg);
        }
    }
    SimConfig::from_features(&skill.meta.env, &skill.meta.family, &skill.meta.task).map_err(|e| {
        InputError::new(format!(
            "skill metadata (family/env/task): {e}; pass --env/--family/--task"
        ))
    })
}

fn eval(args: EvalArgs) -> anyhow::Result<()> {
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
        _ => skill_sim_config(&skill)?,
    };
    let mut sim = sim;
    sim.set_red_model(crate::cli::sim::parse_red(&args.red)?);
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
