//! The SQLite backend: each module owns the queries of one aggregate (`?N` parameters, the clock
//! as `strftime(…, 'now')` UTC text, ids from `last_insert_rowid()`), the mirror image of
//! [`crate::postgres`].

pub(crate) mod atlas;
pub(crate) mod catalog;
pub(crate) mod jobs;
pub(crate) mod models;
pub(crate) mod runs;
pub(crate) mod skills;
pub(crate) mod tokens;

/// The current time as stored: UTC RFC 3339 text with milliseconds, compared as strings.
pub(crate) const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";
