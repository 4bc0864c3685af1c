//! The skill file: a skill's networks as safetensors with PyTorch names (`actor.fc1.weight`, …,
//! docs/training.md#local-maddpg) and the architecture plus provenance in the metadata; bit-exact round trip.

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use skillgraph_nn::optim::Adam;
use skillgraph_sim::{SimConfig, SimError, Task, ACT_DIM};

use crate::maddpg::{LearnerState, PAPER_LR_ACTOR, PAPER_LR_CRITIC};
use crate::mlp::{Dense, Mlp, MlpSpec, NetShape, OutputActivation};
use crate::MarlError;

/// `format` metadata value of a skill file.
pub const SKILL_FORMAT: &str = "skillgraph-skill/1";
/// `activation` metadata value: the hidden activation of every network (docs/training.md#local-maddpg).
pub const ACTIVATION: &str = "leaky_relu";

/// What a skill was trained for and how (stored as JSON strings in the metadata).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkillMeta {
    /// Task family (`flocking`, `adversarial`).
    pub family: String,
    /// Environment feature vector `(boundary, L)`.
    pub env: Vec<f64>,
    /// Task feature vector in the family's paper order.
    pub task: Vec<f64>,
    /// Training configuration and summary (free-form JSON).
    pub training: serde_json::Value,
}

impl SkillMeta {
    /// The features of a skill trained in `sim` (its environment `(boundary, L)` and its
    /// family's task vector), with `training` as its training record.
    pub fn of_sim(sim: &SimConfig, training: serde_json::Value) -> Self {
        let task = match &sim.task {
            Task::Flocking(f) => vec![sim.v_max, sim.v_min, f.d_ref, sim.r_perc],
            Task::Adversarial(a) => vec![sim.v_max, sim.v_min, a.delta_h, a.n_o as f64, a.r_atta],
        };
        Self {
            family: sim.family().name().to_string(),
            env: vec![sim.boundary.feature(), sim.length],
            task,
            training,
        }
    }

    /// The simulator the skill was trained in: the configuration recorded as `training.sim`
    /// when there is one that parses, else the one its family and feature vectors describe.
    pub fn sim_config(&self) -> Result<SimConfig, SimError> {
        if let Some(sim) = self.training.get("sim") {
            if let Ok(cfg) = serde_json::from_value::<SimConfig>(sim.clone()) {
                return Ok(cfg);
            }
        }
        SimConfig::from_features(&self.env, &self.family, &self.task)
    }
}

/// Target networks and optimiser moments: present in trainer checkpoints, so a fine-tuning run
/// resumes exactly where training stopped (docs/training.md#fine-tuning-refine); shipped skills leave it out.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainerState {
    pub target_actor: Mlp,
    pub target_critic: Mlp,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
}

/// A skill's policy: the actor μ, optionally its critic and trainer state, and its metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct Skill {
    pub meta: SkillMeta,
    pub actor: Mlp,
    pub critic: Option<Mlp>,
    pub trainer: Option<TrainerState>,
}

fn format_err(message: impl Into<String>) -> MarlError {
    MarlError::Format(message.into())
}

/// Compact JSON of a metadata value.
fn json<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("metadata values serialise")
}

fn le_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// `(name, shape, data)` of every tensor of `mlp` under `prefix`.
fn named_tensors(prefix: &str, mlp: &Mlp, out: &mut Vec<(String, Vec<usize>, Vec<u8>)>) {
    tensors_like(prefix, mlp, mlp.tensors(), out);
}

/// Like [`named_tensors`] but with `values` (shaped like `mlp`'s parameters, e.g. Adam moments).
fn tensors_like<'a>(
    prefix: &str,
    mlp: &Mlp,
    mut values: impl Iterator<Item = &'a [f32]>,
    out: &mut Vec<(String, Vec<usize>, Vec<u8>)>,
) {
    for (k, l) in mlp.layers().iter().enumerate() {
        let (w, b) = (values.next().expect("weight"), values.next().expect("bias"));
        out.push((
            format!("{prefix}.fc{}.weight", k + 1),
            vec![l.out_dim(), l.in_dim()],
            le_bytes(w),
        ));
        out.push((
            format!("{prefix}.fc{}.bias", k + 1),
            vec![l.out_dim()],
            le_bytes(b),
        ));
    }
}

