//! PostgreSQL twins of [`crate::skills`]. Weights stay content-addressed: one `weights`
//! row (bytea) per SHA-256, shared by every skill with those bytes.

use sqlx::{PgConnection, Postgres, QueryBuilder};

use crate::skills::{record, NewSkill, Row, SkillFilter, SkillRecord, SELECT};
use crate::StoreError;

pub async fn insert(conn: &mut PgConnection, skill: &NewSkill<'_>) -> Result<(), StoreError> {
    if let Some((sha, bytes)) = skill.weights {
        sqlx::query(
            "INSERT INTO weights (sha256, size, bytes) VALUES ($1, $2, $3)
             ON CONFLICT (sha256) DO NOTHING",
        )
        .bind(sha)
        .bind(bytes.len() as i64)
        .bind(bytes)
        .execute(&mut *conn)
        .await?;
    }
    sqlx::query(
        "INSERT INTO skills (name, environment, task, obs_dim, act_dim, weights_sha256, metrics,
             curve, provenance)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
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

pub async fn get(conn: &mut PgConnection, name: &str) -> Result<Option<SkillRecord>, StoreError> {
    let row: Option<Row> = sqlx::query_as(&format!("{SELECT} WHERE s.name = $1"))
        .bind(name)
        .fetch_optional(conn)
        .await?;
    row.map(record).transpose()
}

fn push_filters(q: &mut QueryBuilder<'_, Postgres>, f: &SkillFilter) {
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

pub async fn list(
    conn: &mut PgConnection,
    filter: &SkillFilter,
) -> Result<(Vec<SkillRecord>, usize), StoreError> {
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

pub async fn retire(conn: &mut PgConnection, name: &str) -> Result<bool, StoreError> {
    let done = sqlx::query(
        "UPDATE skills SET status = 'retired', retired_at = sg_now()
         WHERE name = $1 AND status = 'active'",
    )
    .bind(name)
    .execute(conn)
    .await?;
    Ok(done.rows_affected() == 1)
}

pub async fn count_active(conn: &mut PgConnection) -> Result<usize, StoreError> {
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM skills WHERE status = 'active'")
        .fetch_one(conn)
        .await?;
    Ok(n as usize)
}

pub async fn weights(conn: &mut PgConnection, sha256: &str) -> Result<Option<Vec<u8>>, StoreError> {
    let row: Option<(Vec<u8>,)> = sqlx::query_as("SELECT bytes FROM weights WHERE sha256 = $1")
        .bind(sha256)
        .fetch_optional(conn)
        .await?;
    Ok(row.map(|(b,)| b))
}

pub async fn curve(conn: &mut PgConnection, name: &str) -> Result<Option<String>, StoreError> {
    let row: Option<(Option<String>,)> = sqlx::query_as("SELECT curve FROM skills WHERE name = $1")
        .bind(name)
        .fetch_optional(conn)
        .await?;
    Ok(row.and_then(|(c,)| c))
}
