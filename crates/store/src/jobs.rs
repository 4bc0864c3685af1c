//! Refine jobs (SPEC §6): queued by a refine decision, held by a worker through a lease that
//! heartbeats extend, finished `succeeded` with the new skill, `failed` with the reason or
//! `cancelled`. Lease times are UTC RFC 3339 text from SQLite's clock, compared as strings.

use serde::Serialize;

use super::{Conn, StoreError};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl JobStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
        }
    }

    pub fn parse(s: &str) -> Option<JobStatus> {
        Some(match s {
            "queued" => JobStatus::Queued,
            "running" => JobStatus::Running,
            "succeeded" => JobStatus::Succeeded,
            "failed" => JobStatus::Failed,
            "cancelled" => JobStatus::Cancelled,
            _ => return None,
        })
    }

    /// Queued or running: the job can still produce a skill.
    pub fn is_open(self) -> bool {
        matches!(self, JobStatus::Queued | JobStatus::Running)
    }
}

/// A stored job. `progress` is what the worker last reported (`null` before its first heartbeat).
#[derive(Clone, Debug, PartialEq)]
pub struct JobRecord {
    pub id: i64,
    pub status: JobStatus,
    pub base_skill: String,
    pub family: String,
    pub environment: Vec<f64>,
    pub task: Vec<f64>,
    pub episodes: usize,
    pub attempts: u32,
    pub lease_owner: Option<String>,
    /// The secret of the current (or, once finished, the last) lease.
    pub lease_token: Option<String>,
    pub lease_expires_at: Option<String>,
    pub progress: Option<serde_json::Value>,
    pub result_skill: Option<String>,
    pub error: Option<String>,
    pub created_at: String,
    pub updated_at: String,
}

/// A job to enqueue.
pub struct NewJob<'a> {
    pub base_skill: &'a str,
    pub family: &'a str,
    pub environment: &'a [f64],
    pub task: &'a [f64],
    pub dedupe_key: &'a str,
    pub episodes: usize,
    /// `None`: queued; `Some(reason)`: recorded as failed at once (the job cannot run).
    pub failed: Option<&'a str>,
    /// Who asked for it (`token <id>`, `address <ip>`), counted by the per-requester quota.
    pub requester: &'a str,
}

pub(super) type Row = (
    i64,
    String,
    String,
    String,
    String,
    String,
    i64,
    i64,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    String,
    String,
);

pub(super) const SELECT: &str =
    "SELECT id, status, base_skill, family, environment, task, episodes, attempts,
        lease_owner, lease_token, lease_expires_at, progress, result_skill, error, created_at,
        updated_at
    FROM jobs";

const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";

/// The jobs as they are now, without writing: a running job whose lease has run out reads as
/// [`expire_leases`] will leave it (queued again, or failed after `max_attempts` claims), so
/// reads never need the write lock.
fn effective(max_attempts: u32) -> String {
    let expired = format!("(status = 'running' AND lease_expires_at < {NOW})");
    let exhausted = format!("({expired} AND attempts >= {max_attempts})");
    format!(
        "(SELECT id,
            CASE WHEN {exhausted} THEN 'failed' WHEN {expired} THEN 'queued' ELSE status END
                AS status,
            base_skill, family, environment, task, dedupe_key, episodes, attempts,
            CASE WHEN {expired} THEN NULL ELSE lease_owner END AS lease_owner,
            CASE WHEN {expired} AND NOT {exhausted} THEN NULL ELSE lease_token END AS lease_token,
            CASE WHEN {expired} THEN NULL ELSE lease_expires_at END AS lease_expires_at,
            progress, result_skill,
            CASE WHEN {exhausted} THEN 'the lease expired on each of ' || attempts || ' attempts'
                ELSE error END AS error,
            created_at,
            CASE WHEN {expired} THEN lease_expires_at ELSE updated_at END AS updated_at
        FROM jobs)"
    )
}

/// [`SELECT`] over the effective rows of [`effective`].
fn select_effective(max_attempts: u32) -> String {
    format!(
        "SELECT id, status, base_skill, family, environment, task, episodes, attempts,
            lease_owner, lease_token, lease_expires_at, progress, result_skill, error, created_at,
            updated_at
        FROM {} AS j",
        effective(max_attempts)
    )
}

fn parse<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, StoreError> {
    serde_json::from_str(text).map_err(|e| StoreError::corrupt("jobs", e))
}

pub(super) fn record(row: Row) -> Result<JobRecord, StoreError> {
    let (
        id,
        status,
        base_skill,
        family,
        environment,
        task,
        episodes,
        attempts,
        lease_owner,
        lease_token,
        lease_expires_at,
        progress,
        result_skill,
        error,
        created_at,
        updated_at,
    ) = row;
    Ok(JobRecord {
        id,
        status: JobStatus::parse(&status)
            .ok_or_else(|| StoreError::corrupt("jobs", format!("unknown status `{status}`")))?,
        base_skill,
        family,
        environment: parse(&environment)?,
        task: parse(&task)?,
        episodes: episodes as usize,
        attempts: attempts as u32,
        lease_owner,
        lease_token,
        lease_expires_at,
        progress: progress.as_deref().map(parse).transpose()?,
        result_skill,
        error,
        created_at,
        updated_at,
    })
}

