//! `/v1/graph`: status, training runs (start, list, live progress and loss curve), model versions
//! and activation.

use axum::extract::{Path, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::extract::{Authorized, JsonBody, Operate, QueryParams, Read};
use super::problem::ApiError;
use super::{page, AppState};
use skillgraph_service::config::RetrainPolicy;
use skillgraph_service::training::{LiveRun, Trigger};
use skillgraph_store::models::ModelRecord;
use skillgraph_store::runs::{RunRecord, RunStatus};
use skillgraph_wire::graph::{
    GraphStatusView, ModelVersionView, PageParams, RetrainView, RunPage, RunStatusView, RunView,
    TrainAccepted, TrainRequest, TrainingView, VersionPage,
};
use skillgraph_wire::problem::Problem;

/// A stored model version as the wire shows it.
fn model_view(m: ModelRecord) -> ModelVersionView {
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

/// A stored training run as the wire shows it.
fn run_view(r: RunRecord) -> RunView {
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

/// The run in progress as the wire shows it.
fn training_view(r: LiveRun) -> TrainingView {
    TrainingView {
        run_id: r.id,
        trigger: r.trigger.as_str().into(),
        iteration: r.iteration,
        iterations: r.iterations,
    }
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
        active: s.active.map(model_view),
        library_fingerprint: s.library_fingerprint,
        stale,
        active_skills: s.active_skills,
        training: s.training.map(training_view),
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
        items: items.into_iter().map(run_view).collect(),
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
    Ok(Json(run_view(state.service.training_run(id).await?)))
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
        items: items.into_iter().map(model_view).collect(),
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
    Ok(Json(model_view(
        state.service.model_version(&version).await?,
    )))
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
    Ok(Json(model_view(state.service.activate(&version).await?)))
}
