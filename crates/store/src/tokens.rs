//! API tokens: only the SHA-256 of a token is stored, with its role.

use serde::Serialize;

use super::{Conn, StoreError};

/// What a token may do (SPEC §5): robot teams query, operators change the library and the graph,
/// workers run refine jobs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    Query,
    Operator,
    Worker,
}

impl Role {
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Query => "query",
            Role::Operator => "operator",
            Role::Worker => "worker",
        }
    }

    /// Parses `query`, `operator` or `worker`.
    pub fn parse(s: &str) -> Option<Role> {
        match s {
            "query" => Some(Role::Query),
            "operator" => Some(Role::Operator),
            "worker" => Some(Role::Worker),
            _ => None,
        }
    }
}

pub async fn insert(
    conn: &mut Conn,
    name: &str,
    role: Role,
    token_sha256: &str,
) -> Result<(), StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::tokens::insert(c, name, role, token_sha256).await;
    }
    // A hash stored already (a configured token, possibly revoked) stays as it is.
    sqlx::query(
        "INSERT INTO api_tokens (name, role, token_sha256) VALUES (?1, ?2, ?3)
         ON CONFLICT (token_sha256) DO NOTHING",
    )
    .bind(name)
    .bind(role.as_str())
    .bind(token_sha256)
    .execute(conn)
    .await?;
    Ok(())
}

pub(super) fn role(text: &str) -> Result<Role, StoreError> {
    Role::parse(text)
        .ok_or_else(|| StoreError::corrupt("api_tokens", format!("unknown role `{text}`")))
}

/// The id and role of the unrevoked token with this hash.
pub async fn role_of(
    conn: &mut Conn,
    token_sha256: &str,
) -> Result<Option<(i64, Role)>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::tokens::role_of(c, token_sha256).await;
    }
    let row: Option<(i64, String)> = sqlx::query_as(
        "SELECT id, role FROM api_tokens WHERE token_sha256 = ?1 AND revoked_at IS NULL",
    )
    .bind(token_sha256)
    .fetch_optional(conn)
    .await?;
    row.map(|(id, r)| Ok((id, role(&r)?))).transpose()
}

/// A stored token as listed (never the token itself, nor its hash).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TokenRecord {
    pub id: i64,
    pub name: String,
    pub role: Role,
    pub created_at: String,
    pub revoked_at: Option<String>,
}

/// Every token, oldest first.
pub async fn list(conn: &mut Conn) -> Result<Vec<TokenRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::tokens::list(c).await;
    }
    let rows: Vec<(i64, String, String, String, Option<String>)> =
        sqlx::query_as("SELECT id, name, role, created_at, revoked_at FROM api_tokens ORDER BY id")
            .fetch_all(conn)
            .await?;
    rows.into_iter()
        .map(|(id, name, r, created_at, revoked_at)| {
            Ok(TokenRecord {
                id,
                name,
                role: role(&r)?,
                created_at,
                revoked_at,
            })
        })
        .collect()
}

/// Revokes token `id`; `None` when there is no such token. Revoking twice keeps the first time.
pub async fn revoke(conn: &mut Conn, id: i64) -> Result<Option<TokenRecord>, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::tokens::revoke(c, id).await;
    }
    sqlx::query(
        "UPDATE api_tokens SET revoked_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
         WHERE id = ?1 AND revoked_at IS NULL",
    )
    .bind(id)
    .execute(&mut *conn)
    .await?;
    Ok(list(conn).await?.into_iter().find(|t| t.id == id))
}

/// Whether any token has this role.
pub async fn any_with_role(conn: &mut Conn, role: Role) -> Result<bool, StoreError> {
    if let Some(c) = conn.pg() {
        return super::postgres::tokens::any_with_role(c, role).await;
    }
    let (n,): (i64,) =
        sqlx::query_as("SELECT COUNT(*) FROM api_tokens WHERE role = ?1 AND revoked_at IS NULL")
            .bind(role.as_str())
            .fetch_one(conn)
            .await?;
    Ok(n > 0)
}
