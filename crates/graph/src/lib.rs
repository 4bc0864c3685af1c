//! The skill graph of the paper (docs/model.md): feature schema, sample library, TransH model,
//! training and the select / blend / refine query. Knows nothing of HTTP or SQL.

pub mod curve;
pub mod decision;
pub mod encoder;
pub mod error;
pub mod loss;
pub mod manifest;
pub mod model;
pub mod paper;
pub mod presets;
pub mod protocol;
pub mod quality;
pub mod query;
pub mod samples;
pub mod schema;
pub mod screen;
pub mod step;
pub mod train;
pub mod transh;

pub use curve::{CurvePoint, RunStats};
pub use decision::{Decision, DecisionConfig, DecisionKind};
pub use error::GraphError;
pub use loss::{LossWeights, Losses};
pub use manifest::Library;
pub use model::GraphModel;
pub use presets::LossPreset;
pub use protocol::TrainProtocol;
pub use query::{Query, QueryResult};
pub use schema::{FeatureInput, Schema};
pub use train::TrainProgress;
