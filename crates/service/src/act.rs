//! Actions from skills (`POST /v1/act`): the actors of a selected or blended decision evaluated
//! on a batch of observations, `a = Σ w_j a_j` (docs/model.md#decision-rule). Actors are loaded from the stored
//! weights once and cached by the weights' SHA-256.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use skillgraph_graph::decision::Member;

use super::{Service, ServiceError};
use skillgraph_marl::policy::{blend, Policy};

/// Most skills one action request may blend.
pub const MAX_MEMBERS: usize = 16;
/// Most observation rows (agents) in one request.
pub const MAX_ROWS: usize = 100_000;
/// Tolerance on the blend weights summing to 1.
const WEIGHT_SUM_TOLERANCE: f64 = 1e-6;

/// Loaded actors by the SHA-256 of their weights (content-addressed, so never stale).
#[derive(Default)]
pub struct ActorCache {
    actors: Mutex<HashMap<String, Arc<Policy>>>,
}

/// Actions for a batch of observations and the skills that produced them.
#[derive(Clone, Debug, PartialEq)]
pub struct Actions {
    /// One row of `act_dim` values per observation row.
    pub actions: Vec<Vec<f64>>,
    pub members: Vec<Member>,
    pub obs_dim: usize,
    pub act_dim: usize,
}

/// Checks the blend members: 1…MAX_MEMBERS distinct skills, finite positive weights summing to 1.
fn check_members(members: &[Member], field: &str) -> Result<(), ServiceError> {
    if members.is_empty() || members.len() > MAX_MEMBERS {
        return Err(ServiceError::input(
            field,
            format!("name 1 to {MAX_MEMBERS} skills, got {}", members.len()),
        ));
    }
    for (i, m) in members.iter().enumerate() {
        if !(m.weight.is_finite() && m.weight > 0.0 && m.weight <= 1.0) {
            return Err(ServiceError::input(
                &format!("{field}[{i}].weight"),
                "must be a number in (0, 1]",
            ));
        }
        if members[..i].iter().any(|o| o.skill == m.skill) {
            return Err(ServiceError::input(
                &format!("{field}[{i}].skill"),
                format!("`{}` is named twice", m.skill),
            ));
        }
    }
    let sum: f64 = members.iter().map(|m| m.weight).sum();
    if (sum - 1.0).abs() > WEIGHT_SUM_TOLERANCE {
        return Err(ServiceError::input(
            field,
            format!("the weights must sum to 1, they sum to {sum}"),
        ));
    }
    Ok(())
}

/// Flattens the observation rows after checking that each has `obs_dim` finite f32 values.
fn flatten(observations: &[Vec<f64>], obs_dim: usize) -> Result<Vec<f32>, ServiceError> {
    if observations.is_empty() || observations.len() > MAX_ROWS {
        return Err(ServiceError::input(
            "observations",
            format!("send 1 to {MAX_ROWS} rows, got {}", observations.len()),
        ));
    }
    let mut flat = Vec::with_capacity(observations.len() * obs_dim);
    for (i, row) in observations.iter().enumerate() {
        if row.len() != obs_dim {
            return Err(ServiceError::input(
                &format!("observations[{i}]"),
                format!(
                    "expected {obs_dim} values (the skills' observation size), got {}",
                    row.len()
                ),
            ));
        }
        for (j, v) in row.iter().enumerate() {
            let x = *v as f32;
            if !x.is_finite() {
                return Err(ServiceError::input(
                    &format!("observations[{i}][{j}]"),
                    "must be a finite number within the f32 range",
                ));
            }
            flat.push(x);
        }
    }
    Ok(flat)
}

