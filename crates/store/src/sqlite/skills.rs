//! SQLite queries of [`crate::skills`]. Weights stay content-addressed: one `weights` row (blob)
//! per SHA-256, shared by every skill with those bytes.

use sqlx::{Sqlite, SqliteConnection};

use super::NOW;
use crate::error::StoreError;
use crate::records::skills::{NewSkill, SkillFilter, SkillRecord};
use crate::rows::page;
use crate::rows::skills::{count_query, page_query, record, Row, SELECT};

pub async fn insert(conn: &mut SqliteConnection, skill: &NewSkill<'_>) -> Result<(), StoreError> {
    if let Some((sha, bytes)) = skill.weights {
        sqlx::query(
            "INSERT INTO weights (sha256, size, bytes) VALUES (?1, ?2, ?3)
             ON CONFLICT (sha256) DO NOTHING",
        )
        .bind(sha)
        .bind(bytes.len() as i64)
        .bind(bytes)
        .execute(&mut *conn)
        .await?;
    }
    sqlx::query(&format!(
        "INSERT INTO skills (name, environment, task, obs_dim, act_dim, weights_sha256, metrics,
             curve, provenance, admission, forced_by)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10,
             ?11 || ' at ' || {NOW})"
    ))
    .bind(skill.name)
    .bind(skill.environment)
    .bind(skill.task)
    .bind(skill.obs_dim as i64)
    .bind(skill.act_dim as i64)
    .bind(skill.weights.map(|(sha, _)| sha))
    .bind(skill.metrics.map(|m| m.to_string()))
    .bind(skill.curve)
    .bind(skill.provenance)
    .bind(skill.admission.as_str())
    .bind(skill.forced_by)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn get(
    conn: &mut SqliteConnection,
    name: &str,
) -> Result<Option<SkillRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE s.name = ?1"))
        .bind(name)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

pub async fn list(
    conn: &mut SqliteConnection,
    filter: &SkillFilter,
) -> Result<(Vec<SkillRecord>, usize), StoreError> {
    let (total,): (i64,) = count_query::<Sqlite>(filter)
        .build_query_as()
        .fetch_one(&mut *conn)
        .await?;
    let rows: Vec<Row> = page_query::<Sqlite>(filter)
        .build_query_as()
        .fetch_all(conn)
        .await?;
    page(rows, total, record)
}

pub async fn retire(conn: &mut SqliteConnection, name: &str) -> Result<bool, StoreError> {
    let done = sqlx::query(
        "UPDATE skills SET status = 'retired', retired_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
         WHERE name = ?1 AND status = 'active'",
    )
    .bind(name)
    .execute(conn)
    .await?;
    Ok(done.rows_affected() == 1)
}

/// Records a skill's qualification; a pending skill that passed becomes admitted (a forced or
/// admitted one keeps its state, and the figures are kept either way).
pub async fn qualify(
    conn: &mut SqliteConnection,
    name: &str,
    qualification: &serde_json::Value,
    passed: bool,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE skills SET qualification = ?2,
             admission = CASE WHEN admission = 'pending' AND ?3 THEN 'admitted' ELSE admission END
         WHERE name = ?1",
    )
    .bind(name)
    .bind(qualification.to_string())
    .bind(passed)
    .execute(conn)
    .await?;
    Ok(())
}

/// Forces a pending skill into the library; `by` says who and when. Returns whether it was pending.
pub async fn force(conn: &mut SqliteConnection, name: &str, by: &str) -> Result<bool, StoreError> {
    let done = sqlx::query(&format!(
        "UPDATE skills SET admission = 'forced', forced_by = ?2 || ' at ' || {NOW}
         WHERE name = ?1 AND admission = 'pending'"
    ))
    .bind(name)
    .bind(by)
    .execute(conn)
    .await?;
    Ok(done.rows_affected() == 1)
}

/// Active skills the graph may answer (admitted or forced).
pub async fn count_active(conn: &mut SqliteConnection) -> Result<usize, StoreError> {
    let (n,): (i64,) = sqlx::query_as(
        "SELECT COUNT(*) FROM skills WHERE status = 'active' AND admission <> 'pending'",
    )
    .fetch_one(conn)
    .await?;
    Ok(n as usize)
}

pub async fn weights(
    conn: &mut SqliteConnection,
    sha256: &str,
) -> Result<Option<Vec<u8>>, StoreError> {
    let row: Option<(Vec<u8>,)> = sqlx::query_as("SELECT bytes FROM weights WHERE sha256 = ?1")
        .bind(sha256)
        .fetch_optional(conn)
        .await?;
    Ok(row.map(|(b,)| b))
}

pub async fn curve(conn: &mut SqliteConnection, name: &str) -> Result<Option<String>, StoreError> {
    let row: Option<(Option<String>,)> = sqlx::query_as("SELECT curve FROM skills WHERE name = ?1")
        .bind(name)
        .fetch_optional(conn)
        .await?;
    Ok(row.and_then(|(c,)| c))
}