/// Inserts a job and returns its id.
pub async fn insert(conn: &mut Conn, job: &NewJob<'_>) -> Result<i64, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::insert(c, job).await;
    }
    let (status, error) = match job.failed {
        None => ("queued", None),
        Some(reason) => ("failed", Some(reason)),
    };
    let done = sqlx::query(
        "INSERT INTO jobs (status, base_skill, family, environment, task, dedupe_key, episodes, error,
             requester)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
    )
    .bind(status)
    .bind(job.base_skill)
    .bind(job.family)
    .bind(serde_json::to_string(job.environment).expect("numbers serialise"))
    .bind(serde_json::to_string(job.task).expect("numbers serialise"))
    .bind(job.dedupe_key)
    .bind(job.episodes as i64)
    .bind(error)
    .bind(job.requester)
    .execute(conn)
    .await?;
    Ok(done.last_insert_rowid())
}

/// The open job with `dedupe_key`, if any (as it is now: see [`effective`]).
pub async fn open_by_key(
    conn: &mut Conn,
    dedupe_key: &str,
    max_attempts: u32,
) -> Result<Option<JobRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::open_by_key(c, dedupe_key, max_attempts).await;
    }
    let row: Option<Row> = sqlx::query_as(&format!(
        "{} WHERE dedupe_key = ?1 AND status IN ('queued', 'running') ORDER BY id DESC LIMIT 1",
        select_effective(max_attempts)
    ))
    .bind(dedupe_key)
    .fetch_optional(conn)
    .await?;
    row.map(record).transpose()
}

/// The newest job with `dedupe_key` in any state.
pub async fn latest_by_key(
    conn: &mut Conn,
    dedupe_key: &str,
) -> Result<Option<JobRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::latest_by_key(c, dedupe_key).await;
    }
    let row: Option<Row> = sqlx::query_as(&format!(
        "{SELECT} WHERE dedupe_key = ?1 ORDER BY id DESC LIMIT 1"
    ))
    .bind(dedupe_key)
    .fetch_optional(conn)
    .await?;
    row.map(record).transpose()
}

/// The newest succeeded job with `dedupe_key` whose skill is still in the library.
pub async fn succeeded_by_key(
    conn: &mut Conn,
    dedupe_key: &str,
) -> Result<Option<JobRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::succeeded_by_key(c, dedupe_key).await;
    }
    let row: Option<Row> = sqlx::query_as(&format!(
        "{SELECT} WHERE dedupe_key = ?1 AND status = 'succeeded'
             AND result_skill IN (SELECT name FROM skills WHERE status = 'active')
         ORDER BY id DESC LIMIT 1"
    ))
    .bind(dedupe_key)
    .fetch_optional(conn)
    .await?;
    row.map(record).transpose()
}

/// Open jobs in all, and those asked for by `requester` (call after [`expire_leases`]).
pub async fn count_open(conn: &mut Conn, requester: &str) -> Result<(usize, usize), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::count_open(c, requester).await;
    }
    let (all, mine): (i64, i64) = sqlx::query_as(
        "SELECT COUNT(*), COALESCE(SUM(requester = ?1), 0) FROM jobs
         WHERE status IN ('queued', 'running')",
    )
    .bind(requester)
    .fetch_one(conn)
    .await?;
    Ok((all as usize, mine as usize))
}

/// Deletes finished jobs last changed more than `age_seconds` ago, except the succeeded job of
/// a skill still in the library (it records that the target has its refined skill). Returns
/// how many were deleted.
pub async fn prune_finished(conn: &mut Conn, age_seconds: f64) -> Result<u64, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::prune_finished(c, age_seconds).await;
    }
    let done = sqlx::query(
        "DELETE FROM jobs
         WHERE status IN ('succeeded', 'failed', 'cancelled')
           AND updated_at < strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '-' || ?1 || ' seconds')
           AND NOT (status = 'succeeded'
                    AND result_skill IN (SELECT name FROM skills WHERE status = 'active'))",
    )
    .bind(age_seconds)
    .execute(conn)
    .await?;
    Ok(done.rows_affected())
}

/// Job `id` as stored (inside a write transaction, after [`expire_leases`]).
pub async fn get(conn: &mut Conn, id: i64) -> Result<Option<JobRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::get(c, id).await;
    }
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE id = ?1"))
        .bind(id)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

/// Job `id` as it is now (see [`effective`]), without writing.
pub async fn get_effective(
    conn: &mut Conn,
    id: i64,
    max_attempts: u32,
) -> Result<Option<JobRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::get_effective(c, id, max_attempts).await;
    }
    let row: Option<Row> =
        sqlx::query_as(&format!("{} WHERE id = ?1", select_effective(max_attempts)))
            .bind(id)
            .fetch_optional(conn)
            .await?;
    row.map(record).transpose()
}

