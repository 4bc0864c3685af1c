//! PostgreSQL queries of [`crate::tokens`].

use sqlx::PgConnection;

use crate::error::StoreError;
use crate::records::tokens::{Role, TokenRecord};
use crate::rows::tokens::{record, role, Row, LIST};

pub async fn insert(
    conn: &mut PgConnection,
    name: &str,
    role: Role,
    token_sha256: &str,
) -> Result<(), StoreError> {
    sqlx::query(
        "INSERT INTO api_tokens (name, role, token_sha256) VALUES ($1, $2, $3)
         ON CONFLICT (token_sha256) DO NOTHING",
    )
    .bind(name)
    .bind(role.as_str())
    .bind(token_sha256)
    .execute(conn)
    .await?;
    Ok(())
}

pub async fn role_of(
    conn: &mut PgConnection,
    token_sha256: &str,
) -> Result<Option<(i64, Role)>, StoreError> {
    let row: Option<(i64, String)> = sqlx::query_as(
        "SELECT id, role FROM api_tokens WHERE token_sha256 = $1 AND revoked_at IS NULL",
    )
    .bind(token_sha256)
    .fetch_optional(conn)
    .await?;
    row.map(|(id, r)| Ok((id, role(&r)?))).transpose()
}

pub async fn list(conn: &mut PgConnection) -> Result<Vec<TokenRecord>, StoreError> {
    let rows: Vec<Row> = sqlx::query_as(LIST).fetch_all(conn).await?;
    rows.into_iter().map(record).collect()
}

pub async fn revoke(conn: &mut PgConnection, id: i64) -> Result<Option<TokenRecord>, StoreError> {
    sqlx::query("UPDATE api_tokens SET revoked_at = sg_now() WHERE id = $1 AND revoked_at IS NULL")
        .bind(id)
        .execute(&mut *conn)
        .await?;
    Ok(list(conn).await?.into_iter().find(|t| t.id == id))
}

pub async fn any_with_role(conn: &mut PgConnection, role: Role) -> Result<bool, StoreError> {
    let (n,): (i64,) =
        sqlx::query_as("SELECT COUNT(*) FROM api_tokens WHERE role = $1 AND revoked_at IS NULL")
            .bind(role.as_str())
            .fetch_one(conn)
            .await?;
    Ok(n > 0)
}
