//! `POST /v1/query` and `/v1/query/batch`: the engine's query and answer as HTTP bodies (the
//! types are the wire's, `skillgraph_wire::query`).

use axum::extract::State;
use axum::http::HeaderValue;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;
use skillgraph_graph::Query;
use skillgraph_wire::query::{
    AtlasCellView, BatchRequest, BatchResponse, ExpectedView, JobRefView, QueryRequest,
    QueryResponse,
};

use super::extract::{self, Authorized, JsonBody};
use super::jobs::job_status;
use super::problem::ApiError;
use super::AppState;
use skillgraph_service::jobs::Answer;
use skillgraph_wire::problem::Problem;

/// Response header naming the model version that answered.
pub const MODEL_VERSION_HEADER: &str = "x-model-version";

/// The service's answer as the wire's response: the job as a reference to follow.
pub(super) fn response(answer: Answer) -> QueryResponse {
    let Answer {
        result,
        job,
        job_note,
        expected,
    } = answer;
    let job = job.map(|j| JobRefView {
        id: j.id,
        status: job_status(j.status),
        href: format!("/v1/jobs/{}", j.id),
        result_skill: j.result_skill,
    });
    let mut response = QueryResponse::new(result, job, job_note);
    response.expected = expected.map(|e| ExpectedView {
        metrics: serde_json::json!(e.metrics),
        cells: e
            .cells
            .into_iter()
            .map(|c| AtlasCellView {
                task: c.task,
                weight: c.weight,
            })
            .collect(),
        misses_bar: e.misses_bar,
    });
    response
}

pub(super) fn with_version(version: &str, body: impl Serialize) -> Response {
    let mut response = Json(body).into_response();
    if let Ok(v) = HeaderValue::from_str(version) {
        response.headers_mut().insert(MODEL_VERSION_HEADER, v);
    }
    response
}

/// Ranks the skills for an environment + task and decides select / blend / refine.
#[utoipa::path(
    post, path = "/v1/query", tag = "query",
    request_body = QueryRequest,
    responses(
        (status = 200, description = "Ranking and decision", body = QueryResponse,
            headers(("x-model-version" = String, description = "The model version that answered"))),
        (status = 422, description = "Invalid query (the field is named)", body = Problem, content_type = "application/problem+json"),
        (status = 429, description = "Over the rate limit", body = Problem, content_type = "application/problem+json",
            headers(("retry-after" = u32, description = "Seconds to wait"))),
        (status = 503, description = "No graph model is active yet", body = Problem, content_type = "application/problem+json",
            headers(("retry-after" = u32, description = "Seconds to wait"))),
    ),
    security((), ("bearer" = []))
)]
pub async fn query(
    auth: Authorized<extract::Query>,
    State(state): State<AppState>,
    JsonBody(body): JsonBody<QueryRequest>,
) -> Result<Response, ApiError> {
    let answer = state.service.query(body.into(), &auth.caller).await?;
    let version = answer.result.model_version.clone();
    Ok(with_version(&version, response(answer)))
}

/// Answers many queries with one model version (encoders run once for the whole batch).
#[utoipa::path(
    post, path = "/v1/query/batch", tag = "query",
    request_body = BatchRequest,
    responses(
        (status = 200, description = "One answer per query, in order", body = BatchResponse,
            headers(("x-model-version" = String, description = "The model version that answered"))),
        (status = 422, description = "A query is invalid (`queries[i].<field>`) or the batch is too large", body = Problem, content_type = "application/problem+json"),
        (status = 429, description = "Over the rate limit", body = Problem, content_type = "application/problem+json",
            headers(("retry-after" = u32, description = "Seconds to wait"))),
        (status = 503, description = "No graph model is active yet", body = Problem, content_type = "application/problem+json",
            headers(("retry-after" = u32, description = "Seconds to wait"))),
    ),
    security((), ("bearer" = []))
)]
pub async fn query_batch(
    auth: Authorized<extract::Query>,
    State(state): State<AppState>,
    JsonBody(body): JsonBody<BatchRequest>,
) -> Result<Response, ApiError> {
    let max = state.service.config().limits.batch_queries;
    if body.queries.is_empty() || body.queries.len() > max {
        return Err(ApiError::invalid(
            "queries",
            format!(
                "a batch holds 1 to {max} queries, got {}",
                body.queries.len()
            ),
        ));
    }
    let results = state
        .service
        .query_batch(
            body.queries.into_iter().map(Query::from).collect(),
            &auth.caller,
        )
        .await?;
    let model_version = results
        .first()
        .map(|r| r.result.model_version.clone())
        .unwrap_or_default();
    let results = results.into_iter().map(response).collect();
    Ok(with_version(
        &model_version.clone(),
        BatchResponse {
            model_version,
            results,
        },
    ))
}
