//! The optimisers of the hand-trained networks (the skill graph's encoders and tables, the swarm
//! policies): Adam with optional decoupled weight decay, and global gradient-norm clipping.

pub mod adam;
pub mod clip;

pub use adam::Adam;
pub use clip::clip_grad_norm;
