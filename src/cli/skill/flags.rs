//! The flags that pick the scenario a skill is trained or evaluated on, and the adversarial
//! learning switches, applied to the simulator and trainer configurations.

use crate::cli::sim::flags::{scenario_config, ScenarioArgs};
use crate::cli::InputError;
use crate::marl::train::{Curriculum, Imitation, TrainConfig, IMITATION_LR};
use crate::sim::{SimConfig, Task};

/// The scenario a skill is trained or evaluated on.
#[derive(Debug, Clone, clap::Args)]
pub struct ScenarioFlags {
    /// Environment `boundary,L`: `fixed,6`, `periodic,6`, or numerically `1,6` / `0,6`.
    #[arg(long)]
    pub env: String,
    /// Task family: `flocking` or `adversarial`.
    #[arg(long)]
    pub family: String,
    /// Task features, comma-separated: flocking `v_max,v_min,d_ref,r_perc`; adversarial
    /// `v_max,v_min,delta_h,n_o,r_atta`.
    #[arg(long, allow_hyphen_values = true)]
    pub task: String,
    /// Agents (flocking N; adversarial per team). Default 50.
    #[arg(long)]
    pub agents: Option<usize>,
    /// Training episode length in steps (default 200).
    #[arg(long)]
    pub steps: Option<u32>,
    /// Flocking leaders (default 1; 0 = the reference's training configuration).
    #[arg(long)]
    pub leaders: Option<usize>,
    /// Adversarial: the scripted red team's rule, `paper` (default) or `reference`.
    #[arg(long, default_value = "paper")]
    pub red: String,
}

/// The adversarial learning switches (docs/library.md "Learning that can win"); each default is
/// the paper's / reference's behaviour.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct LearningFlags {
    /// Observe health: own and the observed enemies' (÷ hp_max), 32 values instead of 28.
    #[arg(long)]
    pub observe_health: bool,
    /// Damage-taken reward: −K per health point lost to attacks (default 0).
    #[arg(long)]
    pub k_damage: Option<f64>,
    /// Team reward sharing s ∈ [0, 1]: (1 − s)·own + s·team mean (default 0).
    #[arg(long)]
    pub reward_sharing: Option<f64>,
    /// Mark a dying agent's last transition terminal (no bootstrapping past death).
    #[arg(long)]
    pub terminal_on_death: bool,
    /// Curriculum `START,FRACTION`: red's force scaled by START at first, ramped to full
    /// strength over the first FRACTION of the episodes.
    #[arg(long)]
    pub curriculum: Option<String>,
    /// Warm start `EPISODES,ITERATIONS`: behaviour-clone red's own rule (the `scripted` policy)
    /// from EPISODES demonstration episodes with ITERATIONS Adam steps (lr 1e-3).
    #[arg(long)]
    pub imitation: Option<String>,
    /// Critic-only updates for this many episodes before the actor moves (default 0).
    #[arg(long)]
    pub critic_warmup: Option<usize>,
}

impl LearningFlags {
    /// Applies the simulator-side switches to an adversarial `sim`.
    pub fn apply_sim(&self, sim: &mut SimConfig) -> Result<(), InputError> {
        let any = self.observe_health || self.k_damage.is_some() || self.reward_sharing.is_some();
        match &mut sim.task {
            Task::Adversarial(a) => {
                a.observe_health = self.observe_health;
                if let Some(k) = self.k_damage {
                    a.k_damage = k;
                }
                if let Some(s) = self.reward_sharing {
                    a.reward_sharing = s;
                }
            }
            Task::Flocking(_) if any => {
                return Err(InputError::new(
                    "--observe-health, --k-damage and --reward-sharing are adversarial switches",
                ))
            }
            Task::Flocking(_) => {}
        }
        sim.validate()
            .map_err(|e| InputError::new(format!("learning switches: {e}")))
    }

    /// Applies the trainer-side switches.
    pub fn apply_train(&self, config: &mut TrainConfig) -> Result<(), InputError> {
        config.terminal_on_death = config.terminal_on_death || self.terminal_on_death;
        if let Some(text) = &self.curriculum {
            let parts: Vec<f64> = text
                .split(',')
                .map(|p| p.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| InputError::new("--curriculum: expected START,FRACTION numbers"))?;
            let [start, fraction] = parts[..] else {
                return Err(InputError::new("--curriculum: expected START,FRACTION"));
            };
            if !(0.0..=1.0).contains(&start) || !(0.0..=1.0).contains(&fraction) {
                return Err(InputError::new(
                    "--curriculum: START and FRACTION must be in [0, 1]",
                ));
            }
            config.curriculum = Some(Curriculum { start, fraction });
        }
        if let Some(text) = &self.imitation {
            let parts: Vec<usize> = text
                .split(',')
                .map(|p| p.trim().parse::<usize>())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    InputError::new("--imitation: expected EPISODES,ITERATIONS integers")
                })?;
            let [episodes, iterations] = parts[..] else {
                return Err(InputError::new("--imitation: expected EPISODES,ITERATIONS"));
            };
            if episodes == 0 {
                return Err(InputError::new("--imitation: EPISODES must be at least 1"));
            }
            config.imitation = Some(Imitation {
                episodes,
                iterations,
                lr: IMITATION_LR,
            });
        }
        if let Some(n) = self.critic_warmup {
            config.critic_warmup_episodes = n;
        }
        Ok(())
    }
}

impl ScenarioFlags {
    pub fn sim_config(&self) -> Result<SimConfig, InputError> {
        let mut sim = scenario_config(&ScenarioArgs {
            env: self.env.clone(),
            family: self.family.clone(),
            task: self.task.clone(),
            policy: String::new(),
            steps: self.steps,
            agents: self.agents,
            seed: 0,
            red: self.red.clone(),
        })?;
        if let Some(n) = self.leaders {
            match &mut sim.task {
                Task::Flocking(f) if n <= sim.n_agents => f.n_leaders = n,
                Task::Flocking(_) => {
                    return Err(InputError::new("--leaders: at most the number of agents"))
                }
                Task::Adversarial(_) => {
                    return Err(InputError::new("--leaders: only flocking has leaders"))
                }
            }
        }
        Ok(sim)
    }
}
