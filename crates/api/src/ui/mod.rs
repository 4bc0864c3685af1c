//! The operator's web console under `/ui`: server-rendered HTML (maud) over the service layer,
//! SVG charts drawn on the server, a cookie session that counts for `/ui` only, CSRF tokens on
//! every form, and a small script that only enhances (live charts, local times, copy buttons).

mod assets;
mod auth;
mod charts;
mod format;
mod graph;
mod jobs;
mod layout;
mod overview;
mod query;
mod rates;
mod sign_in;
mod skills;
mod upload;

use std::sync::Arc;

use axum::extract::Request;
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Extension, Router};
use maud::{html, Markup};

use super::AppState;
pub use auth::COOKIE;
use skillgraph_service::ServiceError;

/// Where the console lives.
pub const BASE: &str = "/ui";

/// What the console keeps beside the service: the CSRF key and the request-rate samples.
pub struct Console {
    csrf_key: [u8; 32],
    rates: rates::RateSampler,
}

impl Console {
    fn new(metrics: Option<metrics_exporter_prometheus::PrometheusHandle>) -> Arc<Console> {
        let mut csrf_key = [0u8; 32];
        rand::RngCore::fill_bytes(&mut rand::rng(), &mut csrf_key);
        Arc::new(Console {
            csrf_key,
            rates: rates::RateSampler::start(metrics),
        })
    }
}

/// The console's routes (and `/` redirecting to it), for merging into the application.
pub fn router(state: &AppState) -> Router<AppState> {
    let console = Console::new(state.metrics.clone());
    let ui = Router::new()
        .route("/", get(overview::page))
        .route("/login", get(sign_in::login_page).post(sign_in::login))
        .route("/logout", post(sign_in::logout))
        .route("/assets/{file}", get(assets::serve))
        .route("/skills", get(skills::list))
        .route("/skills/{name}", get(skills::page))
        .route("/skills/{name}/weights", get(skills::weights))
        .route("/skills/{name}/retire", post(skills::retire))
        .route("/skills/{name}/force", post(skills::force))
        .route("/query", get(query::form).post(query::submit))
        .route("/graph", get(graph::page))
        .route("/graph/train", post(graph::train))
        .route("/graph/runs/{id}", get(graph::run_page))
        .route("/graph/runs/{id}/live", get(graph::run_live))
        .route("/graph/versions/{version}/activate", post(graph::activate))
        .route("/jobs", get(jobs::list))
        .route("/jobs/{id}", get(jobs::page))
        .route("/jobs/{id}/live", get(jobs::live))
        .route("/jobs/{id}/cancel", post(jobs::cancel))
        .route("/upload", get(upload::form).post(upload::submit))
        .fallback(not_found)
        .layer(middleware::from_fn(same_origin_posts))
        .layer(middleware::map_response(security_headers))
        .layer(Extension(console));
    Router::new()
        .route("/", get(|| async { Redirect::to(BASE) }))
        .nest(BASE, ui)
}

/// An error page: its status and what it says.
pub enum UiError {
    /// Reading needs a token here: go and sign in, then come back to `next`.
    SignIn {
        next: String,
    },
    Forbidden(String),
    NotFound(String),
    BadRequest(String),
    Service(ServiceError),
}

impl From<ServiceError> for UiError {
    fn from(e: ServiceError) -> Self {
        UiError::Service(e)
    }
}

impl UiError {
    fn parts(&self) -> (StatusCode, String, String) {
        match self {
            UiError::SignIn { .. } => (
                StatusCode::UNAUTHORIZED,
                "Sign in".into(),
                "This page needs a token.".into(),
            ),
            UiError::Forbidden(m) => (StatusCode::FORBIDDEN, "Not allowed".into(), m.clone()),
            UiError::NotFound(m) => (StatusCode::NOT_FOUND, "Not found".into(), m.clone()),
            UiError::BadRequest(m) => (StatusCode::BAD_REQUEST, "Bad request".into(), m.clone()),
            UiError::Service(e) => {
                let status = status_of(e);
                let message = if status.is_server_error() {
                    tracing::error!(error = %e, "console page failed");
                    "Internal error; see the server log.".to_string()
                } else {
                    e.to_string()
                };
                (
                    status,
                    status.canonical_reason().unwrap_or("Error").into(),
                    message,
                )
            }
        }
    }
}

/// The status a service error answers with (as the API's problem mapping has it).
fn status_of(e: &ServiceError) -> StatusCode {
    match e {
        ServiceError::Input { .. } => StatusCode::UNPROCESSABLE_ENTITY,
        ServiceError::Conflict { .. } | ServiceError::TrainingInProgress { .. } => {
            StatusCode::CONFLICT
        }
        ServiceError::NotFound { .. } | ServiceError::NoWeights { .. } => StatusCode::NOT_FOUND,
        ServiceError::NotReady(_) => StatusCode::SERVICE_UNAVAILABLE,
        ServiceError::Store(_) | ServiceError::Graph(_) | ServiceError::Internal(_) => {
            StatusCode::INTERNAL_SERVER_ERROR
        }
    }
}

impl IntoResponse for UiError {
    fn into_response(self) -> Response {
        if let UiError::SignIn { next } = &self {
            let target = format!("{BASE}/login?next={}", format::url_encode(next));
            return Redirect::to(&target).into_response();
        }
        let (status, title, message) = self.parts();
        let body = layout::bare(
            &title,
            html! {
                h1 { (title) }
                p.error-text { (message) }
                p { a href=(BASE) { "Back to the overview" } }
            },
        );
        (status, body).into_response()
    }
}

pub type UiResult = Result<Response, UiError>;

/// A full HTML page as a response.
fn html_page(markup: Markup) -> Response {
    markup.into_response()
}

/// Refuses state-changing requests that a browser marks as coming from another site; together
/// with the `SameSite=Strict` cookie and the CSRF token on every form.
async fn same_origin_posts(req: Request, next: Next) -> Response {
    if req.method() != Method::GET && req.method() != Method::HEAD {
        let headers = req.headers();
        let cross_site = headers
            .get("sec-fetch-site")
            .and_then(|v| v.to_str().ok())
            .is_some_and(|v| v == "cross-site");
        let host = headers.get(header::HOST).and_then(|v| v.to_str().ok());
        let origin_mismatch = match (headers.get(header::ORIGIN), host) {
            (Some(origin), Some(host)) => origin
                .to_str()
                .ok()
                .and_then(|o| o.split_once("://").map(|(_, rest)| rest.to_string()))
                .is_none_or(|o| o != host),
            (Some(_), None) => true,
            (None, _) => false,
        };
        if cross_site || origin_mismatch {
            return UiError::Forbidden("cross-site form posts are refused".into()).into_response();
        }
    }
    next.run(req).await
}

/// Headers every console response carries: a strict content security policy (scripts and
/// styles only from the console's own embedded files), no framing, no sniffing, no referrer
/// beyond this origin, and no caching of pages that show private data.
async fn security_headers(mut response: Response) -> Response {
    let h = response.headers_mut();
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; \
             connect-src 'self'; form-action 'self'; frame-ancestors 'none'; base-uri 'none'",
        ),
    );
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("same-origin"),
    );
    if !h.contains_key(header::CACHE_CONTROL) {
        h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    }
    response
}

async fn not_found() -> UiError {
    UiError::NotFound("No console page at this address.".into())
}
