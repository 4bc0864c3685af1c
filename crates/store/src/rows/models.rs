//! The `graph_models` columns (with whether the version is the active one) and their record.

use crate::error::StoreError;
use crate::records::models::ModelRecord;
use crate::rows::json;

pub type Row = (String, String, i64, String, Option<i64>, String, bool);

pub const SELECT: &str =
    "SELECT m.version, m.library_fingerprint, m.skills, m.summary, m.run_id, m.created_at,
        EXISTS (SELECT 1 FROM active_model a WHERE a.version = m.version)
    FROM graph_models m";

pub fn record(row: Row) -> Result<ModelRecord, StoreError> {
    let (version, library_fingerprint, skills, summary, run_id, created_at, active) = row;
    Ok(ModelRecord {
        summary: json("graph_models", &summary)?,
        version,
        library_fingerprint,
        skills: skills as usize,
        run_id,
        created_at,
        active,
    })
}
