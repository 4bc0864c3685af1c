//! RFC 9457 problem details: the one HTTP error enum, its mapping from service errors onto
//! [`Problem`] bodies, and the middleware that turns any other 4xx/5xx (405, 408, 413 from the
//! layers) into a problem body.

use axum::body::Body;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use skillgraph_service::ServiceError;
use skillgraph_wire::problem::Problem;

/// Media type of every error body.
pub const PROBLEM_JSON: &str = "application/problem+json";
/// Problem type URIs are `urn:skillgraph:problem:<slug>`.
const TYPE_PREFIX: &str = "urn:skillgraph:problem:";
/// Seconds a client should wait before asking again while no model is active.
pub const RETRY_AFTER_SECONDS: u32 = 5;
/// Longest detail text copied from a bare error body.
const MAX_BARE_DETAIL: usize = 1024;

/// Everything the HTTP layer answers with an error status.
#[derive(Debug)]
pub enum ApiError {
    /// 400: the body or query string cannot be parsed.
    Malformed {
        field: Option<String>,
        detail: String,
    },
    /// 401: no token where one is needed, or an unknown token.
    Unauthorized(String),
    /// 403: the token's role may not use this route.
    Forbidden(String),
    /// 404: no such resource (`slug` says which kind of absence).
    NotFound {
        slug: &'static str,
        field: Option<String>,
        detail: String,
    },
    /// 409: clashes with the current state.
    Conflict {
        slug: &'static str,
        field: Option<String>,
        detail: String,
    },
    /// 413: the body is over the limit.
    TooLarge(String),
    /// 415: the body has another media type than the route takes.
    UnsupportedMediaType(String),
    /// 422: well-formed but invalid input.
    Invalid { field: String, detail: String },
    /// 429 with `Retry-After`: the caller is over the rate limit.
    TooManyRequests { retry_after: u64, detail: String },
    /// 503 with `Retry-After`: no graph model is active yet.
    NotReady(String),
    /// 500: logged with its cause; the client only learns that it happened.
    Internal(String),
}

impl ApiError {
    fn parts(&self) -> (StatusCode, &'static str, Option<&str>, &str) {
        use ApiError::*;
        match self {
            Malformed { field, detail } => (
                StatusCode::BAD_REQUEST,
                "malformed-request",
                field.as_deref(),
                detail,
            ),
            Unauthorized(d) => (StatusCode::UNAUTHORIZED, "unauthorized", None, d),
            Forbidden(d) => (StatusCode::FORBIDDEN, "forbidden", None, d),
            NotFound {
                slug,
                field,
                detail,
            } => (StatusCode::NOT_FOUND, slug, field.as_deref(), detail),
            Conflict {
                slug,
                field,
                detail,
            } => (StatusCode::CONFLICT, slug, field.as_deref(), detail),
            TooLarge(d) => (StatusCode::PAYLOAD_TOO_LARGE, "payload-too-large", None, d),
            UnsupportedMediaType(d) => (
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported-media-type",
                None,
                d,
            ),
            Invalid { field, detail } => (
                StatusCode::UNPROCESSABLE_ENTITY,
                "invalid-input",
                Some(field),
                detail,
            ),
            TooManyRequests { detail, .. } => {
                (StatusCode::TOO_MANY_REQUESTS, "rate-limited", None, detail)
            }
            NotReady(d) => (StatusCode::SERVICE_UNAVAILABLE, "not-ready", None, d),
            Internal(_) => (
                StatusCode::INTERNAL_SERVER_ERROR,
                "internal",
                None,
                "internal error; see the server log",
            ),
        }
    }

    pub fn invalid(field: &str, detail: impl Into<String>) -> ApiError {
        ApiError::Invalid {
            field: field.to_string(),
            detail: detail.into(),
        }
    }
}

