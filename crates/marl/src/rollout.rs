//! Batched actor inference for rollouts: gathers the learning rows of many environments into one
//! matrix, evaluates μ once, and scatters the (optionally explored) actions back per environment.

use rand_chacha::ChaCha8Rng;
use skillgraph_sim::Env;

use crate::exploration::Exploration;
use crate::mlp::{Mlp, Workspace};

/// Reusable buffers for acting with one group's actor in a batch of environments.
#[derive(Debug, Default)]
pub struct GroupActor {
    /// `(env, row)` of each gathered observation, grouped by environment.
    rows: Vec<(usize, usize)>,
    /// Start of each environment's rows in `rows` (plus the end).
    starts: Vec<usize>,
    obs: Vec<f32>,
    act: Vec<f32>,
    ws: Workspace,
}

impl GroupActor {
    /// Writes μ(o) (perturbed per environment by `explore`, if given) into `actions`, the
    /// concatenation of every environment's n_agents × 2 block; rows the env does not read stay 0.
    pub fn act<'e>(
        &mut self,
        actor: &Mlp,
        envs: impl Iterator<Item = &'e Env>,
        actions: &mut [f32],
        explore: Option<(&Exploration, &mut ChaCha8Rng)>,
    ) {
        self.rows.clear();
        self.starts.clear();
        self.obs.clear();
        let mut block = 0;
        for (k, env) in envs.enumerate() {
            self.starts.push(self.rows.len());
            for (i, _) in env.learner_mask().iter().enumerate().filter(|(_, &m)| m) {
                self.rows.push((k, i));
                self.obs.extend_from_slice(env.obs_row(i));
            }
            block = env.n_agents() * env.act_dim();
        }
        self.starts.push(self.rows.len());
        actions.fill(0.0);
        let (n, act_dim) = (self.rows.len(), actor.output_dim());
        if n == 0 {
            return;
        }
        self.act.resize(n * act_dim, 0.0);
        actor.forward_into(&self.obs, n, &mut self.ws, &mut self.act);
        if let Some((exploration, rng)) = explore {
            for w in self.starts.windows(2) {
                exploration.perturb(&mut self.act[w[0] * act_dim..w[1] * act_dim], rng);
            }
        }
        for (r, &(k, i)) in self.rows.iter().enumerate() {
            let dst = k * block + i * act_dim;
            actions[dst..dst + act_dim].copy_from_slice(&self.act[r * act_dim..(r + 1) * act_dim]);
        }
    }
}
