//! The HTTP API (axum): routes under `/v1`, probes, the middleware stack (request id, trace,
//! body limit, timeout, compression, problem bodies, metrics) and the OpenAPI document, which is
//! generated from the same route list so the two cannot drift.

pub mod act;
pub mod extract;
pub mod graph;
pub mod health;
pub mod jobs;
pub mod metrics;
pub mod problem;
pub mod query;
pub mod rate_limit;
pub mod schema;
pub mod server;
pub mod skills;
pub mod tokens;
pub mod ui;

use std::sync::Arc;
use std::time::Duration;

use axum::extract::DefaultBodyLimit;
use axum::http::{HeaderName, Request, StatusCode};
use axum::{middleware, Router};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::compression::CompressionLayer;
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::timeout::TimeoutLayer;
use tower_http::trace::{DefaultOnFailure, TraceLayer};
use tracing::Level;
use utoipa::openapi::response::ResponseBuilder;
use utoipa::openapi::security::{Http, HttpAuthScheme, SecurityRequirement, SecurityScheme};
use utoipa::openapi::{ContentBuilder, OpenApi as OpenApiDoc, Ref, RefOr};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

pub use server::{Server, ServerError};

use problem::{ApiError, PROBLEM_JSON};
use skillgraph_service::Service;

/// Header carrying the request id (generated when the client sends none).
pub const REQUEST_ID_HEADER: &str = "x-request-id";
/// Room for the multipart framing and metadata around an upload's weights.
const MULTIPART_OVERHEAD: usize = 1 << 20;
/// Largest page a listing returns, and the default.
const MAX_PAGE: usize = 500;
const DEFAULT_PAGE: usize = 50;

/// What every handler can reach.
#[derive(Clone)]
pub struct AppState {
    pub service: Arc<Service>,
    pub metrics: Option<metrics_exporter_prometheus::PrometheusHandle>,
    pub openapi_yaml: Arc<str>,
    pub limiter: rate_limit::Limiter,
}

/// Page size and offset of a listing, checked.
fn page(limit: Option<usize>, offset: Option<usize>) -> Result<(usize, usize), ApiError> {
    let limit = limit.unwrap_or(DEFAULT_PAGE);
    if !(1..=MAX_PAGE).contains(&limit) {
        return Err(ApiError::invalid(
            "limit",
            format!("must be between 1 and {MAX_PAGE}"),
        ));
    }
    Ok((limit, offset.unwrap_or(0)))
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "skillgraph",
        description = "Skill-graph service: robot teams send an environment and a task as feature vectors and get \
            ranked skill scores and a decision (select one skill, blend several, or refine). Operators upload and \
            retire skills and retrain the graph; queries are never blocked by training. Every error is \
            `application/problem+json` (RFC 9457).",
        license(name = "MIT")
    ),
    tags(
        (name = "query", description = "Environment + task → ranking and decision"),
        (name = "skills", description = "The skill library"),
        (name = "schema", description = "Feature schema and classes"),
        (name = "graph", description = "Graph model: training runs, versions, activation"),
        (name = "jobs", description = "Refine jobs and the worker protocol"),
        (name = "tokens", description = "API tokens: list and revoke"),
        (name = "operations", description = "Probes, metrics and this document"),
    )
)]
struct ApiDoc;

/// Every route, each registered with its OpenAPI operation.
fn routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(health::healthz))
        .routes(routes!(health::readyz))
        .routes(routes!(health::metrics))
        .routes(routes!(health::openapi))
        .routes(routes!(query::query))
        .routes(routes!(query::query_batch))
        .routes(routes!(act::act))
        .routes(routes!(schema::get_schema))
        .routes(routes!(schema::add_family))
        .routes(routes!(schema::environments))
        .routes(routes!(schema::tasks))
        .routes(routes!(skills::list, skills::upload))
        .routes(routes!(skills::get))
        .routes(routes!(skills::weights))
        .routes(routes!(skills::curve))
        .routes(routes!(skills::retire))
        .routes(routes!(skills::force))
        .routes(routes!(graph::status))
        .routes(routes!(graph::train))
        .routes(routes!(graph::runs))
        .routes(routes!(graph::run))
        .routes(routes!(graph::versions))
        .routes(routes!(graph::version))
        .routes(routes!(graph::activate))
        .routes(routes!(jobs::list))
        .routes(routes!(jobs::get))
        .routes(routes!(jobs::cancel))
        .routes(routes!(jobs::claim))
        .routes(routes!(jobs::heartbeat))
        .routes(routes!(jobs::complete))
        .routes(routes!(jobs::qualification))
        .routes(routes!(jobs::fail))
        .routes(routes!(tokens::list))
        .routes(routes!(tokens::revoke))
}

