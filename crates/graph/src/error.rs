//! The graph layer's one error enum: a caller's bad input naming its field, an unreadable library
//! or model, and the failures of the layers below.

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
