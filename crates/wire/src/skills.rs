//! `/v1/skills`: a library skill as the API shows it.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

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

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct SkillView {
    pub name: String,
    pub environment: String,
    pub task: String,
    pub family: String,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub status: SkillStatusView,
    /// `null` for skills listed without a trained policy.
    pub weights: Option<WeightsView>,
    #[schema(schema_with = crate::docs::object_or_null)]
    pub metrics: Option<serde_json::Value>,
    pub has_curve: bool,
    pub provenance: Option<String>,
    pub created_at: String,
    pub retired_at: Option<String>,
}
