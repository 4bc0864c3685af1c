//! `skillgraph experiment rho-succ`: the flags of the paper's Table III (§V-C) and the loading of
//! what it acts with (the library, the graph model, the skill files); the experiment itself is
//! `skillgraph_lab::rho_succ` (docs/hrl.md).

use std::path::PathBuf;

use crate::cli::graph::{model_for, Paths};
use crate::cli::InputError;
use crate::graph::{GraphModel, Library};
use crate::lab::rho_succ::{
    self, load_policies, stage_skills, with_low_level, Actors, LowLevel, MAPPO_LOW_LEVEL_DIR,
    SURVIVORS_FILE,
};
use crate::marl::hrl::train::TRAIN_INTERVAL;
use crate::marl::hrl::{HighLevelSpec, DECISION_INTERVAL};
use crate::sim::scenario::{Case, STAGE_LIMITS};

/// The low level of Scheme 2 (HRL-MAPPO): its own MAPPO skills, or the local-MADDPG skills the skill
/// graph routes to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LowLevelArg {
    Mappo,
    Maddpg,
}

impl From<LowLevelArg> for LowLevel {
    fn from(arg: LowLevelArg) -> Self {
        match arg {
            LowLevelArg::Mappo => LowLevel::Mappo,
            LowLevelArg::Maddpg => LowLevel::Maddpg,
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct RhoSuccArgs {
    /// Numbers of available skills, comma-separated.
    #[arg(long, default_value = "2,4,6,8,10,12")]
    pub dims: String,
    /// `all` or a comma-separated list of base, init-num-1.1, init-num-0.9, leader-v-1.4, leader-v-0.6.
    #[arg(long, default_value = "all")]
    pub cases: String,
    /// Test runs per cell (scenario seeds 0, 1, …).
    #[arg(long, default_value_t = 20)]
    pub seeds: u32,
    /// High-level training seeds per dim (each trains its own policy; the std covers them).
    #[arg(long, default_value_t = 2)]
    pub train_seeds: u32,
    /// High-level training episodes (docs/training.md#mappo: 200).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Steps between decisions, both schemes (evaluation).
    #[arg(long, default_value_t = DECISION_INTERVAL)]
    pub interval: u32,
    /// Steps between the high level's decisions while it trains (docs/hrl.md: every step, as the
    /// reference's high-level episodes imply).
    #[arg(long, default_value_t = TRAIN_INTERVAL)]
    pub train_interval: u32,
    /// Noise levels of the noise axis (base case), comma-separated fractions; empty: none.
    #[arg(long, default_value = "0.02,0.05,0.1")]
    pub noise: String,
    /// Robots per group before the case's factor.
    #[arg(long, default_value_t = 50)]
    pub agents: usize,
    /// Stage 3 length, steps (stages 1 and 2 keep the scenario's limits, 600 / 500).
    #[arg(long, default_value_t = STAGE_LIMITS[2])]
    pub stage3_steps: u32,
    /// Add the relative mean velocity to the high-level observation (docs/training.md#mappo option).
    #[arg(long)]
    pub velocity: bool,
    #[command(flatten)]
    pub paths: Paths,
    /// A graph model file (default: the newest model of the library in `<data>/models`, trained
    /// if there is none).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The stage-3 (d_ref 0.6) skill for MAPPO (default `<library>/hrl/floc_d06_fixed.safetensors`).
    #[arg(long)]
    pub survivors_skill: Option<PathBuf>,
    /// Scheme 2's low-level skills: `mappo` (its own, `<library>/hrl/mappo/`, trained with
    /// `skill train --algo mappo`, docs/hrl.md) or `maddpg` (the local-MADDPG skills the skill
    /// graph uses). The skill graph always acts with the library's skills.
    #[arg(long, value_enum, default_value = "mappo")]
    pub low_level: LowLevelArg,
    /// Output directory (default `<data>/experiments/rho-succ`); trained policies are kept there
    /// and reused unless --retrain.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub retrain: bool,
}

fn parse_list<T: std::str::FromStr>(text: &str, flag: &str) -> Result<Vec<T>, InputError> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse()
                .map_err(|_| InputError::new(format!("{flag}: `{s}` is not a valid value")))
        })
        .collect()
}

/// The Table III run the flags ask for, checked (`out` is where results go).
fn options(args: &RhoSuccArgs, out: PathBuf) -> Result<rho_succ::Options, InputError> {
    let dims: Vec<usize> = parse_list(&args.dims, "--dims")?;
    if dims.is_empty() || dims.iter().any(|&d| d < 2) {
        return Err(InputError::new("--dims: every dim must be at least 2"));
    }
    let cases: Vec<Case> = if args.cases.trim() == "all" {
        Case::ALL.to_vec()
    } else {
        args.cases
            .split(',')
            .map(|c| {
                Case::parse(c)
                    .ok_or_else(|| InputError::new(format!("--cases: unknown case `{}`", c.trim())))
            })
            .collect::<Result<_, _>>()?
    };
    let noise: Vec<f64> = parse_list(&args.noise, "--noise")?;
    if noise.iter().any(|&n| !(0.0..1.0).contains(&n)) {
        return Err(InputError::new("--noise: levels must be in [0, 1)"));
    }
    if args.seeds == 0
        || args.train_seeds == 0
        || args.interval == 0
        || args.train_interval == 0
        || args.stage3_steps == 0
    {
        return Err(InputError::new(
            "--seeds, --train-seeds, --interval, --train-interval, --stage3-steps: must be at least 1",
        ));
    }
    if args.agents < 2 {
        return Err(InputError::new("--agents: must be at least 2"));
    }
    let mut spec = HighLevelSpec {
        interval: args.interval,
        train_interval: args.train_interval,
        velocity: args.velocity,
        ..HighLevelSpec::default()
    };
    if let Some(e) = args.episodes {
        if e == 0 {
            return Err(InputError::new("--episodes: must be at least 1"));
        }
        spec.config.episodes = e;
    }
    Ok(rho_succ::Options {
        dims,
        cases,
        seeds: args.seeds,
        train_seeds: args.train_seeds,
        spec,
        noise,
        agents: args.agents,
        stage3_steps: args.stage3_steps,
        low_level: args.low_level.into(),
        out,
        retrain: args.retrain,
    })
}

pub fn run(args: RhoSuccArgs) -> anyhow::Result<()> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.paths.data.join("experiments").join("rho-succ"));
    let options = options(&args, out)?;
    let library = Library::load(&args.paths.library)
        .map_err(|e| InputError::new(format!("--library: {e}")))?;
    let model = match &args.model {
        Some(p) => {
            GraphModel::load(p, &library).map_err(|e| InputError::new(format!("--model: {e}")))?
        }
        None => model_for(&args.paths, &library)?,
    };
    let survivors = args
        .survivors_skill
        .clone()
        .unwrap_or_else(|| args.paths.library.join(SURVIVORS_FILE));
    let policies = load_policies(&library, &args.paths.library, &survivors)?;
    let high_level = match options.low_level {
        LowLevel::Mappo => with_low_level(
            &policies,
            &args.paths.library.join(MAPPO_LOW_LEVEL_DIR),
            &stage_skills(),
        )?,
        LowLevel::Maddpg => policies.clone(),
    };
    let actors = Actors {
        library: policies,
        high_level,
    };
    rho_succ::run(
        &options,
        &model,
        &library,
        &actors,
        &mut std::io::stdout().lock(),
    )
    .map(|_| ())
}
