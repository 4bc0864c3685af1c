//! The skill library's training conventions (docs/library.md): the simulator and probe schedule
//! every library skill is trained with, shared with refine jobs so refined skills compare.

use skillgraph_sim::{Family, SimConfig, Task};

use crate::run::Probe;
use crate::MarlError;

/// Probe evaluations during library training: every 100 episodes, best kept; flocking 5
/// episodes of 500 steps, adversarial 10 (its outcomes vary more between episodes).
pub const PROBE_EVERY: usize = 100;
pub const PROBE_EPISODES_FLOCKING: usize = 5;
pub const PROBE_EPISODES_ADVERSARIAL: usize = 10;

/// The simulator of a library skill for `env` + `family` + `task` (SIM_MARL.md §7.12):
/// flocking is leaderless, the reference's training configuration (§7.6) — with a leader the
/// flock's order stays near 0.96 (docs/library.md "Leaderless flocking").
pub fn library_sim_config(env: &[f64], family: &str, task: &[f64]) -> Result<SimConfig, MarlError> {
    let mut sim = SimConfig::from_features(env, family, task)?;
    if let Task::Flocking(f) = &mut sim.task {
        f.n_leaders = 0;
    }
    Ok(sim)
}

/// The probe schedule of library training for `family`, keeping the best probed policy.
pub fn library_probe(family: Family) -> Probe {
    let episodes = match family {
        Family::Flocking => PROBE_EPISODES_FLOCKING,
        Family::Adversarial => PROBE_EPISODES_ADVERSARIAL,
    };
    Probe::new(PROBE_EVERY, episodes, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn library_flocking_is_leaderless() {
        let sim = library_sim_config(&[1.0, 6.0], "flocking", &[1.0, 0.0, 1.0, 3.0]).unwrap();
        let Task::Flocking(f) = &sim.task else {
            panic!("flocking task expected");
        };
        assert_eq!(f.n_leaders, 0);
    }
}
