//! Refine jobs (docs/service.md#refine-jobs-and-workers): queued by a refine decision, held by a worker through a lease that
//! heartbeats extend, finished `succeeded` with the new skill, `failed` with the reason or
//! `cancelled`. Lease times are UTC RFC 3339 text from the database's clock, compared as strings.

pub use crate::records::jobs::{JobKind, JobRecord, JobStatus, NewJob};

use crate::dispatch::dispatch;
use crate::error::StoreError;

dispatch! { jobs;
    /// Inserts a job and returns its id.
    pub async fn insert(job: &NewJob<'_>) -> Result<i64, StoreError>;
    /// The open job with `dedupe_key`, if any, as it is now: a running job whose lease has run
    /// out reads as [`expire_leases`] will leave it, so reads never need the write lock.
    pub async fn open_by_key(dedupe_key: &str, max_attempts: u32)
        -> Result<Option<JobRecord>, StoreError>;
    /// The newest job with `dedupe_key` in any state.
    pub async fn latest_by_key(dedupe_key: &str) -> Result<Option<JobRecord>, StoreError>;
    /// The newest succeeded job with `dedupe_key` whose skill is still in the library.
    pub async fn succeeded_by_key(dedupe_key: &str) -> Result<Option<JobRecord>, StoreError>;
    /// Open jobs in all, and those asked for by `requester` (call after [`expire_leases`]).
    pub async fn count_open(requester: &str) -> Result<(usize, usize), StoreError>;
    /// Deletes finished jobs last changed more than `age_seconds` ago, except the succeeded job
    /// of a skill still in the library (it records that the target has its refined skill).
    /// Returns how many were deleted.
    pub async fn prune_finished(age_seconds: f64) -> Result<u64, StoreError>;
    /// Job `id` as stored (inside a write transaction, after [`expire_leases`]).
    pub async fn get(id: i64) -> Result<Option<JobRecord>, StoreError>;
    /// Job `id` as it is now (see [`open_by_key`]), without writing.
    pub async fn get_effective(id: i64, max_attempts: u32)
        -> Result<Option<JobRecord>, StoreError>;
    /// One page of jobs (optionally of one status) as they are now, newest first, and the
    /// number matching; nothing is written.
    pub async fn list(
        status: Option<JobStatus>,
        limit: usize,
        offset: usize,
        max_attempts: u32,
    ) -> Result<(Vec<JobRecord>, usize), StoreError>;
    /// Puts running jobs whose lease has expired back in the queue, or fails them once they have
    /// been claimed `max_attempts` times. Returns how many jobs changed.
    pub async fn expire_leases(max_attempts: u32) -> Result<u64, StoreError>;
    /// Leases the oldest queued job to `owner` for `lease_seconds` under `lease_token`.
    pub async fn claim(owner: &str, lease_token: &str, lease_seconds: f64)
        -> Result<Option<JobRecord>, StoreError>;
    /// Extends a running job's lease and records the worker's progress.
    pub async fn heartbeat(id: i64, lease_seconds: f64, progress: &serde_json::Value)
        -> Result<(), StoreError>;
    /// Marks a running job succeeded with the skill it produced (the lease token stays, so the
    /// same worker's repeated completion can be recognised).
    pub async fn succeed(id: i64, skill: &str) -> Result<(), StoreError>;
    /// Marks an open job failed or cancelled with the reason.
    pub async fn finish_unsuccessfully(id: i64, status: JobStatus, reason: &str)
        -> Result<(), StoreError>;
}
