//! Swarm simulator: flocking and adversarial environments (SIM_MARL.md §7).
//! Pure computation: no I/O besides rendering to files on request.
