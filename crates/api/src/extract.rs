//! Request extractors that parse at the boundary and fail with problem bodies naming the field:
//! JSON bodies (size limit, media type, path of the bad value), query strings, and the caller's
//! bearer token checked against the route's permission before any body is read.

use std::marker::PhantomData;

use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::header;
use axum::http::request::Parts;
use serde::de::DeserializeOwned;

use super::problem::ApiError;
use super::AppState;
use skillgraph_service::auth::{allows, Caller, Permission};

/// Whether an error (or one of its sources) is a body over the length limit.
fn is_length_limit(err: &(dyn std::error::Error + 'static)) -> bool {
    let mut cause = Some(err);
    while let Some(e) = cause {
        if e.is::<http_body_util::LengthLimitError>() {
            return true;
        }
        cause = e.source();
    }
    false
}

/// Reads a whole body of at most `limit` bytes.
pub async fn read_body(req: Request, limit: usize) -> Result<axum::body::Bytes, ApiError> {
    axum::body::to_bytes(req.into_body(), limit)
        .await
        .map_err(|e| {
            if is_length_limit(&e) {
                ApiError::TooLarge(format!("the body is larger than {limit} bytes"))
            } else {
                ApiError::Malformed {
                    field: None,
                    detail: format!("cannot read the body: {e}"),
                }
            }
        })
}

/// Deserialises JSON, naming the path of the offending value: syntax errors are 400, values of
/// the wrong type or shape are 422.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8], prefix: Option<&str>) -> Result<T, ApiError> {
    // Every body is an object; serde would also build a struct from an array of its fields.
    if bytes.iter().find(|b| !b.is_ascii_whitespace()) != Some(&b'{') {
        let detail = "the body must be a JSON object".to_string();
        return Err(
            match serde_json::from_slice::<serde::de::IgnoredAny>(bytes) {
                Ok(_) => ApiError::Invalid {
                    field: prefix.unwrap_or("body").to_string(),
                    detail,
                },
                Err(e) => ApiError::Malformed {
                    field: prefix.map(str::to_string),
                    detail: format!("invalid JSON: {e}"),
                },
            },
        );
    }
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        // Segments serde cannot name (inside a malformed map) show as `?`; drop them.
        let path = e.path().to_string();
        let path = path
            .split('.')
            .filter(|s| !s.is_empty() && *s != "?")
            .collect::<Vec<_>>()
            .join(".");
        let inner = e.into_inner();
        let field = match (prefix, path.as_str()) {
            (None, "") => None,
            (Some(p), "") => Some(p.to_string()),
            (None, path) => Some(path.to_string()),
            (Some(p), path) => Some(format!("{p}.{path}")),
        };
        if inner.is_data() {
            ApiError::Invalid {
                field: field.unwrap_or_else(|| "body".into()),
                detail: inner.to_string(),
            }
        } else {
            ApiError::Malformed {
                field,
                detail: format!("invalid JSON: {inner}"),
            }
        }
    })?;
    de.end().map_err(|e| ApiError::Malformed {
        field: prefix.map(str::to_string),
        detail: format!("invalid JSON: {e}"),
    })?;
    Ok(value)
}

fn is_json(req: &Request) -> bool {
    let Some(ct) = req
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
    else {
        return false;
    };
    let essence = ct
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
}

/// A JSON request body of type `T`.
pub struct JsonBody<T>(pub T);

impl<T: DeserializeOwned> FromRequest<AppState> for JsonBody<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, ApiError> {
        if req.headers().get(header::CONTENT_TYPE).is_none() {
            let detail = "a JSON body (`content-type: application/json`) is required".into();
            return Err(ApiError::Malformed {
                field: None,
                detail,
            });
        }
        if !is_json(&req) {
            return Err(ApiError::UnsupportedMediaType(
                "the body must be `application/json`".into(),
            ));
        }
        let bytes = read_body(req, state.service.config().limits.json_body_bytes).await?;
        parse_json(&bytes, None).map(JsonBody)
    }
}

/// Query-string parameters of type `T`; a bad value is a 400 naming the parameter.
pub struct QueryParams<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for QueryParams<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, ApiError> {
        let query = parts.uri.query().unwrap_or("");
        let de = serde_urlencoded::Deserializer::new(form_urlencoded::parse(query.as_bytes()));
        serde_path_to_error::deserialize(de)
            .map(QueryParams)
            .map_err(|e| {
                let path = e.path().to_string();
                ApiError::Malformed {
                    field: (path != ".").then_some(path),
                    detail: format!("invalid query string: {}", e.into_inner()),
                }
            })
    }
}

/// Marks what a route needs; see [`Authorized`].
pub trait Need {
    const PERMISSION: Permission;
}

/// Routes that read.
pub struct Read;
/// Query routes.
pub struct Query;
/// Routes that change the library or the graph.
pub struct Operate;
/// The worker protocol.
pub struct Work;

impl Need for Read {
    const PERMISSION: Permission = Permission::Read;
}
impl Need for Query {
    const PERMISSION: Permission = Permission::Query;
}
impl Need for Operate {
    const PERMISSION: Permission = Permission::Operate;
}
impl Need for Work {
    const PERMISSION: Permission = Permission::Work;
}

/// A caller allowed to use a route needing `N`: a known bearer token with a role that grants
/// it, or no token where anonymous callers are allowed. A presented token must be valid. Query
/// routes take one request from the caller's rate-limit bucket; an unknown token takes one from
/// its address's bucket (guessing tokens is rate limited too).
pub struct Authorized<N> {
    pub caller: Caller,
    need: PhantomData<N>,
}

impl<N: Need> FromRequestParts<AppState> for Authorized<N> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let address = state.limiter.client_address(parts);
        let caller = match parts.headers.get(header::AUTHORIZATION) {
            None => Caller::anonymous(address),
            Some(value) => {
                let token = value
                    .to_str()
                    .ok()
                    .and_then(|v| {
                        v.strip_prefix("Bearer ")
                            .or_else(|| v.strip_prefix("bearer "))
                    })
                    .map(str::trim)
                    .filter(|t| !t.is_empty())
                    .ok_or_else(|| {
                        ApiError::Unauthorized(
                            "the Authorization header must be `Bearer <token>`".into(),
                        )
                    })?;
                let caller = state
                    .service
                    .authenticate(token)
                    .await
                    .map_err(ApiError::from)?;
                match caller {
                    Some(caller) => caller,
                    None => {
                        state.limiter.check(&Caller::anonymous(address).key)?;
                        tracing::info!(address = ?address, "unknown or revoked token refused");
                        return Err(ApiError::Unauthorized("unknown or revoked token".into()));
                    }
                }
            }
        };
        if !allows(
            caller.role,
            N::PERMISSION,
            state.service.config().auth.anonymous_reads,
        ) {
            return Err(match caller.role {
                None => ApiError::Unauthorized("this route needs a bearer token".into()),
                Some(role) => ApiError::Forbidden(format!(
                    "the `{}` role may not use this route",
                    role.as_str()
                )),
            });
        }
        if N::PERMISSION == Permission::Query {
            state.limiter.check(&caller.key)?;
        }
        Ok(Authorized {
            caller,
            need: PhantomData,
        })
    }
}
