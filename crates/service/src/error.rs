//! Errors of the service layer: what went wrong in domain terms. The HTTP layer maps each
//! variant to a status and a problem body once, in `api::problem`.

use skillgraph_graph::GraphError;

use skillgraph_store::StoreError;

#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The caller sent something invalid; `field` names it.
    #[error("{field}: {message}")]
    Input { field: String, message: String },
    /// The request clashes with what exists (a duplicate name, retiring the last skill).
    #[error("{field}: {message}")]
    Conflict { field: String, message: String },
    /// No such skill, model version, run or class.
    #[error("{what} `{name}` not found")]
    NotFound { what: &'static str, name: String },
    /// The skill exists but has no stored weights.
    #[error("skill `{skill}` has no weights: {reason}")]
    NoWeights { skill: String, reason: String },
    /// No graph model is active yet (first training still running or failed).
    #[error("not ready: {0}")]
    NotReady(String),
    /// Only one training run at a time.
    #[error("training run {run_id} is still running")]
    TrainingInProgress { run_id: i64 },
    #[error(transparent)]
    Store(StoreError),
    /// A failure inside the engine that is not the caller's fault.
    #[error("graph engine: {0}")]
    Graph(GraphError),
    #[error("{0}")]
    Internal(String),
}

impl ServiceError {
    pub fn input(field: &str, message: impl Into<String>) -> ServiceError {
        ServiceError::Input {
            field: field.to_string(),
            message: message.into(),
        }
    }

    pub fn conflict(field: &str, message: impl Into<String>) -> ServiceError {
        ServiceError::Conflict {
            field: field.to_string(),
            message: message.into(),
        }
    }

    pub fn not_found(what: &'static str, name: impl Into<String>) -> ServiceError {
        ServiceError::NotFound {
            what,
            name: name.into(),
        }
    }
}

impl From<GraphError> for ServiceError {
    fn from(err: GraphError) -> Self {
        match err {
            GraphError::Input { field, message } => ServiceError::Input { field, message },
            other => ServiceError::Graph(other),
        }
    }
}

impl From<StoreError> for ServiceError {
    fn from(err: StoreError) -> Self {
        match err {
            StoreError::Duplicate { column } => ServiceError::Conflict {
                message: format!("a record with this {column} exists already"),
                field: column,
            },
            other => ServiceError::Store(other),
        }
    }
}
