//! skillgraph: a service that picks, blends or refines multi-agent skills with a TransH skill
//! graph (Zhu et al., RA-L 2025). This crate holds the CLI commands, storage, service and HTTP API.

pub use skillgraph_graph as graph;
pub use skillgraph_marl as marl;
pub use skillgraph_sim as sim;

pub mod api;
pub mod bench;
pub mod cli;
pub mod config;
pub mod service;
pub mod store;
pub mod worker;
