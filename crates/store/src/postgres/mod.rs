//! The PostgreSQL backend: each module owns the queries of one aggregate (`$N` parameters, the
//! clock as `sg_now()`, ids from `RETURNING`), the mirror image of [`crate::sqlite`], plus the
//! locks and channels replicas coordinate with.

pub(crate) mod atlas;
pub(crate) mod catalog;
pub(crate) mod jobs;
pub(crate) mod models;
pub(crate) mod runs;
pub(crate) mod skills;
pub(crate) mod tokens;

use sqlx::PgConnection;

use crate::error::StoreError;

/// The current time as stored (the database's clock, the same text as SQLite's).
pub(crate) const NOW: &str = "sg_now()";
/// Key of the transaction-scoped advisory lock every write transaction takes first: writes are
/// serialised across all replicas as SQLite's single writer serialises them in one process.
pub const WRITE_LOCK: i64 = 0x736b_696c_6c01;
/// Key of the session advisory lock held by the one replica running a training run.
pub const TRAINING_LOCK: i64 = 0x736b_696c_6c02;
/// NOTIFY channel of activations (payload: the activated version).
pub const ACTIVATION_CHANNEL: &str = "skillgraph_activation";

pub(super) async fn take_write_lock(conn: &mut PgConnection) -> Result<(), StoreError> {
    sqlx::query("SELECT pg_advisory_xact_lock($1)")
        .bind(WRITE_LOCK)
        .execute(conn)
        .await?;
    Ok(())
}
