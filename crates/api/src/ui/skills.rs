//! Skills: the filterable, paged table of the library, and one skill's page (classes, reward
//! curve, evaluation snapshot, weights download, retire).

use std::collections::BTreeMap;

use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, HeaderValue};
use axum::response::{IntoResponse, Redirect};
use axum::Form;
use maud::{html, Markup};
use serde::Deserialize;
use serde_json::Value;
use skillgraph_graph::manifest::{EnvClass, TaskClass};
use skillgraph_graph::Schema;

use super::auth::{CsrfForm, Viewer};
use super::charts::{line_chart, LineChart, Series};
use super::format::{bytes, class_features, num, optional_time, time, url_encode};
use super::layout::{self, Nav};
use super::{html_page, UiError, UiResult, BASE};
use crate::AppState;
use skillgraph_service::auth::Permission;
use skillgraph_store::skills::{SkillAdmission, SkillFilter, SkillRecord, SkillStatus};

/// Rows per page of the skills table.
const PAGE: usize = 25;
/// Window of the moving average drawn over a reward curve (episodes).
const REWARD_SMOOTHING: usize = 50;

#[derive(Deserialize, Default, Clone)]
pub struct ListParams {
    #[serde(default)]
    family: String,
    #[serde(default)]
    environment: String,
    #[serde(default)]
    task: String,
    /// `active` (default), `retired`, `all`.
    #[serde(default)]
    status: String,
    /// `any` (default), `yes`, `no`.
    #[serde(default)]
    weights: String,
    offset: Option<usize>,
    notice: Option<String>,
}

impl ListParams {
    fn pairs(&self) -> Vec<(&'static str, String)> {
        vec![
            ("family", self.family.clone()),
            ("environment", self.environment.clone()),
            ("task", self.task.clone()),
            ("status", self.status.clone()),
            ("weights", self.weights.clone()),
        ]
    }
}

/// The bar verdict of a skill's stored evaluation (`metrics.bar.passed`).
fn bar_cell(metrics: Option<&Value>) -> Markup {
    match metrics.and_then(|m| m["bar"]["passed"].as_bool()) {
        Some(true) => html! { span.status.ok { "pass" } },
        Some(false) => html! { span.status.bad { "fail" } },
        None => html! { span.muted { "—" } },
    }
}

/// The evaluation figures of the bar's criteria: `distance_error_ratio 0.21 · order 0.85`.
fn metric_cell(metrics: Option<&Value>) -> Markup {
    let criteria = metrics
        .and_then(|m| m["bar"]["criteria"].as_array())
        .cloned()
        .unwrap_or_default();
    html! {
        @if criteria.is_empty() { span.muted { "—" } }
        @for (i, c) in criteria.iter().enumerate() {
            @if i > 0 { br; }
            span.metric { (c["name"].as_str().unwrap_or("?")) " " (c["value"].as_f64().map(|v| num(v, 3)).unwrap_or_default()) }
        }
    }
}

fn select(name: &str, label: &str, value: &str, options: &[(String, String)]) -> Markup {
    let id = format!("filter-{name}");
    html! {
        div.field {
            label for=(id) { (label) }
            select #(id) name=(name) {
                @for (v, text) in options {
                    option value=(v) selected[v == value] { (text) }
                }
            }
        }
    }
}

