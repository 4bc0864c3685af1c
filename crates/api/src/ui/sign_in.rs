//! The sign-in and sign-out pages: the token form, the cookie it sets (see [`super::auth`]), and
//! where the browser goes next.

use axum::extract::{Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Redirect, Response};
use axum::Form;
use maud::html;
use serde::Deserialize;

use super::auth::{cookie, over_https, CsrfForm, Viewer, COOKIE_MAX_AGE_SECONDS};
use super::{layout, UiResult, BASE};
use crate::AppState;

/// Where to go after signing in: only console paths (no other host, no scheme-relative URL).
fn safe_next(next: Option<&str>) -> String {
    match next {
        Some(n)
            if (n == BASE || n.starts_with("/ui/") || n.starts_with("/ui?"))
                && !n.contains("//")
                && !n.contains('\\') =>
        {
            n.to_string()
        }
        _ => BASE.to_string(),
    }
}

#[derive(Deserialize)]
pub struct NextParam {
    next: Option<String>,
}

fn login_markup(viewer: &Viewer, next: &str, error: Option<&str>) -> maud::Markup {
    layout::page(
        "Sign in",
        viewer,
        layout::Nav::None,
        html! {
            h1 { "Sign in" }
            p {
                "Reading is " @if viewer.anonymous_reads { "open to everyone on this server; " }
                @else { "limited to token holders on this server; " }
                "operator actions (upload, retire, retrain, activate, cancel) need an operator token. "
                "The first start writes one to " code { "<data_dir>/operator.token" } "; "
                code { "skillgraph token create --role operator" } " makes more."
            }
            form.card method="post" action={(BASE) "/login"} {
                input type="hidden" name="csrf" value=(viewer.csrf);
                input type="hidden" name="next" value=(next);
                div.field {
                    label for="token" { "API token" }
                    input #token type="password" name="token" required autocomplete="off"
                        aria-describedby="token-help" aria-invalid=[error.map(|_| "true")];
                    @if let Some(e) = error { p.field-error #token-error role="alert" { (e) } }
                    p.help #token-help {
                        "Kept in an HttpOnly, SameSite=Strict cookie for the console's pages only (12 h)."
                    }
                }
                button type="submit" { "Sign in" }
            }
        },
    )
}

pub async fn login_page(viewer: Viewer, Query(p): Query<NextParam>) -> Response {
    let next = safe_next(p.next.as_deref());
    login_markup(&viewer, &next, None).into_response()
}

#[derive(Deserialize)]
pub struct LoginForm {
    #[serde(default)]
    token: String,
    #[serde(default)]
    next: Option<String>,
    #[serde(default)]
    csrf: String,
}

pub async fn login(
    viewer: Viewer,
    State(state): State<AppState>,
    headers: HeaderMap,
    Form(form): Form<LoginForm>,
) -> UiResult {
    viewer.check_csrf(&form.csrf)?;
    let next = safe_next(form.next.as_deref());
    let token = form.token.trim();
    let role = if token.is_empty() {
        None
    } else {
        state
            .service
            .authenticate(token)
            .await?
            .and_then(|caller| caller.role)
    };
    if role.is_none() {
        let message = if token.is_empty() {
            "Enter a token."
        } else {
            "Unknown token: the server has no token like this one."
        };
        let page = login_markup(&viewer, &next, Some(message));
        return Ok((StatusCode::UNAUTHORIZED, page).into_response());
    }
    let mut response = Redirect::to(&next).into_response();
    response.headers_mut().insert(
        header::SET_COOKIE,
        cookie(
            &hex::encode(token.as_bytes()),
            COOKIE_MAX_AGE_SECONDS,
            over_https(&headers),
        ),
    );
    Ok(response)
}

pub async fn logout(viewer: Viewer, headers: HeaderMap, Form(form): Form<CsrfForm>) -> UiResult {
    viewer.check_csrf(&form.csrf)?;
    let mut response = Redirect::to(BASE).into_response();
    response
        .headers_mut()
        .insert(header::SET_COOKIE, cookie("", 0, over_https(&headers)));
    Ok(response)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn next_stays_inside_the_console() {
        assert_eq!(
            safe_next(Some("/ui/skills?family=flocking")),
            "/ui/skills?family=flocking"
        );
        assert_eq!(safe_next(Some("/ui")), "/ui");
        assert_eq!(safe_next(Some("//evil.example/ui/")), "/ui");
        assert_eq!(safe_next(Some("https://evil.example/")), "/ui");
        assert_eq!(safe_next(Some("/ui/..//evil")), "/ui");
        assert_eq!(safe_next(Some("/uix")), "/ui");
        assert_eq!(safe_next(None), "/ui");
    }
}
