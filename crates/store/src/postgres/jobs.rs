//! PostgreSQL twins of [`crate::jobs`]. A claim takes the oldest queued job that no other
//! transaction holds (`FOR UPDATE SKIP LOCKED`), so replicas and workers never claim one job twice
//! nor wait for each other's claims. Lease times come from the database's clock (`sg_now()`).

use sqlx::PgConnection;

use crate::jobs::{record, JobRecord, JobStatus, NewJob, Row, SELECT};
use crate::StoreError;

pub async fn insert(conn: &mut PgConnection, job: &NewJob<'_>) -> Result<i64, StoreError> {
    let (status, error) = match job.failed {
        None => ("queued", None),
        Some(reason) => ("failed", Some(reason)),
    };
    let (id,): (i64,) = sqlx::query_as(
        "INSERT INTO jobs (status, base_skill, family, environment, task, dedupe_key, episodes, error,
             requester)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9) RETURNING id",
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
    .fetch_one(conn)
    .await?;
    Ok(id)
}

/// The jobs as they are now (see `crate::jobs`): an expired lease reads as the next
/// expiry will leave it, without writing.
fn effective(max_attempts: u32) -> String {
    let expired = "(status = 'running' AND lease_expires_at < sg_now())";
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

fn select_effective(max_attempts: u32) -> String {
    format!(
        "SELECT id, status, base_skill, family, environment, task, episodes, attempts,
            lease_owner, lease_token, lease_expires_at, progress, result_skill, error, created_at,
            updated_at
        FROM {} AS j",
        effective(max_attempts)
    )
}

pub async fn open_by_key(
    conn: &mut PgConnection,
    dedupe_key: &str,
    max_attempts: u32,
) -> Result<Option<JobRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!(
        "{} WHERE dedupe_key = $1 AND status IN ('queued', 'running') ORDER BY id DESC LIMIT 1",
        select_effective(max_attempts)
    ))
    .bind(dedupe_key)
    .fetch_optional(conn)
    .await?;
    row.map(record).transpose()
}

pub async fn latest_by_key(
    conn: &mut PgConnection,
    dedupe_key: &str,
) -> Result<Option<JobRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!(
        "{SELECT} WHERE dedupe_key = $1 ORDER BY id DESC LIMIT 1"
    ))
    .bind(dedupe_key)
    .fetch_optional(conn)
    .await?;
    row.map(record).transpose()
}

pub async fn get(conn: &mut PgConnection, id: i64) -> Result<Option<JobRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE id = $1"))
        .bind(id)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

pub async fn succeeded_by_key(
    conn: &mut PgConnection,
    dedupe_key: &str,
) -> Result<Option<JobRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!(
        "{SELECT} WHERE dedupe_key = $1 AND status = 'succeeded'
             AND result_skill IN (SELECT name FROM skills WHERE status = 'active')
         ORDER BY id DESC LIMIT 1"
    ))
    .bind(dedupe_key)
    .fetch_optional(conn)
    .await?;
    row.map(record).transpose()
}

pub async fn count_open(
    conn: &mut PgConnection,
    requester: &str,
) -> Result<(usize, usize), StoreError> {
    let (all, mine): (i64, i64) = sqlx::query_as(
        "SELECT COUNT(*), COUNT(*) FILTER (WHERE requester = $1) FROM jobs
         WHERE status IN ('queued', 'running')",
    )
    .bind(requester)
    .fetch_one(conn)
    .await?;
    Ok((all as usize, mine as usize))
}

pub async fn prune_finished(conn: &mut PgConnection, age_seconds: f64) -> Result<u64, StoreError> {
    let done = sqlx::query(
        "DELETE FROM jobs
         WHERE status IN ('succeeded', 'failed', 'cancelled')
           AND updated_at < sg_now_plus(-$1)
           AND NOT (status = 'succeeded'
                    AND result_skill IN (SELECT name FROM skills WHERE status = 'active'))",
    )
    .bind(age_seconds)
    .execute(conn)
    .await?;
    Ok(done.rows_affected())
}

