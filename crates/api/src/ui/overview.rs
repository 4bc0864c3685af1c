//! Overview: readiness, the active graph version (when and on which library it was trained, its
//! quality figures), library size per family, open jobs, the last runs and request rates.

use std::collections::BTreeMap;
use std::sync::Arc;

use axum::extract::State;
use axum::response::Response;
use axum::Extension;
use maud::html;
use serde_json::Value;

use super::auth::Viewer;
use super::charts::{line_chart, LineChart, Series};
use super::format::{num, short, time};
use super::layout::{self, Nav};
use super::{graph, html_page, Console, UiError, BASE};
use crate::AppState;
use skillgraph_service::auth::Permission;
use skillgraph_store::jobs::JobStatus;
use skillgraph_store::skills::{SkillFilter, SkillStatus};

/// Runs listed on the overview.
const LAST_RUNS: usize = 5;

pub async fn page(
    viewer: Viewer,
    State(state): State<AppState>,
    Extension(console): Extension<Arc<Console>>,
) -> Result<Response, UiError> {
    viewer.require(Permission::Read)?;
    let service = &state.service;
    let status = service.graph_status().await?;
    let readiness = service.active_version();
    let library = service.library().await?;
    let mut per_family: BTreeMap<String, usize> = library
        .schema
        .families
        .iter()
        .map(|f| (f.name.clone(), 0))
        .collect();
    for skill in &library.skills {
        if let Some(task) = library.tasks.iter().find(|t| t.name == skill.task) {
            *per_family.entry(task.family.clone()).or_default() += 1;
        }
    }
    let retired = service
        .list_skills(&SkillFilter {
            status: Some(SkillStatus::Retired),
            limit: 1,
            ..SkillFilter::default()
        })
        .await?
        .1;
    let queued = service.jobs(Some(JobStatus::Queued), 1, 0).await?.1;
    let running = service.jobs(Some(JobStatus::Running), 1, 0).await?.1;
    let (runs, runs_total) = service.training_runs(LAST_RUNS, 0).await?;
    let stale = status.stale();
    let rates = console.rates.rates();
    let body = html! {
        h1 { "Overview" }
        div.cards {
            section.card aria-labelledby="readiness-h" {
                h2 #readiness-h { "Readiness" }
                @match &readiness {
                    Ok(version) => p { span.status.ok { "ready" } " — queries are answered by " code #active-version { (version) } },
                    Err(e) => p { span.status.bad { "not ready" } " — " (e.to_string()) },
                }
                @if let Some(run) = &status.training {
                    p { "Training run " a href={(BASE) "/graph/runs/" (run.id)} { "#" (run.id) } " in progress: iteration " (run.iteration) " of " (run.iterations) "." }
                }
            }
            section.card.wide aria-labelledby="active-h" {
                h2 #active-h { "Active graph version" }
                @match &status.active {
                    Some(m) => {
                        dl.facts {
                            dt { "version" } dd #overview-version { code { (m.version) } }
                            dt { "trained" } dd { (time(&m.created_at)) @if let Some(r) = m.run_id { " by run " a href={(BASE) "/graph/runs/" (r)} { "#" (r) } } @else { " (imported)" } }
                            dt { "library" } dd { code title=(m.library_fingerprint) { (&m.library_fingerprint[..m.library_fingerprint.len().min(12)]) } " · " (m.skills) " skills"
                                @if stale { " · " span.status.warn { "stale: the library changed since" } } @else { " · " span.status.ok { "current" } } }
                            (quality_facts(&m.summary))
                        }
                    }
                    None => p.muted { "No version is active yet." },
                }
            }
            section.card aria-labelledby="library-h" {
                h2 #library-h { "Library" }
                table.compact {
                    caption.visually-hidden { "Active skills per family" }
                    thead { tr { th scope="col" { "family" } th.num scope="col" { "active skills" } } }
                    tbody {
                        @for (family, n) in &per_family {
                            tr { td { a href={(BASE) "/skills?family=" (super::format::url_encode(family))} { (family) } } td.num { (n) } }
                        }
                    }
                    tfoot { tr { th scope="row" { "total" } td.num { (library.skills.len()) } } }
                }
                p.muted { (retired) " retired skill" @if retired != 1 { "s" } " kept for reference." }
            }
            section.card aria-labelledby="jobs-h" {
                h2 #jobs-h { "Open refine jobs" }
                p.big { a href={(BASE) "/jobs?status=queued"} { (queued) " queued" } " · " a href={(BASE) "/jobs?status=running"} { (running) " running" } }
            }
        }
        section aria-labelledby="runs-h" {
            h2 #runs-h { "Last training runs" }
            @if runs.is_empty() { p.muted { "No runs yet." } } @else {
                (graph::runs_table(&runs))
                @if runs_total > LAST_RUNS { p { a href={(BASE) "/graph"} { "All " (runs_total) " runs" } } }
            }
        }
        section aria-labelledby="rates-h" {
            h2 #rates-h { "Request rates" }
            @if !console.rates.recording() {
                p.muted { "Metrics are not recorded in this process." }
            } @else {
                @match &rates {
                    None => p.muted { "Collecting: the console samples the request counters every " (super::rates::INTERVAL.as_secs()) " s and keeps five minutes; reload in a few seconds." },
                    Some(r) => {
                        p { "Over the last " (r.window.as_secs()) " s (samples every " (super::rates::INTERVAL.as_secs()) " s, five minutes kept), from " code { "http_requests_total" } "." }
                        (line_chart(&LineChart {
                            id: "rates",
                            title: "Requests per second, all routes",
                            x_label: "time (s, 0 = now)",
                            y_label: "requests / s",
                            series: vec![Series { name: "all routes".into(), points: r.history.clone() }],
                        }))
                        table.compact {
                            caption.visually-hidden { "Requests per second per route" }
                            thead { tr { th scope="col" { "method" } th scope="col" { "route" } th.num scope="col" { "requests / s" } th.num scope="col" { "errors (4xx, 5xx) / s" } } }
                            tbody {
                                @for (method, route, rate, errors) in r.routes.iter().take(12) {
                                    tr { td { (method) } td { code { (route) } } td.num { (num(*rate, 3)) } td.num { (num(*errors, 3)) } }
                                }
                                @if r.routes.is_empty() { tr { td colspan="4" { span.muted { "No requests in the window." } } } }
                            }
                        }
                    }
                }
            }
        }
    };
    Ok(html_page(layout::page(
        "Overview",
        &viewer,
        Nav::Overview,
        body,
    )))
}

/// The quality and training figures of a model version's summary.
pub fn quality_facts(summary: &Value) -> maud::Markup {
    let q = &summary["quality"];
    let stats = &summary["stats"];
    html! {
        @if let (Some(first), Some(n)) = (q["centres_first"].as_u64(), q["skills"].as_u64()) {
            dt { "class centres ranked first" } dd { (first) " of " (n)
                @if q["all_centres_first"].as_bool() == Some(true) { " " span.status.ok { "all" } } }
        }
        @if let Some(min) = q["min_centre_score"].as_f64() {
            dt { "lowest centre score" } dd { (num(min, 3)) }
        }
        @if let Some(it) = stats["iterations_run"].as_u64() {
            dt { "training" } dd { (it) " iterations in " (short(stats["seconds"].as_f64().unwrap_or(0.0))) " s"
                @if stats["stopped_early"].as_bool() == Some(true) { " (stopped early)" } }
        }
        @if let Some(loss) = stats["final_losses"]["total"].as_f64() {
            dt { "final loss" } dd { (num(loss, 4)) }
        }
    }
}
