//! The graph model artefact (docs/model.md#query-path): encoder and embedding weights as
//! safetensors plus metadata (config, seed, bounds, library fingerprint, losses, quality). Immutable.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::curve::{CurvePoint, RunStats};
use crate::decision::DEFAULT_ALPHA_HIGH;
use crate::encoder::{Activation, Dense, Encoder};
use crate::error::GraphError;
use crate::manifest::{Library, SkillSpec};
use crate::protocol::{TrainProtocol, EARLY_STOP_MARGIN};
use crate::schema::{Bounds, Schema, TaskLayout};
use crate::screen::{screened_scores, Keep, Screen, SCREEN_MIN_SKILLS};
use crate::transh::{RelationIndex, Tables};

/// `format` of the model metadata; bumped when the layout changes.
pub const MODEL_FORMAT: &str = "skillgraph-graph-model/1";
/// File name of the trained model shipped beside a library's manifest (`skills/graph.safetensors`);
/// `serve` imports it on first start when its fingerprint matches the library.
pub const SHIPPED_MODEL_FILE: &str = "graph.safetensors";
/// Safetensors metadata key holding the JSON [`ModelMeta`].
const META_KEY: &str = "skillgraph_model";

/// How far a warm start's in-class fraction may fall below its starting model's
/// ([`Quality::holds_against`]). The starting model answered another library: an upload adds a
/// class, often with faces it shares with old ones and wider normalisation ranges, and a cold run
/// on the new library does not reach the old fraction either. Measured after the benchmark's
/// upload (`bench graph`, with an earlier shipped model): the starting model 98.8 %, a cold run on
/// the new library 98.0 % (744 of 759 points), the warm run 98.0 % (744). One point is also about the spread of cold runs over
/// seeds (98.3–99.3 %, docs/decisions/README.md).
pub const WARM_QUALITY_TOLERANCE: f64 = 0.01;

/// How well a model fits its own library: each skill queried at its class centre, and at seeded
/// points all over its classes ([`crate::quality`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quality {
    /// Skills whose class-centre query ranks them first with S ≥ α_high.
    pub centres_first: usize,
    pub skills: usize,
    pub all_centres_first: bool,
    /// Lowest class-centre score of a skill for itself.
    pub min_centre_score: f64,
    /// In-class points answered `select` with their skill (or a shared-edge neighbour).
    #[serde(default)]
    pub in_class_selected: usize,
    #[serde(default)]
    pub in_class_points: usize,
    /// Lowest score over the in-class points of the skill that should be selected.
    #[serde(default)]
    pub min_in_class_score: f64,
    /// For a warm start: the in-class fraction of the cold run it descends from through one or
    /// more warm starts, the reference of the warm bar ([`Quality::holds_against`]); `None` for
    /// a cold run, whose own fraction is the reference.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cold_reference: Option<f64>,
}

impl Quality {
    /// `in_class_selected / in_class_points` (0 when none were measured).
    pub fn in_class_select_fraction(&self) -> f64 {
        self.in_class_selected as f64 / self.in_class_points.max(1) as f64
    }

    /// The reference of a warm start from this model: the in-class fraction of the cold run
    /// behind it (its own when it is one).
    pub fn reference_fraction(&self) -> f64 {
        self.cold_reference
            .unwrap_or_else(|| self.in_class_select_fraction())
    }

    /// The stop rule of [`crate::protocol::EarlyStop`]: every centre first, every in-class point
    /// selected, each with S ≥ α_high + [`EARLY_STOP_MARGIN`].
    pub fn meets_stop_rule(&self) -> bool {
        let bar = DEFAULT_ALPHA_HIGH + EARLY_STOP_MARGIN;
        self.all_centres_first
            && self.in_class_selected == self.in_class_points
            && self.min_in_class_score >= bar
    }

