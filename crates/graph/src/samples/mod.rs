//! The sample library (docs/model.md#samples): entity samples drawn per class, normalisation bounds, positives,
//! wrong-relation and entity-to-entity negatives, soft samples and their margin δ, per-step batches.

mod batch;
mod classes;
mod designed;
mod draw;
mod entity;
mod margin;
mod mirror;
mod negatives;
mod rival;
mod rows;
mod soft;

pub use batch::{StepBatch, KINDS};
pub use classes::RIVAL_REACH;
pub use draw::{DEFAULT_SAMPLE_COUNT, EDGE_BAND};
pub use entity::SampleLibrary;
pub use mirror::MIRROR_PAIRS_DIVISOR;
pub use rival::MAX_RIVAL_CANDIDATES;
pub use soft::{SoftMargin, SoftSampling, LOCAL_SPAN, VIRTUAL_SPAN};
