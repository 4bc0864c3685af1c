//! `/v1/graph`: status, training runs (start, list, live progress and loss curve), model versions
//! and activation.

use axum::extract::{Path, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::extract::{Authorized, JsonBody, Operate, QueryParams, Read};
use super::problem::{ApiError, Problem};
use super::{page, AppState};
use skillgraph_service::config::RetrainPolicy;
use skillgraph_service::training::{LiveRun, Trigger};
use skillgraph_store::models::ModelRecord;
use skillgraph_store::runs::{RunRecord, RunStatus};

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelVersionView {
    /// Content-derived id, e.g. `g1a2b3c4d5e6f`.
    pub version: String,
    /// Fingerprint of the library the model was trained on.
    pub library_fingerprint: String,
    pub skills: usize,
    pub active: bool,
    /// The training run that produced it (`null` for an imported model).
    pub run_id: Option<i64>,
    pub created_at: String,
    /// Training configuration, run statistics, quality and skill names.
    #[schema(schema_with = skillgraph_wire::docs::object)]
    pub summary: serde_json::Value,
}

impl From<ModelRecord> for ModelVersionView {
    fn from(m: ModelRecord) -> Self {
        let ModelRecord {
            version,
            library_fingerprint,
            skills,
            summary,
            run_id,
            created_at,
            active,
        } = m;
        ModelVersionView {
            version,
            library_fingerprint,
            skills,
            active,
            run_id,
            created_at,
            summary,
        }
    }
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RunStatusView {
    Running,
    Succeeded,
    Failed,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct RunView {
    pub id: i64,
    pub status: RunStatusView,
    /// `startup`, `manual` or `library_change`.
    pub trigger: String,
    /// Iterations done so far (live while running).
    pub iteration: usize,
    pub iterations: usize,
    /// Mean losses of the last iteration.
    #[schema(schema_with = skillgraph_wire::docs::object_or_null)]
    pub losses: Option<serde_json::Value>,
    /// Loss curve: one `{iteration, losses}` point per iteration.
    #[schema(value_type = Vec<Object>)]
    pub curve: serde_json::Value,
    pub library_fingerprint: String,
    pub skills: usize,
    #[schema(schema_with = skillgraph_wire::docs::object)]
    pub config: serde_json::Value,
    pub model_version: Option<String>,
    pub error: Option<String>,
    pub created_at: String,
    pub finished_at: Option<String>,
}

impl From<RunRecord> for RunView {
    fn from(r: RunRecord) -> Self {
        let RunRecord {
            id,
            status,
            trigger,
            config,
            library_fingerprint,
            skills,
            iteration,
            iterations,
            losses,
            curve,
            model_version,
            error,
            created_at,
            finished_at,
        } = r;
        RunView {
            id,
            status: match status {
                RunStatus::Running => RunStatusView::Running,
                RunStatus::Succeeded => RunStatusView::Succeeded,
                RunStatus::Failed => RunStatusView::Failed,
            },
            trigger,
            iteration,
            iterations,
            losses,
            curve,
            library_fingerprint,
            skills,
            config,
            model_version,
            error,
            created_at,
            finished_at,
        }
    }
}

/// The run in progress.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct TrainingView {
    pub run_id: i64,
    pub trigger: String,
    pub iteration: usize,
    pub iterations: usize,
}

impl From<LiveRun> for TrainingView {
    fn from(r: LiveRun) -> Self {
        TrainingView {
            run_id: r.id,
            trigger: r.trigger.as_str().into(),
            iteration: r.iteration,
            iterations: r.iterations,
        }
    }
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RetrainView {
    Off,
    Immediate,
    Debounced,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct GraphStatusView {
    /// A model is active: queries are answered.
    pub ready: bool,
    /// The version that answers queries.
    pub active_version: Option<String>,
    pub active: Option<ModelVersionView>,
    /// Fingerprint of the current library.
    pub library_fingerprint: String,
    /// The active model was trained on another library (a retrain is due).
    pub stale: bool,
    pub active_skills: usize,
    pub training: Option<TrainingView>,
    /// When the graph is retrained after library changes.
    pub retrain: RetrainView,
}

/// Body of `POST /v1/graph/train`.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"config": {"iterations": 200, "seed": 7}}))]
pub struct TrainRequest {
    /// Overrides of the configured training protocol (any `TrainProtocol` fields).
    #[serde(default)]
    #[schema(schema_with = skillgraph_wire::docs::object_or_null)]
    pub config: Option<serde_json::Value>,
    /// Train from scratch; by default the run starts warm from the active model when the schema
    /// and the encoder shape are unchanged.
    #[serde(default)]
    pub cold: bool,
}

/// Answer to `POST /v1/graph/train`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct TrainAccepted {
    pub run_id: i64,
    /// Where to follow the run.
    pub run: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct RunPage {
    pub items: Vec<RunView>,
    pub total: usize,
    pub limit: usize,
    pub offset: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct VersionPage {
    pub items: Vec<ModelVersionView>,
    pub total: usize,
    pub limit: usize,
    pub offset: usize,
}

#[derive(Clone, Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct PageParams {
    /// Page size, 1–500 (default 50).
    pub limit: Option<usize>,
    pub offset: Option<usize>,
}

/// The active model, whether it is stale, and the run in progress.
#[utoipa::path(
    get, path = "/v1/graph", tag = "graph",
    responses((status = 200, description = "Graph status", body = GraphStatusView)),
    security((), ("bearer" = []))
)]
pub async fn status(
    _: Authorized<Read>,
    State(state): State<AppState>,
) -> Result<Json<GraphStatusView>, ApiError> {
    let s = state.service.graph_status().await?;
    let stale = s.stale();
    Ok(Json(GraphStatusView {
        ready: s.active.is_some(),
        active_version: s.active.as_ref().map(|m| m.version.clone()),
        active: s.active.map(Into::into),
        library_fingerprint: s.library_fingerprint,
        stale,
        active_skills: s.active_skills,
        training: s.training.map(Into::into),
        retrain: match state.service.config().graph.retrain {
            RetrainPolicy::Off => RetrainView::Off,
            RetrainPolicy::Immediate => RetrainView::Immediate,
            RetrainPolicy::Debounced => RetrainView::Debounced,
        },
    }))
}

/// Starts a training run on the current library; queries keep using the active version.
#[utoipa::path(
    post, path = "/v1/graph/train", tag = "graph",
    request_body(content = TrainRequest, description = "`{}` trains with the configured protocol"),
    responses(
        (status = 202, description = "Run started", body = TrainAccepted,
            headers(("location" = String, description = "URL of the run"))),
        (status = 409, description = "A run is in progress, or the library cannot be trained", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid training settings", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn train(
    _: Authorized<Operate>,
    State(state): State<AppState>,
    JsonBody(request): JsonBody<TrainRequest>,
) -> Result<Response, ApiError> {
    let run = state
        .service
        .start_training(Trigger::Manual, request.config, request.cold)
        .await?;
    let location = format!("/v1/graph/runs/{}", run.id);
    let mut response = (
        StatusCode::ACCEPTED,
        Json(TrainAccepted {
            run_id: run.id,
            run: location.clone(),
        }),
    )
        .into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        response.headers_mut().insert(header::LOCATION, v);
    }
    Ok(response)
}

/// Training runs, newest first.
#[utoipa::path(
    get, path = "/v1/graph/runs", tag = "graph",
    params(PageParams),
    responses(
        (status = 200, description = "One page of runs", body = RunPage),
        (status = 400, description = "Bad query parameter", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Page size out of range", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn runs(
    _: Authorized<Read>,
    State(state): State<AppState>,
    QueryParams(p): QueryParams<PageParams>,
) -> Result<Json<RunPage>, ApiError> {
    let (limit, offset) = page(p.limit, p.offset)?;
    let (items, total) = state.service.training_runs(limit, offset).await?;
    Ok(Json(RunPage {
        items: items.into_iter().map(Into::into).collect(),
        total,
        limit,
        offset,
    }))
}

/// One run with its progress and loss curve (live while it runs).
#[utoipa::path(
    get, path = "/v1/graph/runs/{id}", tag = "graph",
    params(("id" = i64, Path, description = "Run id")),
    responses(
        (status = 200, description = "The run", body = RunView),
        (status = 404, description = "No such run", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn run(
    _: Authorized<Read>,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<RunView>, ApiError> {
    let not_found = || ApiError::NotFound {
        slug: "not-found",
        field: Some("id".into()),
        detail: format!("training run `{id}` not found"),
    };
    let id: i64 = id.parse().map_err(|_| not_found())?;
    Ok(Json(state.service.training_run(id).await?.into()))
}

/// Stored model versions, newest first.
#[utoipa::path(
    get, path = "/v1/graph/versions", tag = "graph",
    params(PageParams),
    responses(
        (status = 200, description = "One page of versions", body = VersionPage),
        (status = 400, description = "Bad query parameter", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Page size out of range", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn versions(
    _: Authorized<Read>,
    State(state): State<AppState>,
    QueryParams(p): QueryParams<PageParams>,
) -> Result<Json<VersionPage>, ApiError> {
    let (limit, offset) = page(p.limit, p.offset)?;
    let (items, total) = state.service.model_versions(limit, offset).await?;
    Ok(Json(VersionPage {
        items: items.into_iter().map(Into::into).collect(),
        total,
        limit,
        offset,
    }))
}

/// One model version.
#[utoipa::path(
    get, path = "/v1/graph/versions/{version}", tag = "graph",
    params(("version" = String, Path, description = "Model version")),
    responses(
        (status = 200, description = "The version", body = ModelVersionView),
        (status = 404, description = "No such version", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn version(
    _: Authorized<Read>,
    State(state): State<AppState>,
    Path(version): Path<String>,
) -> Result<Json<ModelVersionView>, ApiError> {
    Ok(Json(state.service.model_version(&version).await?.into()))
}

/// Makes a stored version the one that answers queries (atomic swap).
#[utoipa::path(
    post, path = "/v1/graph/versions/{version}/activate", tag = "graph",
    params(("version" = String, Path, description = "Model version")),
    responses(
        (status = 200, description = "The now active version", body = ModelVersionView),
        (status = 404, description = "No such version", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn activate(
    _: Authorized<Operate>,
    State(state): State<AppState>,
    Path(version): Path<String>,
) -> Result<Json<ModelVersionView>, ApiError> {
    Ok(Json(state.service.activate(&version).await?.into()))
}
