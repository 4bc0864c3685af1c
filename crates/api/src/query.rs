//! `POST /v1/query` and `/v1/query/batch`: the engine's query and answer as HTTP bodies. The
//! request and response types mirror `graph::Query` / `graph::QueryResult` field by field
//! (exhaustive conversions, so the compiler reports any drift).

use axum::extract::State;
use axum::http::HeaderValue;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use skillgraph_graph::decision::{Decision, Excluded, Member};
use skillgraph_graph::query::RankedSkill;
use skillgraph_graph::schema::FeatureInput;
use skillgraph_graph::{DecisionKind, Query, QueryResult};
use utoipa::ToSchema;

use super::extract::{self, Authorized, JsonBody};
use super::jobs::JobStatusView;
use super::problem::{ApiError, Problem};
use super::AppState;
use skillgraph_service::jobs::Answer;

/// Response header naming the model version that answered.
pub const MODEL_VERSION_HEADER: &str = "x-model-version";

/// An environment + task query (SPEC §3.5).
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3]}))]
pub struct QueryRequest {
    /// Environment features: `[boundary, length]` or by name.
    #[schema(schema_with = super::docs::features)]
    pub environment: FeatureInput,
    /// Task family, e.g. `flocking` or `adversarial`.
    pub family: String,
    /// Task features in the family's order (flocking: v_max, v_min, d_ref, r_perc) or by name.
    #[schema(schema_with = super::docs::features)]
    pub task: FeatureInput,
    /// Select above this score (default 0.95); 0 < alpha_low ≤ alpha_high < 1.
    #[serde(default)]
    pub alpha_high: Option<f64>,
    /// Refine at or below this score (default 0.85).
    #[serde(default)]
    pub alpha_low: Option<f64>,
    /// Most skills in a blend (default 2).
    #[serde(default)]
    #[schema(minimum = 1)]
    pub max_blend: Option<usize>,
    /// Refine instead of blending outside the members' class span (default true).
    #[serde(default)]
    pub span_guard: Option<bool>,
    /// Ranking rows to return (default 32).
    #[serde(default)]
    #[schema(minimum = 1)]
    pub top_k: Option<usize>,
}

impl From<QueryRequest> for Query {
    fn from(r: QueryRequest) -> Query {
        let QueryRequest {
            environment,
            family,
            task,
            alpha_high,
            alpha_low,
            max_blend,
            span_guard,
            top_k,
        } = r;
        Query {
            environment,
            family,
            task,
            alpha_high,
            alpha_low,
            max_blend,
            span_guard,
            top_k,
        }
    }
}

/// A batch of queries, answered by one model version.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BatchRequest {
    pub queries: Vec<QueryRequest>,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct RankedSkillView {
    pub skill: String,
    /// S = S_e · S_t.
    pub score: f64,
    pub env_score: f64,
    pub task_score: f64,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum DecisionKindView {
    Select,
    Blend,
    Refine,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct MemberView {
    pub skill: String,
    /// Action weight; the weights of a decision sum to 1.
    pub weight: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ExcludedView {
    pub skill: String,
    pub score: f64,
    pub reason: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct DecisionView {
    pub kind: DecisionKindView,
    /// The skills to run and their weights; for `refine`, what to use meanwhile (the base skill).
    pub skills: Vec<MemberView>,
    /// Blend candidates that were left out, and why.
    pub excluded: Vec<ExcludedView>,
    /// The top-scoring skill.
    pub base: String,
    pub reason: String,
}

/// The refine job a `refine` decision queued (or reused).
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct JobRefView {
    pub id: i64,
    pub status: JobStatusView,
    /// Where to follow it.
    pub href: String,
    /// The refined skill, once the job has succeeded.
    pub result_skill: Option<String>,
}

/// The answer to one query.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct QueryResponse {
    /// The graph model version that answered.
    pub model_version: String,
    /// Skills by score, best first.
    pub ranking: Vec<RankedSkillView>,
    pub decision: DecisionView,
    /// For a `refine` decision: the fine-tuning job for this target (use `decision.skills`, the
    /// base skill, meanwhile) — queued now, still open, or succeeded already; `null` otherwise
    /// or when none was queued (`job_note` says why).
    pub job: Option<JobRefView>,
    /// For a `refine` decision: why no job was queued (anonymous caller, quota, disabled), or
    /// what the succeeded job's skill is waiting for; `null` otherwise.
    pub job_note: Option<String>,
}

impl From<Answer> for QueryResponse {
    fn from(a: Answer) -> QueryResponse {
        let Answer {
            result,
            job,
            job_note,
        } = a;
        let QueryResult {
            model_version,
            ranking,
            decision,
        } = result;
        let Decision {
            kind,
            skills,
            excluded,
            base,
            reason,
        } = decision;
        QueryResponse {
            model_version,
            ranking: ranking
                .into_iter()
                .map(
                    |RankedSkill {
                         skill,
                         score,
                         env_score,
                         task_score,
                     }| RankedSkillView {
                        skill: skill.to_string(),
                        score,
                        env_score,
                        task_score,
                    },
                )
                .collect(),
            decision: DecisionView {
                kind: match kind {
                    DecisionKind::Select => DecisionKindView::Select,
                    DecisionKind::Blend => DecisionKindView::Blend,
                    DecisionKind::Refine => DecisionKindView::Refine,
                },
                skills: skills
                    .into_iter()
                    .map(|Member { skill, weight }| MemberView { skill, weight })
                    .collect(),
                excluded: excluded
                    .into_iter()
                    .map(
                        |Excluded {
                             skill,
                             score,
                             reason,
                         }| ExcludedView {
                            skill,
                            score,
                            reason,
                        },
                    )
                    .collect(),
                base,
                reason,
            },
            job: job.map(|j| JobRefView {
                id: j.id,
                status: j.status.into(),
                href: format!("/v1/jobs/{}", j.id),
                result_skill: j.result_skill,
            }),
            job_note,
        }
    }
}

/// Answers of a batch, in request order.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct BatchResponse {
    pub model_version: String,
    pub results: Vec<QueryResponse>,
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
    Ok(with_version(&version, QueryResponse::from(answer)))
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
    let results = results.into_iter().map(QueryResponse::from).collect();
    Ok(with_version(
        &model_version.clone(),
        BatchResponse {
            model_version,
            results,
        },
    ))
}