    /// The bar of a warm start from a model of quality `before`: the stop rule, or (a starting
    /// model that did not meet it either) every centre first with S ≥ α_high and an in-class
    /// fraction no more than [`WARM_QUALITY_TOLERANCE`] below the starting model's reference
    /// ([`Quality::reference_fraction`]: the last cold run's, so a chain of warm starts cannot
    /// drift further than that). Without `before` this is the stop rule.
    pub fn holds_against(&self, before: Option<&Quality>) -> bool {
        if self.meets_stop_rule() {
            return true;
        }
        before.is_some_and(|b| {
            self.all_centres_first
                && self.min_centre_score >= DEFAULT_ALPHA_HIGH
                && self.in_class_select_fraction()
                    >= b.reference_fraction() - WARM_QUALITY_TOLERANCE
        })
    }
}

/// Everything about a model except its tensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelMeta {
    pub format: String,
    /// Content-derived version id (`g` + first 12 hex digits of the SHA-256 of the tensors + fingerprint).
    pub version: String,
    pub library_fingerprint: String,
    pub schema: Schema,
    pub skills: Vec<SkillSpec>,
    pub config: TrainProtocol,
    pub env_bounds: Bounds,
    pub task_bounds: Bounds,
    pub stats: RunStats,
    pub quality: Quality,
    pub curve: Vec<CurvePoint>,
}

/// What training hands over to build a model.
pub struct ModelParts<'a> {
    pub library: &'a Library,
    pub config: TrainProtocol,
    pub env_layers: Vec<Dense>,
    pub task_layers: Vec<Dense>,
    pub tables: Tables,
    pub env_bounds: Bounds,
    pub task_bounds: Bounds,
    pub curve: Vec<CurvePoint>,
    pub stats: RunStats,
}

/// The largest difference a score (S, S_e or S_t) may show between the inference encoders, whose
/// weights are rounded to half precision ([`crate::encoder::Encoder`]), and the trained f32
/// weights ([`GraphModel::score_raw_exact`]). Measured on the shipped paper library's model: at
/// most 1.5e-4 (mean 9e-6) over 131 072 scores of in-class and perturbed points; the tests hold
/// it to this bound and to the same decisions on the paper cases.
pub const ENCODER_ROUNDING_SCORE_BOUND: f32 = 1e-3;

/// A trained, immutable skill graph, ready to answer queries.
#[derive(Clone, Debug)]
pub struct GraphModel {
    meta: ModelMeta,
    pub(crate) layout: TaskLayout,
    pub(crate) env_encoder: Encoder,
    pub(crate) task_encoder: Encoder,
    tables: Tables,
    pub(crate) env_index: RelationIndex,
    pub(crate) task_index: RelationIndex,
    /// Skill names in index order, shared with every ranking that names them.
    pub(crate) names: Vec<Arc<str>>,
    /// Half-precision screens of both relations, for libraries of at least
    /// [`SCREEN_MIN_SKILLS`] skills (`None` below that or when a row does not fit half precision).
    screens: Option<(Screen, Screen)>,
}