pub async fn list(
    viewer: Viewer,
    State(state): State<AppState>,
    Query(p): Query<ListParams>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let service = &state.service;
    let schema = service.schema().await?;
    let envs = service.env_classes().await?;
    let tasks = service.task_classes().await?;
    let status = match p.status.as_str() {
        "" | "active" => Some(SkillStatus::Active),
        "retired" => Some(SkillStatus::Retired),
        "all" => None,
        other => {
            return Err(UiError::BadRequest(format!(
                "unknown status filter `{other}`"
            )))
        }
    };
    let has_weights = match p.weights.as_str() {
        "" | "any" => None,
        "yes" => Some(true),
        "no" => Some(false),
        other => {
            return Err(UiError::BadRequest(format!(
                "unknown weights filter `{other}`"
            )))
        }
    };
    let offset = p.offset.unwrap_or(0);
    let nonempty = |s: &str| (!s.is_empty()).then(|| s.to_string());
    let filter = SkillFilter {
        status,
        family: nonempty(&p.family),
        environment: nonempty(&p.environment),
        task: nonempty(&p.task),
        has_weights,
        limit: PAGE,
        offset,
    };
    let (skills, total) = service.list_skills(&filter).await?;
    let any = || (String::new(), "any".to_string());
    let families: Vec<(String, String)> = std::iter::once(any())
        .chain(
            schema
                .families
                .iter()
                .map(|f| (f.name.clone(), f.name.clone())),
        )
        .collect();
    let env_options: Vec<(String, String)> = std::iter::once(any())
        .chain(envs.iter().map(|e| (e.name.clone(), e.name.clone())))
        .collect();
    let task_options: Vec<(String, String)> = std::iter::once(any())
        .chain(
            tasks
                .iter()
                .map(|t| (t.name.clone(), format!("{} ({})", t.name, t.family))),
        )
        .collect();
    let opts = |pairs: &[(&str, &str)]| {
        pairs
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect::<Vec<_>>()
    };
    let body = html! {
        h1 { "Skills" }
        (layout::notice(p.notice.as_deref()))
        form.filters method="get" action={(BASE) "/skills"} role="search" aria-label="Filter skills" {
            (select("family", "Family", &p.family, &families))
            (select("environment", "Environment class", &p.environment, &env_options))
            (select("task", "Task class", &p.task, &task_options))
            (select("status", "Status", if p.status.is_empty() { "active" } else { &p.status }, &opts(&[("active", "active"), ("retired", "retired"), ("all", "all")])))
            (select("weights", "Weights", if p.weights.is_empty() { "any" } else { &p.weights }, &opts(&[("any", "any"), ("yes", "with weights"), ("no", "without weights")])))
            div.field.actions { button type="submit" { "Filter" } a href={(BASE) "/skills"} { "Reset" } }
        }
        p #skills-count { (total) " skill" @if total != 1 { "s" } " match." }
        div.scroll {
            table #skills {
                caption.visually-hidden { "Skills matching the filters, in the order they were added" }
                thead { tr {
                    th scope="col" { "name" } th scope="col" { "family" } th scope="col" { "environment" }
                    th scope="col" { "task features" } th.num scope="col" { "obs / act" }
                    th scope="col" { "evaluation" } th scope="col" { "bar" } th scope="col" { "status" } th scope="col" { "weights" }
                } }
                tbody {
                    @for s in &skills {
                        tr {
                            th scope="row" { a href={(BASE) "/skills/" (url_encode(&s.name))} { (s.name) } }
                            td { (s.family) }
                            td { (env_cell(&schema, &envs, &s.environment)) }
                            td { (task_cell(&schema, &tasks, &s.task)) }
                            td.num { (s.obs_dim) " / " (s.act_dim) }
                            td { (metric_cell(s.metrics.as_ref())) }
                            td { (bar_cell(s.metrics.as_ref())) }
                            td { (status_badge(s.status)) " " (admission_badge(s.admission)) }
                            td { @if s.weights.is_some() { "yes" } @else { span.muted { "no" } } }
                        }
                    }
                    @if skills.is_empty() { tr { td colspan="9" { span.muted { "No skill matches these filters." } } } }
                }
            }
        }
        (layout::pager(&format!("{BASE}/skills"), &p.pairs(), "offset", offset, PAGE, total))
    };
    Ok(html_page(layout::page(
        "Skills",
        &viewer,
        Nav::Skills,
        body,
    )))
}