fn read_f32(st: &SafeTensors<'_>, name: &str, shape: &[usize]) -> Result<Vec<f32>, MarlError> {
    let view = st
        .tensor(name)
        .map_err(|_| format_err(format!("missing tensor `{name}`")))?;
    if view.dtype() != Dtype::F32 {
        return Err(format_err(format!(
            "tensor `{name}` is {:?}, expected F32",
            view.dtype()
        )));
    }
    if view.shape() != shape {
        return Err(format_err(format!(
            "tensor `{name}` has shape {:?}, expected {shape:?}",
            view.shape()
        )));
    }
    let values: Vec<f32> = view
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
        return Err(format_err(format!(
            "tensor `{name}` has a non-finite value at index {bad}"
        )));
    }
    Ok(values)
}

/// Architecture of the network under `prefix`, read from the tensor shapes (so PyTorch exports
/// without our metadata load too): `fc1..fcK`, hidden width from `fc1`.
fn infer_spec(
    st: &SafeTensors<'_>,
    prefix: &str,
    output_activation: OutputActivation,
) -> Result<Option<MlpSpec>, MarlError> {
    let shape_of = |k: usize| {
        st.tensor(&format!("{prefix}.fc{k}.weight"))
            .ok()
            .map(|v| v.shape().to_vec())
    };
    let Some(first) = shape_of(1) else {
        return Ok(None);
    };
    let mut count = 1;
    while shape_of(count + 1).is_some() {
        count += 1;
    }
    let last = shape_of(count).expect("counted");
    if first.len() != 2 || last.len() != 2 {
        return Err(format_err(format!("`{prefix}` weights must be matrices")));
    }
    if first.contains(&0) || last.contains(&0) {
        return Err(format_err(format!(
            "`{prefix}` weights must not have a zero dimension"
        )));
    }
    let (input, output) = (first[1], last[0]);
    let hidden = if count == 1 { 0 } else { first[0] };
    let spec = MlpSpec {
        input,
        shape: NetShape {
            hidden,
            layers: count - 1,
        },
        output,
        activation: output_activation,
    };
    Ok(Some(spec))
}

/// Refuses any tensor that is not one of the networks read (a gap in the numbering, a stray
/// name, trainer tensors without a critic), so a file loads as a whole or not at all.
fn check_no_stray_tensors(st: &SafeTensors<'_>, nets: &[(&str, usize)]) -> Result<(), MarlError> {
    let expected: std::collections::HashSet<String> = nets
        .iter()
        .flat_map(|&(prefix, layers)| {
            (1..=layers).flat_map(move |k| {
                [
                    format!("{prefix}.fc{k}.weight"),
                    format!("{prefix}.fc{k}.bias"),
                ]
            })
        })
        .collect();
    let mut names = st.names();
    names.sort();
    match names.into_iter().find(|n| !expected.contains(*n)) {
        Some(name) => Err(format_err(format!(
            "unexpected tensor `{name}` (expected `actor.fc<k>.weight` / `.bias` numbered from 1 \
             without gaps, optionally `critic.…` and, with a critic, the trainer state)"
        ))),
        None => Ok(()),
    }
}

fn read_mlp(st: &SafeTensors<'_>, prefix: &str, spec: MlpSpec) -> Result<Mlp, MarlError> {
    let mut values = read_like(st, prefix, spec)?.into_iter();
    let layers = spec
        .layer_dims()
        .into_iter()
        .map(|(in_dim, out_dim)| {
            let (weight, bias) = (values.next(), values.next());
            weight
                .zip(bias)
                .and_then(|(w, b)| Dense::new(in_dim, out_dim, w, b))
        })
        .collect::<Option<Vec<Dense>>>();
    layers
        .and_then(|layers| Mlp::from_layers(spec, layers))
        .ok_or_else(|| {
            format_err(format!(
                "`{prefix}`: tensors do not form a {spec:?} network"
            ))
        })
}