/// Adds what every operation shares: the bearer scheme, the problem response for 401 (all of
/// `/v1`), 403 (operator routes) and any other error status (`default`).
fn finish(mut doc: OpenApiDoc) -> OpenApiDoc {
    let components = doc.components.get_or_insert_with(Default::default);
    components.add_security_scheme(
        "bearer",
        SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer)),
    );
    let problem = ResponseBuilder::new()
        .description("An error, as RFC 9457 problem details")
        .content(
            PROBLEM_JSON,
            ContentBuilder::new()
                .schema(Some(Ref::from_schema_name("Problem")))
                .build(),
        )
        .build();
    components
        .responses
        .insert("Problem".into(), RefOr::T(problem));
    let problem_ref = || RefOr::Ref(Ref::from_response_name("Problem"));
    for (path, item) in doc.paths.paths.iter_mut() {
        let ops = [
            &mut item.get,
            &mut item.post,
            &mut item.put,
            &mut item.delete,
            &mut item.patch,
        ];
        for op in ops.into_iter().flatten() {
            let responses = &mut op.responses.responses;
            if path.starts_with("/v1/") {
                responses.entry("401".into()).or_insert_with(problem_ref);
            }
            let operator_only = op
                .security
                .as_ref()
                .is_some_and(|s| !s.contains(&SecurityRequirement::default()));
            if operator_only {
                responses.entry("403".into()).or_insert_with(problem_ref);
            }
            responses
                .entry("default".into())
                .or_insert_with(problem_ref);
        }
    }
    doc
}

/// The OpenAPI document of the router.
pub fn openapi() -> OpenApiDoc {
    finish(routes().into_openapi())
}

/// The OpenAPI document as YAML, as committed in `openapi.yaml`.
pub fn openapi_yaml() -> String {
    let yaml = openapi()
        .to_yaml()
        .expect("the OpenAPI document serialises");
    quote_yaml11_booleans(&yaml)
}

/// Quotes plain scalars that YAML 1.1 readers (PyYAML, so schemathesis) take for booleans: the
/// emitter follows YAML 1.2, where `off` is a string, and would write `- off` bare.
fn quote_yaml11_booleans(yaml: &str) -> String {
    const WORDS: [&str; 8] = ["y", "n", "yes", "no", "on", "off", "Y", "N"];
    let mut out = String::with_capacity(yaml.len());
    for line in yaml.lines() {
        let split = line.rfind(": ").map(|i| i + 2).or_else(|| {
            let indent = line.len() - line.trim_start().len();
            line[indent..].starts_with("- ").then_some(indent + 2)
        });
        match split {
            Some(i) if WORDS.iter().any(|w| line[i..].eq_ignore_ascii_case(w)) => {
                out.push_str(&format!("{}'{}'", &line[..i], &line[i..]));
            }
            _ => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

/// The application: routes, fallback and middleware, over `service`.
pub fn app(service: Arc<Service>) -> Router {
    let metrics = metrics::handle();
    if let Some(handle) = &metrics {
        metrics::spawn_upkeep(handle.clone());
    }
    let limits = service.config().limits.clone();
    let limiter = rate_limit::Limiter::new(&service.config().rate_limit);
    limiter.spawn_cleanup();
    let (router, _) = routes().split_for_parts();
    let state = AppState {
        service,
        metrics,
        openapi_yaml: Arc::from(openapi_yaml()),
        limiter,
    };
    // The operator's console (`/ui`, and `/` redirecting there): HTML pages, not API routes.
    let router = router.merge(ui::router(&state));
    let body_limit = limits.weights_bytes + MULTIPART_OVERHEAD;
    let request_id = HeaderName::from_static(REQUEST_ID_HEADER);
    let trace = TraceLayer::new_for_http().make_span_with(|req: &Request<_>| {
        let id = req
            .headers()
            .get(REQUEST_ID_HEADER)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("-");
        tracing::info_span!("request", method = %req.method(), uri = %req.uri(), request_id = %id)
    })
    // 5xx are logged where they arise (with their cause); 503 while training is no failure.
    .on_failure(DefaultOnFailure::new().level(Level::DEBUG));
    // Innermost first: metrics see the matched route; the problem mapping sees the timeout's,
    // the body limit's and a caught panic's responses.
    router
        .fallback(problem::no_route)
        .layer(middleware::from_fn(metrics::track))
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(RequestBodyLimitLayer::new(body_limit))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            Duration::from_secs_f64(limits.request_timeout_seconds),
        ))
        .layer(CatchPanicLayer::new())
        .layer(middleware::map_response(problem::problem_for_bare_errors))
        .layer(CompressionLayer::new())
        .layer(PropagateRequestIdLayer::new(request_id.clone()))
        .layer(trace)
        .layer(SetRequestIdLayer::new(request_id, MakeRequestUuid))
        .with_state(state)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_11_boolean_words_are_quoted_and_other_text_is_not() {
        let yaml = "enum:\n- off\n- immediate\nname: offset\nflag: on\ndescription: turns it off\n";
        let quoted = quote_yaml11_booleans(yaml);
        assert_eq!(
            quoted,
            "enum:\n- 'off'\n- immediate\nname: offset\nflag: 'on'\ndescription: turns it off\n"
        );
    }

    #[test]
    fn page_sizes_outside_1_to_500_are_invalid() {
        assert_eq!(page(None, None).unwrap(), (DEFAULT_PAGE, 0));
        assert!(page(Some(0), None).is_err());
        assert!(page(Some(MAX_PAGE + 1), None).is_err());
        assert_eq!(page(Some(7), Some(3)).unwrap(), (7, 3));
    }
}
