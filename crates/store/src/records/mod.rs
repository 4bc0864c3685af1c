//! The domain types of the service's tables — records as read, new rows as written, their statuses
//! and roles — with no SQL: both backends read and write these, and the layers above use only them.

pub mod jobs;
pub mod models;
pub mod runs;
pub mod skills;
pub mod tokens;
