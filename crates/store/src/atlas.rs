//! The outcome atlas in the database (docs/answers.md): its grids (one row) and its entries, each
//! the measured cells of one skill or blend in one arena, kept as JSON (the store does not read
//! them; `marl::atlas` does).

use crate::dispatch::dispatch;
use crate::error::StoreError;

dispatch! { atlas;
    /// The atlas grids; `None` before an atlas was imported.
    pub async fn grids() -> Result<Option<serde_json::Value>, StoreError>;
    /// Replaces the atlas grids.
    pub async fn set_grids(body: &serde_json::Value) -> Result<(), StoreError>;
    /// Stores (or replaces) the entry `key` of `skill` (its first member).
    pub async fn put_entry(skill: &str, key: &str, body: &serde_json::Value)
        -> Result<(), StoreError>;
    /// Every entry, in insertion order.
    pub async fn entries() -> Result<Vec<serde_json::Value>, StoreError>;
}
