//! High-level MAPPO as a [`Decider`]: one policy per team, deterministic (argmax) for evaluation,
//! or sampling and recording each team's decisions for training.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skillgraph_sim::scenario::Stage;

use super::{
    observation_spans, perturb_observation, reward, Available, Choice, Decider, DecisionPoint,
};
use crate::mappo::learner::{Mappo, PpoBatch};
use crate::mlp::Workspace;
use crate::MarlError;

/// One team's recorded decisions of a training run, in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TeamRecord {
    /// Observations, states, actions and log-probabilities (advantages and returns are filled in
    /// after the run).
    pub batch: PpoBatch,
    pub rewards: Vec<f32>,
    pub values: Vec<f32>,
    /// The stage of each decision.
    pub stages: Vec<Stage>,
}

pub struct MappoDecider<'a> {
    /// The high level of each team (A, B).
    pub learners: [&'a Mappo; 2],
    pub available: &'a Available,
    /// Observation noise level (the drift axis, [`perturb_observation`]).
    pub noise: f64,
    pub rng: ChaCha8Rng,
    /// Sample actions and record each team's decisions (training).
    pub explore: bool,
    pub records: [TeamRecord; 2],
    ws: Workspace,
}

impl<'a> MappoDecider<'a> {
    pub fn new(
        learners: [&'a Mappo; 2],
        available: &'a Available,
        noise: f64,
        seed: u64,
        explore: bool,
    ) -> Self {
        Self {
            learners,
            available,
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
            explore,
            records: Default::default(),
            ws: Workspace::default(),
        }
    }
}

impl Decider for MappoDecider<'_> {
    fn decide(&mut self, point: &DecisionPoint<'_>) -> Result<Choice, MarlError> {
        let learner = self.learners[point.group];
        let mut obs = point.obs.to_vec();
        let spans = observation_spans(obs.len(), point.environment[1]);
        perturb_observation(&mut obs, &spans, self.noise, &mut self.rng);
        let (a, logp) = if self.explore {
            learner.act(&obs, 1, &mut self.ws, Some(&mut self.rng))
        } else {
            learner.act(&obs, 1, &mut self.ws, None)
        };
        let chosen = a[0] as usize;
        let expected = self.available.expected[point.stage.number() - 1];
        if self.explore {
            let v = learner.values(point.state, 1, &mut self.ws)[0];
            let r = &mut self.records[point.group];
            r.batch.rows += 1;
            r.batch.obs.extend_from_slice(&obs);
            r.batch.share.extend_from_slice(point.state);
            r.batch.actions.push(a[0]);
            r.batch.logp.push(logp[0]);
            r.values.push(v);
            r.rewards.push(reward(chosen, expected));
            r.stages.push(point.stage);
        }
        Ok(Choice {
            skills: vec![(self.available.names[chosen].clone(), 1.0)],
            success: chosen == expected,
            reference: None,
        })
    }
}
