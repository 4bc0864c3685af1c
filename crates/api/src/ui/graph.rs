//! Graph: the runs (with a live loss curve while one trains), the stored versions with
//! activation, and starting a retrain (operator).

use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use axum::Form;
use maud::{html, Markup};
use serde::Deserialize;
use serde_json::{json, Value};

use super::auth::{CsrfForm, Viewer};
use super::charts::{line_chart, LineChart, Series};
use super::format::{num, optional_time, time, url_encode};
use super::layout::{self, Nav};
use super::{html_page, UiError, UiResult, BASE};
use crate::AppState;
use skillgraph_service::auth::Permission;
use skillgraph_service::config::RetrainPolicy;
use skillgraph_service::training::Trigger;
use skillgraph_service::ServiceError;
use skillgraph_store::runs::{RunRecord, RunStatus};

/// Rows per page of runs and of versions.
const PAGE: usize = 20;
/// The loss terms drawn, in the engine's order.
const LOSS_TERMS: [&str; 6] = ["total", "ranking", "score", "calibration", "entity", "orth"];

fn run_status(status: RunStatus) -> Markup {
    let (class, text) = match status {
        RunStatus::Running => ("status run", "running"),
        RunStatus::Succeeded => ("status ok", "succeeded"),
        RunStatus::Failed => ("status bad", "failed"),
    };
    html! { span class=(class) { (text) } }
}

/// The runs as a table (the overview shows the last ones too).
pub fn runs_table(runs: &[RunRecord]) -> Markup {
    html! {
        div.scroll {
            table #runs {
                caption.visually-hidden { "Training runs, newest first" }
                thead { tr {
                    th scope="col" { "run" } th scope="col" { "status" } th scope="col" { "trigger" }
                    th.num scope="col" { "iterations" } th.num scope="col" { "last total loss" }
                    th scope="col" { "version" } th scope="col" { "started" } th scope="col" { "finished" }
                } }
                tbody {
                    @for r in runs {
                        tr {
                            td { a href={(BASE) "/graph/runs/" (r.id)} { "#" (r.id) } }
                            td { (run_status(r.status)) @if let Some(e) = &r.error { " " span.muted title=(e) { "(" (truncate(e, 60)) ")" } } }
                            td { (r.trigger) }
                            td.num { (r.iteration) " / " (r.iterations) }
                            td.num { @match r.losses.as_ref().and_then(|l| l["total"].as_f64()) { Some(t) => (num(t, 4)), None => span.muted { "—" } } }
                            td { @match &r.model_version { Some(v) => code { (v) }, None => span.muted { "—" } } }
                            td { (time(&r.created_at)) }
                            td { (optional_time(r.finished_at.as_deref())) }
                        }
                    }
                }
            }
        }
    }
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        format!("{}…", s.chars().take(n).collect::<String>())
    }
}

/// The loss curve of a run: one line per loss term.
fn loss_chart(run: &RunRecord) -> Markup {
    let points = run.curve.as_array().cloned().unwrap_or_default();
    let series = LOSS_TERMS
        .iter()
        .map(|term| Series {
            name: (*term).to_string(),
            points: points
                .iter()
                .filter_map(|p| Some((p["iteration"].as_f64()?, p["losses"][*term].as_f64()?)))
                .collect(),
        })
        .filter(|s| !s.points.is_empty())
        .collect();
    line_chart(&LineChart {
        id: &format!("run-{}-loss", run.id),
        title: &format!("Loss curve of run #{} (mean per iteration)", run.id),
        x_label: "iteration",
        y_label: "loss (dimensionless)",
        series,
    })
}

/// A run's progress and loss chart; while it runs the section names the URL the script polls.
fn run_live_section(run: &RunRecord) -> Markup {
    let live =
        (run.status == RunStatus::Running).then(|| format!("{BASE}/graph/runs/{}/live", run.id));
    html! {
        section.live #{"run-" (run.id) "-live"} data-live=[live] aria-live="polite" {
            p {
                "Run #" (run.id) ": " (run_status(run.status)) " — iteration " (run.iteration) " of " (run.iterations)
                @if let Some(t) = run.losses.as_ref().and_then(|l| l["total"].as_f64()) { ", total loss " (num(t, 4)) }
                @if run.status == RunStatus::Running { span.muted { " (updates every 2 s with JavaScript; reload otherwise)" } }
            }
            (loss_chart(run))
        }
    }
}

#[derive(Deserialize, Default)]
pub struct GraphParams {
    runs_offset: Option<usize>,
    versions_offset: Option<usize>,
    activated: Option<String>,
    started: Option<i64>,
}

#[derive(Default)]
struct TrainErrors {
    iterations: Option<String>,
    seed: Option<String>,
    form: Option<String>,
}

