//! Graph model versions (immutable once stored) and which one answers queries.

/// A stored model version without its bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelRecord {
    pub version: String,
    pub library_fingerprint: String,
    pub skills: usize,
    /// JSON summary of the model's metadata (config, stats, quality), written by the service.
    pub summary: serde_json::Value,
    pub run_id: Option<i64>,
    pub created_at: String,
    pub active: bool,
}

/// A model version to insert.
pub struct NewModel<'a> {
    pub version: &'a str,
    pub library_fingerprint: &'a str,
    pub skills: usize,
    pub summary: &'a serde_json::Value,
    pub run_id: Option<i64>,
    pub bytes: &'a [u8],
}
