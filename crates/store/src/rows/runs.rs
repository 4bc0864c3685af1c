//! The `training_runs` columns and their record.

use crate::error::StoreError;
use crate::records::runs::{RunRecord, RunStatus};
use crate::rows::json;

pub type Row = (
    i64,
    String,
    String,
    String,
    String,
    i64,
    i64,
    i64,
    Option<String>,
    String,
    Option<String>,
    Option<String>,
    String,
    Option<String>,
);

pub const SELECT: &str =
    "SELECT id, status, trigger, config, library_fingerprint, skills, iteration, iterations,
        losses, curve, model_version, error, created_at, finished_at
    FROM training_runs";

pub fn record(row: Row) -> Result<RunRecord, StoreError> {
    let (
        id,
        status,
        trigger,
        config,
        fp,
        skills,
        iteration,
        iterations,
        losses,
        curve,
        model_version,
        error,
        created_at,
        finished_at,
    ) = row;
    let parse = |text: &str| json("training_runs", text);
    Ok(RunRecord {
        id,
        status: RunStatus::parse(&status)?,
        trigger,
        config: parse(&config)?,
        library_fingerprint: fp,
        skills: skills as usize,
        iteration: iteration as usize,
        iterations: iterations as usize,
        losses: losses.as_deref().map(parse).transpose()?,
        curve: parse(&curve)?,
        model_version,
        error,
        created_at,
        finished_at,
    })
}