/// One page of jobs (optionally of one status) as they are now, newest first, and the number
/// matching; nothing is written.
pub async fn list(
    conn: &mut Conn,
    status: Option<JobStatus>,
    limit: usize,
    offset: usize,
    max_attempts: u32,
) -> Result<(Vec<JobRecord>, usize), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::list(c, status, limit, offset, max_attempts).await;
    }
    let status = status.map(JobStatus::as_str);
    let (total,): (i64,) = sqlx::query_as(&format!(
        "SELECT COUNT(*) FROM {} AS j WHERE ?1 IS NULL OR status = ?1",
        effective(max_attempts)
    ))
    .bind(status)
    .fetch_one(&mut *conn)
    .await?;
    let rows: Vec<Row> = sqlx::query_as(&format!(
        "{} WHERE ?1 IS NULL OR status = ?1 ORDER BY id DESC LIMIT ?2 OFFSET ?3",
        select_effective(max_attempts)
    ))
    .bind(status)
    .bind(limit as i64)
    .bind(offset as i64)
    .fetch_all(conn)
    .await?;
    Ok((
        rows.into_iter().map(record).collect::<Result<_, _>>()?,
        total as usize,
    ))
}

/// Puts running jobs whose lease has expired back in the queue, or fails them once they have
/// been claimed `max_attempts` times. Returns how many jobs changed.
pub async fn expire_leases(conn: &mut Conn, max_attempts: u32) -> Result<u64, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::expire_leases(c, max_attempts).await;
    }
    let failed = sqlx::query(&format!(
        "UPDATE jobs SET status = 'failed', lease_owner = NULL, lease_expires_at = NULL,
             error = 'the lease expired on each of ' || attempts || ' attempts', updated_at = {NOW}
         WHERE status = 'running' AND lease_expires_at < {NOW} AND attempts >= ?1"
    ))
    .bind(max_attempts as i64)
    .execute(&mut *conn)
    .await?;
    let requeued = sqlx::query(&format!(
        "UPDATE jobs SET status = 'queued', lease_owner = NULL, lease_token = NULL,
             lease_expires_at = NULL, updated_at = {NOW}
         WHERE status = 'running' AND lease_expires_at < {NOW}"
    ))
    .execute(conn)
    .await?;
    Ok(failed.rows_affected() + requeued.rows_affected())
}

/// Leases the oldest queued job to `owner` for `lease_seconds` under `lease_token`.
pub async fn claim(
    conn: &mut Conn,
    owner: &str,
    lease_token: &str,
    lease_seconds: f64,
) -> Result<Option<JobRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::claim(c, owner, lease_token, lease_seconds).await;
    }
    let Some((id,)): Option<(i64,)> =
        sqlx::query_as("SELECT id FROM jobs WHERE status = 'queued' ORDER BY id LIMIT 1")
            .fetch_optional(&mut *conn)
            .await?
    else {
        return Ok(None);
    };
    sqlx::query(&format!(
        "UPDATE jobs SET status = 'running', attempts = attempts + 1, lease_owner = ?2,
             lease_token = ?3,
             lease_expires_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '+' || ?4 || ' seconds'),
             error = NULL, updated_at = {NOW}
         WHERE id = ?1"
    ))
    .bind(id)
    .bind(owner)
    .bind(lease_token)
    .bind(lease_seconds)
    .execute(&mut *conn)
    .await?;
    get(conn, id).await
}

/// Extends a running job's lease and records the worker's progress.
pub async fn heartbeat(
    conn: &mut Conn,
    id: i64,
    lease_seconds: f64,
    progress: &serde_json::Value,
) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::heartbeat(c, id, lease_seconds, progress).await;
    }
    sqlx::query(&format!(
        "UPDATE jobs SET progress = ?2,
             lease_expires_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '+' || ?3 || ' seconds'),
             updated_at = {NOW}
         WHERE id = ?1 AND status = 'running'"
    ))
    .bind(id)
    .bind(progress.to_string())
    .bind(lease_seconds)
    .execute(conn)
    .await?;
    Ok(())
}

/// Marks a running job succeeded with the skill it produced (the lease token stays, so the same
/// worker's repeated completion can be recognised).
pub async fn succeed(conn: &mut Conn, id: i64, skill: &str) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::succeed(c, id, skill).await;
    }
    sqlx::query(&format!(
        "UPDATE jobs SET status = 'succeeded', result_skill = ?2, lease_expires_at = NULL,
             updated_at = {NOW}
         WHERE id = ?1 AND status = 'running'"
    ))
    .bind(id)
    .bind(skill)
    .execute(conn)
    .await?;
    Ok(())
}

/// Marks an open job failed or cancelled with the reason.
pub async fn finish_unsuccessfully(
    conn: &mut Conn,
    id: i64,
    status: JobStatus,
    reason: &str,
) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::jobs::finish_unsuccessfully(c, id, status, reason).await;
    }
    debug_assert!(matches!(status, JobStatus::Failed | JobStatus::Cancelled));
    sqlx::query(&format!(
        "UPDATE jobs SET status = ?2, error = ?3, lease_expires_at = NULL, updated_at = {NOW}
         WHERE id = ?1 AND status IN ('queued', 'running')"
    ))
    .bind(id)
    .bind(status.as_str())
    .bind(reason)
    .execute(conn)
    .await?;
    Ok(())
}
