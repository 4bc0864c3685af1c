//! The deterministic actor μ of a skill for serving actions (`/v1/act`) and scripted rollouts:
//! loaded from skill-file bytes, evaluated on a batch of observations with plain f32 matmuls;
//! one actor or a blend of several as a simulator [`Controller`].

use skillgraph_sim::policy::Controller;
use skillgraph_sim::{Env, ACT_DIM};

use crate::mlp::{Mlp, OutputActivation, Workspace};
use crate::skill::Skill;
use crate::MarlError;

/// An inference-only actor: observations (rows × obs_dim) → actions (rows × act_dim) in [−1, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    actor: Mlp,
}

impl Policy {
    /// Wraps an actor network (it must end in tanh, as every skill actor does).
    pub fn new(actor: Mlp) -> Result<Self, MarlError> {
        if actor.spec().activation != OutputActivation::Tanh {
            return Err(MarlError::Format("an actor must end in tanh".into()));
        }
        Ok(Self { actor })
    }

    /// The actor of a safetensors skill file (critic and trainer state are ignored).
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self, MarlError> {
        Self::new(Skill::from_bytes(bytes)?.actor)
    }

    pub fn obs_dim(&self) -> usize {
        self.actor.input_dim()
    }

    pub fn act_dim(&self) -> usize {
        self.actor.output_dim()
    }

    pub fn actor(&self) -> &Mlp {
        &self.actor
    }

    /// Actions for `obs`, a row-major batch of observations; errors name what is wrong with it.
    pub fn act(&self, obs: &[f32]) -> Result<Vec<f32>, MarlError> {
        let d = self.obs_dim();
        if obs.is_empty() || !obs.len().is_multiple_of(d) {
            return Err(MarlError::Config(format!(
                "observations: expected a non-empty multiple of obs_dim = {d} values, got {}",
                obs.len()
            )));
        }
        if let Some(i) = obs.iter().position(|v| !v.is_finite()) {
            return Err(MarlError::Config(format!(
                "observations: value {i} is not finite"
            )));
        }
        let rows = obs.len() / d;
        let mut out = vec![0.0; rows * self.act_dim()];
        self.actor
            .forward_into(obs, rows, &mut Workspace::default(), &mut out);
        Ok(out)
    }
}

/// How a blend combines its members' actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BlendRule {
    /// `a = Σ_j w_j μ_j(o)` where the members agree; for a robot where a member's action points
    /// against the heaviest member's (cosine below [`AGREEMENT`]), the heaviest member's action
    /// alone (docs/answers.md#blends: summed, opposed actions cancel, the robot stalls, and the
    /// flock's order falls below both members'). The default: what `/v1/act` serves.
    #[default]
    Agreeing,
    /// `a = Σ_j w_j μ_j(o)` everywhere (docs/model.md#decision-rule, the paper's blend).
    Sum,
    /// The weighted sum rescaled, per action vector, to the weighted mean of the members' action
    /// norms (then clipped to [−1, 1]): members that pull in different directions no longer slow
    /// the robot down.
    NormPreserving,
}

/// Members whose actions for a robot have a cosine below this with the heaviest member's are
/// opposed ([`BlendRule::Agreeing`]).
pub const AGREEMENT: f64 = 0.0;

/// The blended action of a decision for a row-major batch of observations ([`BlendRule`]'s
/// default: the weighted sum `a = Σ_j w_j μ_j(o)` of members that agree, docs/model.md#decision-rule);
/// every member must map the same dims. Accumulated in f64.
pub fn blend(members: &[(&Policy, f64)], obs: &[f32]) -> Result<Vec<f64>, MarlError> {
    blend_with(members, obs, BlendRule::default())
}

fn cosine(a: &[f32], b: &[f32]) -> f64 {
    let dot: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| f64::from(*x) * f64::from(*y))
        .sum();
    let norm = |v: &[f32]| v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
    let n = norm(a) * norm(b);
    if n > 1e-12 {
        dot / n
    } else {
        1.0
    }
}

