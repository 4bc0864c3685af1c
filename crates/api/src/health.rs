//! Probes and exports outside `/v1`: `/healthz` (the process answers), `/readyz` (a model is
//! active and the database answers), `/metrics` (Prometheus) and `/openapi.yaml`.

use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use axum::Json;
use skillgraph_wire::health::{Health, Readiness};
use skillgraph_wire::problem::Problem;

use super::problem::ApiError;
use super::AppState;

/// The process is up and answering.
#[utoipa::path(get, path = "/healthz", tag = "operations", responses((status = 200, description = "Alive", body = Health)))]
pub async fn healthz() -> Json<Health> {
    Json(Health {
        status: "ok".into(),
    })
}

/// Ready to answer queries: a graph model is active and the database answers.
#[utoipa::path(
    get, path = "/readyz", tag = "operations",
    responses(
        (status = 200, description = "Ready", body = Readiness),
        (status = 503, description = "Not ready yet (first training) or the database is unavailable", body = Problem,
            content_type = "application/problem+json", headers(("retry-after" = u32, description = "Seconds to wait"))),
    )
)]
pub async fn readyz(State(state): State<AppState>) -> Result<Json<Readiness>, ApiError> {
    state
        .service
        .store()
        .ping()
        .await
        .map_err(|e| ApiError::NotReady(format!("the database does not answer: {e}")))?;
    let version = state.service.active_version().map_err(ApiError::from)?;
    Ok(Json(Readiness {
        ready: true,
        model_version: version,
    }))
}

/// Prometheus metrics: requests and latencies per route, decisions by kind, training runs,
/// active model version.
#[utoipa::path(
    get, path = "/metrics", tag = "operations",
    responses((status = 200, description = "Prometheus text exposition", content_type = "text/plain", body = String))
)]
pub async fn metrics(State(state): State<AppState>) -> impl IntoResponse {
    let mut text = state
        .metrics
        .as_ref()
        .map(|h| h.render())
        .unwrap_or_default();
    // Written from the active model rather than kept as a labelled gauge, so there is one
    // series, for the active version, however many versions were activated before.
    if let Ok(version) = state.service.active_version() {
        text.push_str(&format!(
            "# HELP skillgraph_active_model_info 1 for the active graph model version\n\
             # TYPE skillgraph_active_model_info gauge\n\
             skillgraph_active_model_info{{version=\"{version}\"}} 1\n"
        ));
    }
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        text,
    )
}

/// This API's OpenAPI 3.1 document.
#[utoipa::path(
    get, path = "/openapi.yaml", tag = "operations",
    responses((status = 200, description = "The OpenAPI document", content_type = "application/yaml", body = String))
)]
pub async fn openapi(State(state): State<AppState>) -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, "application/yaml")],
        state.openapi_yaml.to_string(),
    )
}
