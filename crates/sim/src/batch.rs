//! Many independently seeded environments stepped in parallel with rayon; stepping a batch is
//! exactly stepping each environment in turn.

use rayon::prelude::*;

use crate::config::{SimConfig, SimError};
use crate::env::{Env, StepInfo};

/// A batch of environments with the same configuration.
#[derive(Debug, Clone)]
pub struct BatchEnv {
    envs: Vec<Env>,
    infos: Vec<StepInfo>,
}

impl BatchEnv {
    /// `count` environments of `cfg` (each still needs a seed: [`BatchEnv::reset`]).
    pub fn new(cfg: SimConfig, count: usize) -> Result<Self, SimError> {
        let env = Env::new(cfg)?;
        Ok(Self {
            infos: vec![*env.info(); count],
            envs: vec![env; count],
        })
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Resets every environment, env `k` with `seeds[k]`.
    pub fn reset(&mut self, seeds: &[u64]) -> &[StepInfo] {
        assert_eq!(seeds.len(), self.envs.len(), "one seed per environment");
        self.envs
            .par_iter_mut()
            .zip(seeds.par_iter())
            .zip(self.infos.par_iter_mut())
            .for_each(|((env, &seed), info)| *info = *env.reset(seed));
        &self.infos
    }

    /// Resets one environment (e.g. when its episode is done).
    pub fn reset_one(&mut self, k: usize, seed: u64) -> &StepInfo {
        self.infos[k] = *self.envs[k].reset(seed);
        &self.infos[k]
    }

    /// Steps every environment in parallel; `actions` is the concatenation of each env's
    /// n_agents × 2 block, in env order.
    pub fn step(&mut self, actions: &[f32]) -> &[StepInfo] {
        let per_env = self.envs.first().map_or(0, |e| e.n_agents() * e.act_dim());
        assert_eq!(
            actions.len(),
            per_env * self.envs.len(),
            "step: one action block per environment"
        );
        self.envs
            .par_iter_mut()
            .zip(actions.par_chunks(per_env.max(1)))
            .zip(self.infos.par_iter_mut())
            .for_each(|((env, a), info)| *info = *env.step(a));
        &self.infos
    }

    /// The last infos, one per env.
    pub fn infos(&self) -> &[StepInfo] {
        &self.infos
    }

    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    pub fn env(&self, k: usize) -> &Env {
        &self.envs[k]
    }

    pub fn env_mut(&mut self, k: usize) -> &mut Env {
        &mut self.envs[k]
    }
}
