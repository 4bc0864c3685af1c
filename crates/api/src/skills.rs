//! `/v1/skills`: upload (multipart: JSON metadata + safetensors weights [+ reward curve CSV]),
//! list with filters and paging, get, download weights or curve, retire.

use std::collections::BTreeMap;

use axum::extract::{FromRequest, Multipart, Path, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::extract::{parse_json, Authorized, Operate, QueryParams, Read};
use super::problem::ApiError;
use super::{page, AppState};
use skillgraph_service::library::{EnvRef, SkillUpload, TaskRef};
use skillgraph_store::skills::{SkillAdmission, SkillFilter, SkillRecord, SkillStatus};
use skillgraph_wire::problem::Problem;
use skillgraph_wire::skills::{
    AdmissionStateView, AdmissionView, EnvClassRef, NewEnvClass, NewTaskClass, SkillListParams,
    SkillMetadata, SkillPage, SkillStatusView, SkillUploadForm, SkillView, StatusParam,
    TaskClassRef, WeightsView,
};

/// A stored skill as the wire shows it.
pub(super) fn skill_view(s: SkillRecord) -> SkillView {
    let SkillRecord {
        name,
        environment,
        task,
        family,
        obs_dim,
        act_dim,
        weights,
        metrics,
        has_curve,
        provenance,
        status,
        admission,
        qualification,
        forced_by,
        created_at,
        retired_at,
    } = s;
    SkillView {
        name,
        environment,
        task,
        family,
        obs_dim,
        act_dim,
        status: match status {
            SkillStatus::Active => SkillStatusView::Active,
            SkillStatus::Retired => SkillStatusView::Retired,
        },
        admission: AdmissionView {
            state: match admission {
                SkillAdmission::Pending => AdmissionStateView::Pending,
                SkillAdmission::Admitted => AdmissionStateView::Admitted,
                SkillAdmission::Forced => AdmissionStateView::Forced,
            },
            qualification,
            forced_by,
        },
        weights: weights.map(|w| WeightsView {
            sha256: w.sha256,
            size: w.size,
        }),
        metrics,
        has_curve,
        provenance,
        created_at,
        retired_at,
    }
}

/// Reads a `multipart/form-data` body whose parts may only be the `allowed` names, each at
/// most once.
pub(super) async fn read_multipart(
    req: Request,
    state: &AppState,
    allowed: &[&'static str],
) -> Result<BTreeMap<&'static str, axum::body::Bytes>, ApiError> {
    let Some(content_type) = req.headers().get(header::CONTENT_TYPE) else {
        return Err(ApiError::Malformed {
            field: None,
            detail: "a `multipart/form-data` body is required".into(),
        });
    };
    let multipart_type = content_type
        .to_str()
        .is_ok_and(|v| v.to_ascii_lowercase().starts_with("multipart/form-data"));
    if !multipart_type {
        return Err(ApiError::UnsupportedMediaType(
            "the body must be `multipart/form-data`".into(),
        ));
    }
    let part_error = |e: axum::extract::multipart::MultipartError| {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::TooLarge(e.body_text())
        } else {
            ApiError::Malformed {
                field: None,
                detail: e.body_text(),
            }
        }
    };
    let mut multipart =
        Multipart::from_request(req, state)
            .await
            .map_err(|e| ApiError::Malformed {
                field: None,
                detail: e.body_text(),
            })?;
    let mut parts = BTreeMap::new();
    while let Some(field) = multipart.next_field().await.map_err(part_error)? {
        let name = field.name().unwrap_or_default().to_string();
        let Some(slot) = allowed.iter().find(|a| **a == name) else {
            return Err(ApiError::invalid(
                &name,
                format!("unexpected part (expected {})", allowed.join(", ")),
            ));
        };
        let bytes = field.bytes().await.map_err(part_error)?;
        if parts.insert(*slot, bytes).is_some() {
            return Err(ApiError::invalid(&name, "part given twice"));
        }
    }
    Ok(parts)
}

