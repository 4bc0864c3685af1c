//! `/v1/jobs`: refine jobs (list, get with progress and the reward curve so far, cancel) and the
//! worker protocol (claim with a lease, heartbeat, complete with the new skill, fail).

use axum::extract::{Path, Request, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::extract::{parse_json, Authorized, JsonBody, Operate, QueryParams, Read, Work};
use super::problem::ApiError;
use super::skills::{read_multipart, skill_view};
use super::{page, AppState};
use skillgraph_service::admission::QualificationReport;
use skillgraph_service::jobs::Completion;
use skillgraph_store::jobs::{JobKind, JobRecord, JobStatus};
use skillgraph_wire::jobs::{
    ClaimRequest, ClaimResponse, CompletionForm, CompletionResponse, CompletionResult, FailRequest,
    HeartbeatRequest, HeartbeatResponse, JobKindView, JobListParams, JobPage, JobStatusView,
    JobView, QualificationRequest,
};
use skillgraph_wire::problem::Problem;

/// A stored job state as the wire shows it.
pub(super) fn job_status(s: JobStatus) -> JobStatusView {
    match s {
        JobStatus::Queued => JobStatusView::Queued,
        JobStatus::Running => JobStatusView::Running,
        JobStatus::Succeeded => JobStatusView::Succeeded,
        JobStatus::Failed => JobStatusView::Failed,
        JobStatus::Cancelled => JobStatusView::Cancelled,
    }
}

/// A job state filter of the wire as the store's.
fn stored_status(s: JobStatusView) -> JobStatus {
    match s {
        JobStatusView::Queued => JobStatus::Queued,
        JobStatusView::Running => JobStatus::Running,
        JobStatusView::Succeeded => JobStatus::Succeeded,
        JobStatusView::Failed => JobStatus::Failed,
        JobStatusView::Cancelled => JobStatus::Cancelled,
    }
}

/// A stored job as the wire shows it (without its lease token).
pub(super) fn job_view(j: JobRecord) -> JobView {
    let JobRecord {
        id,
        kind,
        status,
        base_skill,
        family,
        environment,
        task,
        episodes,
        attempts,
        lease_owner,
        lease_token: _,
        lease_expires_at,
        progress,
        result_skill,
        error,
        created_at,
        updated_at,
    } = j;
    JobView {
        id,
        kind: match kind {
            JobKind::Refine => JobKindView::Refine,
            JobKind::Qualify => JobKindView::Qualify,
        },
        status: job_status(status),
        base_skill,
        family,
        environment,
        task,
        episodes,
        attempts,
        lease_owner,
        lease_expires_at,
        progress,
        result_skill,
        error,
        created_at,
        updated_at,
    }
}

fn job_id(id: &str) -> Result<i64, ApiError> {
    id.parse().map_err(|_| ApiError::NotFound {
        slug: "not-found",
        field: Some("id".into()),
        detail: format!("job `{id}` not found"),
    })
}

/// Refine jobs, newest first.
#[utoipa::path(
    get, path = "/v1/jobs", tag = "jobs",
    params(JobListParams),
    responses(
        (status = 200, description = "One page of jobs", body = JobPage),
        (status = 400, description = "Bad query parameter", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Page size out of range", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn list(
    _: Authorized<Read>,
    State(state): State<AppState>,
    QueryParams(p): QueryParams<JobListParams>,
) -> Result<Json<JobPage>, ApiError> {
    let (limit, offset) = page(p.limit, p.offset)?;
    let (items, total) = state
        .service
        .jobs(p.status.map(stored_status), limit, offset)
        .await?;
    Ok(Json(JobPage {
        items: items.into_iter().map(job_view).collect(),
        total,
        limit,
        offset,
    }))
}

/// One job: status, lease, progress and the reward curve so far.
#[utoipa::path(
    get, path = "/v1/jobs/{id}", tag = "jobs",
    params(("id" = i64, Path, description = "Job id")),
    responses(
        (status = 200, description = "The job", body = JobView),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn get(
    _: Authorized<Read>,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<JobView>, ApiError> {
    Ok(Json(job_view(state.service.job(job_id(&id)?).await?)))
}

/// Cancels a queued or running job; its worker stops at the next heartbeat. Idempotent.
#[utoipa::path(
    post, path = "/v1/jobs/{id}/cancel", tag = "jobs",
    params(("id" = i64, Path, description = "Job id")),
    responses(
        (status = 200, description = "The cancelled job", body = JobView),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has finished", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn cancel(
    _: Authorized<Operate>,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<JobView>, ApiError> {
    Ok(Json(job_view(
        state.service.cancel_job(job_id(&id)?).await?,
    )))
}

/// Worker protocol: leases the oldest queued job (204 when there is none).
#[utoipa::path(
    post, path = "/v1/jobs/claim", tag = "jobs",
    request_body = ClaimRequest,
    responses(
        (status = 200, description = "A job and its lease", body = ClaimResponse),
        (status = 204, description = "No job is queued"),
        (status = 422, description = "Invalid worker name", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn claim(
    _: Authorized<Work>,
    State(state): State<AppState>,
    JsonBody(body): JsonBody<ClaimRequest>,
) -> Result<Response, ApiError> {
    let Some(lease) = state.service.claim_job(&body.worker).await? else {
        return Ok(StatusCode::NO_CONTENT.into_response());
    };
    let base_weights = format!("/v1/skills/{}/weights", lease.job.base_skill);
    Ok(Json(ClaimResponse {
        job: job_view(lease.job),
        lease_token: lease.lease_token,
        lease_seconds: state.service.config().jobs.lease_seconds,
        base_weights,
    })
    .into_response())
}

/// Worker protocol: extends the lease and records progress.
#[utoipa::path(
    post, path = "/v1/jobs/{id}/heartbeat", tag = "jobs",
    params(("id" = i64, Path, description = "Job id")),
    request_body = HeartbeatRequest,
    responses(
        (status = 200, description = "Lease extended (or the job was cancelled: `continue` is false)", body = HeartbeatResponse),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The lease is no longer valid, or the job has finished", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid progress", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn heartbeat(
    _: Authorized<Work>,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonBody(body): JsonBody<HeartbeatRequest>,
) -> Result<Json<HeartbeatResponse>, ApiError> {
    let ack = state
        .service
        .heartbeat(job_id(&id)?, &body.lease_token, body.progress)
        .await?;
    Ok(Json(HeartbeatResponse {
        job: job_view(ack.job),
        proceed: ack.proceed,
    }))
}

/// Worker protocol: delivers the fine-tuned skill; it joins the library and the job succeeds in
/// one transaction. Repeating a completion with the same lease returns the same result.
#[utoipa::path(
    post, path = "/v1/jobs/{id}/complete", tag = "jobs",
    params(("id" = i64, Path, description = "Job id")),
    request_body(content = CompletionForm, content_type = "multipart/form-data"),
    responses(
        (status = 200, description = "The job and the skill it added", body = CompletionResponse),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The lease is no longer valid, or the job is not running", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body over the size limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not multipart/form-data", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid result or weights (the field is named)", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn complete(
    _: Authorized<Work>,
    State(state): State<AppState>,
    Path(id): Path<String>,
    req: Request,
) -> Result<Json<CompletionResponse>, ApiError> {
    let id = job_id(&id)?;
    let mut parts = read_multipart(req, &state, &["result", "weights", "curve"]).await?;
    let result = parts
        .remove("result")
        .ok_or_else(|| ApiError::invalid("result", "missing part"))?;
    let result: CompletionResult = parse_json(&result, Some("result"))?;
    let weights = parts
        .remove("weights")
        .ok_or_else(|| ApiError::invalid("weights", "missing part"))?;
    let curve = parts
        .remove("curve")
        .map(|c| {
            String::from_utf8(c.to_vec())
                .map_err(|_| ApiError::invalid("curve", "must be UTF-8 CSV text"))
        })
        .transpose()?;
    let completion = Completion {
        lease_token: result.lease_token,
        weights: weights.to_vec(),
        metrics: result.metrics.map(serde_json::Value::Object),
        curve,
    };
    let (job, skill) = state.service.complete_job(id, completion).await?;
    Ok(Json(CompletionResponse {
        job: job_view(job),
        skill: skill_view(skill),
    }))
}

/// Worker protocol: reports a qualify job's figures. The service checks them against the
/// library's bar at the job's target; a skill that passes is admitted and the graph retrained
/// with it. Repeating the report with the same lease returns the same result.
#[utoipa::path(
    post, path = "/v1/jobs/{id}/qualification", tag = "jobs",
    params(("id" = i64, Path, description = "Job id")),
    request_body = QualificationRequest,
    responses(
        (status = 200, description = "The job and the qualified skill", body = CompletionResponse),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "Not a qualify job, the lease is no longer valid, or the job is not running", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid figures (the field is named)", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn qualification(
    auth: Authorized<Work>,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonBody(body): JsonBody<QualificationRequest>,
) -> Result<Json<CompletionResponse>, ApiError> {
    let report = QualificationReport {
        lease_token: body.lease_token,
        evaluation: body.evaluation,
        first_seed: body.first_seed,
        episodes: body.episodes,
        worker: Some(auth.caller.key),
    };
    let (job, skill) = state
        .service
        .record_qualification(job_id(&id)?, report)
        .await?;
    Ok(Json(CompletionResponse {
        job: job_view(job),
        skill: skill_view(skill),
    }))
}

/// Worker protocol: records why the job could not be finished. Idempotent.
#[utoipa::path(
    post, path = "/v1/jobs/{id}/fail", tag = "jobs",
    params(("id" = i64, Path, description = "Job id")),
    request_body = FailRequest,
    responses(
        (status = 200, description = "The failed job", body = JobView),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The lease is no longer valid, or the job has succeeded", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Empty or overlong reason", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn fail(
    _: Authorized<Work>,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonBody(body): JsonBody<FailRequest>,
) -> Result<Json<JobView>, ApiError> {
    let job = state
        .service
        .fail_job(job_id(&id)?, &body.lease_token, &body.reason)
        .await?;
    Ok(Json(job_view(job)))
}