fn status_badge(status: SkillStatus) -> Markup {
    match status {
        SkillStatus::Active => html! { span.status.ok { "active" } },
        SkillStatus::Retired => html! { span.status.muted { "retired" } },
    }
}

fn admission_badge(admission: SkillAdmission) -> Markup {
    match admission {
        SkillAdmission::Admitted => html! {},
        SkillAdmission::Pending => {
            html! { span.status.warn title="not answered until its qualification passes" { "pending" } }
        }
        SkillAdmission::Forced => {
            html! { span.status.bad title="forced by an operator without passing its qualification" { "forced" } }
        }
    }
}

/// The admission section of a skill's page: its state, the qualification's figures, who forced it.
fn admission_section(viewer: &Viewer, skill: &SkillRecord) -> Markup {
    let state = match skill.admission {
        SkillAdmission::Pending => "pending: listed, not answered until a worker's qualification in the simulator passes the library's bar at its class",
        SkillAdmission::Admitted => "admitted: answered by the graph",
        SkillAdmission::Forced => "forced: answered by the graph although it did not pass a qualification",
    };
    html! {
        section aria-labelledby="admission-h" {
            h2 #admission-h { "Admission " (admission_badge(skill.admission)) }
            p #admission-state { (state) }
            @if let Some(by) = &skill.forced_by { p #forced-by { "Forced by " (by) "." } }
            h3 { "Qualification" }
            @match &skill.qualification {
                Some(q) => (evaluation_table(q)),
                None => p.muted { @if skill.admission == SkillAdmission::Pending { "Waiting for a worker." } @else { "None: the skill was measured by its training (library and refined skills) or forced at upload." } },
            }
            @if viewer.is_operator() && skill.admission == SkillAdmission::Pending {
                section.card.danger aria-labelledby="force-h" {
                    h3 #force-h { "Force" }
                    p { "Admit the skill without a passing qualification. The service logs it and this page shows who forced it." }
                    (layout::action_button(viewer, &format!("{BASE}/skills/{}/force", url_encode(&skill.name)), "Force this skill into the library", "danger"))
                }
            }
        }
    }
}

fn env_cell(schema: &Schema, envs: &[EnvClass], name: &str) -> Markup {
    match envs.iter().find(|e| e.name == name) {
        Some(e) => {
            html! { span.class-name { (e.name) } br; span.small { (class_features(&schema.environment, &e.features)) } }
        }
        None => html! { (name) },
    }
}

fn task_cell(schema: &Schema, tasks: &[TaskClass], name: &str) -> Markup {
    let class = tasks.iter().find(|t| t.name == name);
    let family = class.and_then(|t| schema.families.iter().find(|f| f.name == t.family));
    match (class, family) {
        (Some(t), Some(f)) => {
            html! { span.class-name { (t.name) } br; span.small { (class_features(&f.features, &t.features)) } }
        }
        _ => html! { (name) },
    }
}

/// (episode, reward) and its moving average from a reward-curve CSV with a header row.
fn reward_series(csv: &str) -> Vec<Series> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::trim)
        .collect();
    let (Some(ep), Some(rw)) = (
        header.iter().position(|h| *h == "episode"),
        header.iter().position(|h| *h == "reward"),
    ) else {
        return vec![];
    };
    let points: Vec<(f64, f64)> = lines
        .filter_map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            Some((
                cells.get(ep)?.trim().parse().ok()?,
                cells.get(rw)?.trim().parse().ok()?,
            ))
        })
        .collect();
    let mut smooth = Vec::with_capacity(points.len());
    let mut sum = 0.0;
    for (i, (x, y)) in points.iter().enumerate() {
        sum += y;
        if i >= REWARD_SMOOTHING {
            sum -= points[i - REWARD_SMOOTHING].1;
        }
        if i + 1 >= REWARD_SMOOTHING {
            smooth.push((*x, sum / REWARD_SMOOTHING as f64));
        }
    }
    vec![
        Series {
            name: "reward per episode".into(),
            points,
        },
        Series {
            name: format!("mean of the last {REWARD_SMOOTHING} episodes"),
            points: smooth,
        },
    ]
}