/// Uploads a skill: metadata, safetensors weights (shape-checked against obs/act dims) and an
/// optional reward curve, stored in one transaction. The skill is `pending` (listed, not
/// answered) until a worker's qualification in the simulator passes the library's bar at its
/// class, unless the metadata forces it.
#[utoipa::path(
    post, path = "/v1/skills", tag = "skills",
    request_body(content = SkillUploadForm, content_type = "multipart/form-data"),
    responses(
        (status = 201, description = "The stored skill", body = SkillView,
            headers(("location" = String, description = "URL of the new skill"))),
        (status = 409, description = "A skill or class with this name exists", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body over the size limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not multipart/form-data", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid metadata or weights (the field is named)", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn upload(
    auth: Authorized<Operate>,
    State(state): State<AppState>,
    req: Request,
) -> Result<Response, ApiError> {
    let mut parts = read_multipart(req, &state, &["metadata", "weights", "curve"]).await?;
    let (metadata, weights, curve) = (
        parts.remove("metadata"),
        parts.remove("weights"),
        parts.remove("curve"),
    );
    let metadata = metadata.ok_or_else(|| ApiError::invalid("metadata", "missing part"))?;
    let meta: SkillMetadata = parse_json(&metadata, Some("metadata"))?;
    let weights = weights.ok_or_else(|| ApiError::invalid("weights", "missing part"))?;
    let curve = curve
        .map(|c| {
            String::from_utf8(c.to_vec())
                .map_err(|_| ApiError::invalid("curve", "must be UTF-8 CSV text"))
        })
        .transpose()?;
    let upload = SkillUpload {
        environment: match meta.environment {
            EnvClassRef::Named(name) => EnvRef::Named(name),
            EnvClassRef::New(NewEnvClass { name, features }) => EnvRef::Inline { name, features },
        },
        task: match meta.task {
            TaskClassRef::Named(name) => TaskRef::Named(name),
            TaskClassRef::New(NewTaskClass {
                name,
                family,
                features,
            }) => TaskRef::Inline {
                name,
                family,
                features,
            },
        },
        name: meta.name,
        obs_dim: meta.obs_dim,
        act_dim: meta.act_dim,
        metrics: meta.metrics.map(serde_json::Value::Object),
        provenance: meta.provenance,
        weights: weights.to_vec(),
        curve,
        force: meta.force,
    };
    let skill = state.service.upload_skill(upload, &auth.caller.key).await?;
    let location = format!("/v1/skills/{}", skill.name);
    let mut response = (StatusCode::CREATED, Json(skill_view(skill))).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        response.headers_mut().insert(header::LOCATION, v);
    }
    Ok(response)
}

/// Lists skills, filtered and paged, in the order they were added.
#[utoipa::path(
    get, path = "/v1/skills", tag = "skills",
    params(SkillListParams),
    responses(
        (status = 200, description = "One page of skills", body = SkillPage),
        (status = 400, description = "Bad query parameter", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Page size out of range", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn list(
    _: Authorized<Read>,
    State(state): State<AppState>,
    QueryParams(p): QueryParams<SkillListParams>,
) -> Result<Json<SkillPage>, ApiError> {
    let (limit, offset) = page(p.limit, p.offset)?;
    let filter = SkillFilter {
        status: match p.status.unwrap_or_default() {
            StatusParam::Active => Some(SkillStatus::Active),
            StatusParam::Retired => Some(SkillStatus::Retired),
            StatusParam::All => None,
        },
        family: p.family,
        environment: p.environment,
        task: p.task,
        has_weights: p.has_weights,
        limit,
        offset,
    };
    let (items, total) = state.service.list_skills(&filter).await?;
    Ok(Json(SkillPage {
        items: items.into_iter().map(skill_view).collect(),
        total,
        limit,
        offset,
    }))
}

/// One skill's metadata.
#[utoipa::path(
    get, path = "/v1/skills/{name}", tag = "skills",
    params(("name" = String, Path, description = "Skill name")),
    responses(
        (status = 200, description = "The skill", body = SkillView),
        (status = 404, description = "No such skill", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn get(
    _: Authorized<Read>,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Json<SkillView>, ApiError> {
    Ok(Json(skill_view(state.service.skill(&name).await?)))
}

/// The skill's safetensors weights.
#[utoipa::path(
    get, path = "/v1/skills/{name}/weights", tag = "skills",
    params(("name" = String, Path, description = "Skill name")),
    responses(
        (status = 200, description = "The safetensors file", content_type = "application/octet-stream", body = Vec<u8>,
            headers(("etag" = String, description = "Quoted SHA-256 of the bytes"))),
        (status = 404, description = "No such skill, or the skill has no weights (the detail says why)", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn weights(
    _: Authorized<Read>,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Response, ApiError> {
    let (bytes, sha256) = state.service.skill_weights(&name).await?;
    let mut headers = HeaderMap::new();
    headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/octet-stream"),
    );
    if let Ok(v) = HeaderValue::from_str(&format!("\"{sha256}\"")) {
        headers.insert(header::ETAG, v);
    }
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{name}.safetensors\"")) {
        headers.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok((headers, bytes).into_response())
}

/// The skill's training reward curve (CSV).
#[utoipa::path(
    get, path = "/v1/skills/{name}/curve", tag = "skills",
    params(("name" = String, Path, description = "Skill name")),
    responses(
        (status = 200, description = "The curve", content_type = "text/csv", body = String),
        (status = 404, description = "No such skill, or no curve stored", body = Problem, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
pub async fn curve(
    _: Authorized<Read>,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Response, ApiError> {
    let csv = state.service.skill_curve(&name).await?;
    Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], csv).into_response())
}

/// Retires a skill: it leaves the library and the graph at the next retrain; idempotent.
#[utoipa::path(
    post, path = "/v1/skills/{name}/retire", tag = "skills",
    params(("name" = String, Path, description = "Skill name")),
    responses(
        (status = 200, description = "The retired skill", body = SkillView),
        (status = 404, description = "No such skill", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The last active skill cannot be retired", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn retire(
    _: Authorized<Operate>,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Json<SkillView>, ApiError> {
    Ok(Json(skill_view(state.service.retire_skill(&name).await?)))
}

/// Forces a pending skill into the library without (or against) its qualification; logged and
/// shown with the skill as `admission.forced_by`.
#[utoipa::path(
    post, path = "/v1/skills/{name}/force", tag = "skills",
    params(("name" = String, Path, description = "Skill name")),
    responses(
        (status = 200, description = "The forced skill", body = SkillView),
        (status = 404, description = "No such skill", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The skill is not pending", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn force(
    auth: Authorized<Operate>,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Json<SkillView>, ApiError> {
    Ok(Json(skill_view(
        state.service.force_skill(&name, &auth.caller.key).await?,
    )))
}
