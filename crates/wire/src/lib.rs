//! The HTTP API's wire format: the JSON bodies the server takes and sends (serde, with their
//! OpenAPI schemas) and [`Client`], the one typed client of the worker and the scenario.

pub mod act;
pub mod client;
pub mod docs;
pub mod graph;
pub mod health;
pub mod jobs;
pub mod problem;
pub mod query;
pub mod schema;
pub mod skills;
pub mod tokens;

pub use client::{Client, ClientError};
