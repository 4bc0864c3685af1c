//! PostgreSQL queries of [`crate::jobs`]. A claim takes the oldest queued job that no other
//! transaction holds (`FOR UPDATE SKIP LOCKED`), so replicas and workers never claim one job twice
//! nor wait for each other's claims. Lease times come from the database's clock (`sg_now()`).

use sqlx::PgConnection;

use super::NOW;
use crate::error::StoreError;
use crate::records::jobs::{JobRecord, JobStatus, NewJob};
use crate::rows::jobs::{effective, record, select, select_effective, Row};
use crate::rows::{page, to_json};

pub async fn insert(conn: &mut PgConnection, job: &NewJob<'_>) -> Result<i64, StoreError> {
    let (status, error) = job.initial_state();
    let (id,): (i64,) = sqlx::query_as(
        "INSERT INTO jobs (status, base_skill, family, environment, task, dedupe_key, episodes, error,
             requester, kind)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10) RETURNING id",
    )
    .bind(status)
    .bind(job.base_skill)
    .bind(job.family)
    .bind(to_json(&job.environment))
    .bind(to_json(&job.task))
    .bind(job.dedupe_key)
    .bind(job.episodes as i64)
    .bind(error)
    .bind(job.requester)
    .bind(job.kind.as_str())
    .fetch_one(conn)
    .await?;
    Ok(id)
}

pub async fn open_by_key(
    conn: &mut PgConnection,
    dedupe_key: &str,
    max_attempts: u32,
) -> Result<Option<JobRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!(
        "{} WHERE dedupe_key = $1 AND status IN ('queued', 'running') ORDER BY id DESC LIMIT 1",
        select_effective(NOW, max_attempts)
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
        "{} WHERE dedupe_key = $1 ORDER BY id DESC LIMIT 1",
        select()
    ))
    .bind(dedupe_key)
    .fetch_optional(conn)
    .await?;
    row.map(record).transpose()
}

pub async fn get(conn: &mut PgConnection, id: i64) -> Result<Option<JobRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!("{} WHERE id = $1", select()))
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
        "{} WHERE dedupe_key = $1 AND status = 'succeeded'
             AND result_skill IN (SELECT name FROM skills WHERE status = 'active')
         ORDER BY id DESC LIMIT 1",
        select()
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
    let row: Option<Row> = sqlx::query_as(&format!(
        "{} WHERE id = $1",
        select_effective(NOW, max_attempts)
    ))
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
        effective(NOW, max_attempts)
    ))
    .bind(status)
    .fetch_one(&mut *conn)
    .await?;
    let rows: Vec<Row> = sqlx::query_as(&format!(
        "{} WHERE $1::text IS NULL OR status = $1 ORDER BY id DESC LIMIT $2 OFFSET $3",
        select_effective(NOW, max_attempts)
    ))
    .bind(status)
    .bind(limit as i64)
    .bind(offset as i64)
    .fetch_all(conn)
    .await?;
    page(rows, total, record)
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
