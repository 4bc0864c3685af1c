//! Skills as stored: a row per skill with its content-addressed weights, inserted whole and
//! retired, never deleted.

use serde::{Deserialize, Serialize};

use crate::error::StoreError;

/// Lifecycle of a skill: active skills make up the library; retired ones stay for reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkillStatus {
    Active,
    Retired,
}

impl SkillStatus {
    pub(crate) fn as_str(self) -> &'static str {
        match self {
            SkillStatus::Active => "active",
            SkillStatus::Retired => "retired",
        }
    }

    pub(crate) fn parse(s: &str) -> Result<SkillStatus, StoreError> {
        match s {
            "active" => Ok(SkillStatus::Active),
            "retired" => Ok(SkillStatus::Retired),
            other => Err(StoreError::corrupt(
                "skills",
                format!("unknown status `{other}`"),
            )),
        }
    }
}

/// Whether the graph may answer a skill (docs/service.md#admission): an uploaded skill is
/// `Pending` until a worker's qualification shows it passes the library's bar on its own class;
/// library and refined skills are `Admitted` when stored (measured by their training), and an
/// operator can force a pending one (`Forced`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkillAdmission {
    Pending,
    Admitted,
    Forced,
}

impl SkillAdmission {
    pub fn as_str(self) -> &'static str {
        match self {
            SkillAdmission::Pending => "pending",
            SkillAdmission::Admitted => "admitted",
            SkillAdmission::Forced => "forced",
        }
    }

    pub(crate) fn parse(s: &str) -> Result<SkillAdmission, StoreError> {
        match s {
            "pending" => Ok(SkillAdmission::Pending),
            "admitted" => Ok(SkillAdmission::Admitted),
            "forced" => Ok(SkillAdmission::Forced),
            other => Err(StoreError::corrupt(
                "skills",
                format!("unknown admission `{other}`"),
            )),
        }
    }

    /// Admitted or forced: the skill belongs to the library the graph is trained on.
    pub fn is_answerable(self) -> bool {
        self != SkillAdmission::Pending
    }
}

/// A stored skill (without its weight bytes).
#[derive(Clone, Debug, PartialEq)]
pub struct SkillRecord {
    pub name: String,
    pub environment: String,
    pub task: String,
    pub family: String,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub weights: Option<WeightsRef>,
    pub metrics: Option<serde_json::Value>,
    pub has_curve: bool,
    pub provenance: Option<String>,
    pub status: SkillStatus,
    pub admission: SkillAdmission,
    /// The worker's qualification (figures and bar check), once reported.
    pub qualification: Option<serde_json::Value>,
    /// Who forced the skill past its qualification, and when.
    pub forced_by: Option<String>,
    pub created_at: String,
    pub retired_at: Option<String>,
}

/// Where a skill's weights are: the SHA-256 of the safetensors bytes and their size.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightsRef {
    pub sha256: String,
    pub size: usize,
}

/// A skill to insert; its classes must exist.
pub struct NewSkill<'a> {
    pub name: &'a str,
    pub environment: &'a str,
    pub task: &'a str,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// (SHA-256, bytes) of already validated safetensors weights.
    pub weights: Option<(&'a str, &'a [u8])>,
    pub metrics: Option<&'a serde_json::Value>,
    pub curve: Option<&'a str>,
    pub provenance: Option<&'a str>,
    pub admission: SkillAdmission,
    /// For a forced skill: who forced it.
    pub forced_by: Option<&'a str>,
}

/// Filters and paging of a skill listing; `None` filters match everything.
#[derive(Clone, Debug, Default)]
pub struct SkillFilter {
    pub status: Option<SkillStatus>,
    pub family: Option<String>,
    pub environment: Option<String>,
    pub task: Option<String>,
    pub has_weights: Option<bool>,
    pub limit: usize,
    pub offset: usize,
}
