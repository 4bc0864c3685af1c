//! The catalog in the database: the feature schema, the environment and task classes, and the
//! snapshot of the active library that a graph model is trained on.

use skillgraph_graph::manifest::{EnvClass, SkillEntry, TaskClass};
use skillgraph_graph::{Library, Schema};

use crate::dispatch::dispatch;
use crate::rows::catalog::assemble;
use crate::{Conn, StoreError};

dispatch! { catalog;
    /// The stored feature schema; `None` before the first library import.
    pub async fn schema() -> Result<Option<Schema>, StoreError>;
    /// Replaces the feature schema.
    pub async fn set_schema(schema: &Schema) -> Result<(), StoreError>;
    /// Every environment class, in insertion order.
    pub async fn env_classes() -> Result<Vec<EnvClass>, StoreError>;
    /// Every task class, in insertion order.
    pub async fn task_classes() -> Result<Vec<TaskClass>, StoreError>;
    pub async fn insert_env_class(class: &EnvClass) -> Result<(), StoreError>;
    pub async fn insert_task_class(class: &TaskClass) -> Result<(), StoreError>;
    /// The active skills as library entries, in insertion order.
    async fn active_skills() -> Result<Vec<SkillEntry>, StoreError>;
}

/// The active library: the schema, the active skills in insertion order and the classes they use
/// (in insertion order). Skills with stored weights name `<skill>.safetensors` as their file, the
/// name an export writes. `None` before the first import.
pub async fn snapshot(conn: &mut Conn) -> Result<Option<Library>, StoreError> {
    let Some(schema) = schema(conn).await? else {
        return Ok(None);
    };
    let skills = active_skills(conn).await?;
    let environments = env_classes(conn).await?;
    let tasks = task_classes(conn).await?;
    Ok(Some(assemble(schema, skills, environments, tasks)))
}
