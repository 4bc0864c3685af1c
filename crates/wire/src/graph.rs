//! `/v1/graph`: the graph's status, training runs and model versions as the API shows them, and
//! the body that starts a run.

use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelVersionView {
    /// Content-derived id, e.g. `g1a2b3c4d5e6f`.
    pub version: String,
    /// Fingerprint of the library the model was trained on.
    pub library_fingerprint: String,
    pub skills: usize,
    pub active: bool,
    /// The training run that produced it (`null` for an imported model).
    pub run_id: Option<i64>,
    pub created_at: String,
    /// Training configuration, run statistics, quality and skill names.
    #[schema(schema_with = crate::docs::object)]
    pub summary: serde_json::Value,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RunStatusView {
    Running,
    Succeeded,
    Failed,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct RunView {
    pub id: i64,
    pub status: RunStatusView,
    /// `startup`, `manual` or `library_change`.
    pub trigger: String,
    /// Iterations done so far (live while running).
    pub iteration: usize,
    pub iterations: usize,
    /// Mean losses of the last iteration.
    #[schema(schema_with = crate::docs::object_or_null)]
    pub losses: Option<serde_json::Value>,
    /// Loss curve: one `{iteration, losses}` point per iteration.
    #[schema(value_type = Vec<Object>)]
    pub curve: serde_json::Value,
    pub library_fingerprint: String,
    pub skills: usize,
    #[schema(schema_with = crate::docs::object)]
    pub config: serde_json::Value,
    pub model_version: Option<String>,
    pub error: Option<String>,
    pub created_at: String,
    pub finished_at: Option<String>,
}

/// The run in progress.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct TrainingView {
    pub run_id: i64,
    pub trigger: String,
    pub iteration: usize,
    pub iterations: usize,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RetrainView {
    Off,
    Immediate,
    Debounced,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct GraphStatusView {
    /// A model is active: queries are answered.
    pub ready: bool,
    /// The version that answers queries.
    pub active_version: Option<String>,
    pub active: Option<ModelVersionView>,
    /// Fingerprint of the current library.
    pub library_fingerprint: String,
    /// The active model was trained on another library (a retrain is due).
    pub stale: bool,
    pub active_skills: usize,
    pub training: Option<TrainingView>,
    /// When the graph is retrained after library changes.
    pub retrain: RetrainView,
}

/// Body of `POST /v1/graph/train`.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"config": {"iterations": 200, "seed": 7}}))]
pub struct TrainRequest {
    /// Overrides of the configured training protocol (any `TrainProtocol` fields).
    #[serde(default)]
    #[schema(schema_with = crate::docs::object_or_null)]
    pub config: Option<serde_json::Value>,
    /// Train from scratch; by default the run starts warm from the active model when the schema
    /// and the encoder shape are unchanged.
    #[serde(default)]
    pub cold: bool,
}

/// Answer to `POST /v1/graph/train`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct TrainAccepted {
    pub run_id: i64,
    /// Where to follow the run.
    pub run: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct RunPage {
    pub items: Vec<RunView>,
    pub total: usize,
    pub limit: usize,
    pub offset: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct VersionPage {
    pub items: Vec<ModelVersionView>,
    pub total: usize,
    pub limit: usize,
    pub offset: usize,
}

#[derive(Clone, Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct PageParams {
    /// Page size, 1–500 (default 50).
    pub limit: Option<usize>,
    pub offset: Option<usize>,
}
