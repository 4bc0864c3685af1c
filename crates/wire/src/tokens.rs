//! `/v1/tokens`: the stored API tokens as the API shows them (names, roles, dates — never the
//! secrets).

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RoleView {
    Query,
    Operator,
    Worker,
}

/// A stored token.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct TokenView {
    pub id: i64,
    pub name: String,
    pub role: RoleView,
    pub created_at: String,
    /// When it was revoked; `null` while it is valid.
    pub revoked_at: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct TokenList {
    pub items: Vec<TokenView>,
}
