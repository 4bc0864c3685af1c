//! Jobs: the refine queue with status filters, and one job's page with its live reward curve,
//! lease and worker, the refined skill judged beside its base at the target, and cancel
//! (operator).

use axum::extract::{Path, Query, State};
use axum::response::{IntoResponse, Redirect};
use axum::Form;
use maud::{html, Markup};
use serde::Deserialize;
use skillgraph_graph::Schema;

use super::auth::{CsrfForm, Viewer};
use super::charts::{line_chart, LineChart, Series};
use super::format::{num, optional_time, point_features, time, url_encode};
use super::layout::{self, Nav};
use super::{html_page, UiError, UiResult, BASE};
use crate::AppState;
use skillgraph_service::auth::Permission;
use skillgraph_store::jobs::{JobKind, JobRecord, JobStatus};

/// Rows per page of the queue.
const PAGE: usize = 25;
const STATUSES: [JobStatus; 5] = [
    JobStatus::Queued,
    JobStatus::Running,
    JobStatus::Succeeded,
    JobStatus::Failed,
    JobStatus::Cancelled,
];

fn status_badge(status: JobStatus) -> Markup {
    let class = match status {
        JobStatus::Queued => "status muted",
        JobStatus::Running => "status run",
        JobStatus::Succeeded => "status ok",
        JobStatus::Failed => "status bad",
        JobStatus::Cancelled => "status warn",
    };
    html! { span class=(class) data-status=(status.as_str()) { (status.as_str()) } }
}

/// "episode 120 of 450" from the worker's last report.
fn progress_text(job: &JobRecord) -> Markup {
    let p = job.progress.as_ref();
    let episode = p.and_then(|p| p["episode"].as_u64());
    html! {
        @match episode {
            Some(e) => { (e) " / " (job.episodes) " episodes"
                @if let Some(r) = p.and_then(|p| p["reward"].as_f64()) { ", reward " (num(r, 2)) } }
            None => span.muted { "0 / " (job.episodes) " episodes" },
        }
    }
}

/// The worker's judgement (`progress.judgement`): each bar criterion for the refined skill and
/// its base on the same evaluation episodes at the target, and whether the refined one was
/// admitted.
fn judgement_section(job: &JobRecord) -> Markup {
    let Some(j) = job
        .progress
        .as_ref()
        .map(|p| &p["judgement"])
        .filter(|j| j.is_object())
    else {
        return html! {};
    };
    let criteria = |side: &str| j[side]["criteria"].as_array().cloned().unwrap_or_default();
    let (refined, base) = (criteria("refined_bar"), criteria("base_bar"));
    let mark = |c: &serde_json::Value| {
        if c["passed"].as_bool() == Some(true) {
            "pass"
        } else if c["goal_only"].as_bool() == Some(true) {
            "goal missed"
        } else {
            "fail"
        }
    };
    let bar = |side: &str| j[side]["passed"].as_bool() == Some(true);
    let admitted = j["admitted"].as_bool() == Some(true);
    html! {
        section.card aria-labelledby="judged-h" {
            h2 #judged-h { "Judged at the target" }
            p {
                "Both skills on the same " (j["episodes"]) " evaluation episodes (seeds from " (j["first_seed"]) "). "
                @if admitted { span.status.ok { "admitted" } " — the refined skill beats its base." }
                @else { span.status.bad { "not admitted" } " — the refined skill does not beat its base, which stays the answer." }
            }
            table {
                thead { tr { th scope="col" { "criterion" } th scope="col" { "bar" } th scope="col" { "refined" } th scope="col" { "base" } } }
                tbody {
                    @for (r, b) in refined.iter().zip(&base) {
                        tr {
                            td { (r["name"].as_str().unwrap_or("")) }
                            td { (r["bar"].as_str().unwrap_or("")) }
                            td { (num(r["value"].as_f64().unwrap_or(f64::NAN), 3)) " (" (mark(r)) ")" }
                            td { (num(b["value"].as_f64().unwrap_or(f64::NAN), 3)) " (" (mark(b)) ")" }
                        }
                    }
                    tr {
                        td { "bar" } td { "all criteria" }
                        td { @if bar("refined_bar") { "pass" } @else { "fail" } }
                        td { @if bar("base_bar") { "pass" } @else { "fail" } }
                    }
                }
            }
        }
    }
}

