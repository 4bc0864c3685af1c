//! The crate's error type: one enum for network, file, simulator and configuration failures.
//! Callers (CLI, service) map these to their own exit codes or HTTP problems.

/// Everything that can go wrong while training, evaluating or (de)serialising a skill.
#[derive(Debug, thiserror::Error)]
pub enum MarlError {
    #[error("tensor computation failed: {0}")]
    Candle(#[from] candle_core::Error),
    #[error("safetensors: {0}")]
    Safetensors(#[from] safetensors::SafeTensorError),
    #[error("skill file: {0}")]
    Format(String),
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("plot: {0}")]
    Plot(#[from] skillgraph_plot::PlotError),
    #[error("simulator: {0}")]
    Sim(#[from] skillgraph_sim::SimError),
    #[error("render: {0}")]
    Render(#[from] skillgraph_sim::render::RenderError),
    /// The caller stopped the run (a cancelled job).
    #[error("training was cancelled")]
    Cancelled,
}

impl MarlError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.display().to_string(),
            source,
        }
    }
}
