//! Training runs: created `running`, progress (iteration, last losses, curve so far) written
//! periodically, finished `succeeded` with the model version or `failed` with the reason.

use serde::Serialize;

use super::{Conn, StoreError};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    Running,
    Succeeded,
    Failed,
}

impl RunStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Running => "running",
            RunStatus::Succeeded => "succeeded",
            RunStatus::Failed => "failed",
        }
    }

    fn parse(s: &str) -> Result<RunStatus, StoreError> {
        match s {
            "running" => Ok(RunStatus::Running),
            "succeeded" => Ok(RunStatus::Succeeded),
            "failed" => Ok(RunStatus::Failed),
            other => Err(StoreError::corrupt(
                "training_runs",
                format!("unknown status `{other}`"),
            )),
        }
    }
}

/// A stored training run. `losses` and `curve` hold the engine's JSON (losses of the last
/// iteration; one point per iteration).
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    pub id: i64,
    pub status: RunStatus,
    pub trigger: String,
    pub config: serde_json::Value,
    pub library_fingerprint: String,
    pub skills: usize,
    pub iteration: usize,
    pub iterations: usize,
    pub losses: Option<serde_json::Value>,
    pub curve: serde_json::Value,
    pub model_version: Option<String>,
    pub error: Option<String>,
    pub created_at: String,
    pub finished_at: Option<String>,
}

/// A run to start.
pub struct NewRun<'a> {
    pub trigger: &'a str,
    pub config: &'a serde_json::Value,
    pub library_fingerprint: &'a str,
    pub skills: usize,
    pub iterations: usize,
}

pub(super) type Row = (
    i64,
    String,
    String,
    String,
    String,
    i64,
    i64,
    i64,
    Option<String>,
    String,
    Option<String>,
    Option<String>,
    String,
    Option<String>,
);

pub(super) const SELECT: &str =
    "SELECT id, status, trigger, config, library_fingerprint, skills, iteration, iterations,
        losses, curve, model_version, error, created_at, finished_at
    FROM training_runs";

fn parse_json(text: &str) -> Result<serde_json::Value, StoreError> {
    serde_json::from_str(text).map_err(|e| StoreError::corrupt("training_runs", e))
}

pub(super) fn record(row: Row) -> Result<RunRecord, StoreError> {
    let (
        id,
        status,
        trigger,
        config,
        fp,
        skills,
        iteration,
        iterations,
        losses,
        curve,
        model_version,
        error,
        created_at,
        finished_at,
    ) = row;
    Ok(RunRecord {
        id,
        status: RunStatus::parse(&status)?,
        trigger,
        config: parse_json(&config)?,
        library_fingerprint: fp,
        skills: skills as usize,
        iteration: iteration as usize,
        iterations: iterations as usize,
        losses: losses.as_deref().map(parse_json).transpose()?,
        curve: parse_json(&curve)?,
        model_version,
        error,
        created_at,
        finished_at,
    })
}

/// Inserts a `running` run and returns its id.
pub async fn insert(conn: &mut Conn, run: &NewRun<'_>) -> Result<i64, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::runs::insert(c, run).await;
    }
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

/// Records the progress of a running run.
pub async fn progress(
    conn: &mut Conn,
    id: i64,
    iteration: usize,
    losses: &serde_json::Value,
    curve: &serde_json::Value,
) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::runs::progress(c, id, iteration, losses, curve).await;
    }
    sqlx::query("UPDATE training_runs SET iteration = ?2, losses = ?3, curve = ?4 WHERE id = ?1 AND status = 'running'")
        .bind(id)
        .bind(iteration as i64)
        .bind(losses.to_string())
        .bind(curve.to_string())
        .execute(conn)
        .await?;
    Ok(())
}

/// Marks a run succeeded with the version it produced.
pub async fn succeed(conn: &mut Conn, id: i64, model_version: &str) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::runs::succeed(c, id, model_version).await;
    }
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

/// Marks a run failed with the reason.
pub async fn fail(conn: &mut Conn, id: i64, error: &str) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::runs::fail(c, id, error).await;
    }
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

/// Fails every run still marked running (the process that ran it is gone); returns how many.
pub async fn fail_unfinished(conn: &mut Conn, reason: &str) -> Result<u64, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::runs::fail_unfinished(c, reason).await;
    }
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

pub async fn get(conn: &mut Conn, id: i64) -> Result<Option<RunRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::runs::get(c, id).await;
    }
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE id = ?1"))
        .bind(id)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

/// One page of runs, newest first, and the number of all runs.
pub async fn list(
    conn: &mut Conn,
    limit: usize,
    offset: usize,
) -> Result<(Vec<RunRecord>, usize), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::runs::list(c, limit, offset).await;
    }
    let (total,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM training_runs")
        .fetch_one(&mut *conn)
        .await?;
    let rows: Vec<Row> = sqlx::query_as(&format!("{SELECT} ORDER BY id DESC LIMIT ?1 OFFSET ?2"))
        .bind(limit as i64)
        .bind(offset as i64)
        .fetch_all(conn)
        .await?;
    Ok((
        rows.into_iter().map(record).collect::<Result<_, _>>()?,
        total as usize,
    ))
}
