//! SQLite queries of [`crate::runs`].

use sqlx::SqliteConnection;

use crate::error::StoreError;
use crate::records::runs::{NewRun, RunRecord};
use crate::rows::page;
use crate::rows::runs::{record, Row, SELECT};

pub async fn insert(conn: &mut SqliteConnection, run: &NewRun<'_>) -> Result<i64, StoreError> {
    let done = sqlx::query(
        "INSERT INTO training_runs (status, trigger, config, library_fingerprint, skills, iterations)
         VALUES ('running', ?1, ?2, ?3, ?4, ?5)",
    )
    .bind(run.trigger)
    .bind(run.config.to_string())
    .bind(run.library_fingerprint)
    .bind(run.skills as i64)
    .bind(run.iterations as i64)
    .execute(conn)
    .await?;
    Ok(done.last_insert_rowid())
}

pub async fn progress(
    conn: &mut SqliteConnection,
    id: i64,
    iteration: usize,
    losses: &serde_json::Value,
    curve: &serde_json::Value,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE training_runs SET iteration = ?2, losses = ?3, curve = ?4
         WHERE id = ?1 AND status = 'running'",
    )
    .bind(id)
    .bind(iteration as i64)
    .bind(losses.to_string())
    .bind(curve.to_string())
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn succeed(
    conn: &mut SqliteConnection,
    id: i64,
    model_version: &str,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE training_runs SET status = 'succeeded', model_version = ?2,
             finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
         WHERE id = ?1",
    )
    .bind(id)
    .bind(model_version)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn fail(conn: &mut SqliteConnection, id: i64, error: &str) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE training_runs SET status = 'failed', error = ?2,
             finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
         WHERE id = ?1 AND status = 'running'",
    )
    .bind(id)
    .bind(error)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn fail_unfinished(conn: &mut SqliteConnection, reason: &str) -> Result<u64, StoreError> {
    let done = sqlx::query(
        "UPDATE training_runs SET status = 'failed', error = ?1,
             finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
         WHERE status = 'running'",
    )
    .bind(reason)
    .execute(conn)
    .await?;
    Ok(done.rows_affected())
}

pub async fn get(conn: &mut SqliteConnection, id: i64) -> Result<Option<RunRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE id = ?1"))
        .bind(id)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

pub async fn list(
    conn: &mut SqliteConnection,
    limit: usize,
    offset: usize,
) -> Result<(Vec<RunRecord>, usize), StoreError> {
    let (total,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM training_runs")
        .fetch_one(&mut *conn)
        .await?;
    let rows: Vec<Row> = sqlx::query_as(&format!("{SELECT} ORDER BY id DESC LIMIT ?1 OFFSET ?2"))
        .bind(limit as i64)
        .bind(offset as i64)
        .fetch_all(conn)
        .await?;
    page(rows, total, record)
}
