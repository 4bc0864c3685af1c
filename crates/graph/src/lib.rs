//! The skill graph of the paper (SPEC §2–§4): feature schema, sample library, TransH model,
//! training and the select / blend / refine query. Knows nothing of HTTP or SQL.

pub mod decision;
pub mod encoder;
pub mod library;
pub mod model;
pub mod paper;
pub mod quality;
pub mod query;
pub mod samples;
pub mod schema;
pub mod screen;
pub mod step;
pub mod train;
pub mod transh;

pub use decision::{Decision, DecisionConfig, DecisionKind};
pub use library::Library;
pub use model::GraphModel;
pub use query::{Query, QueryResult};
pub use schema::{FeatureInput, Schema};
pub use train::{TrainConfig, TrainProgress};

/// Errors of the graph layer. `Input` is the caller's fault and names the offending field.
#[derive(Debug, thiserror::Error)]
pub enum GraphError {
    /// Bad input from a caller (HTTP 422 / CLI exit 2).
    #[error("{field}: {message}")]
    Input { field: String, message: String },
    /// The library manifest cannot be read or is inconsistent.
    #[error("library: {0}")]
    Library(String),
    /// A model artefact cannot be loaded or does not fit the current library.
    #[error("model: {0}")]
    Model(String),
    #[error("tensor computation failed: {0}")]
    Candle(#[from] candle_core::Error),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

impl GraphError {
    pub fn input(field: &str, message: impl Into<String>) -> GraphError {
        GraphError::Input {
            field: field.to_string(),
            message: message.into(),
        }
    }

    /// The offending field of an input error.
    pub fn field(&self) -> Option<&str> {
        match self {
            GraphError::Input { field, .. } => Some(field),
            _ => None,
        }
    }

    /// Prefixes the field of an input error with `outer` (`tasks.x` + `family` → `tasks.x.family`).
    pub fn within(self, outer: &str) -> GraphError {
        match self {
            GraphError::Input { field, message } => GraphError::Input {
                field: format!("{outer}.{field}"),
                message,
            },
            other => other,
        }
    }
}
