//! The catalog's columns — the feature schema, the environment and task classes, the active
//! and answerable (not pending) skills as library entries — and the snapshot assembled from them.

use skillgraph_graph::manifest::{EnvClass, SkillEntry, TaskClass};
use skillgraph_graph::{Library, Schema};

use crate::error::StoreError;
use crate::rows::json;

pub const SCHEMA: &str = "SELECT body FROM feature_schema WHERE id = 1";
pub const ENV_CLASSES: &str = "SELECT name, features FROM env_classes ORDER BY id";
pub const TASK_CLASSES: &str = "SELECT name, family, features FROM task_classes ORDER BY id";
pub const ACTIVE_SKILLS: &str =
    "SELECT name, environment, task, obs_dim, act_dim, weights_sha256, metrics, provenance
     FROM skills WHERE status = 'active' AND admission <> 'pending' ORDER BY id";

pub type EnvClassRow = (String, String);
pub type TaskClassRow = (String, String, String);
/// name, environment, task, obs_dim, act_dim, weights_sha256, metrics, provenance
pub type SkillRow = (
    String,
    String,
    String,
    i64,
    i64,
    Option<String>,
    Option<String>,
    Option<String>,
);

pub fn schema((body,): (String,)) -> Result<Schema, StoreError> {
    json("feature_schema", &body)
}

pub fn env_class((name, features): EnvClassRow) -> Result<EnvClass, StoreError> {
    Ok(EnvClass {
        name,
        features: json("env_classes", &features)?,
    })
}

pub fn task_class((name, family, features): TaskClassRow) -> Result<TaskClass, StoreError> {
    Ok(TaskClass {
        name,
        family,
        features: json("task_classes", &features)?,
    })
}

/// A library entry; skills with stored weights name `<skill>.safetensors` as their file, the
/// name an export writes.
pub fn skill_entry(row: SkillRow) -> Result<SkillEntry, StoreError> {
    let (name, environment, task, obs_dim, act_dim, sha, metrics, provenance) = row;
    Ok(SkillEntry {
        weights: sha.map(|_| format!("{name}.safetensors")),
        name,
        environment,
        task,
        obs_dim: obs_dim as usize,
        act_dim: act_dim as usize,
        metrics: metrics.map(|m| json("skills", &m)).transpose()?,
        curve: None,
        provenance,
    })
}

/// The library of `schema` and `skills` with the classes they use (of all classes, in insertion
/// order).
pub fn assemble(
    schema: Schema,
    skills: Vec<SkillEntry>,
    environments: Vec<EnvClass>,
    tasks: Vec<TaskClass>,
) -> Library {
    let used_env = |c: &EnvClass| skills.iter().any(|s| s.environment == c.name);
    let used_task = |c: &TaskClass| skills.iter().any(|s| s.task == c.name);
    let environments = environments.into_iter().filter(used_env).collect();
    let tasks = tasks.into_iter().filter(used_task).collect();
    let mut library = Library::new(schema);
    library.environments = environments;
    library.tasks = tasks;
    library.skills = skills;
    library
}
