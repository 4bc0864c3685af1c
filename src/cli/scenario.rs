//! `skillgraph scenario run`: the flags of the paper's three-stage demonstration against a running
//! service; the run itself is `skillgraph_lab::scenario` (docs/scenario.md).

use std::path::PathBuf;

use clap::Subcommand;

use crate::cli::InputError;
use crate::lab::scenario::{run_scenarios, Options};
use crate::sim::scenario::{Case, STAGE_LIMITS};

#[derive(Debug, Subcommand)]
pub enum ScenarioCommand {
    /// Run the three-stage demo over K seeds against a running service and report ρ_succ.
    Run(RunArgs),
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The service's base URL.
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    pub server: String,
    /// Bearer token (anonymous queries and downloads are allowed by default).
    #[arg(long)]
    pub token: Option<String>,
    /// Seeds per case.
    #[arg(long, default_value_t = 20)]
    pub seeds: u32,
    /// The first seed (run k uses first-seed + k).
    #[arg(long, default_value_t = 0)]
    pub first_seed: u64,
    /// `base`, `init-num-1.1`, `init-num-0.9`, `leader-v-1.4`, `leader-v-0.6`, or `all`.
    #[arg(long, default_value = "base")]
    pub case: String,
    /// Robots per group before the case's factor (leader included).
    #[arg(long, default_value_t = 50)]
    pub agents: usize,
    /// Step limit of every stage (overridden per stage by the next three flags).
    #[arg(long)]
    pub max_steps: Option<u32>,
    /// Stage 1 limit: no encounter by then ends the run (default 600).
    #[arg(long)]
    pub stage1_steps: Option<u32>,
    /// Stage 2 limit: nobody eliminated by then ends the run (default 500, the adversarial
    /// evaluation episode).
    #[arg(long)]
    pub stage2_steps: Option<u32>,
    /// Stage 3 length (default 300).
    #[arg(long)]
    pub stage3_steps: Option<u32>,
    /// Write one PNG per stage (its last state) of each case's first seed into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// With --out: also an animated GIF of each case's first seed.
    #[arg(long)]
    pub gif: bool,
    /// The scripted rule of group B in the fight: `paper` (default) or `reference`.
    #[arg(long, default_value = "paper")]
    pub red: String,
}

/// The run the flags ask for, checked.
pub fn options(args: RunArgs) -> Result<Options, InputError> {
    let cases = match args.case.trim() {
        "all" => Case::ALL.to_vec(),
        name => vec![Case::parse(name).ok_or_else(|| {
            InputError::new(format!(
                "--case: unknown case `{name}` (expected base, init-num-1.1, init-num-0.9, leader-v-1.4, leader-v-0.6 or all)"
            ))
        })?],
    };
    if args.seeds == 0 {
        return Err(InputError::new("--seeds: must be at least 1"));
    }
    if args.agents < 2 {
        return Err(InputError::new("--agents: must be at least 2"));
    }
    if args.gif && args.out.is_none() {
        return Err(InputError::new("--gif: needs --out DIR"));
    }
    let mut limits = STAGE_LIMITS.map(|l| args.max_steps.unwrap_or(l));
    for (k, (flag, value)) in [
        ("--stage1-steps", args.stage1_steps),
        ("--stage2-steps", args.stage2_steps),
        ("--stage3-steps", args.stage3_steps),
    ]
    .into_iter()
    .enumerate()
    {
        if let Some(v) = value {
            limits[k] = v;
        }
        if limits[k] == 0 {
            return Err(InputError::new(format!("{flag}: must be at least 1")));
        }
    }
    Ok(Options {
        server: args.server.trim_end_matches('/').to_string(),
        token: args.token,
        seeds: args.seeds,
        first_seed: args.first_seed,
        cases,
        agents: args.agents,
        limits,
        out: args.out,
        gif: args.gif,
        red: crate::cli::sim::flags::parse_red(&args.red)?,
    })
}

pub fn run(command: ScenarioCommand) -> anyhow::Result<()> {
    match command {
        ScenarioCommand::Run(args) => {
            let options = options(args)?;
            run_scenarios(&options, &mut std::io::stdout().lock()).map(|_| ())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(case: &str) -> RunArgs {
        RunArgs {
            server: "http://localhost:1/".into(),
            token: None,
            seeds: 2,
            first_seed: 0,
            case: case.into(),
            agents: 50,
            max_steps: Some(100),
            stage1_steps: None,
            stage2_steps: Some(50),
            stage3_steps: None,
            out: None,
            gif: false,
            red: "paper".into(),
        }
    }

    #[test]
    fn options_parse_cases_and_per_stage_limits() {
        let o = options(args("all")).unwrap();
        assert_eq!(o.cases, Case::ALL.to_vec());
        assert_eq!(o.limits, [100, 50, 100]);
        assert_eq!(o.server, "http://localhost:1");
        let err = options(args("init-num-2")).unwrap_err();
        assert!(
            err.0.starts_with("--case: unknown case `init-num-2`"),
            "{}",
            err.0
        );
        let mut gif = args("base");
        gif.gif = true;
        assert!(options(gif).unwrap_err().0.starts_with("--gif"));
    }
}
