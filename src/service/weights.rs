//! Skill weights as uploaded: safetensors only (never a pickle or any executable format), within
//! the size limit, with the actor (and critic, when present) checked against the declared dims.

use std::collections::BTreeSet;

use safetensors::{Dtype, SafeTensors};
use sha2::{Digest, Sha256};

use super::ServiceError;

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

/// `(out, in)` of the 2-D weight and 1-D bias of each layer `fc1..fcK` of `net`, checked for
/// contiguous numbering, F32 dtype and bias length.
fn layers(st: &SafeTensors<'_>, net: &str) -> Result<Vec<(usize, usize)>, ServiceError> {
    let mut found = BTreeSet::new();
    for name in st.names() {
        let Some(rest) = name.strip_prefix(&format!("{net}.fc")) else {
            continue;
        };
        let k = rest
            .split_once('.')
            .and_then(|(k, kind)| {
                let k = k.parse::<usize>().ok()?;
                (k > 0 && matches!(kind, "weight" | "bias")).then_some(k)
            })
            .ok_or_else(|| {
                bad(format!(
                    "unexpected tensor `{name}` (expected `{net}.fc<k>.weight` / `.bias`)"
                ))
            })?;
        found.insert(k);
    }
    let mut dims = Vec::new();
    for (i, &k) in found.iter().enumerate() {
        if k != i + 1 {
            return Err(bad(format!(
                "`{net}` layers must be numbered fc1, fc2, … without gaps (fc{} is missing)",
                i + 1
            )));
        }
        let tensor = |kind: &str| {
            let name = format!("{net}.fc{k}.{kind}");
            let t = st
                .tensor(&name)
                .map_err(|_| bad(format!("tensor `{name}` is missing")))?;
            if t.dtype() != Dtype::F32 {
                return Err(bad(format!(
                    "tensor `{name}` is {:?}; weights must be F32",
                    t.dtype()
                )));
            }
            Ok((name, t.shape().to_vec()))
        };
        let (wn, w) = tensor("weight")?;
        let (bn, b) = tensor("bias")?;
        if w.len() != 2 || w.contains(&0) {
            return Err(bad(format!(
                "tensor `{wn}` has shape {w:?}; expected [out, in]"
            )));
        }
        if b != [w[0]] {
            return Err(bad(format!(
                "tensor `{bn}` has shape {b:?}; expected [{}]",
                w[0]
            )));
        }
        if let Some(&(prev_out, _)) = dims.last() {
            if w[1] != prev_out {
                return Err(bad(format!(
                    "tensor `{wn}` takes {} inputs but fc{} gives {prev_out}",
                    w[1],
                    k - 1
                )));
            }
        }
        dims.push((w[0], w[1]));
    }
    Ok(dims)
}

/// Checks `bytes` as the networks of a skill with `obs_dim` observations and `act_dim` actions:
/// the actor maps obs_dim → … → act_dim; a critic, if present, maps obs_dim + act_dim → … → 1.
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
    let st =
        SafeTensors::deserialize(bytes).map_err(|e| bad(format!("not a safetensors file: {e}")))?;
    let actor = layers(&st, "actor")?;
    let (Some(&(_, actor_in)), Some(&(actor_out, _))) = (actor.first(), actor.last()) else {
        return Err(bad(
            "no actor network: expected tensors `actor.fc1.weight`, `actor.fc1.bias`, …",
        ));
    };
    if actor_in != obs_dim {
        return Err(bad(format!(
            "`actor.fc1.weight` takes {actor_in} inputs but obs_dim is {obs_dim}"
        )));
    }
    if actor_out != act_dim {
        return Err(bad(format!(
            "`actor.fc{}.weight` gives {actor_out} outputs but act_dim is {act_dim}",
            actor.len()
        )));
    }
    let critic = layers(&st, "critic")?;
    if let (Some(&(_, critic_in)), Some(&(critic_out, _))) = (critic.first(), critic.last()) {
        if critic_in != obs_dim + act_dim {
            return Err(bad(format!(
                "`critic.fc1.weight` takes {critic_in} inputs; a local critic takes obs_dim + act_dim = {}",
                obs_dim + act_dim
            )));
        }
        if critic_out != 1 {
            return Err(bad(format!(
                "`critic.fc{}.weight` gives {critic_out} outputs; a critic gives 1",
                critic.len()
            )));
        }
    }
    Ok(WeightsInfo {
        sha256: hex::encode(Sha256::digest(bytes)),
        actor_layers: actor.len(),
        has_critic: !critic.is_empty(),
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use safetensors::tensor::TensorView;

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
        assert!(check(&f, 28, 2, LIMIT)
            .unwrap_err()
            .to_string()
            .contains("takes 32 inputs"));
        let f = file(&[("actor", 2, 28), ("critic", 1, 28)]);
        assert!(check(&f, 28, 2, LIMIT)
            .unwrap_err()
            .to_string()
            .contains("obs_dim + act_dim"));
    }

    #[test]
    fn non_safetensors_empty_oversized_and_actorless_files_are_rejected() {
        let err = check(b"\x80\x04pickle", 28, 2, LIMIT).unwrap_err();
        assert!(err.to_string().contains("not a safetensors file"), "{err}");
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
            .contains("no actor"));
    }
}
