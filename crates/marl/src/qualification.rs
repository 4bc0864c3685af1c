//! Qualification of an uploaded skill (docs/service.md#admission): its deterministic actor is
//! evaluated at its own class — the class's centre as the target — on the library's held-out
//! evaluation episodes (seeds [`crate::evaluate::EVAL_FIRST_SEED`]…, which no training or probe
//! uses) and checked against the library's bar. The service answers an uploaded skill only once
//! its qualification passes (or an operator forces it).

use serde::{Deserialize, Serialize};

use crate::bars::{self, BarCheck};
use crate::evaluate::{evaluate, Evaluation};
use crate::policy::Policy;
use crate::refine::{plan, RefineSpec};
use crate::skill::fit_simulator;
use crate::MarlError;

/// A skill's figures at its class and whether they pass the library's bar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Qualification {
    pub first_seed: u64,
    pub episodes: usize,
    pub evaluation: Evaluation,
    pub bar: BarCheck,
}

impl Qualification {
    /// Checks reported figures against the bar of `spec`'s arena (the service recomputes the
    /// verdict rather than trusting the worker's); the figures must be of `spec`'s family.
    pub fn judge(
        evaluation: Evaluation,
        first_seed: u64,
        episodes: usize,
        spec: &RefineSpec,
    ) -> Result<Qualification, MarlError> {
        let (sim, _, _) = plan(spec)?;
        let family = match evaluation {
            Evaluation::Flocking(_) => "flocking",
            Evaluation::Adversarial(_) => "adversarial",
        };
        if family != spec.family {
            return Err(MarlError::Config(format!(
                "the evaluation is of the {family} family, the skill's is {}",
                spec.family
            )));
        }
        Ok(Qualification {
            first_seed,
            episodes,
            bar: bars::check(&evaluation, sim.boundary),
            evaluation,
        })
    }

    pub fn passed(&self) -> bool {
        self.bar.passed
    }
}

/// Evaluates the skill file (or actor-only safetensors) `weights` at `spec`'s target with the
/// evaluation `spec` configures (episodes, swarm size, episode length).
pub fn qualify(weights: &[u8], spec: &RefineSpec) -> Result<Qualification, MarlError> {
    let policy = Policy::from_safetensors(weights)?;
    let (mut sim, _, opts) = plan(spec)?;
    fit_simulator(&mut sim, policy.obs_dim(), policy.act_dim())
        .map_err(|e| MarlError::Config(format!("the skill {e}")))?;
    let evaluation = evaluate(policy.actor(), &sim, &opts.eval, None)?;
    Qualification::judge(evaluation, opts.eval.first_seed, opts.eval.episodes, spec)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::EVAL_FIRST_SEED;
    use crate::refine::train_from_scratch;

    fn tiny() -> RefineSpec {
        RefineSpec {
            episodes: Some(1),
            eval_episodes: 2,
            n_agents: Some(4),
            steps: Some(20),
            ..RefineSpec::new(vec![1.0, 6.0], "flocking", vec![1.0, 0.0, 1.0, 3.0])
        }
    }

    #[test]
    fn a_skill_is_evaluated_on_the_held_out_seeds_and_judged_by_the_bar() {
        let spec = tiny();
        let skill = train_from_scratch(&spec, |_| true).unwrap().skill_bytes;
        let q = qualify(&skill, &spec).unwrap();
        assert_eq!((q.first_seed, q.episodes), (EVAL_FIRST_SEED, 2));
        assert!(matches!(q.evaluation, Evaluation::Flocking(_)));
        let names: Vec<&str> = q.bar.criteria.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["distance_error_ratio", "order"]);
        assert_eq!(q.passed(), q.bar.criteria.iter().all(|c| c.passed));
        // The same figures judged again give the same verdict.
        let again = Qualification::judge(q.evaluation, q.first_seed, q.episodes, &spec).unwrap();
        assert_eq!(again, q);
    }

    #[test]
    fn figures_of_another_family_are_refused() {
        let spec = tiny();
        let skill = train_from_scratch(&spec, |_| true).unwrap().skill_bytes;
        let q = qualify(&skill, &spec).unwrap();
        let adversarial =
            RefineSpec::new(vec![1.0, 6.0], "adversarial", vec![1.0, 0.0, 1.0, 3.0, 0.8]);
        let err = Qualification::judge(q.evaluation, 200, 2, &adversarial).unwrap_err();
        assert!(err.to_string().contains("flocking family"), "{err}");
    }
}
