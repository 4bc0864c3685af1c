//! PostgreSQL twins of [`crate::library`].

use skillgraph_graph::manifest::{EnvClass, TaskClass};
use skillgraph_graph::{Library, Schema};
use sqlx::PgConnection;

use crate::library::{assemble, json, to_json, SkillRow};
use crate::StoreError;

pub async fn schema(conn: &mut PgConnection) -> Result<Option<Schema>, StoreError> {
    let row: Option<(String,)> = sqlx::query_as("SELECT body FROM feature_schema WHERE id = 1")
        .fetch_optional(conn)
        .await?;
    row.map(|(body,)| json("feature_schema", &body)).transpose()
}

pub async fn set_schema(conn: &mut PgConnection, schema: &Schema) -> Result<(), StoreError> {
    sqlx::query(
        "INSERT INTO feature_schema (id, body) VALUES (1, $1)
         ON CONFLICT (id) DO UPDATE SET body = excluded.body, updated_at = sg_now()",
    )
    .bind(to_json(schema))
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn env_classes(conn: &mut PgConnection) -> Result<Vec<EnvClass>, StoreError> {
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

pub async fn task_classes(conn: &mut PgConnection) -> Result<Vec<TaskClass>, StoreError> {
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

pub async fn insert_env_class(conn: &mut PgConnection, class: &EnvClass) -> Result<(), StoreError> {
    sqlx::query("INSERT INTO env_classes (name, features) VALUES ($1, $2)")
        .bind(&class.name)
        .bind(to_json(&class.features))
        .execute(conn)
        .await?;
    Ok(())
}

pub async fn insert_task_class(
    conn: &mut PgConnection,
    class: &TaskClass,
) -> Result<(), StoreError> {
    sqlx::query("INSERT INTO task_classes (name, family, features) VALUES ($1, $2, $3)")
        .bind(&class.name)
        .bind(&class.family)
        .bind(to_json(&class.features))
        .execute(conn)
        .await?;
    Ok(())
}

pub async fn snapshot(conn: &mut PgConnection) -> Result<Option<Library>, StoreError> {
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