fn tensor_names(prefix: &str, layers: usize) -> Vec<(String, String)> {
    (1..=layers)
        .map(|k| {
            (
                format!("{prefix}.fc{k}.weight"),
                format!("{prefix}.fc{k}.bias"),
            )
        })
        .collect()
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

impl GraphModel {
    pub fn from_parts(parts: ModelParts<'_>) -> Result<GraphModel, GraphError> {
        let resolved = parts.library.resolve()?;
        let meta = ModelMeta {
            format: MODEL_FORMAT.into(),
            version: String::new(),
            library_fingerprint: parts.library.fingerprint(),
            schema: parts.library.schema.clone(),
            skills: resolved.skills,
            config: parts.config,
            env_bounds: parts.env_bounds,
            task_bounds: parts.task_bounds,
            stats: parts.stats,
            quality: Quality {
                centres_first: 0,
                skills: 0,
                all_centres_first: false,
                min_centre_score: 0.0,
                in_class_selected: 0,
                in_class_points: 0,
                min_in_class_score: 0.0,
                cold_reference: None,
            },
            curve: parts.curve,
        };
        let mut model =
            GraphModel::assemble(meta, parts.env_layers, parts.task_layers, parts.tables);
        model.meta.quality = model.measure_quality();
        model.meta.version = model.content_version();
        Ok(model)
    }

    fn assemble(
        meta: ModelMeta,
        env_layers: Vec<Dense>,
        task_layers: Vec<Dense>,
        tables: Tables,
    ) -> GraphModel {
        let dim = meta.config.encoder.dim;
        let act = meta.config.encoder.activation;
        let env_index = RelationIndex::new(dim, &tables.skills, &tables.w_env, &tables.d_env);
        let task_index = RelationIndex::new(dim, &tables.skills, &tables.w_task, &tables.d_task);
        let screens = if env_index.len() >= SCREEN_MIN_SKILLS {
            Screen::new(&env_index).zip(Screen::new(&task_index))
        } else {
            None
        };
        GraphModel {
            names: meta
                .skills
                .iter()
                .map(|s| Arc::from(s.name.as_str()))
                .collect(),
            layout: meta.schema.task_layout(),
            env_encoder: Encoder::new(env_layers, act),
            task_encoder: Encoder::new(task_layers, act),
            env_index,
            task_index,
            screens,
            tables,
            meta,
        }
    }

    pub fn meta(&self) -> &ModelMeta {
        &self.meta
    }

    pub fn version(&self) -> &str {
        &self.meta.version
    }

    /// Records the reference of a warm start: the cold run behind `from` ([`Quality::cold_reference`]).
    pub(crate) fn descend_from(&mut self, from: &Quality) {
        self.meta.quality.cold_reference = Some(from.reference_fraction());
    }

    pub fn quality(&self) -> &Quality {
        &self.meta.quality
    }

    pub fn skills(&self) -> &[SkillSpec] {
        &self.meta.skills
    }

    pub fn schema(&self) -> &Schema {
        &self.meta.schema
    }

    pub(crate) fn tables(&self) -> &Tables {
        &self.tables
    }

    pub fn n_skills(&self) -> usize {
        self.meta.skills.len()
    }

    fn content_version(&self) -> String {
        let mut h = Sha256::new();
        h.update(self.meta.library_fingerprint.as_bytes());
        for layer in self
            .env_encoder
            .layers()
            .iter()
            .chain(self.task_encoder.layers())
        {
            h.update(f32_bytes(layer.weight()));
            h.update(f32_bytes(layer.bias()));
        }
        for t in [
            &self.tables.skills,
            &self.tables.w_env,
            &self.tables.d_env,
            &self.tables.w_task,
            &self.tables.d_task,
        ] {
            h.update(f32_bytes(t));
        }
        format!("g{}", &hex::encode(h.finalize())[..12])
    }

    /// The stored quality: [`crate::quality::DEFAULT_POINTS_PER_SKILL`] points per skill, fewer
    /// in large libraries (each point scores every skill, so the total is kept near
    /// [`crate::quality::POINT_BUDGET`] queries; at least the class centre).
    pub(crate) fn measure_quality(&self) -> Quality {
        let per_skill = (crate::quality::POINT_BUDGET / self.n_skills().max(1))
            .clamp(1, crate::quality::DEFAULT_POINTS_PER_SKILL);
        self.measure_quality_with(per_skill)
    }

    /// Quality on `per_skill` in-class points per skill (the first is the class centre).
    pub fn measure_quality_with(&self, per_skill: usize) -> Quality {
        let points = crate::quality::in_class_points(
            &self.meta.skills,
            per_skill.max(1),
            crate::quality::QUALITY_SEED,
        );
        let mut first = 0;
        let mut min_centre = f64::INFINITY;
        let mut selected = 0;
        let mut min_in_class = f64::INFINITY;
        for (k, p) in points.iter().enumerate() {
            let scores = self.score_raw(&p.env, p.family, &p.task);
            let best = (0..scores.total.len())
                .max_by(|&a, &b| scores.total[a].total_cmp(&scores.total[b]).then(b.cmp(&a)))
                .unwrap_or(0);
            let top = scores.total[best] as f64;
            let own = p
                .accept
                .iter()
                .map(|&j| scores.total[j])
                .fold(f32::MIN, f32::max) as f64;
            if p.accept.contains(&best) && top > DEFAULT_ALPHA_HIGH {
                selected += 1;
            }
            min_in_class = min_in_class.min(own);
            if k % per_skill.max(1) == 0 {
                let own = scores.total[p.skill] as f64;
                if best == p.skill && own >= DEFAULT_ALPHA_HIGH {
                    first += 1;
                }
                min_centre = min_centre.min(own);
            }
        }
        let skills = self.meta.skills.len();
        Quality {
            centres_first: first,
            skills,
            all_centres_first: first == skills,
            min_centre_score: min_centre,
            in_class_selected: selected,
            in_class_points: points.len(),
            min_in_class_score: min_in_class,
            cold_reference: None,
        }
    }

    /// Where the answer switches across every face two skills' classes share
    /// ([`crate::quality::face_switches`]), `per_face` seeded points per face, scored like a query.
    pub fn face_switches(&self, per_face: usize, seed: u64) -> Vec<crate::quality::FaceSwitch> {
        let faces = crate::quality::shared_faces(&self.meta.skills);
        crate::quality::face_switches(&self.meta.skills, &faces, per_face, seed, |e, f, t| {
            self.score_raw(e, f, t).total
        })
    }

    /// Normalised encoder inputs of raw env features (schema order) and a family's task features.
    pub(crate) fn encode_inputs(
        &self,
        env: &[f64],
        family: usize,
        task: &[f64],
    ) -> (Vec<f32>, Vec<f32>) {
        let b = &self.meta.env_bounds;
        let env_in = env
            .iter()
            .enumerate()
            .map(|(j, &x)| b.encode(j, x) as f32)
            .collect();
        let n_fam = self.layout.family_slots.len();
        let mut task_in = vec![0.0f32; self.layout.input_dim()];
        task_in[family] = 1.0;
        for (j, &x) in task.iter().enumerate() {
            let slot = self.layout.family_slots[family][j];
            task_in[n_fam + slot] = self.meta.task_bounds.encode(slot, x) as f32;
        }
        (env_in, task_in)
    }

    /// Scores of every skill for raw (un-normalised) features.
    pub fn score_raw(&self, env: &[f64], family: usize, task: &[f64]) -> Scores {
        let (e, t) = self.encode_inputs(env, family, task);
        self.score_encoded(
            &self.env_encoder.forward(&e),
            &self.task_encoder.forward(&t),
        )
    }

    /// [`GraphModel::score_raw`] through the trained f32 weights instead of the half-precision
    /// inference encoders: the reference the rounding is measured against
    /// ([`ENCODER_ROUNDING_SCORE_BOUND`]). Slower (it rebuilds both networks); not a query path.
    pub fn score_raw_exact(&self, env: &[f64], family: usize, task: &[f64]) -> Scores {
        let (e, t) = self.encode_inputs(env, family, task);
        self.score_encoded(
            &self.env_encoder.forward_exact(&e, 1),
            &self.task_encoder.forward_exact(&t, 1),
        )
    }

    /// Scores of every skill for encoded env / task heads: S_e, S_t and S = S_e·S_t.
    pub fn score_encoded(&self, h_env: &[f32], h_task: &[f32]) -> Scores {
        let n = self.n_skills();
        let mut env = vec![0.0; n];
        let mut task = vec![0.0; n];
        self.env_index.score_all(h_env, &mut env);
        self.task_index.score_all(h_task, &mut task);
        let total = env.iter().zip(&task).map(|(a, b)| a * b).collect();
        Scores {
            env,
            task,
            total,
            ids: None,
        }
    }

    /// Scores for answering a query: those of [`GraphModel::score_encoded`], but for a screened
    /// library (at least [`SCREEN_MIN_SKILLS`] skills) only of the skills that can enter the
    /// `keep.top_k` best or score above `keep.floor` (`crate::screen`).
    pub fn score_encoded_keep(&self, h_env: &[f32], h_task: &[f32], keep: Keep) -> Scores {
        match &self.screens {
            Some((env_screen, task_screen)) => {
                let s = screened_scores(
                    (&self.env_index, env_screen, h_env),
                    (&self.task_index, task_screen, h_task),
                    keep,
                );
                Scores {
                    env: s.env,
                    task: s.task,
                    total: s.total,
                    ids: Some(s.ids),
                }
            }
            None => self.score_encoded(h_env, h_task),
        }
    }

    /// Whether queries are answered through the half-precision screen.
    pub fn is_screened(&self) -> bool {
        self.screens.is_some()
    }

    /// Serialises tensors + metadata into one safetensors buffer.
    pub fn to_bytes(&self) -> Result<Vec<u8>, GraphError> {
        let dim = self.meta.config.encoder.dim;
        let n = self.n_skills();
        let mut owned: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
        for (prefix, enc) in [
            ("env_encoder", &self.env_encoder),
            ("task_encoder", &self.task_encoder),
        ] {
            for (l, (wn, bn)) in enc
                .layers()
                .iter()
                .zip(tensor_names(prefix, enc.layers().len()))
            {
                owned.push((wn, vec![l.out_dim(), l.in_dim()], f32_bytes(l.weight())));
                owned.push((bn, vec![l.out_dim()], f32_bytes(l.bias())));
            }
        }
        let t = &self.tables;
        for (name, v) in [
            ("skills", &t.skills),
            ("w_env", &t.w_env),
            ("d_env", &t.d_env),
            ("w_task", &t.w_task),
            ("d_task", &t.d_task),
        ] {
            owned.push((name.to_string(), vec![n, dim], f32_bytes(v)));
        }
        let views = owned
            .iter()
            .map(|(name, shape, data)| {
                Ok((
                    name.clone(),
                    TensorView::new(Dtype::F32, shape.clone(), data)?,
                ))
            })
            .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()
            .map_err(|e| GraphError::Model(e.to_string()))?;
        let meta = HashMap::from([(META_KEY.to_string(), serde_json::to_string(&self.meta)?)]);
        safetensors::serialize(views, Some(meta)).map_err(|e| GraphError::Model(e.to_string()))
    }

    /// Parses a buffer written by [`GraphModel::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<GraphModel, GraphError> {
        let bad = |m: String| GraphError::Model(m);
        let (_, header) = SafeTensors::read_metadata(bytes)
            .map_err(|e| bad(format!("not a safetensors model: {e}")))?;
        let meta_json = header
            .metadata()
            .as_ref()
            .and_then(|m| m.get(META_KEY))
            .ok_or_else(|| bad(format!("safetensors file has no `{META_KEY}` metadata")))?;
        let meta: ModelMeta =
            serde_json::from_str(meta_json).map_err(|e| bad(format!("bad model metadata: {e}")))?;
        if meta.format != MODEL_FORMAT {
            return Err(bad(format!(
                "model format `{}` is not `{MODEL_FORMAT}`",
                meta.format
            )));
        }
        let st = SafeTensors::deserialize(bytes).map_err(|e| bad(e.to_string()))?;
        let read = |name: &str, shape: &[usize]| -> Result<Vec<f32>, GraphError> {
            let t = st
                .tensor(name)
                .map_err(|_| bad(format!("tensor `{name}` missing")))?;
            if t.dtype() != Dtype::F32 || t.shape() != shape {
                return Err(bad(format!(
                    "tensor `{name}` is {:?} {:?}, expected F32 {shape:?}",
                    t.dtype(),
                    t.shape()
                )));
            }
            Ok(t.data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect())
        };
        let layers = |prefix: &str, in_dim: usize| -> Result<Vec<Dense>, GraphError> {
            let mut dims = vec![in_dim];
            dims.extend(&meta.config.encoder.hidden);
            dims.push(meta.config.encoder.dim);
            dims.windows(2)
                .zip(tensor_names(prefix, dims.len() - 1))
                .map(|(w, (wn, bn))| {
                    let (weight, bias) = (read(&wn, &[w[1], w[0]])?, read(&bn, &[w[1]])?);
                    Dense::new(w[0], w[1], weight, bias)
                        .ok_or_else(|| bad(format!("layer `{wn}` has a zero width")))
                })
                .collect()
        };
        let layout = meta.schema.task_layout();
        let env_layers = layers("env_encoder", meta.schema.environment.len())?;
        let task_layers = layers("task_encoder", layout.input_dim())?;
        let shape = [meta.skills.len(), meta.config.encoder.dim];
        let tables = Tables {
            skills: read("skills", &shape)?,
            w_env: read("w_env", &shape)?,
            d_env: read("d_env", &shape)?,
            w_task: read("w_task", &shape)?,
            d_task: read("d_task", &shape)?,
        };
        Ok(GraphModel::assemble(meta, env_layers, task_layers, tables))
    }

    /// Writes `path` atomically (temporary file + rename).
    pub fn save(&self, path: &Path) -> Result<(), GraphError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let tmp = path.with_extension("safetensors.tmp");
        std::fs::write(&tmp, self.to_bytes()?)?;
        std::fs::rename(&tmp, path)?;
        Ok(())
    }

    /// Loads a model and checks it was trained on `library` (same fingerprint).
    pub fn load(path: &Path, library: &Library) -> Result<GraphModel, GraphError> {
        let bytes = std::fs::read(path)
            .map_err(|e| GraphError::Model(format!("cannot read {}: {e}", path.display())))?;
        let model = GraphModel::from_bytes(&bytes)?;
        model.check_library(library)?;
        Ok(model)
    }

    /// Fails unless the model was trained on exactly this library's schema, classes and skills.
    pub fn check_library(&self, library: &Library) -> Result<(), GraphError> {
        let fp = library.fingerprint();
        if fp != self.meta.library_fingerprint {
            return Err(GraphError::Model(format!(
                "model {} was trained on library {} but the current library is {}; retrain the graph",
                self.meta.version,
                &self.meta.library_fingerprint[..12],
                &fp[..12]
            )));
        }
        Ok(())
    }

    /// A library of `n` skills for benchmarks and tests: this model's own skills (trained
    /// tables, names and specs) followed by `n − own` synthetic ones (`synthetic_<i>`, specs
    /// cycled from the own ones, tables from the reference initialisation).
    pub fn with_synthetic_skills(&self, n: usize, seed: u64) -> GraphModel {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let own = self.meta.skills.len().min(n);
        let dim = self.meta.config.encoder.dim;
        let extra = Tables::init(n - own, dim, &mut rng);
        let splice = |mine: &[f32], more: Vec<f32>| [&mine[..own * dim], &more[..]].concat();
        let tables = Tables {
            skills: splice(&self.tables.skills, extra.skills),
            w_env: splice(&self.tables.w_env, extra.w_env),
            d_env: splice(&self.tables.d_env, extra.d_env),
            w_task: splice(&self.tables.w_task, extra.w_task),
            d_task: splice(&self.tables.d_task, extra.d_task),
        };
        let mut meta = self.meta.clone();
        meta.skills = (0..n)
            .map(|i| {
                let mut s = self.meta.skills[i % self.meta.skills.len()].clone();
                if i >= own {
                    s.name = format!("synthetic_{i}");
                }
                s
            })
            .collect();
        meta.version = format!("{}-synthetic{n}", self.meta.version);
        let env = self.env_encoder.layers().to_vec();
        let task = self.task_encoder.layers().to_vec();
        GraphModel::assemble(meta, env, task, tables)
    }

    /// The same model answering every query with the full-precision pass over all skills (no
    /// screen): the baseline the screen is measured and tested against.
    pub fn unscreened(mut self) -> GraphModel {
        self.screens = None;
        self
    }

    /// The hidden activation the encoders use.
    pub fn activation(&self) -> Activation {
        self.env_encoder.activation()
    }
}

