//! API tokens as the service knows them: a name and a role (the token itself is never stored).

use serde::{Deserialize, Serialize};

/// What a token may do (docs/service.md): robot teams query, operators change the library and the graph,
/// workers run refine jobs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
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

/// A stored token as listed (never the token itself, nor its hash).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TokenRecord {
    pub id: i64,
    pub name: String,
    pub role: Role,
    pub created_at: String,
    pub revoked_at: Option<String>,
}
