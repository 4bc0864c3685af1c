//! The error of a value or file the caller supplied (the command line exits with code 2 on it,
//! printing the message, which names the flag).

/// A problem with what the user typed or named (bad vector, unknown case, unreadable file).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

impl InputError {
    pub fn new(message: impl Into<String>) -> Self {
        Self(message.into())
    }
}

/// A graph error as an [`InputError`] when it names an input field (`task[2]: …`).
pub fn graph_error(err: skillgraph_graph::GraphError) -> anyhow::Error {
    match err {
        skillgraph_graph::GraphError::Input { .. } => InputError::new(err.to_string()).into(),
        other => other.into(),
    }
}