pub async fn get_effective(
    conn: &mut PgConnection,
    id: i64,
    max_attempts: u32,
) -> Result<Option<JobRecord>, StoreError> {
    let row: Option<Row> =
        sqlx::query_as(&format!("{} WHERE id = $1", select_effective(max_attempts)))
            .bind(id)
            .fetch_optional(conn)
            .await?;
    row.map(record).transpose()
}

pub async fn list(
    conn: &mut PgConnection,
    status: Option<JobStatus>,
    limit: usize,
    offset: usize,
    max_attempts: u32,
) -> Result<(Vec<JobRecord>, usize), StoreError> {
    let status = status.map(JobStatus::as_str);
    let (total,): (i64,) = sqlx::query_as(&format!(
        "SELECT COUNT(*) FROM {} AS j WHERE $1::text IS NULL OR status = $1",
        effective(max_attempts)
    ))
    .bind(status)
    .fetch_one(&mut *conn)
    .await?;
    let rows: Vec<Row> = sqlx::query_as(&format!(
        "{} WHERE $1::text IS NULL OR status = $1 ORDER BY id DESC LIMIT $2 OFFSET $3",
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

pub async fn expire_leases(conn: &mut PgConnection, max_attempts: u32) -> Result<u64, StoreError> {
    let failed = sqlx::query(
        "UPDATE jobs SET status = 'failed', lease_owner = NULL, lease_expires_at = NULL,
             error = 'the lease expired on each of ' || attempts || ' attempts',
             updated_at = sg_now()
         WHERE status = 'running' AND lease_expires_at < sg_now() AND attempts >= $1",
    )
    .bind(max_attempts as i64)
    .execute(&mut *conn)
    .await?;
    let requeued = sqlx::query(
        "UPDATE jobs SET status = 'queued', lease_owner = NULL, lease_token = NULL,
             lease_expires_at = NULL, updated_at = sg_now()
         WHERE status = 'running' AND lease_expires_at < sg_now()",
    )
    .execute(conn)
    .await?;
    Ok(failed.rows_affected() + requeued.rows_affected())
}

pub async fn claim(
    conn: &mut PgConnection,
    owner: &str,
    lease_token: &str,
    lease_seconds: f64,
) -> Result<Option<JobRecord>, StoreError> {
    let claimed: Option<(i64,)> = sqlx::query_as(
        "UPDATE jobs SET status = 'running', attempts = attempts + 1, lease_owner = $1,
             lease_token = $2, lease_expires_at = sg_now_plus($3), error = NULL,
             updated_at = sg_now()
         WHERE id = (SELECT id FROM jobs WHERE status = 'queued' ORDER BY id LIMIT 1
                     FOR UPDATE SKIP LOCKED)
         RETURNING id",
    )
    .bind(owner)
    .bind(lease_token)
    .bind(lease_seconds)
    .fetch_optional(&mut *conn)
    .await?;
    match claimed {
        Some((id,)) => get(conn, id).await,
        None => Ok(None),
    }
}

pub async fn heartbeat(
    conn: &mut PgConnection,
    id: i64,
    lease_seconds: f64,
    progress: &serde_json::Value,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE jobs SET progress = $2, lease_expires_at = sg_now_plus($3), updated_at = sg_now()
         WHERE id = $1 AND status = 'running'",
    )
    .bind(id)
    .bind(progress.to_string())
    .bind(lease_seconds)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn succeed(conn: &mut PgConnection, id: i64, skill: &str) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE jobs SET status = 'succeeded', result_skill = $2, lease_expires_at = NULL,
             updated_at = sg_now()
         WHERE id = $1 AND status = 'running'",
    )
    .bind(id)
    .bind(skill)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn finish_unsuccessfully(
    conn: &mut PgConnection,
    id: i64,
    status: JobStatus,
    reason: &str,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE jobs SET status = $2, error = $3, lease_expires_at = NULL, updated_at = sg_now()
         WHERE id = $1 AND status IN ('queued', 'running')",
    )
    .bind(id)
    .bind(status.as_str())
    .bind(reason)
    .execute(conn)
    .await?;
    Ok(())
}
