//! The rows a PPO update trains on (agent-steps, row-major), as a rollout collects them and the
//! experience buffer stores them.

/// One on-policy batch of agent-steps, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PpoBatch {
    pub rows: usize,
    /// rows × obs_dim.
    pub obs: Vec<f32>,
    /// rows × share_dim: the critic's centralised input.
    pub share: Vec<f32>,
    /// rows × action_cols (discrete: the index as f32; Gaussian: the unclipped sample).
    pub actions: Vec<f32>,
    /// log π_old(a | o).
    pub logp: Vec<f32>,
    /// GAE advantages (normalised inside the update).
    pub adv: Vec<f32>,
    /// Returns (advantage + old value), unnormalised.
    pub returns: Vec<f32>,
}

impl PpoBatch {
    /// Appends `other`'s rows.
    pub fn extend(&mut self, other: &PpoBatch) {
        self.rows += other.rows;
        self.obs.extend_from_slice(&other.obs);
        self.share.extend_from_slice(&other.share);
        self.actions.extend_from_slice(&other.actions);
        self.logp.extend_from_slice(&other.logp);
        self.adv.extend_from_slice(&other.adv);
        self.returns.extend_from_slice(&other.returns);
    }
}
