//! The `skills` columns (with the task's family and the weights' size) and their record, and the
//! listing queries, which bind the same values in both dialects.

use sqlx::{Database, Encode, QueryBuilder, Type};

use crate::error::StoreError;
use crate::records::skills::{SkillAdmission, SkillFilter, SkillRecord, SkillStatus, WeightsRef};
use crate::rows::json;

/// One `skills` row of [`SELECT`].
#[derive(sqlx::FromRow)]
pub struct Row {
    name: String,
    environment: String,
    task: String,
    family: String,
    obs_dim: i64,
    act_dim: i64,
    weights_sha256: Option<String>,
    weights_size: Option<i64>,
    metrics: Option<String>,
    has_curve: bool,
    provenance: Option<String>,
    status: String,
    admission: String,
    qualification: Option<String>,
    forced_by: Option<String>,
    created_at: String,
    retired_at: Option<String>,
}

pub const SELECT: &str = "SELECT s.name, s.environment, s.task, t.family, s.obs_dim, s.act_dim,
        s.weights_sha256, w.size AS weights_size, s.metrics, s.curve IS NOT NULL AS has_curve, s.provenance, s.status, s.admission, s.qualification,
        s.forced_by, s.created_at, s.retired_at
    FROM skills s
    JOIN task_classes t ON t.name = s.task
    LEFT JOIN weights w ON w.sha256 = s.weights_sha256";

/// The number of skills matching `filter`.
pub fn count_query<'a, DB>(filter: &SkillFilter) -> QueryBuilder<'a, DB>
where
    DB: Database,
    &'a str: Encode<'a, DB> + Type<DB>,
    String: Encode<'a, DB> + Type<DB>,
{
    let mut q =
        QueryBuilder::new("SELECT COUNT(*) FROM skills s JOIN task_classes t ON t.name = s.task");
    push_filters(&mut q, filter);
    q
}

/// One page of [`Row`]s matching `filter`, in insertion order.
pub fn page_query<'a, DB>(filter: &SkillFilter) -> QueryBuilder<'a, DB>
where
    DB: Database,
    &'a str: Encode<'a, DB> + Type<DB>,
    String: Encode<'a, DB> + Type<DB>,
    i64: Encode<'a, DB> + Type<DB>,
{
    let mut q = QueryBuilder::new(SELECT);
    push_filters(&mut q, filter);
    q.push(" ORDER BY s.id LIMIT ")
        .push_bind(filter.limit as i64);
    q.push(" OFFSET ").push_bind(filter.offset as i64);
    q
}

fn push_filters<'a, DB>(q: &mut QueryBuilder<'a, DB>, f: &SkillFilter)
where
    DB: Database,
    &'a str: Encode<'a, DB> + Type<DB>,
    String: Encode<'a, DB> + Type<DB>,
{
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

pub fn record(row: Row) -> Result<SkillRecord, StoreError> {
    let Row {
        name,
        environment,
        task,
        family,
        obs_dim,
        act_dim,
        weights_sha256: sha,
        weights_size: size,
        metrics,
        has_curve,
        provenance,
        status,
        admission,
        qualification,
        forced_by,
        created_at,
        retired_at,
    } = row;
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
        metrics: metrics.map(|m| json("skills", &m)).transpose()?,
        status: SkillStatus::parse(&status)?,
        admission: SkillAdmission::parse(&admission)?,
        qualification: qualification.map(|q| json("skills", &q)).transpose()?,
        forced_by,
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
