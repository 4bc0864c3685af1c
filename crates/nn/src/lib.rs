//! The one f32 multi-layer perceptron of the project, shared by the skill graph's encoders
//! (`skillgraph-graph`) and the swarm policies (`skillgraph-marl`): dense layers in PyTorch's
//! layout, their activations, one checked matrix product on one GEMM crate, and the optimisers
//! both train with ([`optim`]), and the one hand-written backward pass both training passes run
//! ([`backprop`]: the graph's step, local-MADDPG's update).

pub mod activation;
pub mod backprop;
pub mod dense;
pub mod matmul;
pub mod mlp;
pub mod optim;

pub use activation::{tanh, Activation, LEAKY_SLOPE};
pub use dense::Dense;
pub use matmul::{matmul, Strides};
pub use mlp::{Mlp, Workspace};