/// [`blend`] under `rule`.
pub fn blend_with(
    members: &[(&Policy, f64)],
    obs: &[f32],
    rule: BlendRule,
) -> Result<Vec<f64>, MarlError> {
    let Some((first, _)) = members.first() else {
        return Err(MarlError::Config("a blend needs at least one skill".into()));
    };
    let (obs_dim, act_dim) = (first.obs_dim(), first.act_dim());
    if let Some((p, _)) = members
        .iter()
        .find(|(p, _)| p.obs_dim() != obs_dim || p.act_dim() != act_dim)
    {
        return Err(MarlError::Config(format!(
            "cannot blend an actor of {} → {} with one of {obs_dim} → {act_dim}",
            p.obs_dim(),
            p.act_dim()
        )));
    }
    let actions: Vec<Vec<f32>> = members
        .iter()
        .map(|(p, _)| p.act(obs))
        .collect::<Result<_, _>>()?;
    let heaviest = (0..members.len())
        .max_by(|&a, &b| members[a].1.total_cmp(&members[b].1).then(b.cmp(&a)))
        .unwrap_or(0);
    let ad = act_dim.max(1);
    let mut blended = vec![0.0f64; obs.len() / obs_dim.max(1) * act_dim];
    for (r, out) in blended.chunks_mut(ad).enumerate() {
        let row = |k: usize| &actions[k][r * ad..(r + 1) * ad];
        let opposed = rule == BlendRule::Agreeing
            && (0..members.len())
                .any(|k| k != heaviest && cosine(row(k), row(heaviest)) < AGREEMENT);
        if opposed {
            for (o, a) in out.iter_mut().zip(row(heaviest)) {
                *o = f64::from(*a);
            }
            continue;
        }
        let mut norm = 0.0;
        for (k, (_, weight)) in members.iter().enumerate() {
            for (o, a) in out.iter_mut().zip(row(k)) {
                *o += weight * f64::from(*a);
            }
            norm += weight
                * row(k)
                    .iter()
                    .map(|x| f64::from(*x).powi(2))
                    .sum::<f64>()
                    .sqrt();
        }
        if rule == BlendRule::NormPreserving {
            let have = out.iter().map(|x| x * x).sum::<f64>().sqrt();
            if have > 1e-12 {
                out.iter_mut()
                    .for_each(|x| *x = (*x * norm / have).clamp(-1.0, 1.0));
            }
        }
    }
    Ok(blended)
}

/// Actions for every row of `env`, the members' [`blend`] on its learner rows' observations
/// (the other rows, and every row when there are no members, stay 0): how a decision's skills
/// act in the simulator, blended as `/v1/act` blends them.
pub fn blend_learner_rows(env: &Env, members: &[(&Policy, f64)]) -> Result<Vec<f32>, MarlError> {
    if let Some((p, _)) = members.iter().find(|(p, _)| p.act_dim() != ACT_DIM) {
        return Err(MarlError::Config(format!(
            "an actor of {} actions cannot drive the simulator's {ACT_DIM}",
            p.act_dim()
        )));
    }
    let mut actions = vec![0.0f32; env.n_agents() * ACT_DIM];
    let rows: Vec<usize> = (0..env.n_agents())
        .filter(|&i| env.learner_mask()[i])
        .collect();
    if rows.is_empty() || members.is_empty() {
        return Ok(actions);
    }
    let obs: Vec<f32> = rows.iter().flat_map(|&i| env.obs_row(i)).copied().collect();
    let blended = blend(members, &obs)?;
    for (k, &i) in rows.iter().enumerate() {
        for d in 0..ACT_DIM {
            actions[ACT_DIM * i + d] = blended[ACT_DIM * k + d] as f32;
        }
    }
    Ok(actions)
}

/// `policy` acting for every row of the simulator's observations, as a [`Controller`].
pub fn controller(policy: Policy) -> Controller {
    Box::new(move |obs: &[f32], actions: &mut [f32]| {
        // The simulator's observations are finite, which is all `act` checks.
        if let Ok(out) = policy.act(obs) {
            actions.copy_from_slice(&out);
        }
    })
}