/// The stored evaluation (`metrics.evaluation`): each figure's mean ± std.
fn evaluation_table(metrics: &Value) -> Markup {
    let eval = &metrics["evaluation"];
    let Some(map) = eval.as_object() else {
        return html! { p.muted { "No evaluation snapshot is stored for this skill." } };
    };
    html! {
        p { "Evaluated over " (eval["episodes"].as_u64().map(|n| n.to_string()).unwrap_or("?".into())) " episodes of "
            (eval["steps"].as_u64().map(|n| n.to_string()).unwrap_or("?".into())) " steps." }
        table.compact #evaluation {
            caption.visually-hidden { "Evaluation snapshot" }
            thead { tr { th scope="col" { "figure" } th.num scope="col" { "mean" } th.num scope="col" { "std" } } }
            tbody {
                @for (k, v) in map.iter().filter(|(_, v)| v.get("mean").is_some()) {
                    tr { th scope="row" { (k) } td.num { (v["mean"].as_f64().map(|x| num(x, 4)).unwrap_or_default()) } td.num { (v["std"].as_f64().map(|x| num(x, 4)).unwrap_or_default()) } }
                }
            }
        }
        @if let Some(criteria) = metrics["bar"]["criteria"].as_array() {
            h3 { "Bar " (bar_cell(Some(metrics))) }
            ul.criteria {
                @for c in criteria {
                    li { (c["name"].as_str().unwrap_or("?")) " " (c["value"].as_f64().map(|v| num(v, 3)).unwrap_or_default()) " (bar " (c["bar"].as_str().unwrap_or("?")) "): "
                        @if c["passed"].as_bool() == Some(true) { span.status.ok { "pass" } } @else { span.status.bad { "fail" } } }
                }
            }
        }
    }
}