#[derive(Deserialize, Default)]
pub struct ListParams {
    #[serde(default)]
    status: String,
    offset: Option<usize>,
}

pub async fn list(
    viewer: Viewer,
    State(state): State<AppState>,
    Query(p): Query<ListParams>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let status = match p.status.as_str() {
        "" | "all" => None,
        s => Some(
            JobStatus::parse(s)
                .ok_or_else(|| UiError::BadRequest(format!("unknown job status `{s}`")))?,
        ),
    };
    let offset = p.offset.unwrap_or(0);
    let (jobs, total) = state.service.jobs(status, PAGE, offset).await?;
    let current = status.map(|s| s.as_str()).unwrap_or("all");
    let body = html! {
        h1 { "Jobs" }
        p { "Refine jobs: a query whose decision is refine queues one; workers fine-tune the base skill on the queried features and add the result to the library. Qualify jobs: an upload queues one; a worker evaluates the uploaded skill at its class, and it is answered once it passes the library's bar." }
        nav.tabs aria-label="Job status" {
            ul {
                @for (value, label) in std::iter::once(("all", "all")).chain(STATUSES.iter().map(|s| (s.as_str(), s.as_str()))) {
                    li { a href={(BASE) "/jobs" @if value != "all" { "?status=" (value) }} aria-current=[(value == current).then_some("page")] { (label) } }
                }
            }
        }
        p #jobs-count { (total) " job" @if total != 1 { "s" } "." }
        div.scroll {
            table #jobs {
                caption.visually-hidden { "Jobs, newest first" }
                thead { tr {
                    th scope="col" { "job" } th scope="col" { "kind" } th scope="col" { "status" } th scope="col" { "base skill" } th scope="col" { "family" }
                    th scope="col" { "progress" } th scope="col" { "worker" } th scope="col" { "result" } th scope="col" { "queued" }
                } }
                tbody {
                    @for j in &jobs {
                        tr {
                            td { a href={(BASE) "/jobs/" (j.id)} { "#" (j.id) } }
                            td { (j.kind.as_str()) }
                            td { (status_badge(j.status)) }
                            td { a href={(BASE) "/skills/" (url_encode(&j.base_skill))} { (j.base_skill) } }
                            td { (j.family) }
                            td { (progress_text(j)) }
                            td { (j.lease_owner.as_deref().unwrap_or("—")) }
                            td { @match &j.result_skill { Some(s) => a href={(BASE) "/skills/" (url_encode(s))} { (s) }, None => span.muted { "—" } } }
                            td { (time(&j.created_at)) }
                        }
                    }
                    @if jobs.is_empty() { tr { td colspan="9" { span.muted { "No jobs with this status." } } } }
                }
            }
        }
        (layout::pager(&format!("{BASE}/jobs"), &[("status", p.status.clone())], "offset", offset, PAGE, total))
    };
    Ok(html_page(layout::page("Jobs", &viewer, Nav::Jobs, body)))
}

/// The reward curve the worker reported so far (`progress.curve`, every `curve_stride`-th
/// episode).
fn reward_chart(job: &JobRecord) -> Markup {
    let p = job.progress.as_ref();
    let stride = p
        .and_then(|p| p["curve_stride"].as_u64())
        .unwrap_or(1)
        .max(1) as f64;
    let points: Vec<(f64, f64)> = p
        .and_then(|p| p["curve"].as_array())
        .map(|c| {
            c.iter()
                .enumerate()
                .filter_map(|(i, v)| Some((i as f64 * stride + 1.0, v.as_f64()?)))
                .collect()
        })
        .unwrap_or_default();
    line_chart(&LineChart {
        id: &format!("job-{}-reward", job.id),
        title: &format!("Fine-tuning reward of job #{}", job.id),
        x_label: "episode",
        y_label: "episode reward",
        series: vec![Series {
            name: "reward per episode".into(),
            points,
        }],
    })
}

