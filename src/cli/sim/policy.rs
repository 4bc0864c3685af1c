//! `--policy`: `random`, `scripted`, a skill file or a blend of skill files, as the simulator's
//! [`Controller`] for the learning team.

use crate::cli::InputError;
use crate::marl::policy::{blend_controller, controller, BlendRule, Policy};
use crate::sim::policy::{self, Controller};
use crate::sim::SimConfig;

/// The policy named by `--policy`: `random` (seeded), `scripted`, or a trained skill file whose
/// deterministic actor acts for every learning agent (an adversarial `cfg` takes the skill's
/// observation layout: 28 values, or 32 with health).
pub fn select_policy(name: &str, cfg: &mut SimConfig, seed: u64) -> Result<Controller, InputError> {
    match name {
        "random" => Ok(Box::new(policy::random(seed))),
        "scripted" => Ok(Box::new(policy::scripted(cfg))),
        spec if spec.starts_with("blend") && spec.contains(':') => {
            let (head, list) = spec.split_once(':').expect("contains `:`");
            let rule = match head {
                "blend" => BlendRule::default(),
                "blend-sum" => BlendRule::Sum,
                "blend-norm" => BlendRule::NormPreserving,
                other => {
                    return Err(InputError::new(format!(
                        "--policy: unknown blend `{other}:` (expected blend:, blend-sum: or blend-norm:)"
                    )))
                }
            };
            Ok(blend_controller(parse_blend(list, cfg)?, rule))
        }
        path if std::path::Path::new(path).is_file() => Ok(controller(load_actor(path, cfg)?)),
        other => Err(InputError::new(format!(
            "--policy: unknown policy `{other}` (expected random, scripted, a skill file or \
             blend:FILE=WEIGHT,FILE=WEIGHT…)"
        ))),
    }
}

/// A skill file's actor, checked against the simulator's observation and action widths.
fn load_actor(path: &str, cfg: &mut SimConfig) -> Result<Policy, InputError> {
    let bytes = std::fs::read(path)
        .map_err(|e| InputError::new(format!("--policy: cannot read {path}: {e}")))?;
    let actor = Policy::from_safetensors(&bytes)
        .map_err(|e| InputError::new(format!("--policy: {path}: {e}")))?;
    // Adversarial: health observed or not, as the skill was trained.
    crate::marl::skill::fit_simulator(cfg, actor.obs_dim(), actor.act_dim())
        .map_err(|e| InputError::new(format!("--policy: {path} {e}")))?;
    Ok(actor)
}

/// `FILE=WEIGHT,FILE=WEIGHT…` of `--policy blend:…`: the decision's blend (`/v1/act`'s,
/// docs/answers.md#blends), weights as given (positive and finite).
fn parse_blend(spec: &str, cfg: &mut SimConfig) -> Result<Vec<(Policy, f64)>, InputError> {
    let mut members = Vec::new();
    for part in spec.split(',').filter(|p| !p.is_empty()) {
        let (path, weight) = part.rsplit_once('=').ok_or_else(|| {
            InputError::new(format!(
                "--policy blend: `{part}` is not FILE=WEIGHT (e.g. skills/floc_3_fixed.safetensors=0.5)"
            ))
        })?;
        let weight: f64 = weight
            .parse()
            .ok()
            .filter(|w: &f64| w.is_finite() && *w > 0.0)
            .ok_or_else(|| {
                InputError::new(format!(
                    "--policy blend: the weight of {path} must be a positive number, not `{weight}`"
                ))
            })?;
        members.push((load_actor(path, cfg)?, weight));
    }
    if members.is_empty() {
        return Err(InputError::new(
            "--policy blend: name at least one FILE=WEIGHT".to_string(),
        ));
    }
    Ok(members)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::sim::flags::scenario_config;
    use crate::cli::sim::flags::tests::scenario;

    #[test]
    fn blend_policies_are_checked_and_blend_sum_acts_with_the_weighted_sum() {
        let mut cfg = scenario_config(&scenario("fixed,6", "flocking", "1,0,0.6,3")).unwrap();
        for (spec, want) in [
            ("blend:", "name at least one"),
            (
                "blend:skills/floc_3_fixed.safetensors",
                "is not FILE=WEIGHT",
            ),
            (
                "blend:skills/floc_3_fixed.safetensors=-1",
                "must be a positive number",
            ),
            (
                "blend:skills/floc_3_fixed.safetensors=nan",
                "must be a positive number",
            ),
            (
                "blend:no-such.safetensors=1",
                "cannot read no-such.safetensors",
            ),
        ] {
            let err = select_policy(spec, &mut cfg, 0).err().expect(spec);
            assert!(err.0.contains(want), "{spec}: {}", err.0);
        }
        let root = env!("CARGO_MANIFEST_DIR");
        let (a, b) = (
            format!("{root}/skills/floc_3_fixed.safetensors"),
            format!("{root}/skills/floc_4_fixed.safetensors"),
        );
        let mut blend =
            select_policy(&format!("blend-sum:{a}=0.25,{b}=0.75"), &mut cfg, 0).unwrap();
        let load = |p: &str| Policy::from_safetensors(&std::fs::read(p).unwrap()).unwrap();
        let obs: Vec<f32> = (0..cfg.obs_dim()).map(|i| (i as f32 * 0.3).sin()).collect();
        let (pa, pb) = (load(&a).act(&obs).unwrap(), load(&b).act(&obs).unwrap());
        let mut got = vec![0.0f32; 2];
        blend(&obs, &mut got);
        for k in 0..2 {
            let want = (0.25 * f64::from(pa[k]) + 0.75 * f64::from(pb[k])) as f32;
            assert!((got[k] - want).abs() < 1e-6, "{got:?}");
        }
    }

    #[test]
    fn unknown_policy_is_an_input_error() {
        let mut cfg = scenario_config(&scenario("fixed,6", "flocking", "1,0,0.4,3")).unwrap();
        let err = select_policy("no-such-skill.safetensors", &mut cfg, 0)
            .err()
            .unwrap();
        assert!(err.0.starts_with("--policy: unknown policy"));
    }

    #[test]
    fn a_skill_file_acts_with_its_actor() {
        let mut cfg = scenario_config(&scenario("fixed,6", "flocking", "1,0,0.4,3")).unwrap();
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/skills/floc_3_fixed.safetensors"
        );
        let mut skill = select_policy(path, &mut cfg, 0).unwrap();
        let bytes = std::fs::read(path).unwrap();
        let actor = Policy::from_safetensors(&bytes).unwrap();
        let obs: Vec<f32> = (0..2 * cfg.obs_dim())
            .map(|i| (i % 7) as f32 * 0.1)
            .collect();
        let mut actions = vec![0.0; 4];
        skill(&obs, &mut actions);
        assert_eq!(actions, actor.act(&obs).unwrap());
    }
}
