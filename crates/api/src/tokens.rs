//! `/v1/tokens`: the stored API tokens (names, roles, dates — never the secrets) and their
//! revocation, for operators. A revoked token is refused from its next request on.

use axum::extract::{Path, State};
use axum::Json;

use super::extract::{Authorized, Operate};
use super::problem::ApiError;
use super::AppState;
use skillgraph_store::tokens::{Role, TokenRecord};
use skillgraph_wire::problem::Problem;
use skillgraph_wire::tokens::{RoleView, TokenList, TokenView};

/// A stored token as the wire shows it.
fn token_view(t: TokenRecord) -> TokenView {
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
        items: items.into_iter().map(token_view).collect(),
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
    Ok(Json(token_view(state.service.revoke_token(id).await?)))
}
