//! `skillgraph sim …`: run simulator episodes with a chosen policy, print their metrics, and
//! render them (PNG snapshot, GIF animation).

use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;

use crate::cli::InputError;
use crate::sim::episode::{self, Episode};
use crate::sim::metrics::mean_std;
use crate::sim::policy::{self, Controller};
use crate::sim::render::{self, Frame};
use crate::sim::{Boundary, Env, Family, RedModel, SimConfig, SimError};

#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Run one episode and draw its final state (and optionally the whole episode as a GIF).
    Render(RenderArgs),
    /// Run episodes and print one line of metrics per episode, then the mean ± std.
    Run(RunArgs),
}

/// Which simulator and which policy.
#[derive(Debug, clap::Args)]
pub struct ScenarioArgs {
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
    /// Policy for the learning team: `random`, `scripted`, a skill file (`*.safetensors`), or a blend
    /// of skill files `blend:FILE=WEIGHT,FILE=WEIGHT…` acting with `a = Σ w_j μ_j(o)`
    /// (`blend-norm:…`: rescaled to the members' mean action norm).
    #[arg(long, default_value = "random")]
    pub policy: String,
    /// Episode length in steps (default: the simulator's 200).
    #[arg(long)]
    pub steps: Option<u32>,
    /// Agents (flocking N; adversarial per team). Default 50.
    #[arg(long)]
    pub agents: Option<usize>,
    /// Seed of the first episode (episode k uses seed + k).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Adversarial: the scripted red team's rule, `paper` (default) or `reference` (docs/simulator.md#the-scripted-red-team).
    #[arg(long, default_value = "paper")]
    pub red: String,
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

/// Parses `--env`: a boundary name or value, then L.
pub fn parse_env(text: &str) -> Result<[f64; 2], InputError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 2 {
        return Err(InputError::new(format!(
            "--env: expected `boundary,L` (e.g. fixed,6 or 0,6), got {} values",
            parts.len()
        )));
    }
    let boundary = Boundary::parse(parts[0]).map_err(|e| input("--env", e))?;
    let length: f64 = parts[1]
        .parse()
        .map_err(|_| InputError::new(format!("--env: L must be a number, got `{}`", parts[1])))?;
    Ok([boundary.feature(), length])
}

/// Parses `--task` for `family`: exactly the family's number of comma-separated numbers.
pub fn parse_task(text: &str, family: Family) -> Result<Vec<f64>, InputError> {
    let values = text
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| InputError::new(format!("--task: `{}` is not a number", s.trim())))
        })
        .collect::<Result<Vec<f64>, _>>()?;
    let expected = family.feature_names().len();
    if values.len() != expected {
        return Err(InputError::new(format!(
            "--task: expected {expected} numbers for family {family}, got {}",
            values.len()
        )));
    }
    Ok(values)
}

fn input(flag: &str, err: SimError) -> InputError {
    match err {
        SimError::Invalid { field, message } => {
            let name = field.split_once('.').map_or(field, |(_, rest)| rest);
            InputError::new(format!("{flag}: {name} {message}"))
        }
        other => InputError::new(format!("{flag}: {other}")),
    }
}

/// Builds the simulator configuration from the scenario flags.
pub fn scenario_config(args: &ScenarioArgs) -> Result<SimConfig, InputError> {
    let family = Family::parse(&args.family).map_err(|e| input("--family", e))?;
    let env = parse_env(&args.env)?;
    let task = parse_task(&args.task, family)?;
    let mut cfg = SimConfig::from_features(&env, family.name(), &task).map_err(|e| match &e {
        SimError::Invalid { field, .. } if field.starts_with("env") => input("--env", e),
        _ => input("--task", e),
    })?;
    if let Some(steps) = args.steps {
        if steps == 0 {
            return Err(InputError::new("--steps: must be at least 1"));
        }
        cfg.episode_len = steps;
    }
    if let Some(n) = args.agents {
        if n == 0 {
            return Err(InputError::new("--agents: must be at least 1"));
        }
        cfg.n_agents = n;
        if let crate::sim::Task::Adversarial(a) = &mut cfg.task {
            a.n_red = n;
        }
        if let crate::sim::Task::Flocking(f) = &mut cfg.task {
            f.n_leaders = f.n_leaders.min(n);
        }
    }
    cfg.set_red_model(parse_red(&args.red)?);
    cfg.validate().map_err(|e| input("--task", e))?;
    Ok(cfg)
}

