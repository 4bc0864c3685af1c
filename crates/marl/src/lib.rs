//! local-MADDPG (docs/training.md): actor and local critic per homogeneous group, replay
//! buffer, training, evaluation and fine-tuning of swarm skills.

pub mod atlas;
pub mod bars;
pub mod buffer;
pub mod curve;
pub mod error;
pub mod evaluate;
pub mod exploration;
pub mod hrl;
pub mod maddpg;
pub mod malloc;
pub mod mappo;
pub mod mlp;
pub mod network;
pub mod ops;
pub mod policy;
pub mod qualification;
pub mod recipe;
pub mod refine;
pub mod rollout;
pub mod run;
pub mod seed;
pub mod skill;
pub mod train;

pub use error::MarlError;
