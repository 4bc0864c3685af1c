//! Skill rows and their content-addressed weights. A skill is inserted whole (classes, weights
//! blob and row in the caller's transaction) and retired, never deleted.

use serde::Serialize;
use sqlx::{QueryBuilder, Sqlite};

use super::{Conn, StoreError};

/// Lifecycle of a skill: active skills make up the library; retired ones stay for reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkillStatus {
    Active,
    Retired,
}

impl SkillStatus {
    pub(super) fn as_str(self) -> &'static str {
        match self {
            SkillStatus::Active => "active",
            SkillStatus::Retired => "retired",
        }
    }

    fn parse(s: &str) -> Result<SkillStatus, StoreError> {
        match s {
            "active" => Ok(SkillStatus::Active),
            "retired" => Ok(SkillStatus::Retired),
            other => Err(StoreError::corrupt(
                "skills",
                format!("unknown status `{other}`"),
            )),
        }
    }
}

/// A stored skill (without its weight bytes).
#[derive(Clone, Debug, PartialEq)]
pub struct SkillRecord {
    pub name: String,
    pub environment: String,
    pub task: String,
    pub family: String,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub weights: Option<WeightsRef>,
    pub metrics: Option<serde_json::Value>,
    pub has_curve: bool,
    pub provenance: Option<String>,
    pub status: SkillStatus,
    pub created_at: String,
    pub retired_at: Option<String>,
}

/// Where a skill's weights are: the SHA-256 of the safetensors bytes and their size.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightsRef {
    pub sha256: String,
    pub size: usize,
}

/// A skill to insert; its classes must exist.
pub struct NewSkill<'a> {
    pub name: &'a str,
    pub environment: &'a str,
    pub task: &'a str,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// (SHA-256, bytes) of already validated safetensors weights.
    pub weights: Option<(&'a str, &'a [u8])>,
    pub metrics: Option<&'a serde_json::Value>,
    pub curve: Option<&'a str>,
    pub provenance: Option<&'a str>,
}

/// Filters and paging of a skill listing; `None` filters match everything.
#[derive(Clone, Debug, Default)]
pub struct SkillFilter {
    pub status: Option<SkillStatus>,
    pub family: Option<String>,
    pub environment: Option<String>,
    pub task: Option<String>,
    pub has_weights: Option<bool>,
    pub limit: usize,
    pub offset: usize,
}

pub(super) type Row = (
    String,
    String,
    String,
    String,
    i64,
    i64,
    Option<String>,
    Option<i64>,
    Option<String>,
    bool,
    Option<String>,
    String,
    String,
    Option<String>,
);

pub(super) const SELECT: &str = "SELECT s.name, s.environment, s.task, t.family, s.obs_dim, s.act_dim, s.weights_sha256, w.size,
        s.metrics, s.curve IS NOT NULL, s.provenance, s.status, s.created_at, s.retired_at
    FROM skills s
    JOIN task_classes t ON t.name = s.task
    LEFT JOIN weights w ON w.sha256 = s.weights_sha256";

pub(super) fn record(row: Row) -> Result<SkillRecord, StoreError> {
    let (
        name,
        environment,
        task,
        family,
        obs_dim,
        act_dim,
        sha,
        size,
        metrics,
        has_curve,
        provenance,
        status,
        created_at,
        retired_at,
    ) = row;
    let weights = match (sha, size) {
        (Some(sha256), Some(size)) => Some(WeightsRef {
            sha256,
            size: size as usize,
        }),
        (None, _) => None,
        (Some(sha), None) => {
            return Err(StoreError::corrupt(
                "skills",
                format!("weights {sha} of `{name}` are missing"),
            ))
        }
    };
    Ok(SkillRecord {
        metrics: metrics
            .map(|m| serde_json::from_str(&m))
            .transpose()
            .map_err(|e| StoreError::corrupt("skills", e))?,
        status: SkillStatus::parse(&status)?,
        name,
        environment,
        task,
        family,
        obs_dim: obs_dim as usize,
        act_dim: act_dim as usize,
        weights,
        has_curve,
        provenance,
        created_at,
        retired_at,
    })
}

