//! Skill weights as uploaded or delivered by a worker: within the size limit, and accepted by
//! the skill loader itself (`marl::skill::Skill::from_bytes`: safetensors only — never a pickle
//! or any executable format — F32, finite, uniform hidden widths, no stray tensors), then
//! checked against the declared dims. One check, so whatever is stored can act and be refined.

use sha2::{Digest, Sha256};

use super::ServiceError;
use skillgraph_marl::skill::Skill;

/// Field name that weight errors are reported under.
const FIELD: &str = "weights";

/// What the check found in a valid weights file.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightsInfo {
    pub sha256: String,
    pub actor_layers: usize,
    pub has_critic: bool,
}

fn bad(message: impl Into<String>) -> ServiceError {
    ServiceError::input(FIELD, message)
}

/// Checks `bytes` as the networks of a skill with `obs_dim` observations and `act_dim` actions:
/// the loader accepts them, the actor maps obs_dim → … → act_dim (a critic, if present, maps
/// obs_dim + act_dim → … → 1: the loader checks that).
pub fn check(
    bytes: &[u8],
    obs_dim: usize,
    act_dim: usize,
    max_bytes: usize,
) -> Result<WeightsInfo, ServiceError> {
    if bytes.is_empty() {
        return Err(bad("the weights file is empty"));
    }
    if bytes.len() > max_bytes {
        return Err(bad(format!(
            "the weights file has {} bytes; the limit is {max_bytes}",
            bytes.len()
        )));
    }
    let skill = Skill::from_bytes(bytes).map_err(|e| bad(e.to_string()))?;
    if skill.obs_dim() != obs_dim {
        return Err(bad(format!(
            "`actor.fc1.weight` takes {} inputs but obs_dim is {obs_dim}",
            skill.obs_dim()
        )));
    }
    if skill.act_dim() != act_dim {
        return Err(bad(format!(
            "`actor.fc{}.weight` gives {} outputs but act_dim is {act_dim}",
            skill.actor.layers().len(),
            skill.act_dim()
        )));
    }
    Ok(WeightsInfo {
        sha256: hex::encode(Sha256::digest(bytes)),
        actor_layers: skill.actor.layers().len(),
        has_critic: skill.critic.is_some(),
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use safetensors::tensor::TensorView;
    use safetensors::Dtype;

    /// A safetensors file with `actor.fc{k}` layers of the given `(out, in)` shapes (zeros).
    pub(crate) fn file(layers: &[(&str, usize, usize)]) -> Vec<u8> {
        let data: Vec<(String, Vec<usize>, Vec<u8>)> = layers
            .iter()
            .enumerate()
            .flat_map(|(i, &(net, out, inp))| {
                let k = layers[..i].iter().filter(|l| l.0 == net).count() + 1;
                [
                    (
                        format!("{net}.fc{k}.weight"),
                        vec![out, inp],
                        vec![0u8; 4 * out * inp],
                    ),
                    (format!("{net}.fc{k}.bias"), vec![out], vec![0u8; 4 * out]),
                ]
            })
            .collect();
        let views: Vec<(String, TensorView<'_>)> = data
            .iter()
            .map(|(n, s, d)| {
                (
                    n.clone(),
                    TensorView::new(Dtype::F32, s.clone(), d).unwrap(),
                )
            })
            .collect();
        safetensors::serialize(views, None).unwrap()
    }

    const LIMIT: usize = 1 << 20;

    #[test]
    fn actor_and_critic_matching_the_dims_pass() {
        let f = file(&[
            ("actor", 64, 28),
            ("actor", 64, 64),
            ("actor", 2, 64),
            ("critic", 64, 30),
            ("critic", 1, 64),
        ]);
        let info = check(&f, 28, 2, LIMIT).unwrap();
        assert_eq!(info.actor_layers, 3);
        assert!(info.has_critic);
        assert_eq!(info.sha256.len(), 64);
    }

    #[test]
    fn shapes_that_do_not_match_the_declared_dims_are_rejected() {
        let f = file(&[("actor", 64, 27), ("actor", 2, 64)]);
        assert!(check(&f, 28, 2, LIMIT)
            .unwrap_err()
            .to_string()
            .contains("obs_dim is 28"));
        let f = file(&[("actor", 64, 28), ("actor", 3, 64)]);
        assert!(check(&f, 28, 2, LIMIT)
            .unwrap_err()
            .to_string()
            .contains("act_dim is 2"));
        let f = file(&[("actor", 64, 28), ("actor", 2, 32)]);
        let err = check(&f, 28, 2, LIMIT).unwrap_err().to_string();
        assert!(
            err.contains("actor.fc2.weight") && err.contains("[2, 32]"),
            "{err}"
        );
        let f = file(&[("actor", 2, 28), ("critic", 1, 28)]);
        let err = check(&f, 28, 2, LIMIT).unwrap_err().to_string();
        assert!(err.contains("obs_dim + act_dim"), "{err}");
        // Hidden widths must be uniform (the loader's networks have one width).
        let f = file(&[("actor", 64, 28), ("actor", 32, 64), ("actor", 2, 32)]);
        let err = check(&f, 28, 2, LIMIT).unwrap_err().to_string();
        assert!(err.contains("actor.fc2.weight"), "{err}");
    }

    #[test]
    fn non_safetensors_empty_oversized_and_actorless_files_are_rejected() {
        let err = check(b"\x80\x04pickle", 28, 2, LIMIT).unwrap_err();
        assert!(err.to_string().starts_with("weights: safetensors"), "{err}");
        assert!(check(b"", 28, 2, LIMIT).is_err());
        let f = file(&[("actor", 2, 28)]);
        assert!(check(&f, 28, 2, 10)
            .unwrap_err()
            .to_string()
            .contains("limit"));
        let f = file(&[("critic", 1, 30)]);
        assert!(check(&f, 28, 2, LIMIT)
            .unwrap_err()
            .to_string()
            .contains("actor.fc1.weight"));
    }
}
