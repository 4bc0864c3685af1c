//! The skill graph as a Table III decider: one in-process query per decision (the stage's
//! environment and task, continuous features perturbed by the noise level), acting on its
//! decision.

use rand_chacha::ChaCha8Rng;
use skillgraph_graph::{DecisionConfig, GraphModel, Query};
use skillgraph_marl::hrl::{perturb, Choice, Decider, DecisionPoint};
use skillgraph_marl::MarlError;

use crate::success::is_success;

pub struct GraphDecider<'a> {
    pub model: &'a GraphModel,
    pub noise: f64,
    pub rng: ChaCha8Rng,
}

impl Decider for GraphDecider<'_> {
    fn decide(&mut self, point: &DecisionPoint<'_>) -> Result<Choice, MarlError> {
        // Boundary (feature 0) is categorical; the arena side and every task feature are continuous.
        let mut env: Vec<f32> = point.environment.iter().map(|&x| x as f32).collect();
        let mut side = [env[1]];
        perturb(&mut side, self.noise, &mut self.rng);
        env[1] = side[0];
        let mut task: Vec<f32> = point.query.task.iter().map(|&x| x as f32).collect();
        perturb(&mut task, self.noise, &mut self.rng);
        let env: Vec<f64> = env.iter().map(|&x| f64::from(x)).collect();
        let task: Vec<f64> = task.iter().map(|&x| f64::from(x)).collect();
        let q = Query::vectors(&env, point.query.family.name(), &task);
        let result = self
            .model
            .query(&q, &DecisionConfig::default())
            .map_err(|e| MarlError::Config(format!("skill-graph query {q:?}: {e}")))?;
        let skills: Vec<(String, f32)> = result
            .decision
            .skills
            .iter()
            .map(|m| (m.skill.clone(), m.weight as f32))
            .collect();
        Ok(Choice {
            success: is_success(
                point.stage,
                result.decision.kind,
                skills.iter().map(|(s, _)| s.as_str()),
            ),
            skills,
        })
    }
}
