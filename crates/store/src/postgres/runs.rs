//! PostgreSQL queries of [`crate::runs`].

use sqlx::PgConnection;

use crate::error::StoreError;
use crate::records::runs::{NewRun, RunRecord};
use crate::rows::page;
use crate::rows::runs::{record, Row, SELECT};

pub async fn insert(conn: &mut PgConnection, run: &NewRun<'_>) -> Result<i64, StoreError> {
    let (id,): (i64,) = sqlx::query_as(
        "INSERT INTO training_runs (status, trigger, config, library_fingerprint, skills, iterations)
         VALUES ('running', $1, $2, $3, $4, $5) RETURNING id",
    )
    .bind(run.trigger)
    .bind(run.config.to_string())
    .bind(run.library_fingerprint)
    .bind(run.skills as i64)
    .bind(run.iterations as i64)
    .fetch_one(conn)
    .await?;
    Ok(id)
}

pub async fn progress(
    conn: &mut PgConnection,
    id: i64,
    iteration: usize,
    losses: &serde_json::Value,
    curve: &serde_json::Value,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE training_runs SET iteration = $2, losses = $3, curve = $4
         WHERE id = $1 AND status = 'running'",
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
    conn: &mut PgConnection,
    id: i64,
    model_version: &str,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE training_runs SET status = 'succeeded', model_version = $2, finished_at = sg_now()
         WHERE id = $1",
    )
    .bind(id)
    .bind(model_version)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn fail(conn: &mut PgConnection, id: i64, error: &str) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE training_runs SET status = 'failed', error = $2, finished_at = sg_now()
         WHERE id = $1 AND status = 'running'",
    )
    .bind(id)
    .bind(error)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn fail_unfinished(conn: &mut PgConnection, reason: &str) -> Result<u64, StoreError> {
    let done = sqlx::query(
        "UPDATE training_runs SET status = 'failed', error = $1, finished_at = sg_now()
         WHERE status = 'running'",
    )
    .bind(reason)
    .execute(conn)
    .await?;
    Ok(done.rows_affected())
}

pub async fn get(conn: &mut PgConnection, id: i64) -> Result<Option<RunRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE id = $1"))
        .bind(id)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

pub async fn list(
    conn: &mut PgConnection,
    limit: usize,
    offset: usize,
) -> Result<(Vec<RunRecord>, usize), StoreError> {
    let (total,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM training_runs")
        .fetch_one(&mut *conn)
        .await?;
    let rows: Vec<Row> = sqlx::query_as(&format!("{SELECT} ORDER BY id DESC LIMIT $1 OFFSET $2"))
        .bind(limit as i64)
        .bind(offset as i64)
        .fetch_all(conn)
        .await?;
    page(rows, total, record)
}