async fn render(
    viewer: &Viewer,
    state: &AppState,
    p: &GraphParams,
    train_values: (&str, &str),
    errors: &TrainErrors,
) -> Result<Markup, UiError> {
    let service = &state.service;
    let status = service.graph_status().await?;
    let runs_offset = p.runs_offset.unwrap_or(0);
    let versions_offset = p.versions_offset.unwrap_or(0);
    let (runs, runs_total) = service.training_runs(PAGE, runs_offset).await?;
    let (versions, versions_total) = service.model_versions(PAGE, versions_offset).await?;
    let live_run = match &status.training {
        Some(t) => Some(service.training_run(t.id).await?),
        None => None,
    };
    let notice = match (&p.activated, p.started) {
        (Some(v), _) => Some(format!("Version {v} is now active.")),
        (None, Some(id)) => Some(format!("Training run #{id} started.")),
        _ => None,
    };
    let retrain = match service.config().graph.retrain {
        RetrainPolicy::Off => "off (only manual runs)",
        RetrainPolicy::Immediate => "immediate (a run after each library change)",
        RetrainPolicy::Debounced => "debounced (a run once the library stops changing)",
    };
    let keep_versions = [("versions_offset", versions_offset.to_string())];
    let keep_runs = [("runs_offset", runs_offset.to_string())];
    Ok(html! {
        h1 { "Graph" }
        (layout::notice(notice.as_deref()))
        section.card aria-labelledby="status-h" {
            h2 #status-h { "Status" }
            dl.facts {
                dt { "active version" } dd { @match &status.active { Some(m) => code #graph-active { (m.version) }, None => span.muted { "none" } } }
                dt { "library" } dd { (status.active_skills) " active skills · fingerprint " code { (&status.library_fingerprint[..status.library_fingerprint.len().min(12)]) }
                    @if status.stale() { " · " span.status.warn { "the active version was trained on another library" } } }
                dt { "retrain policy" } dd { (retrain) }
            }
        }
        @if let Some(run) = &live_run {
            section aria-labelledby="live-h" {
                h2 #live-h { "Training now" }
                (run_live_section(run))
            }
        }
        @if viewer.is_operator() {
            section.card aria-labelledby="train-h" {
                h2 #train-h { "Start a retrain" }
                @if let Some(e) = &errors.form { p.field-error role="alert" { (e) } }
                form #train-form method="post" action={(BASE) "/graph/train"} {
                    (layout::csrf(viewer))
                    p.help { "Trains on the current library with the configured protocol; queries keep using the active version until the new one is activated. Leave a field empty to keep the configured value." }
                    div.row {
                        (number_field("iterations", "Iterations", train_values.0, "1", errors.iterations.as_deref()))
                        (number_field("seed", "Seed", train_values.1, "0", errors.seed.as_deref()))
                    }
                    button type="submit" disabled[status.training.is_some()] { "Start retrain" }
                    @if let Some(t) = &status.training { span.muted { " Run #" (t.id) " is still running." } }
                }
            }
        }
        section aria-labelledby="runs-h" {
            h2 #runs-h { "Runs" }
            @if runs.is_empty() { p.muted { "No runs yet." } } @else { (runs_table(&runs)) }
            (layout::pager(&format!("{BASE}/graph"), &keep_versions, "runs_offset", runs_offset, PAGE, runs_total))
        }
        section aria-labelledby="versions-h" {
            h2 #versions-h { "Versions" }
            div.scroll {
                table #versions {
                    caption.visually-hidden { "Stored graph model versions, newest first" }
                    thead { tr {
                        th scope="col" { "version" } th scope="col" { "state" } th scope="col" { "trained" }
                        th.num scope="col" { "skills" } th.num scope="col" { "centres first" } th.num scope="col" { "lowest centre score" }
                        th scope="col" { "run" } th scope="col" { span.visually-hidden { "actions" } }
                    } }
                    tbody {
                        @for v in &versions {
                            tr data-version=(v.version) {
                                td { code { (v.version) } }
                                td { @if v.active { span.status.ok { "active" } } @else { span.muted { "stored" } } }
                                td { (time(&v.created_at)) }
                                td.num { (v.skills) }
                                td.num { @if let (Some(a), Some(b)) = (v.summary["quality"]["centres_first"].as_u64(), v.summary["quality"]["skills"].as_u64()) { (a) " / " (b) } }
                                td.num { @if let Some(m) = v.summary["quality"]["min_centre_score"].as_f64() { (num(m, 3)) } }
                                td { @match v.run_id { Some(r) => a href={(BASE) "/graph/runs/" (r)} { "#" (r) }, None => span.muted { "imported" } } }
                                td {
                                    @if viewer.is_operator() && !v.active {
                                        (layout::action_button(viewer, &format!("{BASE}/graph/versions/{}/activate", url_encode(&v.version)), "Activate", "small"))
                                    }
                                }
                            }
                        }
                    }
                }
            }
            (layout::pager(&format!("{BASE}/graph"), &keep_runs, "versions_offset", versions_offset, PAGE, versions_total))
        }
    })
}