/// Every tensor under `prefix` shaped like a network of `spec`, in [`Mlp::tensors`] order.
fn read_like(
    st: &SafeTensors<'_>,
    prefix: &str,
    spec: MlpSpec,
) -> Result<Vec<Vec<f32>>, MarlError> {
    let mut out = Vec::new();
    for (k, (in_dim, out_dim)) in spec.layer_dims().into_iter().enumerate() {
        out.push(read_f32(
            st,
            &format!("{prefix}.fc{}.weight", k + 1),
            &[out_dim, in_dim],
        )?);
        out.push(read_f32(
            st,
            &format!("{prefix}.fc{}.bias", k + 1),
            &[out_dim],
        )?);
    }
    Ok(out)
}

fn read_adam(
    st: &SafeTensors<'_>,
    meta: &HashMap<String, String>,
    name: &str,
    spec: MlpSpec,
    lr: f64,
) -> Result<Adam, MarlError> {
    let step = meta
        .get(&format!("adam_{name}_step"))
        .ok_or_else(|| format_err(format!("missing metadata `adam_{name}_step`")))?
        .parse()
        .map_err(|_| format_err(format!("metadata `adam_{name}_step` is not an integer")))?;
    let m = read_like(st, &format!("adam.{name}.m"), spec)?;
    let mut adam = Adam::new(m.iter().map(Vec::len), lr as f32);
    adam.m = m;
    adam.v = read_like(st, &format!("adam.{name}.v"), spec)?;
    adam.set_steps(step);
    Ok(adam)
}

impl Skill {
    /// The skill of a learner: actor and critic, plus targets and Adam when `with_trainer`.
    pub fn from_learner(meta: SkillMeta, state: &LearnerState, with_trainer: bool) -> Self {
        let trainer = with_trainer.then(|| TrainerState {
            target_actor: state.target_actor.clone(),
            target_critic: state.target_critic.clone(),
            actor_opt: state.actor_opt.clone(),
            critic_opt: state.critic_opt.clone(),
        });
        Self {
            meta,
            actor: state.actor.clone(),
            critic: Some(state.critic.clone()),
            trainer,
        }
    }

    pub fn obs_dim(&self) -> usize {
        self.actor.input_dim()
    }

    pub fn act_dim(&self) -> usize {
        self.actor.output_dim()
    }