/// Parses `--red`: `paper` or `reference`.
pub fn parse_red(text: &str) -> Result<RedModel, InputError> {
    RedModel::parse(text).map_err(|e| input("--red", e))
}

/// The policy named by `--policy`: `random` (seeded), `scripted`, or a trained skill file whose
/// deterministic actor acts for every learning agent (an adversarial `cfg` takes the skill's
/// observation layout: 28 values, or 32 with health).
pub fn select_policy(name: &str, cfg: &mut SimConfig, seed: u64) -> Result<Controller, InputError> {
    match name {
        "random" => Ok(Box::new(policy::random(seed))),
        "scripted" => Ok(Box::new(policy::scripted(cfg))),
        spec if spec.starts_with("blend:") || spec.starts_with("blend-norm:") => {
            use crate::marl::policy::BlendRule;
            let (rule, list) = match spec.strip_prefix("blend:") {
                Some(list) => (BlendRule::Sum, list),
                None => (BlendRule::NormPreserving, &spec["blend-norm:".len()..]),
            };
            let members = parse_blend(list, cfg)?;
            Ok(Box::new(move |obs: &[f32], actions: &mut [f32]| {
                let refs: Vec<(&crate::marl::policy::Policy, f64)> =
                    members.iter().map(|(p, w)| (p, *w)).collect();
                // Same dims by construction and finite observations: blending cannot fail.
                if let Ok(out) = crate::marl::policy::blend_with(&refs, obs, rule) {
                    for (a, b) in actions.iter_mut().zip(out) {
                        *a = b as f32;
                    }
                }
            }))
        }
        path if std::path::Path::new(path).is_file() => {
            let actor = load_actor(path, cfg)?;
            Ok(Box::new(move |obs: &[f32], actions: &mut [f32]| {
                // The simulator's observations are finite, which is all `act` checks.
                if let Ok(out) = actor.act(obs) {
                    actions.copy_from_slice(&out);
                }
            }))
        }
        other => Err(InputError::new(format!(
            "--policy: unknown policy `{other}` (expected random, scripted, a skill file or \
             blend:FILE=WEIGHT,FILE=WEIGHT…)"
        ))),
    }
}

/// A skill file's actor, checked against the simulator's observation and action widths.
fn load_actor(path: &str, cfg: &mut SimConfig) -> Result<crate::marl::policy::Policy, InputError> {
    let bytes = std::fs::read(path)
        .map_err(|e| InputError::new(format!("--policy: cannot read {path}: {e}")))?;
    let actor = crate::marl::policy::Policy::from_safetensors(&bytes)
        .map_err(|e| InputError::new(format!("--policy: {path}: {e}")))?;
    // Adversarial: health observed or not, as the skill was trained.
    crate::marl::skill::fit_simulator(cfg, actor.obs_dim(), actor.act_dim())
        .map_err(|e| InputError::new(format!("--policy: {path} {e}")))?;
    Ok(actor)
}

