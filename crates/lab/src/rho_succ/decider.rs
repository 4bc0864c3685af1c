//! The skill graph as a Table III decider: one in-process query per decision (the stage's
//! environment and task, perturbed on the drift axis), acting on its decision, scored against the
//! expected answer of the query it was asked; beside it, the ideal model's answer to the same query.

use rand_chacha::ChaCha8Rng;
use skillgraph_graph::{DecisionConfig, GraphModel, Query};
use skillgraph_marl::hrl::{Choice, Decider, DecisionPoint};
use skillgraph_marl::MarlError;

use super::drift::Drift;

pub struct GraphDecider<'a> {
    pub model: &'a GraphModel,
    pub drift: &'a Drift,
    /// Query noise level ([`Drift::perturb`]; 0 = the stage's true query).
    pub noise: f64,
    pub rng: ChaCha8Rng,
}

impl Decider for GraphDecider<'_> {
    fn decide(&mut self, point: &DecisionPoint<'_>) -> Result<Choice, MarlError> {
        let family_name = point.query.family.name();
        let family = self
            .drift
            .schema()
            .family_index(family_name)
            .map_err(|e| MarlError::Config(format!("skill-graph query: {e}")))?;
        let (env, task) = self.drift.perturb(
            &point.environment,
            family,
            &point.query.task,
            self.noise,
            &mut self.rng,
        );
        let q = Query::vectors(&env, family_name, &task);
        let cfg = DecisionConfig::default();
        let result = self
            .model
            .query(&q, &cfg)
            .map_err(|e| MarlError::Config(format!("skill-graph query {q:?}: {e}")))?;
        let expected = self.drift.expected(&env, family, &task);
        let ideal = self.drift.ideal(&env, family, &task, &cfg);
        let skills: Vec<(String, f32)> = result
            .decision
            .skills
            .iter()
            .map(|m| (m.skill.clone(), m.weight as f32))
            .collect();
        Ok(Choice {
            success: expected.accepts(result.decision.kind, skills.iter().map(|(s, _)| s.as_str())),
            reference: Some(
                expected.accepts(ideal.kind, ideal.skills.iter().map(|m| m.skill.as_str())),
            ),
            skills,
        })
    }
}