pub async fn page(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let service = &state.service;
    let skill: SkillRecord = service.skill(&name).await?;
    let schema = service.schema().await?;
    let envs = service.env_classes().await?;
    let tasks = service.task_classes().await?;
    let curve = if skill.has_curve {
        Some(service.skill_curve(&name).await?)
    } else {
        None
    };
    let env = envs.iter().find(|e| e.name == skill.environment);
    let task = tasks.iter().find(|t| t.name == skill.task);
    let family = schema.families.iter().find(|f| f.name == skill.family);
    let features_table =
        |features: &[skillgraph_graph::schema::Feature],
         values: &BTreeMap<String, skillgraph_graph::manifest::ClassValue>| {
            html! {
                table.compact {
                    thead { tr { th scope="col" { "feature" } th scope="col" { "value" } th scope="col" { "unit" } } }
                    tbody {
                        @for f in features.iter().filter(|f| values.contains_key(&f.name)) {
                            tr { th scope="row" { (f.name) } td { (super::format::class_value(&values[&f.name], None)) } td { (f.unit.as_deref().unwrap_or("—")) } }
                        }
                    }
                }
            }
        };
    let body = html! {
        p { a href={(BASE) "/skills"} { "← Skills" } }
        h1 { "Skill " span #skill-name { (skill.name) } " " (status_badge(skill.status)) }
        dl.facts {
            dt { "family" } dd { (skill.family) }
            dt { "dimensions" } dd { (skill.obs_dim) " observations → " (skill.act_dim) " actions" }
            dt { "added" } dd { (time(&skill.created_at)) }
            @if skill.retired_at.is_some() { dt { "retired" } dd { (optional_time(skill.retired_at.as_deref())) } }
            dt { "provenance" } dd #provenance { (skill.provenance.as_deref().unwrap_or("—")) }
            dt { "weights" } dd {
                @match &skill.weights {
                    Some(w) => { a #weights-download href={(BASE) "/skills/" (url_encode(&skill.name)) "/weights"} download { "Download " (skill.name) ".safetensors" } " (" (bytes(w.size)) ", SHA-256 " code.hash { (w.sha256) } ")" }
                    None => span.muted { "none stored: the library lists this skill without a trained policy" },
                }
            }
        }
        div.cards {
            section.card aria-labelledby="env-h" {
                h2 #env-h { "Environment class " span.class-name { (skill.environment) } }
                @if let Some(e) = env { (features_table(&schema.environment, &e.features)) }
            }
            section.card aria-labelledby="task-h" {
                h2 #task-h { "Task class " span.class-name { (skill.task) } }
                @if let (Some(t), Some(f)) = (task, family) { (features_table(&f.features, &t.features)) }
            }
        }
        section aria-labelledby="curve-h" {
            h2 #curve-h { "Reward curve" }
            @match &curve {
                Some(csv) => (line_chart(&LineChart {
                    id: "reward",
                    title: &format!("Training reward of {}", skill.name),
                    x_label: "episode",
                    y_label: "episode reward",
                    series: reward_series(csv),
                })),
                None => p.muted { "No reward curve is stored for this skill." },
            }
        }
        (admission_section(&viewer, &skill))
        section aria-labelledby="eval-h" {
            h2 #eval-h { "Evaluation" }
            @match &skill.metrics {
                Some(m) => (evaluation_table(m)),
                None => p.muted { "No evaluation is stored for this skill." },
            }
        }
        @if viewer.is_operator() && skill.status == SkillStatus::Active {
            section.card.danger aria-labelledby="retire-h" {
                h2 #retire-h { "Retire" }
                p { "The skill leaves the library and the graph at the next retrain; its name, weights and history stay." }
                (layout::action_button(&viewer, &format!("{BASE}/skills/{}/retire", url_encode(&skill.name)), "Retire this skill", "danger"))
            }
        }
    };
    Ok(html_page(layout::page(
        &format!("Skill {}", skill.name),
        &viewer,
        Nav::Skills,
        body,
    )))
}

pub async fn weights(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let (bytes, sha256) = state.service.skill_weights(&name).await?;
    let mut headers = HeaderMap::new();
    headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/octet-stream"),
    );
    if let Ok(v) = HeaderValue::from_str(&format!("\"{sha256}\"")) {
        headers.insert(header::ETAG, v);
    }
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{name}.safetensors\"")) {
        headers.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok((headers, bytes).into_response())
}

pub async fn retire(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(name): Path<String>,
    Form(form): Form<CsrfForm>,
) -> UiResult {
    viewer.require_operator()?;
    viewer.check_csrf(&form.csrf)?;
    let skill = state.service.retire_skill(&name).await?;
    let to = format!("{BASE}/skills/{}", url_encode(&skill.name));
    Ok(Redirect::to(&to).into_response())
}

pub async fn force(
    viewer: Viewer,
    State(state): State<AppState>,
    Path(name): Path<String>,
    Form(form): Form<CsrfForm>,
) -> UiResult {
    viewer.require_operator()?;
    viewer.check_csrf(&form.csrf)?;
    let skill = state
        .service
        .force_skill(&name, &viewer.requester())
        .await?;
    let to = format!("{BASE}/skills/{}", url_encode(&skill.name));
    Ok(Redirect::to(&to).into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reward_curves_are_read_by_header_and_smoothed() {
        let mut csv = String::from("episode,reward,reward_std\n");
        for i in 1..=60 {
            csv.push_str(&format!("{i},{},0.1\n", i as f64));
        }
        let s = reward_series(&csv);
        assert_eq!(s[0].points.len(), 60);
        assert_eq!(s[1].points.len(), 60 - REWARD_SMOOTHING + 1);
        assert_eq!(s[1].points[0], (50.0, 25.5));
        assert!(reward_series("x,y\n1,2\n").is_empty());
    }
}