/// Status, lease, progress and reward curve; while the job is open the section names the URL
/// the script polls.
fn live_section(job: &JobRecord, schema: &Schema) -> Markup {
    let live = job
        .status
        .is_open()
        .then(|| format!("{BASE}/jobs/{}/live", job.id));
    let family = schema.families.iter().find(|f| f.name == job.family);
    html! {
        section.live #{"job-" (job.id) "-live"} data-live=[live] aria-live="polite" {
            dl.facts {
                dt { "status" } dd #job-status { (status_badge(job.status)) }
                dt { "progress" } dd { (progress_text(job)) }
                dt { "worker" } dd { (job.lease_owner.as_deref().unwrap_or("—")) }
                dt { "lease expires" } dd { (optional_time(job.lease_expires_at.as_deref())) }
                dt { "attempts" } dd { (job.attempts) }
                dt { "target environment" } dd { (point_features(&schema.environment, &job.environment)) }
                dt { "target task" } dd { @match family { Some(f) => (point_features(&f.features, &job.task)), None => (format!("{:?}", job.task)) } }
                @if let Some(s) = &job.result_skill { dt { "result" } dd { a href={(BASE) "/skills/" (url_encode(s))} { (s) } } }
                @if let Some(e) = &job.error { dt { "error" } dd.error-text { (e) } }
                dt { "updated" } dd { (time(&job.updated_at)) }
            }
            (reward_chart(job))
        }
    }
}

pub async fn page(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let id: i64 = id
        .parse()
        .map_err(|_| UiError::NotFound(format!("job `{id}` not found")))?;
    let job = state.service.job(id).await?;
    let schema = state.service.schema().await?;
    let body = html! {
        p { a href={(BASE) "/jobs"} { "← Jobs" } }
        @match job.kind {
            JobKind::Refine => {
                h1 { "Refine job #" (job.id) }
                p { "Fine-tunes " a href={(BASE) "/skills/" (url_encode(&job.base_skill))} { (job.base_skill) } " (" (job.family) ") for " (job.episodes) " episodes; queued " (time(&job.created_at)) "." }
            }
            JobKind::Qualify => {
                h1 { "Qualify job #" (job.id) }
                p { "Evaluates the uploaded " a href={(BASE) "/skills/" (url_encode(&job.base_skill))} { (job.base_skill) } " (" (job.family) ") at its class over " (job.episodes) " episodes; queued " (time(&job.created_at)) ". The skill page shows the figures and the verdict." }
            }
        }
        (live_section(&job, &schema))
        (judgement_section(&job))
        @if viewer.is_operator() && job.status.is_open() {
            section.card.danger aria-labelledby="cancel-h" {
                h2 #cancel-h { "Cancel" }
                p { "A running worker stops at its next heartbeat; the job produces no skill." }
                (layout::action_button(&viewer, &format!("{BASE}/jobs/{}/cancel", job.id), "Cancel this job", "danger"))
            }
        }
    };
    Ok(html_page(layout::page(
        &format!("Job #{id}"),
        &viewer,
        Nav::Jobs,
        body,
    )))
}

pub async fn live(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let id: i64 = id
        .parse()
        .map_err(|_| UiError::NotFound(format!("job `{id}` not found")))?;
    let job = state.service.job(id).await?;
    let schema = state.service.schema().await?;
    Ok(live_section(&job, &schema).into_response())
}

pub async fn cancel(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(id): Path<String>,
    Form(form): Form<CsrfForm>,
) -> UiResult {
    viewer.require_operator()?;
    viewer.check_csrf(&form.csrf)?;
    let id: i64 = id
        .parse()
        .map_err(|_| UiError::NotFound(format!("job `{id}` not found")))?;
    let job = state.service.cancel_job(id).await?;
    Ok(Redirect::to(&format!("{BASE}/jobs/{}", job.id)).into_response())
}
