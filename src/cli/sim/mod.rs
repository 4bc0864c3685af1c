//! `skillgraph sim …`: run simulator episodes with a chosen policy, print their metrics, and
//! render them (PNG snapshot, GIF animation).

pub mod flags;
pub mod policy;

use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;

use crate::cli::InputError;
use crate::sim::episode::{self, Episode, EpisodeSummary};
use crate::sim::render;
use crate::sim::{Env, Family, SimConfig};
use flags::{scenario_config, ScenarioArgs};
use policy::select_policy;

#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Run one episode and draw its final state (and optionally the whole episode as a GIF).
    Render(RenderArgs),
    /// Run episodes and print one line of metrics per episode, then the mean ± std.
    Run(RunArgs),
}

#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// PNG of the final state.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the episode as an animated GIF.
    #[arg(long)]
    pub gif: Option<PathBuf>,
    /// GIF: record every k-th step.
    #[arg(long, default_value_t = 2)]
    pub frame_every: u32,
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Number of episodes.
    #[arg(long, default_value_t = 5)]
    pub episodes: u32,
    /// Print JSON lines instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(command: SimCommand) -> anyhow::Result<()> {
    match command {
        SimCommand::Render(args) => render_episode(args),
        SimCommand::Run(args) => run_episodes(args),
    }
}

/// `sim run` / `sim render`: an adversarial episode lasts until a team is eliminated or the
/// evaluation's step limit (500) unless `--steps` says otherwise.
fn run_config(args: &ScenarioArgs) -> Result<SimConfig, InputError> {
    let mut cfg = scenario_config(args)?;
    if args.steps.is_none() && cfg.family() == Family::Adversarial {
        cfg.episode_len = crate::marl::evaluate::ADVERSARIAL_EVAL_STEPS;
    }
    Ok(cfg)
}

fn render_episode(args: RenderArgs) -> anyhow::Result<()> {
    let mut cfg = run_config(&args.scenario)?;
    if args.frame_every == 0 {
        return Err(InputError::new("--frame-every: must be at least 1").into());
    }
    let mut policy = select_policy(&args.scenario.policy, &mut cfg, args.scenario.seed)?;
    let mut env = Env::new(cfg)?;
    let frame_every = args.gif.is_some().then_some(args.frame_every);
    let (episode, frames) =
        episode::record_episode(&mut env, args.scenario.seed, &mut policy, frame_every);
    render::snapshot(&env, &args.out).with_context(|| "writing the snapshot")?;
    println!("{}", describe(0, args.scenario.seed, &episode));
    println!("wrote {}", args.out.display());
    if let Some(path) = &args.gif {
        render::gif(&frames, path, 8).with_context(|| "writing the animation")?;
        println!("wrote {} ({} frames)", path.display(), frames.len());
    }
    Ok(())
}

fn run_episodes(args: RunArgs) -> anyhow::Result<()> {
    let mut cfg = run_config(&args.scenario)?;
    if args.episodes == 0 {
        return Err(InputError::new("--episodes: must be at least 1").into());
    }
    let mut policy = select_policy(&args.scenario.policy, &mut cfg, args.scenario.seed)?;
    let mut env = Env::new(cfg)?;
    let episodes = episode::run_episodes(
        &mut env,
        args.scenario.seed,
        args.episodes,
        &mut policy,
        |k, seed, episode| {
            if args.json {
                let line = serde_json::json!({ "episode": k, "seed": seed, "metrics": episode });
                println!("{line}");
            } else {
                println!("{}", describe(k, seed, episode));
            }
        },
    );
    if !args.json {
        println!("{}", summary_line(&episode::summarise(&episodes)));
    }
    Ok(())
}

fn describe(k: u32, seed: u64, episode: &Episode) -> String {
    match episode {
        Episode::Flocking(f) => format!(
            "episode {k} seed {seed}: steps {} distance {:.3} distance_error {:.3} order {:.3} mean_reward {:.3}",
            f.steps, f.distance, f.distance_error, f.order, f.mean_reward
        ),
        Episode::Adversarial(a) => format!(
            "episode {k} seed {seed}: steps {} win {} green_alive {} red_alive {} kills {} losses {} self_damage {:.3} time {:.1} exchange_ratio {}",
            a.steps, a.win, a.green_alive, a.red_alive, a.kills, a.losses, a.self_damage, a.time,
            a.exchange_ratio().map_or("–".to_string(), |x| format!("{x:.3}"))
        ),
    }
}

/// `mean over N episodes: figure mean ± std, …`.
fn summary_line(summary: &EpisodeSummary) -> String {
    let mut parts: Vec<String> = summary
        .figures
        .iter()
        .map(|f| format!("{} {:.3} ± {:.3}", f.name, f.mean, f.std))
        .collect();
    if summary.adversarial {
        parts.push(match summary.exchange_ratio {
            Some(x) => format!("exchange_ratio {x:.3}"),
            None => "exchange_ratio –".to_string(),
        });
    }
    format!(
        "mean over {} episodes: {}",
        summary.episodes,
        parts.join(", ")
    )
}
