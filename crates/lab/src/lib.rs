//! The project's experiments as a library: the scripted three-stage scenario against a running
//! service, Table III (ρ_succ of high-level MAPPO beside the skill graph), refine vs scratch,
//! training the skill library, and the one rule that says when a decision succeeded. The command
//! line parses and prints; the models, libraries and skill files it loads come in as values.

pub mod answers;
pub mod atlas;
pub mod input;
pub mod library_training;
pub mod refine;
pub mod report;
pub mod rho_succ;
pub mod scenario;
pub mod service;
pub mod success;

pub use input::{graph_error, InputError};
