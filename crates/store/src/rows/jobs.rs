//! The `jobs` columns and their record. Both dialects read the same effective rows (an expired
//! lease reads as the next expiry will leave it); only the clock expression differs.

use crate::error::StoreError;
use crate::records::jobs::{JobKind, JobRecord, JobStatus};
use crate::rows::json;

/// One `jobs` row of [`select`] or [`select_effective`].
#[derive(sqlx::FromRow)]
pub struct Row {
    id: i64,
    kind: String,
    status: String,
    base_skill: String,
    family: String,
    environment: String,
    task: String,
    episodes: i64,
    attempts: i64,
    lease_owner: Option<String>,
    lease_token: Option<String>,
    lease_expires_at: Option<String>,
    progress: Option<String>,
    result_skill: Option<String>,
    error: Option<String>,
    created_at: String,
    updated_at: String,
}

const COLUMNS: &str = "id, kind, status, base_skill, family, environment, task, episodes, attempts,
        lease_owner, lease_token, lease_expires_at, progress, result_skill, error, created_at,
        updated_at";

/// The stored rows, as they are.
pub fn select() -> String {
    format!("SELECT {COLUMNS} FROM jobs")
}

/// The jobs as they are at `now` (the dialect's clock), without writing: a running job whose
/// lease has run out reads as the lease expiry will leave it (queued again, or failed after
/// `max_attempts` claims), so reads never need the write lock.
pub fn effective(now: &str, max_attempts: u32) -> String {
    let expired = format!("(status = 'running' AND lease_expires_at < {now})");
    let exhausted = format!("({expired} AND attempts >= {max_attempts})");
    format!(
        "(SELECT id, kind,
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

/// [`select`] over the effective rows of [`effective`].
pub fn select_effective(now: &str, max_attempts: u32) -> String {
    format!(
        "SELECT {COLUMNS} FROM {} AS j",
        effective(now, max_attempts)
    )
}

pub fn record(row: Row) -> Result<JobRecord, StoreError> {
    let Row {
        id,
        kind,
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
    } = row;
    Ok(JobRecord {
        id,
        kind: JobKind::parse(&kind)
            .ok_or_else(|| StoreError::corrupt("jobs", format!("unknown kind `{kind}`")))?,
        status: JobStatus::parse(&status)
            .ok_or_else(|| StoreError::corrupt("jobs", format!("unknown status `{status}`")))?,
        base_skill,
        family,
        environment: json("jobs", &environment)?,
        task: json("jobs", &task)?,
        episodes: episodes as usize,
        attempts: attempts as u32,
        lease_owner,
        lease_token,
        lease_expires_at,
        progress: progress.as_deref().map(|p| json("jobs", p)).transpose()?,
        result_skill,
        error,
        created_at,
        updated_at,
    })
}
