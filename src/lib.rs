//! skillgraph: a service that picks, blends or refines multi-agent skills with a TransH skill
//! graph (Zhu et al., RA-L 2025). This crate is the command line (`cli`), the benchmarks (`bench`)
//! and the model registry they share (`registry`); every layer below is a crate of its own,
//! re-exported here under its layer's name.

pub use skillgraph_api as api;
pub use skillgraph_graph as graph;
pub use skillgraph_lab as lab;
pub use skillgraph_marl as marl;
pub use skillgraph_service as service;
pub use skillgraph_service::config;
pub use skillgraph_sim as sim;
pub use skillgraph_store as store;
pub use skillgraph_worker as worker;

pub mod bench;
pub mod cli;
pub mod registry;
