//! The skill library's training recipe (docs/library.md): the simulator and probe schedule
//! every library skill is trained with, shared with refine jobs so refined skills compare.

use skillgraph_sim::{Boundary, Family, SimConfig, Task};

use crate::run::Probe;
use crate::train::{Imitation, TrainConfig, IMITATION_LR};
use crate::MarlError;

/// Probe evaluations during library training: every 100 episodes, best kept; flocking 5
/// episodes of 500 steps, adversarial 10 (its outcomes vary more between episodes).
pub const PROBE_EVERY: usize = 100;
pub const PROBE_EPISODES_FLOCKING: usize = 5;
pub const PROBE_EPISODES_ADVERSARIAL: usize = 10;

/// The library's adversarial recipe (docs/library.md "Learning that can win", measured on two
/// skills × two seeds): health observed (32-value observations), damage-taken reward k_damage 1,
/// a behaviour-cloned warm start from red's own rule with 50 critic-only episodes, and terminal
/// transitions on death.
pub const RECIPE_K_DAMAGE: f64 = 1.0;
pub const RECIPE_IMITATION: Imitation = Imitation {
    episodes: 20,
    iterations: 2000,
    lr: IMITATION_LR,
};
pub const RECIPE_CRITIC_WARMUP_EPISODES: usize = 50;
pub const RECIPE_TERMINAL_ON_DEATH: bool = true;

/// The simulator of a library skill for `env` + `family` + `task` (docs/simulator.md#state-and-constants):
/// flocking is leaderless, the reference's training configuration (docs/simulator.md#flocking-leaders) — with a leader the
/// flock's order stays near 0.96 (docs/library.md "Leaderless flocking"); adversarial observes
/// health and pays for damage taken (the recipe above).
pub fn library_sim_config(env: &[f64], family: &str, task: &[f64]) -> Result<SimConfig, MarlError> {
    let mut sim = SimConfig::from_features(env, family, task)?;
    match &mut sim.task {
        Task::Flocking(f) => f.n_leaders = 0,
        Task::Adversarial(a) => {
            a.observe_health = true;
            a.k_damage = RECIPE_K_DAMAGE;
        }
    }
    Ok(sim)
}

/// The training configuration of a library skill of `family`: the paper table
/// (docs/training.md#local-maddpg) plus, for adversarial skills, the recipe above (the warm start applies to
/// training from scratch only; fine-tuning starts from the base skill).
pub fn library_train_config(family: Family) -> TrainConfig {
    let mut config = TrainConfig::paper(family);
    if family == Family::Adversarial {
        config.imitation = Some(RECIPE_IMITATION);
        config.critic_warmup_episodes = RECIPE_CRITIC_WARMUP_EPISODES;
        config.terminal_on_death = RECIPE_TERMINAL_ON_DEATH;
    }
    config
}

/// The probe schedule of library training for `family` in an arena with `boundary`, keeping the
/// best probed policy: one that passes the arena's bar on the probe seeds before one that does
/// not, then the higher score (the return alone can prefer a flock below the order bar).
pub fn library_probe(family: Family, boundary: Boundary) -> Probe {
    let episodes = match family {
        Family::Flocking => PROBE_EPISODES_FLOCKING,
        Family::Adversarial => PROBE_EPISODES_ADVERSARIAL,
    };
    Probe {
        rank_by_bar: Some(boundary),
        ..Probe::new(PROBE_EVERY, episodes, true)
    }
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
