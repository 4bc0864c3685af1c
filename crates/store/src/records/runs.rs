//! Training runs: created `running`, progress (iteration, last losses, curve so far) written
//! periodically, finished `succeeded` with the model version or `failed` with the reason.

use serde::{Deserialize, Serialize};

use crate::error::StoreError;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    Running,
    Succeeded,
    Failed,
}

impl RunStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Running => "running",
            RunStatus::Succeeded => "succeeded",
            RunStatus::Failed => "failed",
        }
    }

    pub(crate) fn parse(s: &str) -> Result<RunStatus, StoreError> {
        match s {
            "running" => Ok(RunStatus::Running),
            "succeeded" => Ok(RunStatus::Succeeded),
            "failed" => Ok(RunStatus::Failed),
            other => Err(StoreError::corrupt(
                "training_runs",
                format!("unknown status `{other}`"),
            )),
        }
    }
}

/// A stored training run. `losses` and `curve` hold the engine's JSON (losses of the last
/// iteration; one point per iteration).
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    pub id: i64,
    pub status: RunStatus,
    pub trigger: String,
    pub config: serde_json::Value,
    pub library_fingerprint: String,
    pub skills: usize,
    pub iteration: usize,
    pub iterations: usize,
    pub losses: Option<serde_json::Value>,
    pub curve: serde_json::Value,
    pub model_version: Option<String>,
    pub error: Option<String>,
    pub created_at: String,
    pub finished_at: Option<String>,
}

/// A run to start.
pub struct NewRun<'a> {
    pub trigger: &'a str,
    pub config: &'a serde_json::Value,
    pub library_fingerprint: &'a str,
    pub skills: usize,
    pub iterations: usize,
}
