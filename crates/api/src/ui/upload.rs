//! Upload: a form for a new skill (metadata fields, an existing or new environment and task
//! class, weights and curve files) whose errors are the service's own validation messages,
//! each shown next to the field it names.

use std::collections::BTreeMap;

use axum::extract::{Multipart, Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect};
use maud::{html, Markup};
use serde::Deserialize;
use skillgraph_graph::manifest::ClassValue;
use skillgraph_graph::schema::Feature;
use skillgraph_graph::Schema;

use super::auth::Viewer;
use super::format::url_encode;
use super::layout::{self, Nav};
use super::{html_page, UiError, UiResult, BASE};
use crate::AppState;
use skillgraph_service::library::{EnvRef, SkillUpload, TaskRef};
use skillgraph_service::ServiceError;
use skillgraph_store::skills::SkillAdmission;

/// The select value that asks for a new class.
const NEW: &str = "+new";
/// Errors that are not about one field of the form.
const FORM: &str = "form";

/// The text fields of a submitted (or empty) form.
#[derive(Default)]
struct Fields(BTreeMap<String, String>);

impl Fields {
    fn get(&self, name: &str) -> &str {
        self.0.get(name).map(|s| s.trim()).unwrap_or("")
    }
}

/// A class feature as typed: a number, a range `lo..hi` (or `lo–hi`, `[lo, hi]`), or a label.
pub fn parse_class_value(text: &str) -> ClassValue {
    let t = text.trim();
    let inner = t
        .strip_prefix('[')
        .and_then(|r| r.strip_suffix(']'))
        .unwrap_or(t);
    for sep in ["..", "–", ","] {
        if let Some((lo, hi)) = inner.split_once(sep) {
            if let (Ok(lo), Ok(hi)) = (lo.trim().parse::<f64>(), hi.trim().parse::<f64>()) {
                return ClassValue::Range([lo, hi]);
            }
        }
    }
    match t.parse::<f64>() {
        Ok(x) => ClassValue::Number(x),
        Err(_) => ClassValue::Label(t.to_string()),
    }
}

fn class_features(
    features: &[Feature],
    prefix: &str,
    fields: &Fields,
) -> BTreeMap<String, ClassValue> {
    features
        .iter()
        .filter_map(|f| {
            let text = fields.get(&format!("{prefix}.{}", f.name));
            (!text.is_empty()).then(|| (f.name.clone(), parse_class_value(text)))
        })
        .collect()
}

/// The form field a service error names (`environment.features.length` → `env.length`,
/// `task.features.d_ref` → `task.<family>.d_ref`, `metadata.obs_dim` → `obs_dim`).
fn form_field(error_field: &str, family: &str) -> String {
    let f = error_field.strip_prefix("metadata.").unwrap_or(error_field);
    if let Some(rest) = f.strip_prefix("environment.features.") {
        return format!("env.{rest}");
    }
    if let Some(rest) = f.strip_prefix("task.features.") {
        return format!("task.{family}.{rest}");
    }
    match f {
        "environment.features" | "environment.name" | "environment" => "environment".into(),
        "task.features" | "task.name" | "task.family" | "task" => "task".into(),
        "name" | "obs_dim" | "act_dim" | "metrics" | "provenance" | "weights" | "curve"
        | "force" => f.into(),
        _ if f.starts_with("metrics") => "metrics".into(),
        _ => FORM.into(),
    }
}

