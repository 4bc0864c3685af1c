//! A simulator configuration from the Python arguments: family, environment features
//! `(boundary, L)` (the boundary as `fixed` / `periodic` or 0 / 1), task features in the family's
//! paper order, and the agent count, episode length and red model. Errors are `ValueError`s
//! that start with the field (`task.v_max: …`), as the service names them.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use skillgraph_sim::{Boundary, Family, RedModel, SimConfig, SimError, Task};

/// Names of the environment features, in vector order.
const ENV_FEATURES: [&str; 2] = ["boundary", "length"];

/// An environment feature value: a number, or a boundary name.
#[derive(FromPyObject)]
pub enum EnvValue {
    Number(f64),
    Name(String),
}

/// `ValueError("<field>: <message>")`, with the simulator's `env.` fields named `environment.`
/// as the Python arguments are.
pub fn value_error(err: SimError) -> PyErr {
    let text = match err {
        SimError::Invalid { field, message } => {
            let field = match field.strip_prefix("env.") {
                Some(rest) => format!("environment.{rest}"),
                None => field.to_string(),
            };
            format!("{field}: {message}")
        }
        SimError::WrongLength {
            field,
            expected,
            names,
            got,
        } => {
            let field = if field == "env" { "environment" } else { field };
            format!("{field}: expected {expected} numbers ({names}), got {got}")
        }
        SimError::UnknownFamily(_) => format!("family: {err}"),
    };
    PyValueError::new_err(text)
}

/// The feature names of `family`: `(environment names, task names)`.
#[pyfunction]
pub fn feature_names(family: &str) -> PyResult<(Vec<&'static str>, Vec<&'static str>)> {
    let family = Family::parse(family).map_err(value_error)?;
    Ok((ENV_FEATURES.to_vec(), family.feature_names().to_vec()))
}

/// The configuration the arguments describe, validated.
pub fn config(
    family: &str,
    environment: Vec<EnvValue>,
    task: Vec<f64>,
    n_agents: Option<usize>,
    max_steps: Option<u32>,
    red: Option<&str>,
    observe_health: bool,
) -> PyResult<SimConfig> {
    let env = environment
        .into_iter()
        .enumerate()
        .map(|(i, v)| match v {
            EnvValue::Number(x) => Ok(x),
            EnvValue::Name(text) if i == 0 => Boundary::parse(&text).map(Boundary::feature),
            EnvValue::Name(text) => text.trim().parse::<f64>().map_err(|_| SimError::Invalid {
                field: "env.length",
                message: format!("must be a number, got `{text}`"),
            }),
        })
        .collect::<Result<Vec<f64>, SimError>>()
        .map_err(value_error)?;
    let mut cfg = SimConfig::from_features(&env, family, &task).map_err(value_error)?;
    if let Some(steps) = max_steps {
        if steps == 0 {
            return Err(PyValueError::new_err("max_steps: must be at least 1"));
        }
        cfg.episode_len = steps;
    }
    if let Some(n) = n_agents {
        if n == 0 {
            return Err(PyValueError::new_err("n_agents: must be at least 1"));
        }
        cfg.n_agents = n;
        match &mut cfg.task {
            Task::Adversarial(a) => a.n_red = n,
            Task::Flocking(f) => f.n_leaders = f.n_leaders.min(n),
        }
    }
    if let Some(red) = red {
        let model = RedModel::parse(red).map_err(|e| match e {
            SimError::Invalid { message, .. } => PyValueError::new_err(format!("red: {message}")),
            other => value_error(other),
        })?;
        cfg.set_red_model(model);
    }
    if observe_health {
        match &mut cfg.task {
            Task::Adversarial(a) => a.observe_health = true,
            Task::Flocking(_) => {
                return Err(PyValueError::new_err(
                    "observe_health: only adversarial agents have health to observe",
                ))
            }
        }
    }
    cfg.validate().map_err(value_error)?;
    Ok(cfg)
}
