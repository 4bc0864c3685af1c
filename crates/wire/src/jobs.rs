//! `/v1/jobs`: refine jobs as the API shows them, and the bodies of the worker protocol (claim
//! with a lease, heartbeat, complete with the new skill, fail).

use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use crate::skills::SkillView;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobStatusView {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

/// What a job asks of a worker.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobKindView {
    /// Fine-tune `base_skill` for the target; completed with the new skill.
    Refine,
    /// Evaluate the uploaded `base_skill` at its own class (the target); reported with its
    /// figures to `/v1/jobs/{id}/qualification`.
    Qualify,
}

/// A worker job: fine-tune `base_skill` on the queried environment and task (`refine`), or
/// evaluate the uploaded `base_skill` at its class (`qualify`).
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct JobView {
    pub id: i64,
    pub kind: JobKindView,
    pub status: JobStatusView,
    pub base_skill: String,
    pub family: String,
    /// Target environment features in schema order.
    pub environment: Vec<f64>,
    /// Target task features in the family's order.
    pub task: Vec<f64>,
    /// Episode budget of the fine-tuning, or evaluation episodes of a qualification.
    pub episodes: usize,
    /// Times a worker has claimed it.
    pub attempts: u32,
    /// The worker holding the lease.
    pub lease_owner: Option<String>,
    pub lease_expires_at: Option<String>,
    /// The worker's last report: episode, episodes, reward and the reward curve so far.
    #[schema(schema_with = crate::docs::object_or_null)]
    pub progress: Option<serde_json::Value>,
    /// The skill the job added (refine) or qualified (qualify).
    pub result_skill: Option<String>,
    pub error: Option<String>,
    pub created_at: String,
    pub updated_at: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct JobPage {
    pub items: Vec<JobView>,
    pub total: usize,
    pub limit: usize,
    pub offset: usize,
}

#[derive(Clone, Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct JobListParams {
    /// Only jobs in this state.
    #[param(inline)]
    pub status: Option<JobStatusView>,
    /// Page size, 1–500 (default 50).
    pub limit: Option<usize>,
    pub offset: Option<usize>,
}

/// Body of `POST /v1/jobs/claim`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"worker": "host-1/worker-0"}))]
pub struct ClaimRequest {
    /// A name for the claiming worker (shown as the lease owner).
    pub worker: String,
}

/// A job leased to the caller.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ClaimResponse {
    pub job: JobView,
    /// Present it with every heartbeat, completion or failure of this job.
    pub lease_token: String,
    /// Send a heartbeat at least this often to keep the lease.
    pub lease_seconds: f64,
    /// Where to download the base skill's weights.
    pub base_weights: String,
}

/// Body of `POST /v1/jobs/{id}/heartbeat`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"lease_token": "sg_…", "progress": {"episode": 40, "episodes": 450, "reward": -12.5}}))]
pub struct HeartbeatRequest {
    pub lease_token: String,
    /// Anything the worker wants to show (episode, reward, curve so far); a JSON object.
    #[schema(schema_with = crate::docs::object)]
    pub progress: serde_json::Value,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct HeartbeatResponse {
    pub job: JobView,
    /// `false` once the job was cancelled: stop working on it.
    #[serde(rename = "continue")]
    pub proceed: bool,
}

/// Body of `POST /v1/jobs/{id}/qualification`: a qualify job's figures.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct QualificationRequest {
    pub lease_token: String,
    /// The skill's evaluation at its class, tagged by family (`{"family": "flocking", …}`,
    /// the fields of docs/library.md#evaluation); the service checks it against the bar.
    #[schema(schema_with = crate::docs::object)]
    pub evaluation: serde_json::Value,
    /// Seed of the first evaluation episode (episode k uses `first_seed + k`).
    pub first_seed: u64,
    #[schema(minimum = 1)]
    pub episodes: usize,
}

/// Body of `POST /v1/jobs/{id}/fail`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FailRequest {
    pub lease_token: String,
    /// Why the job could not be finished.
    pub reason: String,
}

/// The `result` part of a completion.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CompletionResult {
    pub lease_token: String,
    /// Evaluation metrics of the fine-tuned policy (any JSON object).
    #[serde(default)]
    #[schema(schema_with = crate::docs::object_or_null)]
    pub metrics: Option<serde_json::Map<String, serde_json::Value>>,
}

/// The multipart body of `POST /v1/jobs/{id}/complete`.
#[derive(ToSchema)]
pub struct CompletionForm {
    /// JSON: [`CompletionResult`].
    #[schema(value_type = String, content_media_type = "application/json")]
    pub result: String,
    /// Safetensors skill file (actor and critic) with the base skill's dimensions.
    #[schema(value_type = String, format = Binary, content_media_type = "application/octet-stream")]
    pub weights: Vec<u8>,
    /// Fine-tuning reward curve as CSV.
    #[schema(value_type = Option<String>)]
    pub curve: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct CompletionResponse {
    pub job: JobView,
    /// The skill the job added to the library.
    pub skill: SkillView,
}