/// `FILE=WEIGHT,FILE=WEIGHT…` of `--policy blend:…`: the decision's blend `a = Σ w_j μ_j(o)`
/// (docs/model.md#decision-rule), weights as given (positive and finite).
fn parse_blend(
    spec: &str,
    cfg: &mut SimConfig,
) -> Result<Vec<(crate::marl::policy::Policy, f64)>, InputError> {
    let mut members = Vec::new();
    for part in spec.split(',').filter(|p| !p.is_empty()) {
        let (path, weight) = part.rsplit_once('=').ok_or_else(|| {
            InputError::new(format!(
                "--policy blend: `{part}` is not FILE=WEIGHT (e.g. skills/floc_3_fixed.safetensors=0.5)"
            ))
        })?;
        let weight: f64 = weight
            .parse()
            .ok()
            .filter(|w: &f64| w.is_finite() && *w > 0.0)
            .ok_or_else(|| {
                InputError::new(format!(
                    "--policy blend: the weight of {path} must be a positive number, not `{weight}`"
                ))
            })?;
        members.push((load_actor(path, cfg)?, weight));
    }
    if members.is_empty() {
        return Err(InputError::new(
            "--policy blend: name at least one FILE=WEIGHT".to_string(),
        ));
    }
    Ok(members)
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
    let mut frames = Vec::new();
    let record = args.gif.is_some();
    env.reset(args.scenario.seed);
    if record {
        frames.push(Frame::capture(&env));
    }
    let episode = episode::run_episode(&mut env, args.scenario.seed, &mut policy, |env| {
        if record && env.info().step % args.frame_every == 0 {
            frames.push(Frame::capture(env));
        }
    });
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
    let mut episodes = Vec::new();
    for k in 0..args.episodes {
        let seed = args.scenario.seed + u64::from(k);
        let episode = episode::run_episode(&mut env, seed, &mut policy, |_| {});
        if args.json {
            let line = serde_json::json!({ "episode": k, "seed": seed, "metrics": episode });
            println!("{line}");
        } else {
            println!("{}", describe(k, seed, &episode));
        }
        episodes.push(episode);
    }
    if !args.json {
        println!("{}", summarise(&episodes));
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

fn summarise(episodes: &[Episode]) -> String {
    let stat = |name: &str, values: Vec<f64>| {
        let (mean, std) = mean_std(&values);
        format!("{name} {mean:.3} ± {std:.3}")
    };
    let mut flocking = Vec::new();
    let mut adversarial = Vec::new();
    for episode in episodes {
        match episode {
            Episode::Flocking(f) => flocking.push(*f),
            Episode::Adversarial(a) => adversarial.push(*a),
        }
    }
    let mut parts = if adversarial.is_empty() {
        vec![
            stat("distance", flocking.iter().map(|f| f.distance).collect()),
            stat(
                "distance_error",
                flocking.iter().map(|f| f.distance_error).collect(),
            ),
            stat("order", flocking.iter().map(|f| f.order).collect()),
            stat(
                "mean_reward",
                flocking.iter().map(|f| f.mean_reward).collect(),
            ),
        ]
    } else {
        vec![
            stat(
                "win_rate",
                adversarial
                    .iter()
                    .map(|a| f64::from(u8::from(a.win)))
                    .collect(),
            ),
            stat(
                "green_alive",
                adversarial
                    .iter()
                    .map(|a| f64::from(a.green_alive))
                    .collect(),
            ),
            stat(
                "red_alive",
                adversarial.iter().map(|a| f64::from(a.red_alive)).collect(),
            ),
            stat(
                "kills",
                adversarial.iter().map(|a| f64::from(a.kills)).collect(),
            ),
        ]
    };
    if !adversarial.is_empty() {
        let red: f64 = adversarial.iter().map(|a| a.red_damage).sum();
        let green: f64 = adversarial.iter().map(|a| a.green_damage).sum();
        parts.push(if green > 0.0 {
            format!("exchange_ratio {:.3}", red / green)
        } else {
            "exchange_ratio –".to_string()
        });
    }
    format!(
        "mean over {} episodes: {}",
        episodes.len(),
        parts.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(env: &str, family: &str, task: &str) -> ScenarioArgs {
        ScenarioArgs {
            env: env.into(),
            family: family.into(),
            task: task.into(),
            policy: "random".into(),
            steps: None,
            agents: None,
            seed: 0,
            red: "paper".into(),
        }
    }

    #[test]
    fn env_accepts_names_and_numbers() {
        assert_eq!(parse_env("fixed,6").unwrap(), [1.0, 6.0]);
        assert_eq!(parse_env("periodic, 4.5").unwrap(), [0.0, 4.5]);
        assert_eq!(parse_env("1,6").unwrap(), [1.0, 6.0]);
        assert_eq!(parse_env("0,6").unwrap(), [0.0, 6.0]);
    }

    #[test]
    fn env_rejects_unknown_boundary_and_wrong_length() {
        assert!(parse_env("torus,6").unwrap_err().0.starts_with("--env:"));
        assert!(parse_env("2,6").unwrap_err().0.starts_with("--env:"));
        assert!(parse_env("fixed").unwrap_err().0.starts_with("--env:"));
    }

    #[test]
    fn task_of_wrong_length_names_the_family() {
        let err = parse_task("1,0,0.4", Family::Flocking).unwrap_err();
        assert_eq!(
            err.0,
            "--task: expected 4 numbers for family flocking, got 3"
        );
    }

    #[test]
    fn bad_values_and_families_are_input_errors() {
        let err = scenario_config(&scenario("fixed,6", "flocking", "1,2,0.4,3")).unwrap_err();
        assert!(err.0.starts_with("--task: v_min"), "{}", err.0);
        let err = scenario_config(&scenario("fixed,-6", "flocking", "1,0,0.4,3")).unwrap_err();
        assert!(err.0.starts_with("--env: length"), "{}", err.0);
        let err = scenario_config(&scenario("fixed,6", "formation", "1,0,0.4,3")).unwrap_err();
        assert!(
            err.0
                .starts_with("--family: unknown task family `formation`"),
            "{}",
            err.0
        );
        let err = scenario_config(&scenario("fixed,6", "flocking", "1,x,0.4,3")).unwrap_err();
        assert_eq!(err.0, "--task: `x` is not a number");
    }

    #[test]
    fn blend_policies_are_checked_and_act_with_the_weighted_sum() {
        let mut cfg = scenario_config(&scenario("fixed,6", "flocking", "1,0,0.6,3")).unwrap();
        for (spec, want) in [
            ("blend:", "name at least one"),
            (
                "blend:skills/floc_3_fixed.safetensors",
                "is not FILE=WEIGHT",
            ),
            (
                "blend:skills/floc_3_fixed.safetensors=-1",
                "must be a positive number",
            ),
            (
                "blend:skills/floc_3_fixed.safetensors=nan",
                "must be a positive number",
            ),
            (
                "blend:no-such.safetensors=1",
                "cannot read no-such.safetensors",
            ),
        ] {
            let err = select_policy(spec, &mut cfg, 0).err().expect(spec);
            assert!(err.0.contains(want), "{spec}: {}", err.0);
        }
        let root = env!("CARGO_MANIFEST_DIR");
        let (a, b) = (
            format!("{root}/skills/floc_3_fixed.safetensors"),
            format!("{root}/skills/floc_4_fixed.safetensors"),
        );
        let mut blend = select_policy(&format!("blend:{a}=0.25,{b}=0.75"), &mut cfg, 0).unwrap();
        let load = |p: &str| {
            crate::marl::policy::Policy::from_safetensors(&std::fs::read(p).unwrap()).unwrap()
        };
        let obs: Vec<f32> = (0..cfg.obs_dim()).map(|i| (i as f32 * 0.3).sin()).collect();
        let (pa, pb) = (load(&a).act(&obs).unwrap(), load(&b).act(&obs).unwrap());
        let mut got = vec![0.0f32; 2];
        blend(&obs, &mut got);
        for k in 0..2 {
            let want = (0.25 * f64::from(pa[k]) + 0.75 * f64::from(pb[k])) as f32;
            assert!((got[k] - want).abs() < 1e-6, "{got:?}");
        }
    }

    #[test]
    fn unknown_policy_is_an_input_error() {
        let mut cfg = scenario_config(&scenario("fixed,6", "flocking", "1,0,0.4,3")).unwrap();
        let err = select_policy("no-such-skill.safetensors", &mut cfg, 0)
            .err()
            .unwrap();
        assert!(err.0.starts_with("--policy: unknown policy"));
    }

    #[test]
    fn a_skill_file_acts_with_its_actor() {
        let mut cfg = scenario_config(&scenario("fixed,6", "flocking", "1,0,0.4,3")).unwrap();
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/skills/floc_3_fixed.safetensors"
        );
        let mut skill = select_policy(path, &mut cfg, 0).unwrap();
        let bytes = std::fs::read(path).unwrap();
        let actor = crate::marl::policy::Policy::from_safetensors(&bytes).unwrap();
        let obs: Vec<f32> = (0..2 * cfg.obs_dim())
            .map(|i| (i % 7) as f32 * 0.1)
            .collect();
        let mut actions = vec![0.0; 4];
        skill(&obs, &mut actions);
        assert_eq!(actions, actor.act(&obs).unwrap());
    }
}