impl Service {
    /// The actor of an active or retired skill with weights, loaded once.
    async fn actor(&self, skill: &str) -> Result<Arc<Policy>, ServiceError> {
        let record = self.skill(skill).await?;
        let sha = match &record.weights {
            Some(w) => w.sha256.clone(),
            None => {
                return Err(ServiceError::NoWeights {
                    skill: skill.to_string(),
                    reason: "it was listed without a trained policy".into(),
                })
            }
        };
        if let Some(p) = self
            .actors
            .actors
            .lock()
            .expect("actor cache lock")
            .get(&sha)
        {
            return Ok(Arc::clone(p));
        }
        let (bytes, _) = self.skill_weights(skill).await?;
        let policy = Policy::from_safetensors(&bytes).map_err(|e| {
            ServiceError::Internal(format!("stored weights of `{skill}` do not load: {e}"))
        })?;
        let policy = Arc::new(policy);
        self.actors
            .actors
            .lock()
            .expect("actor cache lock")
            .insert(sha, Arc::clone(&policy));
        Ok(policy)
    }

    /// `Σ w_j μ_j(o)` for every observation row; `field` names the members in errors.
    pub async fn act(
        &self,
        observations: &[Vec<f64>],
        members: Vec<Member>,
        field: &str,
    ) -> Result<Actions, ServiceError> {
        check_members(&members, field)?;
        let mut actors = Vec::with_capacity(members.len());
        for m in &members {
            actors.push(self.actor(&m.skill).await?);
        }
        let (obs_dim, act_dim) = (actors[0].obs_dim(), actors[0].act_dim());
        if let Some(i) = actors
            .iter()
            .position(|a| a.obs_dim() != obs_dim || a.act_dim() != act_dim)
        {
            return Err(ServiceError::input(
                &format!("{field}[{i}].skill"),
                format!(
                    "`{}` maps {} observations to {} actions, `{}` maps {obs_dim} to {act_dim}: they cannot be blended",
                    members[i].skill,
                    actors[i].obs_dim(),
                    actors[i].act_dim(),
                    members[0].skill
                ),
            ));
        }
        let flat = flatten(observations, obs_dim)?;
        let weighted: Vec<(&Policy, f64)> = actors
            .iter()
            .zip(&members)
            .map(|(a, m)| (a.as_ref(), m.weight))
            .collect();
        let blended = blend(&weighted, &flat)
            .map_err(|e| ServiceError::input("observations", e.to_string()))?;
        Ok(Actions {
            actions: blended.chunks(act_dim).map(<[f64]>::to_vec).collect(),
            members,
            obs_dim,
            act_dim,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn member(skill: &str, weight: f64) -> Member {
        Member {
            skill: skill.into(),
            weight,
        }
    }

    #[test]
    fn members_need_positive_weights_summing_to_one() {
        assert!(check_members(&[member("a", 0.6), member("b", 0.4)], "skills").is_ok());
        let err = check_members(&[member("a", 0.6), member("b", 0.5)], "skills").unwrap_err();
        assert!(err.to_string().contains("sum to 1"), "{err}");
        let err = check_members(&[member("a", 1.0), member("b", 0.0)], "skills").unwrap_err();
        assert!(err.to_string().starts_with("skills[1].weight"), "{err}");
        let err = check_members(&[member("a", 0.5), member("a", 0.5)], "skills").unwrap_err();
        assert!(err.to_string().starts_with("skills[1].skill"), "{err}");
        assert!(check_members(&[], "skills").is_err());
    }

    #[test]
    fn observation_rows_must_have_the_skill_width_and_fit_f32() {
        assert_eq!(flatten(&[vec![1.0, 2.0]], 2).unwrap(), vec![1.0f32, 2.0]);
        let err = flatten(&[vec![1.0, 2.0], vec![1.0]], 2).unwrap_err();
        assert!(err.to_string().starts_with("observations[1]:"), "{err}");
        let err = flatten(&[vec![1.0, 1e300]], 2).unwrap_err();
        assert!(err.to_string().starts_with("observations[0][1]"), "{err}");
        assert!(flatten(&[], 2).is_err());
    }
}
