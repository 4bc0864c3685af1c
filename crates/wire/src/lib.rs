//! The HTTP API's wire format: the JSON bodies the server takes and sends (serde, with their
//! OpenAPI schemas) and [`Client`], the one typed client of the worker and the scenario.

pub mod act;
pub mod client;
pub mod docs;
pub mod jobs;
pub mod query;
pub mod skills;

pub use client::{Client, ClientError};