fn problem_response(status: StatusCode, slug: &str, field: Option<&str>, detail: &str) -> Response {
    let problem = Problem {
        kind: format!("{TYPE_PREFIX}{slug}"),
        title: status.canonical_reason().unwrap_or("Error").to_string(),
        status: status.as_u16(),
        detail: detail.to_string(),
        field: field.map(str::to_string),
    };
    let body = serde_json::to_vec(&problem).expect("problem serialises");
    let mut response = (status, body).into_response();
    response
        .headers_mut()
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    response
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::Internal(cause) = &self {
            tracing::error!(%cause, "internal error");
        }
        let (status, slug, field, detail) = self.parts();
        let mut response = problem_response(status, slug, field, detail);
        let headers = response.headers_mut();
        match self {
            ApiError::Unauthorized(_) => {
                headers.insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            }
            ApiError::NotReady(_) => {
                headers.insert(header::RETRY_AFTER, HeaderValue::from(RETRY_AFTER_SECONDS));
            }
            ApiError::TooManyRequests { retry_after, .. } => {
                headers.insert(header::RETRY_AFTER, HeaderValue::from(retry_after));
            }
            _ => {}
        }
        response
    }
}

/// The field a not-found resource is named by in requests.
fn not_found_field(what: &str) -> &'static str {
    match what {
        "model version" => "version",
        "training run" | "job" | "token" => "id",
        _ => "name",
    }
}

impl From<ServiceError> for ApiError {
    fn from(err: ServiceError) -> Self {
        match err {
            ServiceError::Input { field, message } => ApiError::Invalid {
                field,
                detail: message,
            },
            ServiceError::Conflict { field, message } => ApiError::Conflict {
                slug: "conflict",
                field: Some(field),
                detail: message,
            },
            ServiceError::NotFound { what, name } => ApiError::NotFound {
                slug: "not-found",
                field: Some(not_found_field(what).to_string()),
                detail: format!("{what} `{name}` not found"),
            },
            ServiceError::NoWeights { skill, reason } => ApiError::NotFound {
                slug: "no-weights",
                field: Some("name".into()),
                detail: format!("skill `{skill}` has no weights: {reason}"),
            },
            ServiceError::NotReady(reason) => ApiError::NotReady(reason),
            ServiceError::TrainingInProgress { run_id } => ApiError::Conflict {
                slug: "training-in-progress",
                field: None,
                detail: format!(
                    "training run {run_id} is still running; see GET /v1/graph/runs/{run_id}"
                ),
            },
            other @ (ServiceError::Store(_)
            | ServiceError::Graph(_)
            | ServiceError::Internal(_)) => ApiError::Internal(other.to_string()),
        }
    }
}

/// Answer for paths no route matches.
pub async fn no_route() -> ApiError {
    ApiError::NotFound {
        slug: "no-route",
        field: None,
        detail: "no route matches this path; see /openapi.yaml".into(),
    }
}

/// Gives error responses made outside the handlers (405 from routing, 408 from the timeout,
/// 413 from the body limit, 500 from a caught panic) a problem body, keeping their headers.
pub async fn problem_for_bare_errors(response: Response) -> Response {
    let status = response.status();
    let is_problem = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes() == PROBLEM_JSON.as_bytes());
    // The console's error pages are HTML for people and stay as they are.
    let is_html = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(b"text/html"));
    if !(status.is_client_error() || status.is_server_error()) || is_problem || is_html {
        return response;
    }
    let (mut parts, body) = response.into_parts();
    let text = axum::body::to_bytes(body, MAX_BARE_DETAIL)
        .await
        .unwrap_or_default();
    let reason = status.canonical_reason().unwrap_or("Error");
    let detail = match std::str::from_utf8(&text).map(str::trim) {
        Ok(t) if !t.is_empty() && status != StatusCode::INTERNAL_SERVER_ERROR => t.to_string(),
        _ => reason.to_string(),
    };
    if status.is_server_error() {
        tracing::error!(status = status.as_u16(), %detail, "error response");
    }
    let slug = reason.to_ascii_lowercase().replace(' ', "-");
    let problem = problem_response(status, &slug, None, &detail);
    parts.headers.remove(header::CONTENT_LENGTH);
    parts
        .headers
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    Response::from_parts(parts, Body::new(problem.into_body()))
}
