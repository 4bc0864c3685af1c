//! local-MADDPG (SIM_MARL.md §8): actor and local critic per homogeneous group, replay
//! buffer, training, evaluation and fine-tuning of swarm skills.
