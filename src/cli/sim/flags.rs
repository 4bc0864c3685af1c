//! The flags that pick a simulator (`--env`, `--family`, `--task`, `--steps`, `--agents`,
//! `--red`) and a policy, parsed into a [`SimConfig`]; errors name the flag.

use crate::cli::InputError;
use crate::sim::{Boundary, Family, RedModel, SimConfig, SimError};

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
    /// of skill files `blend:FILE=WEIGHT,FILE=WEIGHT…` acting as `/v1/act` blends (`a = Σ w_j μ_j(o)`
    /// where the members agree, the heaviest member where they oppose; `blend-sum:…`: the weighted
    /// sum everywhere; `blend-norm:…`: the sum rescaled to the members' mean action norm).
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

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    pub(in crate::cli::sim) fn scenario(env: &str, family: &str, task: &str) -> ScenarioArgs {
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
}