    /// Serialises to safetensors bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, MarlError> {
        let mut meta = HashMap::from([
            ("format".to_string(), SKILL_FORMAT.to_string()),
            ("obs_dim".to_string(), self.obs_dim().to_string()),
            ("act_dim".to_string(), self.act_dim().to_string()),
            (
                "actor_hidden".to_string(),
                self.actor.spec().shape.hidden.to_string(),
            ),
            (
                "actor_layers".to_string(),
                self.actor.spec().shape.layers.to_string(),
            ),
            ("activation".to_string(), ACTIVATION.to_string()),
            ("family".to_string(), self.meta.family.clone()),
            ("env".to_string(), json(&self.meta.env)),
            ("task".to_string(), json(&self.meta.task)),
            ("training".to_string(), json(&self.meta.training)),
        ]);
        let mut tensors = Vec::new();
        named_tensors("actor", &self.actor, &mut tensors);
        if let Some(critic) = &self.critic {
            meta.insert(
                "critic_hidden".into(),
                critic.spec().shape.hidden.to_string(),
            );
            meta.insert(
                "critic_layers".into(),
                critic.spec().shape.layers.to_string(),
            );
            named_tensors("critic", critic, &mut tensors);
        }
        if let Some(t) = &self.trainer {
            named_tensors("target_actor", &t.target_actor, &mut tensors);
            named_tensors("target_critic", &t.target_critic, &mut tensors);
            for (name, opt, net) in [
                ("actor", &t.actor_opt, &self.actor),
                ("critic", &t.critic_opt, &t.target_critic),
            ] {
                meta.insert(format!("adam_{name}_step"), opt.steps().to_string());
                tensors_like(
                    &format!("adam.{name}.m"),
                    net,
                    opt.m.iter().map(Vec::as_slice),
                    &mut tensors,
                );
                tensors_like(
                    &format!("adam.{name}.v"),
                    net,
                    opt.v.iter().map(Vec::as_slice),
                    &mut tensors,
                );
            }
        }
        let views = tensors
            .iter()
            .map(|(name, shape, data)| {
                Ok((
                    name.clone(),
                    TensorView::new(Dtype::F32, shape.clone(), data)?,
                ))
            })
            .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()?;
        Ok(safetensors::serialize(views, Some(meta))?)
    }

    /// Parses safetensors bytes, checking names (no stray tensors), shapes (uniform hidden
    /// widths), dtypes, finiteness and the metadata. This is the one check of a skill file: the
    /// service runs it on uploads and job completions too, so whatever is accepted loads.
    /// Restored optimisers carry the paper learning rates; a resumed run applies its own.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, MarlError> {
        let st = SafeTensors::deserialize(bytes)?;
        let (_, header) = SafeTensors::read_metadata(bytes)?;
        let meta = header.metadata().clone().unwrap_or_default();
        if let Some(format) = meta.get("format") {
            if format != SKILL_FORMAT {
                return Err(format_err(format!(
                    "format `{format}` is not `{SKILL_FORMAT}`"
                )));
            }
        }
        if let Some(act) = meta.get("activation") {
            if act != ACTIVATION {
                return Err(format_err(format!(
                    "activation `{act}` is not supported (only `{ACTIVATION}`)"
                )));
            }
        }
        let actor_spec = infer_spec(&st, "actor", OutputActivation::Tanh)?
            .ok_or_else(|| format_err("missing tensor `actor.fc1.weight`"))?;
        let check = |key: &str, value: usize| -> Result<(), MarlError> {
            match meta.get(key) {
                Some(text) if text.parse::<usize>().ok() != Some(value) => Err(format_err(
                    format!("metadata `{key}` = {text} but the tensors say {value}"),
                )),
                _ => Ok(()),
            }
        };
        check("obs_dim", actor_spec.input)?;
        check("act_dim", actor_spec.output)?;
        check("actor_hidden", actor_spec.shape.hidden)?;
        check("actor_layers", actor_spec.shape.layers)?;
        let actor = read_mlp(&st, "actor", actor_spec)?;
        let critic = match infer_spec(&st, "critic", OutputActivation::Linear)? {
            Some(spec) => {
                if spec.input != actor_spec.input + actor_spec.output || spec.output != 1 {
                    return Err(format_err(format!(
                        "critic maps {} inputs to {}, expected obs_dim + act_dim = {} to 1",
                        spec.input,
                        spec.output,
                        actor_spec.input + actor_spec.output
                    )));
                }
                check("critic_hidden", spec.shape.hidden)?;
                check("critic_layers", spec.shape.layers)?;
                Some(read_mlp(&st, "critic", spec)?)
            }
            None => None,
        };
        let trainer = match (&critic, st.tensor("target_actor.fc1.weight").is_ok()) {
            (Some(critic), true) => Some(TrainerState {
                target_actor: read_mlp(&st, "target_actor", actor_spec)?,
                target_critic: read_mlp(&st, "target_critic", *critic.spec())?,
                actor_opt: read_adam(&st, &meta, "actor", actor_spec, PAPER_LR_ACTOR)?,
                critic_opt: read_adam(&st, &meta, "critic", *critic.spec(), PAPER_LR_CRITIC)?,
            }),
            _ => None,
        };
        let layers = |m: &Mlp| m.layers().len();
        let mut nets = vec![("actor", layers(&actor))];
        if let Some(c) = &critic {
            nets.push(("critic", layers(c)));
        }
        if trainer.is_some() {
            let (a, c) = (layers(&actor), critic.as_ref().map_or(0, layers));
            nets.extend([
                ("target_actor", a),
                ("target_critic", c),
                ("adam.actor.m", a),
                ("adam.actor.v", a),
                ("adam.critic.m", c),
                ("adam.critic.v", c),
            ]);
        }
        check_no_stray_tensors(&st, &nets)?;
        let parse_json =
            |key: &str, default: serde_json::Value| -> Result<serde_json::Value, MarlError> {
                match meta.get(key) {
                    Some(text) => serde_json::from_str(text)
                        .map_err(|e| format_err(format!("metadata `{key}`: {e}"))),
                    None => Ok(default),
                }
            };
        let vector = |key: &str| -> Result<Vec<f64>, MarlError> {
            serde_json::from_value(parse_json(key, serde_json::json!([]))?)
                .map_err(|e| format_err(format!("metadata `{key}` must be a list of numbers: {e}")))
        };
        let meta = SkillMeta {
            family: meta.get("family").cloned().unwrap_or_default(),
            env: vector("env")?,
            task: vector("task")?,
            training: parse_json("training", serde_json::Value::Null)?,
        };
        Ok(Self {
            meta,
            actor,
            critic,
            trainer,
        })
    }

    /// Writes the file atomically (temporary file + rename).
    pub fn save(&self, path: &Path) -> Result<(), MarlError> {
        let bytes = self.to_bytes()?;
        let tmp = path.with_extension("safetensors.tmp");
        std::fs::write(&tmp, bytes).map_err(|e| MarlError::io(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| MarlError::io(path, e))
    }

    pub fn load(path: &Path) -> Result<Self, MarlError> {
        let bytes = std::fs::read(path).map_err(|e| MarlError::io(path, e))?;
        Self::from_bytes(&bytes)
    }

    /// The skill file at `path` for acting in `sim`: [`Skill::load`], then [`fit_simulator`].
    pub fn load_for(path: &Path, sim: &mut SimConfig) -> Result<Self, MarlError> {
        let skill = Self::load(path)?;
        fit_simulator(sim, skill.obs_dim(), skill.act_dim())
            .map_err(|e| MarlError::Config(format!("{}: the skill {e}", path.display())))?;
        Ok(skill)
    }
}