/// Stores a weights blob (once per content) and inserts the skill row.
pub async fn insert(conn: &mut Conn, skill: &NewSkill<'_>) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::skills::insert(c, skill).await;
    }
    if let Some((sha, bytes)) = skill.weights {
        sqlx::query("INSERT INTO weights (sha256, size, bytes) VALUES (?1, ?2, ?3) ON CONFLICT (sha256) DO NOTHING")
            .bind(sha)
            .bind(bytes.len() as i64)
            .bind(bytes)
            .execute(&mut *conn)
            .await?;
    }
    sqlx::query(
        "INSERT INTO skills (name, environment, task, obs_dim, act_dim, weights_sha256, metrics, curve, provenance)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
    )
    .bind(skill.name)
    .bind(skill.environment)
    .bind(skill.task)
    .bind(skill.obs_dim as i64)
    .bind(skill.act_dim as i64)
    .bind(skill.weights.map(|(sha, _)| sha))
    .bind(skill.metrics.map(|m| m.to_string()))
    .bind(skill.curve)
    .bind(skill.provenance)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn get(conn: &mut Conn, name: &str) -> Result<Option<SkillRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::skills::get(c, name).await;
    }
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE s.name = ?1"))
        .bind(name)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

fn push_filters(q: &mut QueryBuilder<'_, Sqlite>, f: &SkillFilter) {
    q.push(" WHERE 1 = 1");
    if let Some(status) = f.status {
        q.push(" AND s.status = ").push_bind(status.as_str());
    }
    if let Some(family) = &f.family {
        q.push(" AND t.family = ").push_bind(family.clone());
    }
    if let Some(env) = &f.environment {
        q.push(" AND s.environment = ").push_bind(env.clone());
    }
    if let Some(task) = &f.task {
        q.push(" AND s.task = ").push_bind(task.clone());
    }
    match f.has_weights {
        Some(true) => q.push(" AND s.weights_sha256 IS NOT NULL"),
        Some(false) => q.push(" AND s.weights_sha256 IS NULL"),
        None => q,
    };
}

/// One page of skills matching `filter`, in insertion order, and the number of all matches.
pub async fn list(
    conn: &mut Conn,
    filter: &SkillFilter,
) -> Result<(Vec<SkillRecord>, usize), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::skills::list(c, filter).await;
    }
    let mut count =
        QueryBuilder::new("SELECT COUNT(*) FROM skills s JOIN task_classes t ON t.name = s.task");
    push_filters(&mut count, filter);
    let (total,): (i64,) = count.build_query_as().fetch_one(&mut *conn).await?;
    let mut page = QueryBuilder::new(SELECT);
    push_filters(&mut page, filter);
    page.push(" ORDER BY s.id LIMIT ")
        .push_bind(filter.limit as i64);
    page.push(" OFFSET ").push_bind(filter.offset as i64);
    let rows: Vec<Row> = page.build_query_as().fetch_all(conn).await?;
    Ok((
        rows.into_iter().map(record).collect::<Result<_, _>>()?,
        total as usize,
    ))
}

/// Marks an active skill retired; `false` when it was not active.
pub async fn retire(conn: &mut Conn, name: &str) -> Result<bool, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::skills::retire(c, name).await;
    }
    let done = sqlx::query(
        "UPDATE skills SET status = 'retired', retired_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
         WHERE name = ?1 AND status = 'active'",
    )
    .bind(name)
    .execute(conn)
    .await?;
    Ok(done.rows_affected() == 1)
}

/// Number of active skills.
pub async fn count_active(conn: &mut Conn) -> Result<usize, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::skills::count_active(c).await;
    }
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM skills WHERE status = 'active'")
        .fetch_one(conn)
        .await?;
    Ok(n as usize)
}

/// The safetensors bytes of a skill's weights.
pub async fn weights(conn: &mut Conn, sha256: &str) -> Result<Option<Vec<u8>>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::skills::weights(c, sha256).await;
    }
    let row: Option<(Vec<u8>,)> = sqlx::query_as("SELECT bytes FROM weights WHERE sha256 = ?1")
        .bind(sha256)
        .fetch_optional(conn)
        .await?;
    Ok(row.map(|(b,)| b))
}

/// The training reward curve (CSV) of a skill.
pub async fn curve(conn: &mut Conn, name: &str) -> Result<Option<String>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::skills::curve(c, name).await;
    }
    let row: Option<(Option<String>,)> = sqlx::query_as("SELECT curve FROM skills WHERE name = ?1")
        .bind(name)
        .fetch_optional(conn)
        .await?;
    Ok(row.and_then(|(c,)| c))
}
