//! `POST /v1/act`: observations (one row per agent) plus either a query, answered first, or an
//! explicit decision → actions `a = Σ w_j a_j` of the decided skills' actors.

use axum::extract::State;
use axum::response::{IntoResponse, Response};
use axum::Json;
use skillgraph_graph::decision::Member;
use skillgraph_wire::act::{ActRequest, ActResponse};
use skillgraph_wire::query::MemberView;

use super::extract::{self, Authorized, JsonBody};
use super::problem::ApiError;
use super::query::{response, with_version};
use super::AppState;
use skillgraph_wire::problem::Problem;

/// Actions of a selected or blended decision for a batch of observations.
#[utoipa::path(
    post, path = "/v1/act", tag = "query",
    request_body = ActRequest,
    responses(
        (status = 200, description = "One action row per observation row", body = ActResponse),
        (status = 404, description = "A named skill does not exist or has no weights", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid observations, weights or query (the field is named)", body = Problem, content_type = "application/problem+json"),
        (status = 429, description = "Over the rate limit", body = Problem, content_type = "application/problem+json",
            headers(("retry-after" = u32, description = "Seconds to wait"))),
        (status = 503, description = "A query was sent and no graph model is active yet", body = Problem, content_type = "application/problem+json",
            headers(("retry-after" = u32, description = "Seconds to wait"))),
    ),
    security((), ("bearer" = []))
)]
pub async fn act(
    auth: Authorized<extract::Query>,
    State(state): State<AppState>,
    JsonBody(body): JsonBody<ActRequest>,
) -> Result<Response, ApiError> {
    let (members, field, answer) = match (body.query, body.decision) {
        (Some(query), None) => {
            let answer = state.service.query(query.into(), &auth.caller).await?;
            let members = answer.result.decision.skills.clone();
            (members, "query", Some(answer))
        }
        (None, Some(decision)) => {
            let members = decision.skills.into_iter().map(Member::from).collect();
            (members, "decision.skills", None)
        }
        _ => {
            return Err(ApiError::invalid(
                "decision",
                "send exactly one of `query` and `decision`",
            ))
        }
    };
    let actions = state
        .service
        .act(&body.observations, members, field)
        .await?;
    let version = answer.as_ref().map(|a| a.result.model_version.clone());
    let response = ActResponse {
        actions: actions.actions,
        skills: actions.members.into_iter().map(MemberView::from).collect(),
        obs_dim: actions.obs_dim,
        act_dim: actions.act_dim,
        query: answer.map(response),
    };
    Ok(match version {
        Some(v) => with_version(&v, response),
        None => Json(response).into_response(),
    })
}