/// Per-skill scores of one query.
#[derive(Clone, Debug, PartialEq)]
pub struct Scores {
    pub env: Vec<f32>,
    pub task: Vec<f32>,
    /// `None`: entry `i` is skill `i`, every skill scored. `Some(ids)`: entry `i` is skill
    /// `ids[i]` (ascending), the skills a screened query can rank or blend.
    pub ids: Option<Vec<usize>>,
    pub total: Vec<f32>,
}

impl Scores {
    /// The largest difference between two scorings of the same skills (S, S_e and S_t alike).
    pub fn max_difference(&self, other: &Scores) -> f32 {
        [
            (&self.total, &other.total),
            (&self.env, &other.env),
            (&self.task, &other.task),
        ]
        .into_iter()
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f32::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_difference_of_two_scorings_is_the_largest_over_all_three_scores() {
        let a = Scores {
            env: vec![0.5, 0.9],
            task: vec![0.8, 0.7],
            ids: None,
            total: vec![0.4, 0.63],
        };
        let b = Scores {
            env: vec![0.5, 0.8],
            task: vec![0.85, 0.7],
            ids: None,
            total: vec![0.425, 0.56],
        };
        assert!((a.max_difference(&b) - 0.1).abs() < 1e-6);
        assert_eq!(a.max_difference(&a), 0.0);
    }

    fn quality(selected: usize, min_centre: f64) -> Quality {
        Quality {
            centres_first: 32,
            skills: 32,
            all_centres_first: true,
            min_centre_score: min_centre,
            in_class_selected: selected,
            in_class_points: 1000,
            min_in_class_score: 0.9,
            cold_reference: None,
        }
    }

    #[test]
    fn a_warm_start_may_fall_one_point_below_its_starting_model_and_no_more() {
        let before = quality(988, 0.98);
        // 98.8 % before: 97.8 % holds, 97.7 % does not
        assert!(quality(988, 0.98).holds_against(Some(&before)));
        assert!(quality(978, 0.98).holds_against(Some(&before)));
        assert!(!quality(977, 0.98).holds_against(Some(&before)));
        // every centre must still be first with S ≥ α_high
        assert!(!quality(990, 0.949).holds_against(Some(&before)));
        let mut behind = quality(990, 0.98);
        behind.all_centres_first = false;
        assert!(!behind.holds_against(Some(&before)));
        // without a starting model only the stop rule counts
        assert!(!quality(999, 0.98).holds_against(None));
        let mut perfect = quality(1000, 0.98);
        perfect.min_in_class_score = DEFAULT_ALPHA_HIGH + EARLY_STOP_MARGIN;
        assert!(perfect.holds_against(None));
    }

    #[test]
    fn a_chain_of_warm_starts_is_held_to_the_cold_run_behind_it() {
        // a warm model at 97.9 % that descends from a cold run at 98.8 %
        let mut warm = quality(979, 0.98);
        warm.cold_reference = Some(0.988);
        assert_eq!(warm.reference_fraction(), 0.988);
        assert!(quality(978, 0.98).holds_against(Some(&warm)));
        // one more point down would hold against the warm model's own 97.9 %, not the reference
        assert!(!quality(970, 0.98).holds_against(Some(&warm)));
        assert_eq!(quality(970, 0.98).reference_fraction(), 0.97);
    }
}
