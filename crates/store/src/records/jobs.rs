//! Worker jobs (docs/service.md#refine-jobs-and-workers): a refine job is queued by a refine
//! decision, a qualify job by an upload (docs/service.md#admission); a worker holds either through
//! a lease that heartbeats extend, and it ends `succeeded` (with the new skill, or with the
//! qualified skill's figures), `failed` with the reason or `cancelled`.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl JobStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
        }
    }

    pub fn parse(s: &str) -> Option<JobStatus> {
        Some(match s {
            "queued" => JobStatus::Queued,
            "running" => JobStatus::Running,
            "succeeded" => JobStatus::Succeeded,
            "failed" => JobStatus::Failed,
            "cancelled" => JobStatus::Cancelled,
            _ => return None,
        })
    }

    /// Queued or running: the job can still produce a skill.
    pub fn is_open(self) -> bool {
        matches!(self, JobStatus::Queued | JobStatus::Running)
    }
}

/// What a job asks of a worker.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    /// Fine-tune `base_skill` for the target environment and task; the result is a new skill.
    Refine,
    /// Evaluate the uploaded `base_skill` at its own class (the target); the result is its
    /// qualification.
    Qualify,
}

impl JobKind {
    pub fn as_str(self) -> &'static str {
        match self {
            JobKind::Refine => "refine",
            JobKind::Qualify => "qualify",
        }
    }

    pub fn parse(s: &str) -> Option<JobKind> {
        Some(match s {
            "refine" => JobKind::Refine,
            "qualify" => JobKind::Qualify,
            _ => return None,
        })
    }
}

/// A stored job. `progress` is what the worker last reported (`null` before its first heartbeat).
#[derive(Clone, Debug, PartialEq)]
pub struct JobRecord {
    pub id: i64,
    pub kind: JobKind,
    pub status: JobStatus,
    pub base_skill: String,
    pub family: String,
    pub environment: Vec<f64>,
    pub task: Vec<f64>,
    pub episodes: usize,
    pub attempts: u32,
    pub lease_owner: Option<String>,
    /// The secret of the current (or, once finished, the last) lease.
    pub lease_token: Option<String>,
    pub lease_expires_at: Option<String>,
    pub progress: Option<serde_json::Value>,
    pub result_skill: Option<String>,
    pub error: Option<String>,
    pub created_at: String,
    pub updated_at: String,
}

/// A job to enqueue.
pub struct NewJob<'a> {
    pub kind: JobKind,
    pub base_skill: &'a str,
    pub family: &'a str,
    pub environment: &'a [f64],
    pub task: &'a [f64],
    pub dedupe_key: &'a str,
    pub episodes: usize,
    /// `None`: queued; `Some(reason)`: recorded as failed at once (the job cannot run).
    pub failed: Option<&'a str>,
    /// Who asked for it (`token <id>`, `address <ip>`), counted by the per-requester quota.
    pub requester: &'a str,
}

impl NewJob<'_> {
    /// The status and error the job is recorded with.
    pub(crate) fn initial_state(&self) -> (&'static str, Option<&str>) {
        match self.failed {
            None => ("queued", None),
            Some(reason) => ("failed", Some(reason)),
        }
    }
}