fn error_for(errors: &BTreeMap<String, String>, name: &str, id: &str) -> Markup {
    html! { @if let Some(e) = errors.get(name) { p.field-error #{(id) "-error"} role="alert" { (e) } } }
}

fn described(errors: &BTreeMap<String, String>, name: &str, id: &str, help: bool) -> String {
    let mut ids = Vec::new();
    if help {
        ids.push(format!("{id}-help"));
    }
    if errors.contains_key(name) {
        ids.push(format!("{id}-error"));
    }
    ids.join(" ")
}

fn text_field(
    name: &str,
    label: &str,
    help: &str,
    fields: &Fields,
    errors: &BTreeMap<String, String>,
    kind: &str,
) -> Markup {
    let id = format!("u-{}", name.replace('.', "-"));
    html! {
        div.field {
            label for=(id) { (label) }
            input #(id) type=(kind) name=(name) value=(fields.get(name)) min=[(kind == "number").then_some("1")]
                aria-invalid=[errors.contains_key(name).then_some("true")] aria-describedby=(described(errors, name, &id, !help.is_empty()));
            @if !help.is_empty() { p.help #{(id) "-help"} { (help) } }
            (error_for(errors, name, &id))
        }
    }
}

fn feature_field(
    f: &Feature,
    prefix: &str,
    fields: &Fields,
    errors: &BTreeMap<String, String>,
) -> Markup {
    let name = format!("{prefix}.{}", f.name);
    let id = format!("u-{}", name.replace('.', "-"));
    let unit = f
        .unit
        .as_deref()
        .map(|u| format!(" ({u})"))
        .unwrap_or_default();
    html! {
        div.field {
            label for=(id) { (f.name) (unit) }
            @match &f.categories {
                Some(c) => select #(id) name=(name) aria-invalid=[errors.contains_key(&name).then_some("true")] aria-describedby=(described(errors, &name, &id, false)) {
                    @for label in c.keys() { option value=(label) selected[fields.get(&name) == label] { (label) } }
                },
                None => input #(id) type="text" name=(name) value=(fields.get(&name)) placeholder={"e.g. 0.4 or 0.35..0.45"}
                    aria-invalid=[errors.contains_key(&name).then_some("true")] aria-describedby=(described(errors, &name, &id, true));,
            }
            @if f.categories.is_none() { p.help #{(id) "-help"} { "a value (± " (f.tolerance) ") or a range lo..hi" } }
            (error_for(errors, &name, &id))
        }
    }
}

async fn render(
    viewer: &Viewer,
    state: &AppState,
    fields: &Fields,
    errors: &BTreeMap<String, String>,
) -> Result<Markup, UiError> {
    let service = &state.service;
    let schema: Schema = service.schema().await?;
    let envs = service.env_classes().await?;
    let tasks = service.task_classes().await?;
    let env_choice = fields.get("environment");
    let task_choice = fields.get("task");
    Ok(html! {
        h1 { "Upload a skill" }
        @if !viewer.is_operator() {
            p.notice { "Uploading needs an operator token: " a href={(BASE) "/login?next=" (url_encode(&format!("{BASE}/upload")))} { "sign in" } " first." }
        }
        @if let Some(e) = errors.get(FORM) { p.field-error #upload-error role="alert" { (e) } }
        @if !errors.is_empty() { p.notice role="status" { "Nothing was stored. Fix the fields marked below and choose the files again." } }
        form #upload-form method="post" action={(BASE) "/upload"} enctype="multipart/form-data" {
            (layout::csrf(viewer))
            fieldset {
                legend { "Skill" }
                div.row {
                    (text_field("name", "Name", "letters, digits, _ - . (1–128); unique", fields, errors, "text"))
                    (text_field("obs_dim", "Observation size", "inputs of the actor", fields, errors, "number"))
                    (text_field("act_dim", "Action size", "outputs of the actor", fields, errors, "number"))
                }
                (text_field("provenance", "Provenance (optional)", "where the policy comes from", fields, errors, "text"))
                div.field {
                    label for="u-force" {
                        input #u-force type="checkbox" name="force" aria-describedby="u-force-help" checked[fields.get("force") == "on"];
                        " Admit at once, without the qualification in the simulator (logged, shown with the skill)"
                    }
                    p.help #u-force-help { "Unchecked, the skill stays pending — listed, not answered — until a worker shows that it passes the library's bar at its class." }
                }
                div.field {
                    label for="u-metrics" { "Evaluation metrics (optional JSON object)" }
                    textarea #u-metrics name="metrics" rows="3" aria-invalid=[errors.contains_key("metrics").then_some("true")] aria-describedby=(described(errors, "metrics", "u-metrics", false)) { (fields.get("metrics")) }
                    (error_for(errors, "metrics", "u-metrics"))
                }
            }
            fieldset {
                legend { "Environment class" }
                div.field {
                    label for="u-environment" { "Environment" }
                    select #u-environment name="environment" data-reveal="env-new" aria-invalid=[errors.contains_key("environment").then_some("true")] aria-describedby=(described(errors, "environment", "u-environment", false)) {
                        @for e in &envs { option value=(e.name) selected[env_choice == e.name] { (e.name) } }
                        option value=(NEW) selected[env_choice == NEW] { "a new class (features below)" }
                    }
                    (error_for(errors, "environment", "u-environment"))
                }
                div.reveal #env-new data-when=(NEW) {
                    p.help { "Used only when “a new class” is chosen." }
                    div.row {
                        (text_field("env_name", "New class name (optional)", "defaults to the skill's name", fields, errors, "text"))
                        @for f in &schema.environment { (feature_field(f, "env", fields, errors)) }
                    }
                }
            }
            fieldset {
                legend { "Task class" }
                div.field {
                    label for="u-task" { "Task" }
                    select #u-task name="task" data-reveal="task-new" aria-invalid=[errors.contains_key("task").then_some("true")] aria-describedby=(described(errors, "task", "u-task", false)) {
                        @for fam in &schema.families {
                            optgroup label=(fam.name) {
                                @for t in tasks.iter().filter(|t| t.family == fam.name) { option value=(t.name) selected[task_choice == t.name] { (t.name) } }
                                @let new = format!("{NEW}:{}", fam.name);
                                option value=(new) selected[task_choice == new] { "a new " (fam.name) " class (features below)" }
                            }
                        }
                    }
                    (error_for(errors, "task", "u-task"))
                }
                div.reveal #task-new data-when-prefix=(NEW) {
                    (text_field("task_name", "New class name (optional)", "defaults to the skill's name", fields, errors, "text"))
                    @for fam in &schema.families {
                        fieldset.family data-family=(fam.name) {
                            legend { "Features of a new " (fam.name) " class" }
                            div.row { @for f in &fam.features { (feature_field(f, &format!("task.{}", fam.name), fields, errors)) } }
                        }
                    }
                }
            }
            fieldset {
                legend { "Files" }
                div.row {
                    div.field {
                        label for="u-weights" { "Weights (safetensors)" }
                        input #u-weights type="file" name="weights" accept=".safetensors,application/octet-stream" required
                            aria-invalid=[errors.contains_key("weights").then_some("true")] aria-describedby=(described(errors, "weights", "u-weights", true));
                        p.help #u-weights-help { "actor.fc1…fcK weight and bias (F32); optionally a critic" }
                        (error_for(errors, "weights", "u-weights"))
                    }
                    div.field {
                        label for="u-curve" { "Reward curve (CSV, optional)" }
                        input #u-curve type="file" name="curve" accept=".csv,text/csv"
                            aria-invalid=[errors.contains_key("curve").then_some("true")] aria-describedby=(described(errors, "curve", "u-curve", false));
                        (error_for(errors, "curve", "u-curve"))
                    }
                }
            }
            button type="submit" disabled[!viewer.is_operator()] { "Upload" }
        }
    })
}

