//! The `skills` columns (with the task's family and the weights' size) and their record, and the
//! listing queries, which bind the same values in both dialects.

use sqlx::{Database, Encode, QueryBuilder, Type};

use crate::error::StoreError;
use crate::records::skills::{SkillFilter, SkillRecord, SkillStatus, WeightsRef};
use crate::rows::json;

pub type Row = (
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

pub const SELECT: &str = "SELECT s.name, s.environment, s.task, t.family, s.obs_dim, s.act_dim, s.weights_sha256, w.size,
        s.metrics, s.curve IS NOT NULL, s.provenance, s.status, s.created_at, s.retired_at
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
        metrics: metrics.map(|m| json("skills", &m)).transpose()?,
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
