//! `/v1/tokens`: the stored API tokens (names, roles, dates — never the secrets) and their
//! revocation, for operators. A revoked token is refused from its next request on.

use axum::extract::{Path, State};
use axum::Json;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::extract::{Authorized, Operate};
use super::problem::{ApiError, Problem};
use super::AppState;
use skillgraph_store::tokens::{Role, TokenRecord};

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

impl From<TokenRecord> for TokenView {
    fn from(t: TokenRecord) -> Self {
        let TokenRecord {
            id,
            name,
            role,
            created_at,
            revoked_at,
        } = t;
        TokenView {
            id,
            name,
            role: match role {
                Role::Query => RoleView::Query,
                Role::Operator => RoleView::Operator,
                Role::Worker => RoleView::Worker,
            },
            created_at,
            revoked_at,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct TokenList {
    pub items: Vec<TokenView>,
}

/// Every stored token, oldest first.
#[utoipa::path(
    get, path = "/v1/tokens", tag = "tokens",
    responses((status = 200, description = "The tokens", body = TokenList)),
    security(("bearer" = []))
)]
pub async fn list(
    _: Authorized<Operate>,
    State(state): State<AppState>,
) -> Result<Json<TokenList>, ApiError> {
    let items = state.service.tokens().await?;
    Ok(Json(TokenList {
        items: items.into_iter().map(TokenView::from).collect(),
    }))
}

/// Revokes a token: its next request is refused with 401. Idempotent.
#[utoipa::path(
    post, path = "/v1/tokens/{id}/revoke", tag = "tokens",
    params(("id" = i64, Path, description = "Token id")),
    responses(
        (status = 200, description = "The revoked token", body = TokenView),
        (status = 404, description = "No such token", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn revoke(
    _: Authorized<Operate>,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<TokenView>, ApiError> {
    let id: i64 = id.parse().map_err(|_| ApiError::NotFound {
        slug: "not-found",
        field: Some("id".into()),
        detail: format!("token `{id}` not found"),
    })?;
    Ok(Json(state.service.revoke_token(id).await?.into()))
}