#[derive(Deserialize, Default)]
pub struct Empty {}

pub async fn form(
    viewer: Viewer,
    State(state): State<AppState>,
    Query(_): Query<Empty>,
) -> UiResult {
    viewer.require(skillgraph_service::auth::Permission::Read)?;
    let body = render(&viewer, &state, &Fields::default(), &BTreeMap::new()).await?;
    Ok(html_page(layout::page(
        "Upload",
        &viewer,
        Nav::Upload,
        body,
    )))
}

/// The upload the form describes, or the fields it gets wrong before the service is asked.
fn build(
    schema: &Schema,
    fields: &Fields,
    weights: Vec<u8>,
    curve: Option<Vec<u8>>,
) -> Result<SkillUpload, BTreeMap<String, String>> {
    let mut errors = BTreeMap::new();
    let mut dim = |name: &str| match fields.get(name).parse::<usize>() {
        Ok(n) => n,
        Err(_) => {
            errors.insert(name.to_string(), "must be a whole number ≥ 1".to_string());
            0
        }
    };
    let (obs_dim, act_dim) = (dim("obs_dim"), dim("act_dim"));
    let metrics = match fields.get("metrics") {
        "" => None,
        text => match serde_json::from_str::<serde_json::Value>(text) {
            Ok(v @ serde_json::Value::Object(_)) => Some(v),
            Ok(_) => {
                errors.insert("metrics".into(), "must be a JSON object".into());
                None
            }
            Err(e) => {
                errors.insert("metrics".into(), format!("not JSON: {e}"));
                None
            }
        },
    };
    let optional = |name: &str| Some(fields.get(name).to_string()).filter(|s| !s.is_empty());
    let environment = match fields.get("environment") {
        NEW => EnvRef::Inline {
            name: optional("env_name"),
            features: class_features(&schema.environment, "env", fields),
        },
        name => EnvRef::Named(name.to_string()),
    };
    let task = match fields
        .get("task")
        .strip_prefix(NEW)
        .and_then(|r| r.strip_prefix(':'))
    {
        Some(family) => {
            let features = schema
                .families
                .iter()
                .find(|f| f.name == family)
                .map(|f| class_features(&f.features, &format!("task.{family}"), fields))
                .unwrap_or_default();
            TaskRef::Inline {
                name: optional("task_name"),
                family: family.to_string(),
                features,
            }
        }
        None => TaskRef::Named(fields.get("task").to_string()),
    };
    if weights.is_empty() {
        errors.insert("weights".into(), "choose a safetensors file".into());
    }
    let curve = match curve
        .filter(|c| !c.is_empty())
        .map(String::from_utf8)
        .transpose()
    {
        Ok(c) => c,
        Err(_) => {
            errors.insert("curve".into(), "must be UTF-8 CSV text".into());
            None
        }
    };
    if !errors.is_empty() {
        return Err(errors);
    }
    Ok(SkillUpload {
        name: fields.get("name").to_string(),
        environment,
        task,
        obs_dim,
        act_dim,
        metrics,
        provenance: optional("provenance"),
        weights,
        curve,
        force: fields.get("force") == "on",
    })
}

