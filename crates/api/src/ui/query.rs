//! Query: a form generated from the schema (the environment's and one family's features with
//! their units, categorical features as selects, optional thresholds), the answer as score bars
//! with α_high and α_low, the decision, the excluded candidates, and the query as curl.

use std::collections::BTreeMap;

use axum::extract::{Query as QueryString, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::IntoResponse;
use axum::Form;
use maud::{html, Markup};
use serde::Deserialize;
use serde_json::{json, Map, Value};
use skillgraph_graph::decision::Decision;
use skillgraph_graph::schema::{Feature, FeatureInput};
use skillgraph_graph::{DecisionKind, Query, Schema};

use super::auth::Viewer;
use super::charts::{score_bars, Bar, BarRole};
use super::format::{num, url_encode};
use super::layout::{self, Nav};
use super::{html_page, UiError, UiResult, BASE};
use crate::AppState;
use skillgraph_marl::atlas::Expected;
use skillgraph_marl::bars::BarMetrics;
use skillgraph_service::auth::Caller;
use skillgraph_service::auth::Permission;
use skillgraph_service::jobs::Answer;
use skillgraph_service::ServiceError;

/// Ranking rows asked for when the form leaves `top_k` at its default.
const DEFAULT_TOP_K: &str = "10";
/// What the acting skills are expected to do at the query (the outcome atlas), beside the decision.
fn expected_section(expected: Option<&Expected>) -> Markup {
    let Some(e) = expected else {
        return html! { p.muted #expected { "Expected outcome: the atlas has no entry for the acting skills in this arena." } };
    };
    let figures: Vec<(&str, f64)> = match e.metrics {
        BarMetrics::Flocking {
            distance_error_ratio,
            order,
        } => {
            vec![
                ("distance error / d_ref", distance_error_ratio),
                ("order", order),
            ]
        }
        BarMetrics::Adversarial {
            win_rate,
            red_alive,
            green_alive,
        } => vec![
            ("win rate", win_rate),
            ("red alive", red_alive),
            ("green alive", green_alive),
        ],
    };
    html! {
        div #expected {
            h3 { "Expected outcome "
                @if e.misses_bar { span.status.bad { "misses the library's bar" } } @else { span.status.ok { "meets the library's bar" } } }
            p { @for (i, (name, value)) in figures.iter().enumerate() { @if i > 0 { ", " } (name) " " (num(*value, 3)) } "." }
            p.muted { "Interpolated from " (e.cells.len()) " atlas cell" @if e.cells.len() != 1 { "s" } " measured in the simulator (docs/answers.md)." }
        }
    }
}

/// The optional decision settings, as form fields and query keys.
const OPTIONS: [(&str, &str, &str); 4] = [
    (
        "alpha_high",
        "α_high (select above)",
        "0 < α_low ≤ α_high < 1",
    ),
    (
        "alpha_low",
        "α_low (refine at or below)",
        "0 < α_low ≤ α_high < 1",
    ),
    ("max_blend", "Most skills in a blend", "a whole number ≥ 1"),
    ("top_k", "Ranking rows", "a whole number ≥ 1"),
];

/// The submitted form: every field by name (`env.<feature>`, `task.<feature>`, options).
struct Submitted {
    fields: BTreeMap<String, String>,
}

impl Submitted {
    fn get(&self, name: &str) -> &str {
        self.fields.get(name).map(|s| s.trim()).unwrap_or("")
    }
}

/// A feature value as the API takes it: a number when it reads as one, else the text (a
/// category label, or something the engine will reject naming the field).
fn feature_value(text: &str) -> Value {
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() => json!(x),
        _ => json!(text),
    }
}

fn features_input(features: &[Feature], prefix: &str, form: &Submitted) -> BTreeMap<String, Value> {
    features
        .iter()
        .filter(|f| !form.get(&format!("{prefix}.{}", f.name)).is_empty())
        .map(|f| {
            (
                f.name.clone(),
                feature_value(form.get(&format!("{prefix}.{}", f.name))),
            )
        })
        .collect()
}