/// The [`blend_with`] of `members` under `rule` acting for every row of the simulator's
/// observations, as a [`Controller`]; the members must map the same dims.
pub fn blend_controller(members: Vec<(Policy, f64)>, rule: BlendRule) -> Controller {
    Box::new(move |obs: &[f32], actions: &mut [f32]| {
        let refs: Vec<(&Policy, f64)> = members.iter().map(|(p, w)| (p, *w)).collect();
        // Same dims and finite observations: blending cannot fail.
        if let Ok(out) = blend_with(&refs, obs, rule) {
            for (a, b) in actions.iter_mut().zip(out) {
                *a = b as f32;
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maddpg::{LearnerState, MaddpgConfig, FLOCKING_NET};
    use crate::skill::SkillMeta;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn serves_the_same_actions_as_the_trained_actor() {
        let config = MaddpgConfig::paper(FLOCKING_NET);
        let state = LearnerState::init(28, 2, &config, &mut ChaCha8Rng::seed_from_u64(3));
        let meta = SkillMeta {
            family: "flocking".into(),
            env: vec![],
            task: vec![],
            training: serde_json::Value::Null,
        };
        let bytes = Skill::from_learner(meta, &state, false).to_bytes().unwrap();
        let policy = Policy::from_safetensors(&bytes).unwrap();
        let obs: Vec<f32> = (0..3 * 28).map(|i| (i as f32 * 0.1).sin()).collect();
        let actions = policy.act(&obs).unwrap();
        assert_eq!(actions, state.actor.forward(&obs, 3));
        assert!(actions.iter().all(|a| (-1.0..=1.0).contains(a)));
        assert!(policy
            .act(&obs[..27])
            .unwrap_err()
            .to_string()
            .contains("obs_dim = 28"));
        assert!(policy.act(&[f32::NAN; 28]).is_err());
    }

    fn random_policy(seed: u64) -> Policy {
        let config = MaddpgConfig::paper(FLOCKING_NET);
        let state = LearnerState::init(28, 2, &config, &mut ChaCha8Rng::seed_from_u64(seed));
        let meta = SkillMeta {
            family: "flocking".into(),
            env: vec![],
            task: vec![],
            training: serde_json::Value::Null,
        };
        Policy::from_safetensors(&Skill::from_learner(meta, &state, false).to_bytes().unwrap())
            .unwrap()
    }

    #[test]
    fn the_norm_preserving_blend_keeps_the_direction_and_takes_the_mean_norm() {
        let (a, b) = (random_policy(1), random_policy(2));
        let obs: Vec<f32> = (0..4 * 28).map(|i| (i as f32 * 0.37).cos()).collect();
        let members = [(&a, 0.3), (&b, 0.7)];
        let sum = blend_with(&members, &obs, BlendRule::Sum).unwrap();
        let kept = blend_with(&members, &obs, BlendRule::NormPreserving).unwrap();
        let (aa, ab) = (a.act(&obs).unwrap(), b.act(&obs).unwrap());
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        for r in 0..4 {
            let row = |v: &[f32]| {
                v[2 * r..2 * r + 2]
                    .iter()
                    .map(|x| f64::from(*x))
                    .collect::<Vec<_>>()
            };
            let s = &sum[2 * r..2 * r + 2];
            let want = 0.3 * norm(&row(&aa)) + 0.7 * norm(&row(&ab));
            let k = &kept[2 * r..2 * r + 2];
            // same direction as the weighted sum, the members' mean norm (none clipped here)
            assert!((s[0] * k[1] - s[1] * k[0]).abs() < 1e-9 && s[0] * k[0] + s[1] * k[1] > 0.0);
            if k.iter().all(|x| x.abs() < 1.0) {
                assert!((norm(k) - want).abs() < 1e-9, "{k:?} vs {want}");
            }
            assert!(norm(k) >= norm(s) - 1e-12);
        }
    }

    #[test]
    fn the_default_blend_sums_agreeing_members_and_follows_the_heaviest_where_they_oppose() {
        let (a, b) = (random_policy(6), random_policy(7));
        let obs: Vec<f32> = (0..64 * 28).map(|i| (i as f32 * 0.113).sin()).collect();
        let members = [(&a, 0.4), (&b, 0.6)];
        let got = blend(&members, &obs).unwrap();
        let sum = blend_with(&members, &obs, BlendRule::Sum).unwrap();
        let (aa, ab) = (a.act(&obs).unwrap(), b.act(&obs).unwrap());
        let (mut agreeing, mut opposed) = (0, 0);
        for r in 0..64 {
            let (ra, rb) = (&aa[2 * r..2 * r + 2], &ab[2 * r..2 * r + 2]);
            let row = &got[2 * r..2 * r + 2];
            if cosine(ra, rb) < AGREEMENT {
                opposed += 1;
                assert_eq!(
                    row,
                    &[f64::from(rb[0]), f64::from(rb[1])],
                    "row {r}: the heavier member"
                );
            } else {
                agreeing += 1;
                assert_eq!(row, &sum[2 * r..2 * r + 2], "row {r}: the weighted sum");
            }
        }
        assert!(
            agreeing > 0 && opposed > 0,
            "{agreeing} agreeing, {opposed} opposed rows"
        );
    }

    #[test]
    fn controllers_act_as_the_actor_and_as_the_blend() {
        let (a, b) = (random_policy(4), random_policy(5));
        let obs: Vec<f32> = (0..3 * 28).map(|i| (i as f32 * 0.21).sin()).collect();
        let mut actions = vec![0.0f32; 3 * 2];
        controller(a.clone())(&obs, &mut actions);
        assert_eq!(actions, a.act(&obs).unwrap());
        let members = [(&a, 0.25), (&b, 0.75)];
        for rule in [
            BlendRule::Agreeing,
            BlendRule::Sum,
            BlendRule::NormPreserving,
        ] {
            let want: Vec<f32> = blend_with(&members, &obs, rule)
                .unwrap()
                .into_iter()
                .map(|x| x as f32)
                .collect();
            let mut blended = vec![0.0f32; 3 * 2];
            blend_controller(vec![(a.clone(), 0.25), (b.clone(), 0.75)], rule)(&obs, &mut blended);
            assert_eq!(blended, want);
        }
    }
}
