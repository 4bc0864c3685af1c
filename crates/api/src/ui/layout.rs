//! The page shell: head with the embedded assets, the navigation (a skip link first, the
//! current page marked), who is signed in, and the sign-in / sign-out controls.

use maud::{html, Markup, DOCTYPE};

use super::assets;
use super::auth::Viewer;
use super::BASE;

/// Which navigation entry a page belongs to.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Nav {
    Overview,
    Skills,
    Query,
    Graph,
    Jobs,
    Upload,
    None,
}

const ENTRIES: [(Nav, &str, &str); 6] = [
    (Nav::Overview, "", "Overview"),
    (Nav::Skills, "/skills", "Skills"),
    (Nav::Query, "/query", "Query"),
    (Nav::Graph, "/graph", "Graph"),
    (Nav::Jobs, "/jobs", "Jobs"),
    (Nav::Upload, "/upload", "Upload"),
];

fn head(title: &str) -> Markup {
    html! {
        head {
            meta charset="utf-8";
            meta name="viewport" content="width=device-width, initial-scale=1";
            meta name="color-scheme" content="light dark";
            title { (title) " · skillgraph console" }
            link rel="stylesheet" href=(assets::url("console.css"));
            link rel="icon" href=(assets::url("favicon.svg")) type="image/svg+xml";
            script src=(assets::url("console.js")) defer {}
        }
    }
}

/// A console page with navigation.
pub fn page(title: &str, viewer: &Viewer, nav: Nav, body: Markup) -> Markup {
    html! {
        (DOCTYPE)
        html lang="en" {
            (head(title))
            body {
                a.skip href="#main" { "Skip to content" }
                header.top {
                    a.brand href=(BASE) { "skillgraph" }
                    nav aria-label="Console" {
                        ul {
                            @for (entry, path, label) in ENTRIES {
                                li {
                                    a href={(BASE) (path)} aria-current=[(entry == nav).then_some("page")] { (label) }
                                }
                            }
                        }
                    }
                    div.who {
                        @match viewer.role {
                            Some(role) => {
                                span.badge { "signed in: " (role.as_str()) }
                                form.inline method="post" action={(BASE) "/logout"} {
                                    input type="hidden" name="csrf" value=(viewer.csrf);
                                    button.link type="submit" { "Sign out" }
                                }
                            }
                            None => {
                                @if viewer.stale_cookie { span.badge.warn { "token no longer valid" } }
                                a href={(BASE) "/login?next=" (super::format::url_encode(&viewer.here))} { "Sign in" }
                            }
                        }
                    }
                }
                main #main { (body) }
                footer.bottom {
                    "Times are shown in your browser's locale (UTC without JavaScript). "
                    a href="/openapi.yaml" { "API description" }
                }
            }
        }
    }
}

/// A page without navigation (error pages, which may have no viewer).
pub fn bare(title: &str, body: Markup) -> Markup {
    html! {
        (DOCTYPE)
        html lang="en" {
            (head(title))
            body {
                header.top { a.brand href=(BASE) { "skillgraph" } }
                main #main { (body) }
            }
        }
    }
}

/// A note at the top of a page after an action.
pub fn notice(text: Option<&str>) -> Markup {
    html! {
        @if let Some(t) = text { p.notice role="status" { (t) } }
    }
}

/// A hidden CSRF field for a form.
pub fn csrf(viewer: &Viewer) -> Markup {
    html! { input type="hidden" name="csrf" value=(viewer.csrf); }
}

/// A one-button form posting to `action` (operator actions).
pub fn action_button(viewer: &Viewer, action: &str, label: &str, class: &str) -> Markup {
    html! {
        form.inline method="post" action=(action) {
            (csrf(viewer))
            button type="submit" class=(class) { (label) }
        }
    }
}

/// Pager links for a listing: `offset` into `total` rows, `limit` per page; the offset travels
/// as `offset_name` beside the other `params`.
pub fn pager(
    base: &str,
    params: &[(&str, String)],
    offset_name: &str,
    offset: usize,
    limit: usize,
    total: usize,
) -> Markup {
    let link = |off: usize| {
        let mut p: Vec<(&str, String)> = params.to_vec();
        if off > 0 {
            p.push((offset_name, off.to_string()));
        }
        let q = super::format::query_string(&p);
        if q.is_empty() {
            base.to_string()
        } else {
            format!("{base}?{q}")
        }
    };
    let last = if total == 0 {
        0
    } else {
        (total - 1) / limit * limit
    };
    html! {
        nav.pager aria-label="Pages" {
            @if offset > 0 { a href=(link(offset.saturating_sub(limit))) rel="prev" { "← Previous" } }
            span { "Rows " (if total == 0 { 0 } else { offset + 1 }) "–" ((offset + limit).min(total)) " of " (total) }
            @if offset + limit < total {
                a href=(link(offset + limit)) rel="next" { "Next →" }
                a href=(link(last)) { "Last" }
            }
        }
    }
}
