//! PostgreSQL queries of [`crate::catalog`].

use skillgraph_graph::manifest::{EnvClass, SkillEntry, TaskClass};
use skillgraph_graph::Schema;
use sqlx::PgConnection;

use crate::error::StoreError;
use crate::rows::catalog::{
    self as rows, EnvClassRow, SkillRow, TaskClassRow, ACTIVE_SKILLS, ENV_CLASSES, SCHEMA,
    TASK_CLASSES,
};
use crate::rows::to_json;

pub async fn schema(conn: &mut PgConnection) -> Result<Option<Schema>, StoreError> {
    let row: Option<(String,)> = sqlx::query_as(SCHEMA).fetch_optional(conn).await?;
    row.map(rows::schema).transpose()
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
    let rows: Vec<EnvClassRow> = sqlx::query_as(ENV_CLASSES).fetch_all(conn).await?;
    rows.into_iter().map(rows::env_class).collect()
}

pub async fn task_classes(conn: &mut PgConnection) -> Result<Vec<TaskClass>, StoreError> {
    let rows: Vec<TaskClassRow> = sqlx::query_as(TASK_CLASSES).fetch_all(conn).await?;
    rows.into_iter().map(rows::task_class).collect()
}

pub async fn active_skills(conn: &mut PgConnection) -> Result<Vec<SkillEntry>, StoreError> {
    let rows: Vec<SkillRow> = sqlx::query_as(ACTIVE_SKILLS).fetch_all(conn).await?;
    rows.into_iter().map(rows::skill_entry).collect()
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