fn number_field(name: &str, label: &str, value: &str, min: &str, error: Option<&str>) -> Markup {
    let id = format!("train-{name}");
    let err_id = format!("{id}-error");
    html! {
        div.field {
            label for=(id) { (label) }
            input #(id) type="number" name=(name) min=(min) step="1" value=(value)
                aria-invalid=[error.map(|_| "true")] aria-describedby=[error.map(|_| err_id.clone())];
            @if let Some(e) = error { p.field-error #(err_id) role="alert" { (e) } }
        }
    }
}

pub async fn page(
    viewer: Viewer,
    State(state): State<AppState>,
    Query(p): Query<GraphParams>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let body = render(&viewer, &state, &p, ("", ""), &TrainErrors::default()).await?;
    Ok(html_page(layout::page("Graph", &viewer, Nav::Graph, body)))
}

pub async fn run_page(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let id: i64 = id
        .parse()
        .map_err(|_| UiError::NotFound(format!("training run `{id}` not found")))?;
    let run = state.service.training_run(id).await?;
    let body = html! {
        p { a href={(BASE) "/graph"} { "← Graph" } }
        h1 { "Training run #" (run.id) }
        dl.facts {
            dt { "status" } dd { (run_status(run.status)) }
            dt { "trigger" } dd { (run.trigger) }
            dt { "library" } dd { (run.skills) " skills · fingerprint " code { (&run.library_fingerprint[..run.library_fingerprint.len().min(12)]) } }
            dt { "started" } dd { (time(&run.created_at)) }
            dt { "finished" } dd { (optional_time(run.finished_at.as_deref())) }
            dt { "version" } dd { @match &run.model_version { Some(v) => code { (v) }, None => span.muted { "—" } } }
            @if let Some(e) = &run.error { dt { "error" } dd.error-text { (e) } }
        }
        (run_live_section(&run))
        details {
            summary { "Training configuration" }
            pre.code { (serde_json::to_string_pretty(&run.config).unwrap_or_default()) }
        }
    };
    Ok(html_page(layout::page(
        &format!("Run #{id}"),
        &viewer,
        Nav::Graph,
        body,
    )))
}

/// The live section alone, for the script's polling.
pub async fn run_live(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let id: i64 = id
        .parse()
        .map_err(|_| UiError::NotFound(format!("training run `{id}` not found")))?;
    let run = state.service.training_run(id).await?;
    Ok(run_live_section(&run).into_response())
}

#[derive(Deserialize)]
pub struct TrainForm {
    #[serde(default)]
    csrf: String,
    #[serde(default)]
    iterations: String,
    #[serde(default)]
    seed: String,
}

pub async fn train(
    viewer: Viewer,
    State(state): State<AppState>,
    Form(form): Form<TrainForm>,
) -> UiResult {
    viewer.require_operator()?;
    viewer.check_csrf(&form.csrf)?;
    let mut errors = TrainErrors::default();
    let mut overrides = serde_json::Map::new();
    for (name, text, slot) in [
        ("iterations", form.iterations.trim(), &mut errors.iterations),
        ("seed", form.seed.trim(), &mut errors.seed),
    ] {
        if text.is_empty() {
            continue;
        }
        match text.parse::<u64>() {
            Ok(n) => {
                overrides.insert(name.to_string(), json!(n));
            }
            Err(_) => *slot = Some("must be a whole number ≥ 0".into()),
        }
    }
    if errors.iterations.is_none() && errors.seed.is_none() {
        let config = (!overrides.is_empty()).then(|| Value::Object(overrides));
        match state
            .service
            .start_training(Trigger::Manual, config, false)
            .await
        {
            Ok(run) => {
                return Ok(Redirect::to(&format!("{BASE}/graph?started={}", run.id)).into_response())
            }
            Err(ServiceError::Input { field, message }) => {
                match field.trim_start_matches("config.") {
                    "iterations" => errors.iterations = Some(message),
                    "seed" => errors.seed = Some(message),
                    _ => errors.form = Some(format!("{field}: {message}")),
                }
            }
            Err(e @ (ServiceError::TrainingInProgress { .. } | ServiceError::Conflict { .. })) => {
                errors.form = Some(e.to_string());
            }
            Err(e) => return Err(e.into()),
        }
    }
    let body = render(
        &viewer,
        &state,
        &GraphParams::default(),
        (&form.iterations, &form.seed),
        &errors,
    )
    .await?;
    let status = if errors.form.is_some() && errors.iterations.is_none() && errors.seed.is_none() {
        StatusCode::CONFLICT
    } else {
        StatusCode::UNPROCESSABLE_ENTITY
    };
    Ok((status, layout::page("Graph", &viewer, Nav::Graph, body)).into_response())
}

pub async fn activate(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(version): Path<String>,
    Form(form): Form<CsrfForm>,
) -> Result<Response, UiError> {
    viewer.require_operator()?;
    viewer.check_csrf(&form.csrf)?;
    let active = state.service.activate(&version).await?;
    Ok(Redirect::to(&format!(
        "{BASE}/graph?activated={}",
        url_encode(&active.version)
    ))
    .into_response())
}