pub async fn submit(
    viewer: Viewer,
    State(state): State<AppState>,
    mut multipart: Multipart,
) -> UiResult {
    viewer.require_operator()?;
    let mut fields = Fields::default();
    let (mut weights, mut curve) = (Vec::new(), None);
    while let Some(part) = multipart
        .next_field()
        .await
        .map_err(|e| UiError::BadRequest(format!("cannot read the form: {}", e.body_text())))?
    {
        let name = part.name().unwrap_or_default().to_string();
        let bytes = part
            .bytes()
            .await
            .map_err(|e| UiError::BadRequest(format!("cannot read the form: {}", e.body_text())))?;
        match name.as_str() {
            "weights" => weights = bytes.to_vec(),
            "curve" => curve = Some(bytes.to_vec()),
            _ => {
                fields
                    .0
                    .insert(name, String::from_utf8_lossy(&bytes).into_owned());
            }
        }
    }
    viewer.check_csrf(fields.get("csrf"))?;
    let schema = state.service.schema().await?;
    let family = fields
        .get("task")
        .strip_prefix(NEW)
        .and_then(|r| r.strip_prefix(':'))
        .unwrap_or("")
        .to_string();
    let (status, errors) = match build(&schema, &fields, weights, curve) {
        Err(errors) => (StatusCode::UNPROCESSABLE_ENTITY, errors),
        Ok(upload) => match state
            .service
            .upload_skill(upload, &viewer.requester())
            .await
        {
            Ok(skill) => {
                // The table filtered to the new skill's classes shows it on the first page.
                let notice = match skill.admission {
                    SkillAdmission::Pending => format!(
                        "Skill {} uploaded; it is pending until its qualification in the simulator passes.",
                        skill.name
                    ),
                    _ => format!("Skill {} uploaded and forced into the library.", skill.name),
                };
                let query = super::format::query_string(&[
                    ("environment", skill.environment.clone()),
                    ("task", skill.task.clone()),
                    ("status", "all".into()),
                    ("notice", notice),
                ]);
                let to = format!("{BASE}/skills?{query}");
                return Ok(Redirect::to(&to).into_response());
            }
            Err(e @ (ServiceError::Input { .. } | ServiceError::Conflict { .. })) => {
                let status = if matches!(e, ServiceError::Conflict { .. }) {
                    StatusCode::CONFLICT
                } else {
                    StatusCode::UNPROCESSABLE_ENTITY
                };
                let (field, message) = match e {
                    ServiceError::Input { field, message }
                    | ServiceError::Conflict { field, message } => (field, message),
                    _ => unreachable!("matched above"),
                };
                let name = form_field(&field, &family);
                let message = if name == FORM {
                    format!("{field}: {message}")
                } else {
                    message
                };
                (status, BTreeMap::from([(name, message)]))
            }
            Err(e) => return Err(e.into()),
        },
    };
    let body = render(&viewer, &state, &fields, &errors).await?;
    Ok((status, layout::page("Upload", &viewer, Nav::Upload, body)).into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_values_read_numbers_ranges_and_labels() {
        assert_eq!(parse_class_value("0.4"), ClassValue::Number(0.4));
        assert_eq!(
            parse_class_value("0.35..0.45"),
            ClassValue::Range([0.35, 0.45])
        );
        assert_eq!(
            parse_class_value("[5.5, 6.5]"),
            ClassValue::Range([5.5, 6.5])
        );
        assert_eq!(parse_class_value("-1–1"), ClassValue::Range([-1.0, 1.0]));
        assert_eq!(
            parse_class_value("fixed"),
            ClassValue::Label("fixed".into())
        );
    }

    #[test]
    fn service_fields_map_onto_the_form() {
        assert_eq!(
            form_field("environment.features.length", "flocking"),
            "env.length"
        );
        assert_eq!(
            form_field("task.features.d_ref", "flocking"),
            "task.flocking.d_ref"
        );
        assert_eq!(form_field("metadata.obs_dim", ""), "obs_dim");
        assert_eq!(form_field("weights", ""), "weights");
        assert_eq!(form_field("name", ""), "name");
        assert_eq!(form_field("something.else", ""), FORM);
    }
}
