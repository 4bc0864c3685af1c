//! Graph model versions (immutable: a trigger refuses updates) and the single `active_model` row
//! that says which version answers queries.

use super::{Conn, StoreError};

/// A stored model version without its bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelRecord {
    pub version: String,
    pub library_fingerprint: String,
    pub skills: usize,
    /// JSON summary of the model's metadata (config, stats, quality), written by the service.
    pub summary: serde_json::Value,
    pub run_id: Option<i64>,
    pub created_at: String,
    pub active: bool,
}

/// A model version to insert.
pub struct NewModel<'a> {
    pub version: &'a str,
    pub library_fingerprint: &'a str,
    pub skills: usize,
    pub summary: &'a serde_json::Value,
    pub run_id: Option<i64>,
    pub bytes: &'a [u8],
}

pub(super) type Row = (String, String, i64, String, Option<i64>, String, bool);

pub(super) const SELECT: &str =
    "SELECT m.version, m.library_fingerprint, m.skills, m.summary, m.run_id, m.created_at,
        EXISTS (SELECT 1 FROM active_model a WHERE a.version = m.version)
    FROM graph_models m";

pub(super) fn record(row: Row) -> Result<ModelRecord, StoreError> {
    let (version, library_fingerprint, skills, summary, run_id, created_at, active) = row;
    Ok(ModelRecord {
        summary: serde_json::from_str(&summary)
            .map_err(|e| StoreError::corrupt("graph_models", e))?,
        version,
        library_fingerprint,
        skills: skills as usize,
        run_id,
        created_at,
        active,
    })
}

/// Inserts a version; a version that exists already (same content) is left as it is.
pub async fn insert(conn: &mut Conn, model: &NewModel<'_>) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::models::insert(c, model).await;
    }
    sqlx::query(
        "INSERT INTO graph_models (version, library_fingerprint, skills, summary, run_id, bytes)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6) ON CONFLICT (version) DO NOTHING",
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

pub async fn get(conn: &mut Conn, version: &str) -> Result<Option<ModelRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::models::get(c, version).await;
    }
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE m.version = ?1"))
        .bind(version)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

/// The safetensors artefact of a version.
pub async fn bytes(conn: &mut Conn, version: &str) -> Result<Option<Vec<u8>>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::models::bytes(c, version).await;
    }
    let row: Option<(Vec<u8>,)> =
        sqlx::query_as("SELECT bytes FROM graph_models WHERE version = ?1")
            .bind(version)
            .fetch_optional(conn)
            .await?;
    Ok(row.map(|(b,)| b))
}

/// One page of versions, newest first, and the number of all versions.
pub async fn list(
    conn: &mut Conn,
    limit: usize,
    offset: usize,
) -> Result<(Vec<ModelRecord>, usize), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::models::list(c, limit, offset).await;
    }
    let (total,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM graph_models")
        .fetch_one(&mut *conn)
        .await?;
    let rows: Vec<Row> = sqlx::query_as(&format!(
        "{SELECT} ORDER BY m.rowid DESC LIMIT ?1 OFFSET ?2"
    ))
    .bind(limit as i64)
    .bind(offset as i64)
    .fetch_all(conn)
    .await?;
    Ok((
        rows.into_iter().map(record).collect::<Result<_, _>>()?,
        total as usize,
    ))
}

/// The version that answers queries, if any.
pub async fn active_version(conn: &mut Conn) -> Result<Option<String>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::models::active_version(c).await;
    }
    let row: Option<(String,)> = sqlx::query_as("SELECT version FROM active_model WHERE id = 1")
        .fetch_optional(conn)
        .await?;
    Ok(row.map(|(v,)| v))
}

/// Makes `version` the active one (it must exist).
pub async fn activate(conn: &mut Conn, version: &str) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::models::activate(c, version).await;
    }
    sqlx::query(
        "INSERT INTO active_model (id, version) VALUES (1, ?1)
         ON CONFLICT (id) DO UPDATE SET version = excluded.version,
             activated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')",
    )
    .bind(version)
    .execute(conn)
    .await?;
    Ok(())
}

/// Number of stored versions.
pub async fn count(conn: &mut Conn) -> Result<usize, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::models::count(c).await;
    }
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM graph_models")
        .fetch_one(conn)
        .await?;
    Ok(n as usize)
}

/// Deletes versions beyond the `keep` newest, never the active one nor one a running training
/// run names; returns how many were deleted.
pub async fn prune(conn: &mut Conn, keep: usize) -> Result<u64, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::models::prune(c, keep).await;
    }
    let done = sqlx::query(
        "DELETE FROM graph_models
         WHERE version NOT IN (SELECT version FROM active_model)
           AND version NOT IN (SELECT model_version FROM training_runs
                               WHERE status = 'running' AND model_version IS NOT NULL)
           AND rowid NOT IN (SELECT rowid FROM graph_models
                             WHERE version NOT IN (SELECT version FROM active_model)
                             ORDER BY rowid DESC LIMIT ?1)",
    )
    .bind(keep as i64)
    .execute(conn)
    .await?;
    Ok(done.rows_affected())
}
