//! `/v1/skills`: a library skill as the API shows it, the parts of an upload (metadata naming or
//! creating its classes, weights, curve) and the listing's page and filters.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use skillgraph_graph::manifest::ClassValue;
use utoipa::{IntoParams, ToSchema};

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct WeightsView {
    /// SHA-256 of the safetensors bytes (also the download's ETag).
    pub sha256: String,
    pub size: usize,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SkillStatusView {
    Active,
    Retired,
}

/// Whether the graph may answer a skill (docs/service.md#admission).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum AdmissionStateView {
    /// Uploaded; not answered until its qualification passes or an operator forces it.
    Pending,
    /// Passed its qualification, or measured by its training (library and refined skills).
    Admitted,
    /// Forced by an operator without passing a qualification.
    Forced,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct AdmissionView {
    pub state: AdmissionStateView,
    /// The worker's figures at the skill's class and the library's bar check, once reported.
    #[schema(schema_with = crate::docs::object_or_null)]
    pub qualification: Option<serde_json::Value>,
    /// Who forced the skill, and when.
    pub forced_by: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct SkillView {
    pub name: String,
    pub environment: String,
    pub task: String,
    pub family: String,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub status: SkillStatusView,
    pub admission: AdmissionView,
    /// `null` for skills listed without a trained policy.
    pub weights: Option<WeightsView>,
    #[schema(schema_with = crate::docs::object_or_null)]
    pub metrics: Option<serde_json::Value>,
    pub has_curve: bool,
    pub provenance: Option<String>,
    pub created_at: String,
    pub retired_at: Option<String>,
}

/// A new environment class, created with the skill.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewEnvClass {
    /// Defaults to the skill's name.
    #[serde(default)]
    pub name: Option<String>,
    #[schema(schema_with = crate::docs::class_features)]
    pub features: BTreeMap<String, ClassValue>,
}

/// A new task class, created with the skill.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewTaskClass {
    /// Defaults to the skill's name.
    #[serde(default)]
    pub name: Option<String>,
    pub family: String,
    #[schema(schema_with = crate::docs::class_features)]
    pub features: BTreeMap<String, ClassValue>,
}

/// An existing environment class by name, or a new one.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(untagged)]
pub enum EnvClassRef {
    Named(String),
    New(NewEnvClass),
}

/// An existing task class by name, or a new one.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(untagged)]
pub enum TaskClassRef {
    Named(String),
    New(NewTaskClass),
}

/// The `metadata` part of a skill upload.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({
    "name": "floc_mid_fixed", "environment": "fixed",
    "task": {"family": "flocking", "features": {"v_max": 1, "v_min": 0, "d_ref": 0.6, "r_perc": 3}},
    "obs_dim": 28, "act_dim": 2, "provenance": "trained offline"
}))]
pub struct SkillMetadata {
    /// Letters, digits, `_`, `-`, `.`; unique (retired skills keep their names).
    pub name: String,
    pub environment: EnvClassRef,
    pub task: TaskClassRef,
    #[schema(minimum = 1)]
    pub obs_dim: usize,
    #[schema(minimum = 1)]
    pub act_dim: usize,
    /// Evaluation metrics of the policy (any JSON object).
    #[serde(default)]
    #[schema(schema_with = crate::docs::object_or_null)]
    pub metrics: Option<serde_json::Map<String, serde_json::Value>>,
    #[serde(default)]
    pub provenance: Option<String>,
    /// Admit the skill at once, without its qualification in the simulator (logged, and shown
    /// with the skill). Default `false`: the skill stays pending until a worker's
    /// qualification passes.
    #[serde(default)]
    pub force: bool,
}

/// The multipart body of `POST /v1/skills`.
/// It documents the form; the handler reads the parts one by one.
#[derive(ToSchema)]
pub struct SkillUploadForm {
    /// JSON: [`SkillMetadata`].
    #[schema(value_type = String, content_media_type = "application/json")]
    pub metadata: String,
    /// Safetensors file with `actor.fc<k>.weight/bias` (and optionally `critic.fc<k>.…`), F32.
    #[schema(value_type = String, format = Binary, content_media_type = "application/octet-stream")]
    pub weights: Vec<u8>,
    /// Training reward curve as CSV.
    #[schema(value_type = Option<String>)]
    pub curve: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct SkillPage {
    pub items: Vec<SkillView>,
    /// Number of skills matching the filters.
    pub total: usize,
    pub limit: usize,
    pub offset: usize,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum StatusParam {
    #[default]
    Active,
    Retired,
    All,
}

#[derive(Clone, Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct SkillListParams {
    /// `active` (default), `retired` or `all`.
    #[param(inline)]
    pub status: Option<StatusParam>,
    pub family: Option<String>,
    /// Environment class name.
    pub environment: Option<String>,
    /// Task class name.
    pub task: Option<String>,
    pub has_weights: Option<bool>,
    /// Page size, 1–500 (default 50).
    pub limit: Option<usize>,
    pub offset: Option<usize>,
}
