//! Who is looking: the console's cookie (a token entered once on the sign-in page, `HttpOnly`,
//! `SameSite=Strict`, path `/ui`), the role it grants, and the CSRF token its forms carry.
//! The `/v1` API never reads this cookie: it stays bearer-only.

use std::sync::Arc;

use axum::extract::{FromRequestParts, OriginalUri};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, HeaderValue};
use hmac::{Hmac, Mac};
use serde::Deserialize;
use sha2::Sha256;

use super::{Console, UiError, BASE};
use crate::AppState;
use skillgraph_service::auth::{allows, hash_token, Permission};
use skillgraph_store::tokens::Role;

/// Name of the console's session cookie.
pub const COOKIE: &str = "skillgraph_console";
/// How long the cookie lasts (12 h): an operator signs in once per working day.
pub(super) const COOKIE_MAX_AGE_SECONDS: u32 = 12 * 3600;

/// The caller of a console page.
pub struct Viewer {
    pub role: Option<Role>,
    /// The cookie names a token the service does not know: shown as signed out.
    pub stale_cookie: bool,
    /// The CSRF token this caller's forms must send back.
    pub csrf: String,
    /// Whether reading needs no token on this server (said on the sign-in page).
    pub anonymous_reads: bool,
    /// Path and query of this request (where to come back after signing in).
    pub here: String,
    console: Arc<Console>,
    token_hash: Option<String>,
}

fn csrf_mac(console: &Console, token_hash: Option<&str>) -> Hmac<Sha256> {
    let mut mac =
        Hmac::<Sha256>::new_from_slice(&console.csrf_key).expect("HMAC takes any key length");
    mac.update(b"skillgraph console csrf:");
    mac.update(token_hash.unwrap_or("anonymous").as_bytes());
    mac
}

/// The console token in the request's cookies, if any (hex-encoded in the cookie value).
fn cookie_token(headers: &HeaderMap) -> Option<String> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|pair| pair.trim().split_once('='))
        .find(|(name, _)| *name == COOKIE)
        .and_then(|(_, value)| hex::decode(value).ok())
        .and_then(|bytes| String::from_utf8(bytes).ok())
        .filter(|t| !t.is_empty())
}

impl FromRequestParts<AppState> for Viewer {
    type Rejection = UiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, UiError> {
        let console = parts
            .extensions
            .get::<Arc<Console>>()
            .cloned()
            .ok_or_else(|| UiError::BadRequest("the console is not mounted here".into()))?;
        let (mut role, mut stale_cookie, mut token_hash) = (None, false, None);
        if let Some(token) = cookie_token(&parts.headers) {
            match state.service.authenticate(&token).await? {
                Some(caller) => {
                    role = caller.role;
                    token_hash = Some(hash_token(&token));
                }
                None => stale_cookie = true,
            }
        }
        let csrf = hex::encode(
            csrf_mac(&console, token_hash.as_deref())
                .finalize()
                .into_bytes(),
        );
        // Inside the nested router `uri` lacks the `/ui` prefix; the original keeps it.
        let uri = parts
            .extensions
            .get::<OriginalUri>()
            .map(|o| o.0.clone())
            .unwrap_or_else(|| parts.uri.clone());
        let here = uri
            .path_and_query()
            .map(|p| p.as_str().to_string())
            .unwrap_or_else(|| BASE.to_string());
        Ok(Viewer {
            role,
            stale_cookie,
            csrf,
            anonymous_reads: state.service.config().auth.anonymous_reads,
            here,
            console,
            token_hash,
        })
    }
}

impl Viewer {
    /// Who the service records as asking (quotas, a forced skill's `forced_by`).
    pub fn requester(&self) -> String {
        match &self.token_hash {
            Some(hash) => format!("console, token {}", &hash[..hash.len().min(12)]),
            None => "console, anonymous".into(),
        }
    }

    pub fn can(&self, permission: Permission) -> bool {
        allows(self.role, permission, self.anonymous_reads)
    }

    pub fn is_operator(&self) -> bool {
        self.role == Some(Role::Operator)
    }

    /// Whether the `/v1` API needs a token for reads (the copyable curl commands then send one).
    pub fn api_needs_token(&self) -> bool {
        !self.anonymous_reads
    }

    /// Reading pages: allowed, or sign in first.
    pub fn require(&self, permission: Permission) -> Result<(), UiError> {
        if self.can(permission) {
            return Ok(());
        }
        Err(match self.role {
            None => UiError::SignIn {
                next: self.here.clone(),
            },
            Some(role) => UiError::Forbidden(format!(
                "the `{}` role may not do this; sign in with another token",
                role.as_str()
            )),
        })
    }

    /// Operator actions need an operator token.
    pub fn require_operator(&self) -> Result<(), UiError> {
        if self.is_operator() {
            return Ok(());
        }
        Err(match self.role {
            None => UiError::SignIn {
                next: format!("{BASE}/"),
            },
            Some(_) => UiError::Forbidden("this action needs an operator token".into()),
        })
    }

    /// The form's CSRF token must be the one issued for this caller.
    pub fn check_csrf(&self, given: &str) -> Result<(), UiError> {
        let ok = hex::decode(given.trim()).is_ok_and(|bytes| {
            csrf_mac(&self.console, self.token_hash.as_deref())
                .verify_slice(&bytes)
                .is_ok()
        });
        if ok {
            Ok(())
        } else {
            Err(UiError::Forbidden(
                "the form's CSRF token is missing or out of date; reload the page and try again"
                    .into(),
            ))
        }
    }
}

pub(super) fn cookie(value: &str, max_age: u32, secure: bool) -> HeaderValue {
    let secure = if secure { "; Secure" } else { "" };
    HeaderValue::from_str(&format!(
        "{COOKIE}={value}; Path={BASE}; HttpOnly; SameSite=Strict; Max-Age={max_age}{secure}"
    ))
    .expect("cookie text is ASCII")
}

/// Whether the browser reached us over HTTPS (directly or through a proxy that says so).
pub(super) fn over_https(headers: &HeaderMap) -> bool {
    let forwarded = headers
        .get("x-forwarded-proto")
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.eq_ignore_ascii_case("https"));
    let origin = headers
        .get(header::ORIGIN)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("https://"));
    forwarded || origin
}

/// The body of a one-button form: just its CSRF token.
#[derive(Deserialize)]
pub struct CsrfForm {
    #[serde(default)]
    pub csrf: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cookie_token_is_read_back_from_hex() {
        let mut headers = HeaderMap::new();
        let value = format!("other=1; {COOKIE}={}", hex::encode("sg_abc"));
        headers.insert(header::COOKIE, HeaderValue::from_str(&value).unwrap());
        assert_eq!(cookie_token(&headers).as_deref(), Some("sg_abc"));
        headers.insert(
            header::COOKIE,
            HeaderValue::from_static("skillgraph_console=zz"),
        );
        assert_eq!(cookie_token(&headers), None);
    }

    #[test]
    fn the_cookie_is_http_only_strict_and_scoped_to_the_console() {
        let c = cookie("abc", 60, false);
        let c = c.to_str().unwrap();
        assert!(c.contains("HttpOnly") && c.contains("SameSite=Strict") && c.contains("Path=/ui"));
        assert!(!c.contains("Secure"));
        assert!(cookie("abc", 60, true)
            .to_str()
            .unwrap()
            .ends_with("; Secure"));
    }
}
