//! What the two backends share about the tables: the column tuples a query reads, the column
//! lists and the SQL that both dialects accept as it is, and the conversions from rows to
//! records, written once for both.

pub mod catalog;
pub mod jobs;
pub mod models;
pub mod runs;
pub mod skills;
pub mod tokens;

use crate::error::StoreError;

/// Decodes a JSON column of `table`.
pub fn json<T: serde::de::DeserializeOwned>(
    table: &'static str,
    text: &str,
) -> Result<T, StoreError> {
    serde_json::from_str(text).map_err(|e| StoreError::corrupt(table, e))
}

/// The JSON text a column stores.
pub fn to_json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("stored values serialise")
}

/// The records of `rows` and the number of all matches, as a page listing returns them.
pub fn page<R, T>(
    rows: Vec<R>,
    total: i64,
    record: impl Fn(R) -> Result<T, StoreError>,
) -> Result<(Vec<T>, usize), StoreError> {
    Ok((
        rows.into_iter().map(record).collect::<Result<_, _>>()?,
        total as usize,
    ))
}
