//! PostgreSQL queries of [`crate::atlas`].

use sqlx::PgConnection;

use crate::error::StoreError;
use crate::rows::json;

pub async fn grids(conn: &mut PgConnection) -> Result<Option<serde_json::Value>, StoreError> {
    let row: Option<(String,)> = sqlx::query_as("SELECT body FROM atlas_grids WHERE id = 1")
        .fetch_optional(conn)
        .await?;
    row.map(|(b,)| json("atlas_grids", &b)).transpose()
}

pub async fn set_grids(
    conn: &mut PgConnection,
    body: &serde_json::Value,
) -> Result<(), StoreError> {
    sqlx::query(
        "INSERT INTO atlas_grids (id, body) VALUES (1, $1)
         ON CONFLICT (id) DO UPDATE SET body = excluded.body",
    )
    .bind(body.to_string())
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn put_entry(
    conn: &mut PgConnection,
    skill: &str,
    key: &str,
    body: &serde_json::Value,
) -> Result<(), StoreError> {
    sqlx::query(
        "INSERT INTO atlas_entries (skill, key, body) VALUES ($1, $2, $3)
         ON CONFLICT (key) DO UPDATE SET body = excluded.body",
    )
    .bind(skill)
    .bind(key)
    .bind(body.to_string())
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn entries(conn: &mut PgConnection) -> Result<Vec<serde_json::Value>, StoreError> {
    let rows: Vec<(String,)> = sqlx::query_as("SELECT body FROM atlas_entries ORDER BY id")
        .fetch_all(conn)
        .await?;
    rows.iter().map(|(b,)| json("atlas_entries", b)).collect()
}
