//! Graph model versions (immutable: a trigger refuses updates) and the single `active_model` row
//! that says which version answers queries.

pub use crate::records::models::{ModelRecord, NewModel};

use crate::dispatch::dispatch;
use crate::error::StoreError;

dispatch! { models;
    /// Inserts a version; a version that exists already (same content) is left as it is.
    pub async fn insert(model: &NewModel<'_>) -> Result<(), StoreError>;
    pub async fn get(version: &str) -> Result<Option<ModelRecord>, StoreError>;
    /// The safetensors artefact of a version.
    pub async fn bytes(version: &str) -> Result<Option<Vec<u8>>, StoreError>;
    /// One page of versions, newest first, and the number of all versions.
    pub async fn list(limit: usize, offset: usize) -> Result<(Vec<ModelRecord>, usize), StoreError>;
    /// The version that answers queries, if any.
    pub async fn active_version() -> Result<Option<String>, StoreError>;
    /// Makes `version` the active one (it must exist). On PostgreSQL this also notifies the
    /// activation channel, delivered when the transaction commits.
    pub async fn activate(version: &str) -> Result<(), StoreError>;
    /// Number of stored versions.
    pub async fn count() -> Result<usize, StoreError>;
    /// Deletes versions beyond the `keep` newest, never the active one nor one a running
    /// training run names; returns how many were deleted.
    pub async fn prune(keep: usize) -> Result<u64, StoreError>;
}
