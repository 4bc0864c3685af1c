//! Training runs: created `running`, progress (iteration, last losses, curve so far) written
//! periodically, finished `succeeded` with the model version or `failed` with the reason.

pub use crate::records::runs::{NewRun, RunRecord, RunStatus};

use crate::dispatch::dispatch;
use crate::error::StoreError;

dispatch! { runs;
    /// Inserts a `running` run and returns its id.
    pub async fn insert(run: &NewRun<'_>) -> Result<i64, StoreError>;
    /// Records the progress of a running run.
    pub async fn progress(
        id: i64,
        iteration: usize,
        losses: &serde_json::Value,
        curve: &serde_json::Value,
    ) -> Result<(), StoreError>;
    /// Marks a run succeeded with the version it produced.
    pub async fn succeed(id: i64, model_version: &str) -> Result<(), StoreError>;
    /// Marks a run failed with the reason.
    pub async fn fail(id: i64, error: &str) -> Result<(), StoreError>;
    /// Fails every run still marked running (the process that ran it is gone); returns how many.
    pub async fn fail_unfinished(reason: &str) -> Result<u64, StoreError>;
    pub async fn get(id: i64) -> Result<Option<RunRecord>, StoreError>;
    /// One page of runs, newest first, and the number of all runs.
    pub async fn list(limit: usize, offset: usize) -> Result<(Vec<RunRecord>, usize), StoreError>;
}
