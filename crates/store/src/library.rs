//! The library part of the database: the feature schema, environment and task classes, and the
//! snapshot of the active library that a graph model is trained on.

use skillgraph_graph::manifest::{EnvClass, SkillEntry, TaskClass};
use skillgraph_graph::{Library, Schema};

use super::{Conn, StoreError};

pub(super) fn json<T: serde::de::DeserializeOwned>(
    table: &'static str,
    text: &str,
) -> Result<T, StoreError> {
    serde_json::from_str(text).map_err(|e| StoreError::corrupt(table, e))
}

pub(super) fn to_json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("library values serialise")
}

/// The stored feature schema; `None` before the first library import.
pub async fn schema(conn: &mut Conn) -> Result<Option<Schema>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::library::schema(c).await;
    }
    let row: Option<(String,)> = sqlx::query_as("SELECT body FROM feature_schema WHERE id = 1")
        .fetch_optional(conn)
        .await?;
    row.map(|(body,)| json("feature_schema", &body)).transpose()
}

/// Replaces the feature schema.
pub async fn set_schema(conn: &mut Conn, schema: &Schema) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::library::set_schema(c, schema).await;
    }
    sqlx::query(
        "INSERT INTO feature_schema (id, body) VALUES (1, ?1)
         ON CONFLICT (id) DO UPDATE SET body = excluded.body,
             updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')",
    )
    .bind(to_json(schema))
    .execute(conn)
    .await?;
    Ok(())
}

/// Every environment class, in insertion order.
pub async fn env_classes(conn: &mut Conn) -> Result<Vec<EnvClass>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::library::env_classes(c).await;
    }
    let rows: Vec<(String, String)> =
        sqlx::query_as("SELECT name, features FROM env_classes ORDER BY id")
            .fetch_all(conn)
            .await?;
    rows.into_iter()
        .map(|(name, features)| {
            Ok(EnvClass {
                name,
                features: json("env_classes", &features)?,
            })
        })
        .collect()
}

/// Every task class, in insertion order.
pub async fn task_classes(conn: &mut Conn) -> Result<Vec<TaskClass>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::library::task_classes(c).await;
    }
    let rows: Vec<(String, String, String)> =
        sqlx::query_as("SELECT name, family, features FROM task_classes ORDER BY id")
            .fetch_all(conn)
            .await?;
    rows.into_iter()
        .map(|(name, family, features)| {
            Ok(TaskClass {
                name,
                family,
                features: json("task_classes", &features)?,
            })
        })
        .collect()
}

pub async fn insert_env_class(conn: &mut Conn, class: &EnvClass) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::library::insert_env_class(c, class).await;
    }
    sqlx::query("INSERT INTO env_classes (name, features) VALUES (?1, ?2)")
        .bind(&class.name)
        .bind(to_json(&class.features))
        .execute(conn)
        .await?;
    Ok(())
}

pub async fn insert_task_class(conn: &mut Conn, class: &TaskClass) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::library::insert_task_class(c, class).await;
    }
    sqlx::query("INSERT INTO task_classes (name, family, features) VALUES (?1, ?2, ?3)")
        .bind(&class.name)
        .bind(&class.family)
        .bind(to_json(&class.features))
        .execute(conn)
        .await?;
    Ok(())
}

/// name, environment, task, obs_dim, act_dim, weights_sha256, metrics, provenance
pub(super) type SkillRow = (
    String,
    String,
    String,
    i64,
    i64,
    Option<String>,
    Option<String>,
    Option<String>,
);

/// The active library: the schema, the active skills in insertion order and the classes they use
/// (in insertion order). Skills with stored weights name `<skill>.safetensors` as their file, the
/// name an export writes. `None` before the first import.
pub async fn snapshot(conn: &mut Conn) -> Result<Option<Library>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::library::snapshot(c).await;
    }
    let Some(schema) = schema(&mut *conn).await? else {
        return Ok(None);
    };
    let rows: Vec<SkillRow> = sqlx::query_as(
        "SELECT name, environment, task, obs_dim, act_dim, weights_sha256, metrics, provenance
         FROM skills WHERE status = 'active' ORDER BY id",
    )
    .fetch_all(&mut *conn)
    .await?;
    let environments = env_classes(&mut *conn).await?;
    let tasks = task_classes(&mut *conn).await?;
    Ok(Some(assemble(schema, rows, environments, tasks)?))
}

/// The library of `schema`, the active skills' rows and the classes they use (of all classes,
/// in insertion order).
pub(super) fn assemble(
    schema: Schema,
    rows: Vec<SkillRow>,
    environments: Vec<EnvClass>,
    tasks: Vec<TaskClass>,
) -> Result<Library, StoreError> {
    let skills = rows
        .into_iter()
        .map(
            |(name, environment, task, obs_dim, act_dim, sha, metrics, provenance)| {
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
            },
        )
        .collect::<Result<Vec<_>, StoreError>>()?;
    let used_env = |c: &EnvClass| skills.iter().any(|s| s.environment == c.name);
    let used_task = |c: &TaskClass| skills.iter().any(|s| s.task == c.name);
    let environments = environments.into_iter().filter(used_env).collect();
    let tasks = tasks.into_iter().filter(used_task).collect();
    let mut library = Library::new(schema);
    library.environments = environments;
    library.tasks = tasks;
    library.skills = skills;
    Ok(library)
}