/// The query from the form, the same as JSON for curl, or the fields the form itself rejects.
fn build(
    schema: &Schema,
    family: &str,
    form: &Submitted,
) -> Result<(Query, Value), BTreeMap<String, String>> {
    let task_features = schema
        .families
        .iter()
        .find(|f| f.name == family)
        .map(|f| f.features.as_slice())
        .unwrap_or(&[]);
    let environment = features_input(&schema.environment, "env", form);
    let task = features_input(task_features, "task", form);
    let mut errors = BTreeMap::new();
    let mut body = Map::new();
    body.insert("environment".into(), json!(environment));
    body.insert("family".into(), json!(family));
    body.insert("task".into(), json!(task));
    let mut float = |name: &str| -> Option<f64> {
        let text = form.get(name);
        if text.is_empty() {
            return None;
        }
        match text.parse::<f64>() {
            Ok(x) if x.is_finite() => {
                body.insert(name.into(), json!(x));
                Some(x)
            }
            _ => {
                errors.insert(name.to_string(), "must be a number".to_string());
                None
            }
        }
    };
    let alpha_high = float("alpha_high");
    let alpha_low = float("alpha_low");
    let mut whole = |name: &str| -> Option<usize> {
        let text = form.get(name);
        if text.is_empty() {
            return None;
        }
        match text.parse::<usize>() {
            Ok(n) => {
                body.insert(name.into(), json!(n));
                Some(n)
            }
            Err(_) => {
                errors.insert(name.to_string(), "must be a whole number ≥ 1".to_string());
                None
            }
        }
    };
    let max_blend = whole("max_blend");
    let top_k = whole("top_k");
    let span_guard = match form.get("span_guard") {
        "on" => Some(true),
        "off" => Some(false),
        _ => None,
    };
    if let Some(g) = span_guard {
        body.insert("span_guard".into(), json!(g));
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let query = Query {
        environment: FeatureInput::Named(environment),
        family: family.to_string(),
        task: FeatureInput::Named(task),
        alpha_high,
        alpha_low,
        max_blend,
        span_guard,
        top_k,
    };
    Ok((query, Value::Object(body)))
}

/// The form field an engine error names: `task.d_ref` → `task.d_ref`, `environment.length` →
/// `env.length`, `environment` / `task` → the first feature's field.
fn field_of(error_field: &str) -> String {
    match error_field.split_once('.') {
        Some(("environment", rest)) => format!("env.{rest}"),
        _ if error_field == "environment" => "env".into(),
        _ => error_field.to_string(),
    }
}

/// A shell-safe single-quoted word.
fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn curl(headers: &HeaderMap, body: &Value, needs_token: bool) -> String {
    let host = headers
        .get(header::HOST)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("localhost:8080");
    let scheme = match headers
        .get("x-forwarded-proto")
        .and_then(|v| v.to_str().ok())
    {
        Some(p) if p.eq_ignore_ascii_case("https") => "https",
        _ => "http",
    };
    let auth = if needs_token {
        " -H \"authorization: Bearer $SKILLGRAPH_TOKEN\""
    } else {
        ""
    };
    format!(
        "curl -s {} -H 'content-type: application/json'{auth} -d {}",
        shell_quote(&format!("{scheme}://{host}/v1/query")),
        shell_quote(&body.to_string())
    )
}

fn field_error(errors: &BTreeMap<String, String>, name: &str, id: &str) -> Markup {
    html! {
        @if let Some(e) = errors.get(name) { p.field-error #{(id) "-error"} role="alert" { (e) } }
    }
}

fn feature_input(
    f: &Feature,
    prefix: &str,
    form: &Submitted,
    errors: &BTreeMap<String, String>,
) -> Markup {
    let name = format!("{prefix}.{}", f.name);
    let id = format!("q-{prefix}-{}", f.name);
    let value = form.get(&name);
    let invalid = errors.contains_key(&name);
    let described = format!(
        "{id}-help{}",
        if invalid {
            format!(" {id}-error")
        } else {
            String::new()
        }
    );
    html! {
        div.field {
            label for=(id) { (f.name) @if let Some(u) = &f.unit { " (" (u) ")" } }
            @match &f.categories {
                Some(categories) => {
                    select #(id) name=(name) aria-invalid=[invalid.then_some("true")] aria-describedby=(described) {
                        @for (label, code) in categories {
                            option value=(label) selected[value == label || value == num(*code, 0)] { (label) " (" (num(*code, 0)) ")" }
                        }
                    }
                }
                None => {
                    input #(id) type="text" inputmode="decimal" name=(name) value=(value) required
                        aria-invalid=[invalid.then_some("true")] aria-describedby=(described);
                }
            }
            p.help #{(id) "-help"} { "tolerance ± " (f.tolerance) }
            (field_error(errors, &name, &id))
        }
    }
}

struct Rendered<'a> {
    family: &'a str,
    form: &'a Submitted,
    errors: BTreeMap<String, String>,
    answer: Option<(Answer, f64, f64)>,
    curl: Option<String>,
    general_error: Option<String>,
}