/// An actor that cannot act in a simulator: its widths and the simulator's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("maps {obs_dim} observations to {act_dim} actions, this simulator needs {sim_obs_dim} → {sim_act_dim}")]
pub struct DimensionMismatch {
    pub obs_dim: usize,
    pub act_dim: usize,
    pub sim_obs_dim: usize,
    pub sim_act_dim: usize,
}

/// Sets `sim` up for an actor of `obs_dim → act_dim` — an adversarial skill observes as it was
/// trained, 28 values or 32 with health — and checks that the actor reads what `sim` observes
/// and writes its [`ACT_DIM`] actions.
pub fn fit_simulator(
    sim: &mut SimConfig,
    obs_dim: usize,
    act_dim: usize,
) -> Result<(), DimensionMismatch> {
    // A width no layout gives is reported by the check below.
    let _ = sim.match_obs_dim(obs_dim);
    if obs_dim != sim.obs_dim() || act_dim != ACT_DIM {
        return Err(DimensionMismatch {
            obs_dim,
            act_dim,
            sim_obs_dim: sim.obs_dim(),
            sim_act_dim: ACT_DIM,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::NetShape;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn fitting_an_adversarial_simulator_takes_the_skills_health_layout() {
        let task = [1.0, 0.0, 1.0, 3.0, 0.3];
        let mut sim = SimConfig::from_features(&[1.0, 6.0], "adversarial", &task).unwrap();
        fit_simulator(&mut sim, 32, ACT_DIM).unwrap();
        assert_eq!(sim.obs_dim(), 32, "health observed");
        fit_simulator(&mut sim, 28, ACT_DIM).unwrap();
        assert_eq!(sim.obs_dim(), 28, "health not observed");
        let e = fit_simulator(&mut sim, 29, ACT_DIM).unwrap_err();
        assert_eq!(
            e.to_string(),
            "maps 29 observations to 2 actions, this simulator needs 28 → 2"
        );
        assert!(fit_simulator(&mut sim, 28, 3).is_err(), "three actions");
    }

    #[test]
    fn skill_meta_of_a_simulator_holds_its_features() {
        let task = [1.0, 0.0, 0.4, 3.0];
        let sim = SimConfig::from_features(&[1.0, 6.0], "flocking", &task).unwrap();
        let meta = SkillMeta::of_sim(&sim, serde_json::Value::Null);
        assert_eq!(meta.family, "flocking");
        assert_eq!(meta.env, [1.0, 6.0]);
        assert_eq!(meta.task, task);
    }

    #[test]
    fn a_skill_meta_trained_in_a_recorded_simulator_gives_that_one_back() {
        let task = [1.0, 0.0, 0.4, 3.0];
        let mut sim = SimConfig::from_features(&[0.0, 6.0], "flocking", &task).unwrap();
        sim.n_agents = 7;
        let recorded = SkillMeta::of_sim(&sim, serde_json::json!({ "sim": sim }));
        assert_eq!(recorded.sim_config().unwrap(), sim);
        let features = SkillMeta::of_sim(&sim, serde_json::json!({ "sim": "unreadable" }));
        let described = SimConfig::from_features(&[0.0, 6.0], "flocking", &task).unwrap();
        assert_eq!(features.sim_config().unwrap(), described);
        let unknown = SkillMeta {
            family: "formation".into(),
            ..features
        };
        assert!(unknown.sim_config().is_err());
    }

    fn meta() -> SkillMeta {
        SkillMeta {
            family: "flocking".into(),
            env: vec![1.0, 6.0],
            task: vec![1.0, 0.0, 0.4, 3.0],
            training: serde_json::json!({"episodes": 3}),
        }
    }

    fn state() -> LearnerState {
        let config = crate::maddpg::MaddpgConfig::paper(NetShape {
            hidden: 16,
            layers: 3,
        });
        let mut state = LearnerState::init(28, 2, &config, &mut ChaCha8Rng::seed_from_u64(1));
        state.target_actor.soft_update_from(
            &LearnerState::init(28, 2, &config, &mut ChaCha8Rng::seed_from_u64(2)).actor,
            0.3,
        );
        state.actor_opt.set_steps(17);
        state.critic_opt.m[0][3] = 0.25;
        state
    }

    #[test]
    fn save_load_round_trip_is_bit_exact() {
        let state = state();
        for with_trainer in [false, true] {
            let skill = Skill::from_learner(meta(), &state, with_trainer);
            let bytes = skill.to_bytes().unwrap();
            let back = Skill::from_bytes(&bytes).unwrap();
            assert_eq!(back, skill);
            let bits = |m: &Mlp| {
                m.tensors()
                    .flatten()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&back.actor), bits(&state.actor));
        }
    }

    #[test]
    fn file_uses_pytorch_names_and_documented_metadata() {
        let state = state();
        let bytes = Skill::from_learner(meta(), &state, false)
            .to_bytes()
            .unwrap();
        let st = SafeTensors::deserialize(&bytes).unwrap();
        assert_eq!(st.tensor("actor.fc1.weight").unwrap().shape(), &[16, 28]);
        assert_eq!(st.tensor("actor.fc4.bias").unwrap().shape(), &[2]);
        assert_eq!(st.tensor("critic.fc1.weight").unwrap().shape(), &[16, 30]);
        let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
        let m = header.metadata().as_ref().unwrap();
        assert_eq!(m["format"], SKILL_FORMAT);
        assert_eq!(m["actor_hidden"], "16");
        assert_eq!(m["critic_layers"], "3");
        assert_eq!(m["activation"], "leaky_relu");
        assert_eq!(m["env"], "[1.0,6.0]");
    }

    #[test]
    fn rejects_mismatched_shapes_and_metadata() {
        let state = state();
        let mut skill = Skill::from_learner(meta(), &state, false);
        let critic = skill.critic.as_mut().unwrap();
        let spec = MlpSpec {
            input: 29,
            ..*critic.spec()
        };
        *critic = Mlp::init(spec, &mut ChaCha8Rng::seed_from_u64(1));
        let err = Skill::from_bytes(&skill.to_bytes().unwrap()).unwrap_err();
        assert!(err.to_string().contains("critic maps 29 inputs"), "{err}");
        let views = vec![(
            "actor.fc1.weight",
            TensorView::new(Dtype::F32, vec![1, 1], &[0, 0, 0, 0]).unwrap(),
        )];
        let meta = HashMap::from([("obs_dim".to_string(), "28".to_string())]);
        let bytes = safetensors::serialize(views, Some(meta)).unwrap();
        assert!(Skill::from_bytes(&bytes)
            .unwrap_err()
            .to_string()
            .contains("obs_dim"));
        assert!(Skill::from_bytes(b"not a safetensors file").is_err());
    }
}
