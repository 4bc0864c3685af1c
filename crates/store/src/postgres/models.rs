//! PostgreSQL queries of [`crate::models`]. Activation also notifies
//! [`super::ACTIVATION_CHANNEL`] (delivered when the transaction commits).

use sqlx::PgConnection;

use super::ACTIVATION_CHANNEL;
use crate::error::StoreError;
use crate::records::models::{ModelRecord, NewModel};
use crate::rows::models::{record, Row, SELECT};
use crate::rows::page;

pub async fn insert(conn: &mut PgConnection, model: &NewModel<'_>) -> Result<(), StoreError> {
    sqlx::query(
        "INSERT INTO graph_models (version, library_fingerprint, skills, summary, run_id, bytes)
         VALUES ($1, $2, $3, $4, $5, $6) ON CONFLICT (version) DO NOTHING",
    )
    .bind(model.version)
    .bind(model.library_fingerprint)
    .bind(model.skills as i64)
    .bind(model.summary.to_string())
    .bind(model.run_id)
    .bind(model.bytes)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn get(
    conn: &mut PgConnection,
    version: &str,
) -> Result<Option<ModelRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE m.version = $1"))
        .bind(version)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

pub async fn bytes(conn: &mut PgConnection, version: &str) -> Result<Option<Vec<u8>>, StoreError> {
    let row: Option<(Vec<u8>,)> =
        sqlx::query_as("SELECT bytes FROM graph_models WHERE version = $1")
            .bind(version)
            .fetch_optional(conn)
            .await?;
    Ok(row.map(|(b,)| b))
}

pub async fn list(
    conn: &mut PgConnection,
    limit: usize,
    offset: usize,
) -> Result<(Vec<ModelRecord>, usize), StoreError> {
    let (total,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM graph_models")
        .fetch_one(&mut *conn)
        .await?;
    let rows: Vec<Row> =
        sqlx::query_as(&format!("{SELECT} ORDER BY m.seq DESC LIMIT $1 OFFSET $2"))
            .bind(limit as i64)
            .bind(offset as i64)
            .fetch_all(conn)
            .await?;
    page(rows, total, record)
}

pub async fn active_version(conn: &mut PgConnection) -> Result<Option<String>, StoreError> {
    let row: Option<(String,)> = sqlx::query_as("SELECT version FROM active_model WHERE id = 1")
        .fetch_optional(conn)
        .await?;
    Ok(row.map(|(v,)| v))
}

pub async fn activate(conn: &mut PgConnection, version: &str) -> Result<(), StoreError> {
    sqlx::query(
        "INSERT INTO active_model (id, version) VALUES (1, $1)
         ON CONFLICT (id) DO UPDATE SET version = excluded.version, activated_at = sg_now()",
    )
    .bind(version)
    .execute(&mut *conn)
    .await?;
    sqlx::query("SELECT pg_notify($1, $2)")
        .bind(ACTIVATION_CHANNEL)
        .bind(version)
        .execute(conn)
        .await?;
    Ok(())
}

pub async fn count(conn: &mut PgConnection) -> Result<usize, StoreError> {
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM graph_models")
        .fetch_one(conn)
        .await?;
    Ok(n as usize)
}

pub async fn prune(conn: &mut PgConnection, keep: usize) -> Result<u64, StoreError> {
    let done = sqlx::query(
        "DELETE FROM graph_models
         WHERE version NOT IN (SELECT version FROM active_model)
           AND version NOT IN (SELECT model_version FROM training_runs
                               WHERE status = 'running' AND model_version IS NOT NULL)
           AND seq NOT IN (SELECT seq FROM graph_models
                           WHERE version NOT IN (SELECT version FROM active_model)
                           ORDER BY seq DESC LIMIT $1)",
    )
    .bind(keep as i64)
    .execute(conn)
    .await?;
    Ok(done.rows_affected())
}