fn decision_summary(d: &Decision) -> Markup {
    html! {
        @match d.kind {
            DecisionKind::Select => { span.kind { "select" } " " span.skill { (d.base) } },
            DecisionKind::Blend => { span.kind { "blend" } " "
                @for (i, m) in d.skills.iter().enumerate() { @if i > 0 { " + " } span.skill { (m.skill) } " " span.weight { (num(m.weight, 2)) } } },
            DecisionKind::Refine => { span.kind { "refine" } " from " span.skill { (d.base) } },
        }
    }
}

fn page_body(viewer: &Viewer, schema: &Schema, r: &Rendered) -> Markup {
    let family = schema.families.iter().find(|f| f.name == r.family);
    html! {
        h1 { "Query" }
        p { "Ask the graph which skill fits an environment and a task: the answer ranks the skills by score S and decides to select one, blend several, or refine." }
        form.family-switch method="get" action={(BASE) "/query"} {
            div.field {
                label for="q-family-switch" { "Task family" }
                select #q-family-switch name="family" data-autosubmit {
                    @for f in &schema.families { option value=(f.name) selected[f.name == r.family] { (f.name) } }
                }
            }
            button.secondary type="submit" { "Switch family" }
        }
        @if let Some(e) = &r.general_error { p.field-error role="alert" #query-error { (e) } }
        form #query-form method="post" action={(BASE) "/query"} {
            (layout::csrf(viewer))
            input type="hidden" name="family" value=(r.family);
            fieldset {
                legend { "Environment" }
                div.row { @for f in &schema.environment { (feature_input(f, "env", r.form, &r.errors)) } }
            }
            fieldset {
                legend { "Task: " (r.family) }
                div.row {
                    @match family {
                        Some(f) => { @for feat in &f.features { (feature_input(feat, "task", r.form, &r.errors)) } },
                        None => p.field-error { "Unknown family." },
                    }
                }
            }
            details open[OPTIONS.iter().any(|(n, _, _)| r.errors.contains_key(*n))] {
                summary { "Decision settings (optional)" }
                div.row {
                    @for (name, label, help) in OPTIONS {
                        @let id = format!("q-{name}");
                        div.field {
                            label for=(id) { (label) }
                            @let value = if name == "top_k" && !r.form.fields.contains_key("top_k") { DEFAULT_TOP_K } else { r.form.get(name) };
                            input #(id) type="text" inputmode="decimal" name=(name) value=(value) aria-describedby={(id) "-help"}
                                aria-invalid=[r.errors.contains_key(name).then_some("true")];
                            p.help #{(id) "-help"} { (help) "; empty: the server's setting" }
                            (field_error(&r.errors, name, &id))
                        }
                    }
                    div.field {
                        label for="q-span_guard" { "Span guard" }
                        select #q-span_guard name="span_guard" {
                            @for (v, l) in [("", "server's setting"), ("on", "on: refine outside the blend's class span"), ("off", "off")] {
                                option value=(v) selected[r.form.get("span_guard") == v] { (l) }
                            }
                        }
                    }
                }
            }
            button type="submit" { "Ask" }
        }
        @if let Some((answer, alpha_high, alpha_low)) = &r.answer {
            @let result = &answer.result;
            @let d = &result.decision;
            section #answer aria-labelledby="answer-h" {
                h2 #answer-h { "Answer" }
                p.decision #decision { (decision_summary(d)) }
                p { (d.reason) }
                @if let Some(job) = &answer.job {
                    p #refine-job { "Refine job " a href={(BASE) "/jobs/" (job.id)} { "#" (job.id) } " (" (job.status.as_str()) "); meanwhile the base skill runs." }
                }
                (expected_section(answer.expected.as_ref()))
                p.muted { "Answered by graph version " code { (result.model_version) } "." }
                @let chosen: Vec<&str> = d.skills.iter().map(|m| m.skill.as_str()).collect();
                @let bars: Vec<Bar> = result.ranking.iter().map(|s| Bar {
                    label: s.skill.to_string(),
                    value: s.score,
                    role: if chosen.contains(&&*s.skill) { BarRole::Chosen }
                          else if d.excluded.iter().any(|e| *e.skill == *s.skill) { BarRole::Excluded }
                          else { BarRole::Other },
                }).collect();
                (score_bars("scores", &format!("Top {} scores", bars.len()), &bars, *alpha_high, *alpha_low))
                @if !d.excluded.is_empty() {
                    h3 { "Excluded candidates" }
                    table.compact #excluded {
                        thead { tr { th scope="col" { "skill" } th.num scope="col" { "S" } th scope="col" { "reason" } } }
                        tbody { @for e in &d.excluded { tr { td { (e.skill) } td.num { (num(e.score, 3)) } td { (e.reason) } } } }
                    }
                }
                details {
                    summary { "Ranking as a table" }
                    table.compact #ranking {
                        thead { tr { th.num scope="col" { "#" } th scope="col" { "skill" } th.num scope="col" { "S" } th.num scope="col" { "S_e" } th.num scope="col" { "S_t" } } }
                        tbody { @for (i, s) in result.ranking.iter().enumerate() {
                            tr { td.num { (i + 1) } td { a href={(BASE) "/skills/" (url_encode(&s.skill))} { (s.skill) } } td.num { (num(s.score, 4)) } td.num { (num(s.env_score, 4)) } td.num { (num(s.task_score, 4)) } }
                        } }
                    }
                }
            }
        }
        @if let Some(c) = &r.curl {
            section aria-labelledby="curl-h" {
                h2 #curl-h { "The same query with curl" }
                div.copy {
                    pre.code #curl { code { (c) } }
                    button.secondary type="button" data-copy="curl" hidden { "Copy" }
                }
            }
        }
    }
}

