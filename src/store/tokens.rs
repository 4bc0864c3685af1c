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
    sqlx::query("INSERT INTO api_tokens (name, role, token_sha256) VALUES (?1, ?2, ?3)")
        .bind(name)
        .bind(role.as_str())
        .bind(token_sha256)
        .execute(conn)
        .await?;
    Ok(())
}

/// The role of the token with this hash.
pub async fn role_of(conn: &mut Conn, token_sha256: &str) -> Result<Option<Role>, StoreError> {
    let row: Option<(String,)> =
        sqlx::query_as("SELECT role FROM api_tokens WHERE token_sha256 = ?1")
            .bind(token_sha256)
            .fetch_optional(conn)
            .await?;
    row.map(|(r,)| {
        Role::parse(&r)
            .ok_or_else(|| StoreError::corrupt("api_tokens", format!("unknown role `{r}`")))
    })
    .transpose()
}

/// Whether any token has this role.
pub async fn any_with_role(conn: &mut Conn, role: Role) -> Result<bool, StoreError> {
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM api_tokens WHERE role = ?1")
        .bind(role.as_str())
        .fetch_one(conn)
        .await?;
    Ok(n > 0)
}