#[derive(Deserialize, Default)]
pub struct FamilyParam {
    family: Option<String>,
}

fn pick_family(schema: &Schema, asked: Option<&str>) -> Result<String, UiError> {
    match asked {
        Some(f) if schema.families.iter().any(|x| x.name == f) => Ok(f.to_string()),
        Some(f) => Err(UiError::BadRequest(format!("unknown family `{f}`"))),
        None => schema
            .families
            .first()
            .map(|f| f.name.clone())
            .ok_or_else(|| UiError::BadRequest("the schema has no task family".into())),
    }
}

pub async fn form(
    viewer: Viewer,
    State(state): State<AppState>,
    QueryString(p): QueryString<FamilyParam>,
) -> UiResult {
    viewer.require(Permission::Read)?;
    let schema = state.service.schema().await?;
    let family = pick_family(&schema, p.family.as_deref())?;
    let form = Submitted {
        fields: BTreeMap::new(),
    };
    let r = Rendered {
        family: &family,
        form: &form,
        errors: BTreeMap::new(),
        answer: None,
        curl: None,
        general_error: None,
    };
    Ok(html_page(layout::page(
        "Query",
        &viewer,
        Nav::Query,
        page_body(&viewer, &schema, &r),
    )))
}

pub async fn submit(
    viewer: Viewer,
    State(state): State<AppState>,
    headers: HeaderMap,
    Form(fields): Form<Vec<(String, String)>>,
) -> UiResult {
    viewer.require(Permission::Query)?;
    let form = Submitted {
        fields: fields.into_iter().collect(),
    };
    viewer.check_csrf(form.get("csrf"))?;
    let schema = state.service.schema().await?;
    let family = pick_family(&schema, Some(form.get("family")))?;
    let mut r = Rendered {
        family: &family,
        form: &form,
        errors: BTreeMap::new(),
        answer: None,
        curl: None,
        general_error: None,
    };
    let status = match build(&schema, &family, &form) {
        Err(errors) => {
            r.errors = errors;
            StatusCode::UNPROCESSABLE_ENTITY
        }
        Ok((query, body)) => {
            r.curl = Some(curl(&headers, &body, viewer.api_needs_token()));
            let defaults = &state.service.config().graph.decision;
            let alphas = (
                query.alpha_high.unwrap_or(defaults.alpha_high),
                query.alpha_low.unwrap_or(defaults.alpha_low),
            );
            // The console's queries count as the signed-in role's, under one quota key.
            let caller = Caller {
                role: viewer.role,
                key: "console".into(),
            };
            match state.service.query(query, &caller).await {
                Ok(answer) => {
                    r.answer = Some((answer, alphas.0, alphas.1));
                    StatusCode::OK
                }
                Err(ServiceError::Input { field, message }) => {
                    let name = field_of(&field);
                    let known = name.starts_with("env.")
                        || name.starts_with("task.")
                        || OPTIONS.iter().any(|(n, _, _)| *n == name);
                    if known {
                        r.errors.insert(name, message);
                    } else {
                        r.general_error = Some(format!("{field}: {message}"));
                    }
                    StatusCode::UNPROCESSABLE_ENTITY
                }
                Err(ServiceError::NotReady(m)) => {
                    r.general_error = Some(format!("Not ready: {m}"));
                    StatusCode::SERVICE_UNAVAILABLE
                }
                Err(e) => return Err(e.into()),
            }
        }
    };
    let page = layout::page(
        "Query",
        &viewer,
        Nav::Query,
        page_body(&viewer, &schema, &r),
    );
    Ok((status, page).into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn engine_fields_map_to_form_fields() {
        assert_eq!(field_of("environment.length"), "env.length");
        assert_eq!(field_of("task.d_ref"), "task.d_ref");
        assert_eq!(field_of("alpha_low"), "alpha_low");
    }

    #[test]
    fn curl_commands_are_shell_quoted() {
        let mut headers = HeaderMap::new();
        headers.insert(header::HOST, "127.0.0.1:8080".parse().unwrap());
        let c = curl(&headers, &json!({"family": "it's"}), false);
        assert_eq!(
            c,
            r#"curl -s 'http://127.0.0.1:8080/v1/query' -H 'content-type: application/json' -d '{"family":"it'\''s"}'"#
        );
        assert!(curl(&headers, &json!({}), true).contains("$SKILLGRAPH_TOKEN"));
    }

    #[test]
    fn feature_values_are_numbers_when_they_read_as_numbers() {
        assert_eq!(feature_value("0.4"), json!(0.4));
        assert_eq!(feature_value("fixed"), json!("fixed"));
        assert_eq!(feature_value("NaN"), json!("NaN"));
    }
}
