//! The skill library on disk (docs/model.md#classes-and-entity-samples, docs/library-format.md): a versioned JSON manifest with the
//! schema, environment and task classes and skills, plus one safetensors file per trained skill.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::GraphError;
use crate::schema::{Feature, Schema};

/// `format` field of a library manifest.
pub const LIBRARY_FORMAT: &str = "skillgraph-library";
/// Current manifest version; older versions are rejected with a clear message.
pub const LIBRARY_VERSION: u32 = 1;
/// File name of the manifest inside a library directory.
pub const MANIFEST_FILE: &str = "library.json";

/// A class value: a number (widened by the feature's tolerance), a `[lo, hi]` range, or a label.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ClassValue {
    Number(f64),
    Range([f64; 2]),
    Label(String),
}

impl ClassValue {
    /// The sampling range of this value for `feature`: the declared value(s) must lie in the
    /// feature's domain (a categorical one: be a declared code or label); a bare value is widened
    /// by the tolerance, and the result is clipped to the domain.
    pub fn range(&self, feature: &Feature, field: &str) -> Result<(f64, f64), GraphError> {
        let finite = |x: f64| {
            if x.is_finite() {
                Ok(x)
            } else {
                Err(GraphError::input(field, "must be a finite number"))
            }
        };
        let (lo, hi) = match self {
            ClassValue::Number(x) => {
                let x = feature.check(finite(*x)?, field)?;
                (x - feature.tolerance, x + feature.tolerance)
            }
            ClassValue::Range([lo, hi]) => {
                let (lo, hi) = (finite(*lo)?, finite(*hi)?);
                if lo > hi {
                    return Err(GraphError::input(field, "range must have lo ≤ hi"));
                }
                if feature.categories.is_some() {
                    return Err(GraphError::input(
                        field,
                        "a categorical feature takes one code or label, not a range",
                    ));
                }
                (feature.check(lo, field)?, feature.check(hi, field)?)
            }
            ClassValue::Label(label) => {
                let x = feature.code_of(label, field)?;
                (x - feature.tolerance, x + feature.tolerance)
            }
        };
        Ok((lo.max(feature.min), hi.min(feature.max)))
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvClass {
    pub name: String,
    pub features: BTreeMap<String, ClassValue>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskClass {
    pub name: String,
    pub family: String,
    pub features: BTreeMap<String, ClassValue>,
}

/// One skill: an (environment class, task class) pair plus its policy files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkillEntry {
    pub name: String,
    pub environment: String,
    pub task: String,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// File name (next to the manifest) of the skill's safetensors networks, once trained.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<String>,
    /// Evaluation metrics of the trained policy.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<serde_json::Value>,
    /// File name of the training reward curve (CSV).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curve: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<String>,
}

/// The manifest of a skill library.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Library {
    pub format: String,
    pub version: u32,
    pub schema: Schema,
    pub environments: Vec<EnvClass>,
    pub tasks: Vec<TaskClass>,
    pub skills: Vec<SkillEntry>,
}

/// A skill with its classes resolved to per-feature ranges in schema order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkillSpec {
    pub name: String,
    pub family: usize,
    pub env_class: usize,
    pub task_class: usize,
    pub env_ranges: Vec<(f64, f64)>,
    pub task_ranges: Vec<(f64, f64)>,
    pub obs_dim: usize,
    pub act_dim: usize,
}

/// Classes resolved to ranges; what the graph trains on.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved {
    pub env_classes: Vec<Vec<(f64, f64)>>,
    /// (family index, ranges in the family's feature order)
    pub task_classes: Vec<(usize, Vec<(f64, f64)>)>,
    pub skills: Vec<SkillSpec>,
}

/// Skill names are path- and URL-safe: letters, digits, `_`, `-`, `.`, at most 128 characters.
pub fn check_skill_name(name: &str) -> Result<(), GraphError> {
    let ok = !name.is_empty()
        && name.len() <= 128
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(())
    } else {
        Err(GraphError::input(
            "name",
            "skill names use letters, digits, `_`, `-`, `.` (1–128 characters)",
        ))
    }
}

fn resolve_features(
    features: &[Feature],
    values: &BTreeMap<String, ClassValue>,
    field: &str,
) -> Result<Vec<(f64, f64)>, GraphError> {
    crate::schema::by_name(features, values, field, |f, v, name| v.range(f, name))
}

impl Library {
    /// An empty library over `schema`.
    pub fn new(schema: Schema) -> Library {
        Library {
            format: LIBRARY_FORMAT.into(),
            version: LIBRARY_VERSION,
            schema,
            environments: Vec::new(),
            tasks: Vec::new(),
            skills: Vec::new(),
        }
    }

    /// Reads `dir/library.json` and validates it.
    pub fn load(dir: &Path) -> Result<Library, GraphError> {
        let path = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| GraphError::Library(format!("cannot read {}: {e}", path.display())))?;
        let lib: Library = serde_json::from_str(&text).map_err(|e| {
            GraphError::Library(format!(
                "{} is not a valid library manifest: {e}",
                path.display()
            ))
        })?;
        if lib.format != LIBRARY_FORMAT || lib.version != LIBRARY_VERSION {
            return Err(GraphError::Library(format!(
                "{}: format `{}` version {} is not supported (expected `{LIBRARY_FORMAT}` version {LIBRARY_VERSION})",
                path.display(),
                lib.format,
                lib.version
            )));
        }
        lib.resolve()?;
        Ok(lib)
    }

    /// Writes `dir/library.json` atomically (temporary file + rename).
    pub fn save(&self, dir: &Path) -> Result<(), GraphError> {
        self.resolve()?;
        std::fs::create_dir_all(dir)?;
        let tmp = dir.join(format!(".{MANIFEST_FILE}.tmp"));
        let mut text = serde_json::to_string_pretty(self)?;
        text.push('\n');
        std::fs::write(&tmp, text)?;
        std::fs::rename(&tmp, dir.join(MANIFEST_FILE))?;
        Ok(())
    }

    pub fn skill(&self, name: &str) -> Option<&SkillEntry> {
        self.skills.iter().find(|s| s.name == name)
    }

    /// Validates the manifest and resolves every class to ranges.
    pub fn resolve(&self) -> Result<Resolved, GraphError> {
        self.schema.validate()?;
        let mut names = HashSet::new();
        let env_classes = self
            .environments
            .iter()
            .map(|c| {
                if !names.insert(("env", c.name.as_str())) {
                    return Err(GraphError::input(
                        &format!("environments.{}", c.name),
                        "duplicate class",
                    ));
                }
                resolve_features(
                    &self.schema.environment,
                    &c.features,
                    &format!("environments.{}", c.name),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let task_classes = self
            .tasks
            .iter()
            .map(|c| {
                let field = format!("tasks.{}", c.name);
                if !names.insert(("task", c.name.as_str())) {
                    return Err(GraphError::input(&field, "duplicate class"));
                }
                let fam = self
                    .schema
                    .family_index(&c.family)
                    .map_err(|e| e.within(&field))?;
                Ok((
                    fam,
                    resolve_features(&self.schema.families[fam].features, &c.features, &field)?,
                ))
            })
            .collect::<Result<Vec<_>, GraphError>>()?;
        let mut skill_names = HashSet::new();
        let skills = self
            .skills
            .iter()
            .map(|s| {
                let field = format!("skills.{}", s.name);
                check_skill_name(&s.name).map_err(|e| e.within(&field))?;
                if !skill_names.insert(s.name.as_str()) {
                    return Err(GraphError::input(&field, "duplicate skill name"));
                }
                if s.obs_dim == 0 || s.act_dim == 0 {
                    return Err(GraphError::input(
                        &field,
                        "obs_dim and act_dim must be positive",
                    ));
                }
                let env_class = self
                    .environments
                    .iter()
                    .position(|c| c.name == s.environment)
                    .ok_or_else(|| {
                        GraphError::input(
                            &format!("{field}.environment"),
                            format!("unknown class `{}`", s.environment),
                        )
                    })?;
                let task_class = self
                    .tasks
                    .iter()
                    .position(|c| c.name == s.task)
                    .ok_or_else(|| {
                        GraphError::input(
                            &format!("{field}.task"),
                            format!("unknown class `{}`", s.task),
                        )
                    })?;
                Ok(SkillSpec {
                    name: s.name.clone(),
                    family: task_classes[task_class].0,
                    env_class,
                    task_class,
                    env_ranges: env_classes[env_class].clone(),
                    task_ranges: task_classes[task_class].1.clone(),
                    obs_dim: s.obs_dim,
                    act_dim: s.act_dim,
                })
            })
            .collect::<Result<Vec<_>, GraphError>>()?;
        if skills.is_empty() {
            return Err(GraphError::input("skills", "the library has no skills"));
        }
        Ok(Resolved {
            env_classes,
            task_classes,
            skills,
        })
    }

    /// SHA-256 over what the graph depends on: schema, classes, and each skill's name, classes and
    /// dimensions (not weights, metrics or curves). A model trained on another fingerprint is stale.
    pub fn fingerprint(&self) -> String {
        #[derive(Serialize)]
        struct Canon<'a> {
            schema: &'a Schema,
            environments: &'a [EnvClass],
            tasks: &'a [TaskClass],
            skills: Vec<(&'a str, &'a str, &'a str, usize, usize)>,
        }
        let canon = Canon {
            schema: &self.schema,
            environments: &self.environments,
            tasks: &self.tasks,
            skills: self
                .skills
                .iter()
                .map(|s| {
                    (
                        s.name.as_str(),
                        s.environment.as_str(),
                        s.task.as_str(),
                        s.obs_dim,
                        s.act_dim,
                    )
                })
                .collect(),
        };
        let bytes = serde_json::to_vec(&canon).expect("library serialises");
        hex::encode(Sha256::digest(bytes))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn shipped() -> Library {
        Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills")).unwrap()
    }

    #[test]
    fn shipped_library_has_the_32_paper_skills() {
        let lib = shipped();
        assert_eq!(lib.skills.len(), 32);
        let resolved = lib.resolve().unwrap();
        let floc3 = resolved
            .skills
            .iter()
            .find(|s| s.name == "floc_3_fixed")
            .unwrap();
        assert_eq!(floc3.env_ranges, vec![(1.0, 1.0), (5.5, 6.5)]);
        assert_eq!(floc3.task_ranges[2], (0.35, 0.45));
        assert_eq!(floc3.task_ranges[3], (2.5, 3.5));
        let adve2 = resolved
            .skills
            .iter()
            .find(|s| s.name == "adve_2_periodic")
            .unwrap();
        assert_eq!(adve2.env_ranges[0], (0.0, 0.0));
        assert!(
            (adve2.task_ranges[3].0 - 2.9).abs() < 1e-12
                && (adve2.task_ranges[4].1 - 0.31).abs() < 1e-12
        );
    }

    #[test]
    fn fingerprint_ignores_weights_but_not_classes() {
        let lib = shipped();
        let mut with_weights = lib.clone();
        with_weights.skills[0].weights = Some("x.safetensors".into());
        assert_eq!(lib.fingerprint(), with_weights.fingerprint());
        let mut moved = lib.clone();
        moved.skills[0].task = "floc_2".into();
        assert_ne!(lib.fingerprint(), moved.fingerprint());
    }

    #[test]
    fn invalid_manifests_name_the_field() {
        let mut lib = shipped();
        lib.skills[1].name = lib.skills[0].name.clone();
        assert!(lib
            .resolve()
            .unwrap_err()
            .to_string()
            .contains("duplicate skill name"));
        let mut lib = shipped();
        lib.skills[0].task = "nope".into();
        assert!(lib
            .resolve()
            .unwrap_err()
            .field()
            .unwrap()
            .ends_with(".task"));
        let mut lib = shipped();
        lib.tasks[0]
            .features
            .insert("d_ref".into(), ClassValue::Range([0.5, 0.4]));
        assert!(lib.resolve().is_err());
    }

    #[test]
    fn class_values_outside_the_domain_are_rejected_and_widened_ranges_clipped() {
        let lib = shipped();
        let resolved = lib.resolve().unwrap();
        // v_min = 0 with tolerance 0.05 samples [0, 0.05]: the domain starts at 0
        assert_eq!(resolved.task_classes[0].1[1], (0.0, 0.05));
        for (feature, value) in [
            ("d_ref", ClassValue::Number(1e308)),
            ("d_ref", ClassValue::Range([0.0, 0.4])),
            ("r_perc", ClassValue::Number(f64::INFINITY)),
            ("v_max", ClassValue::Range([1.0, 11.0])),
        ] {
            let mut lib = shipped();
            lib.tasks[0].features.insert(feature.into(), value.clone());
            let err = lib.resolve().unwrap_err();
            assert_eq!(
                err.field(),
                Some(format!("tasks.floc_1.{feature}").as_str()),
                "{value:?}: {err}"
            );
        }
        for value in [
            ClassValue::Number(0.5),
            ClassValue::Label("0.5".into()),
            ClassValue::Label("circular".into()),
            ClassValue::Range([0.0, 1.0]),
        ] {
            let mut lib = shipped();
            lib.environments[0]
                .features
                .insert("boundary".into(), value.clone());
            let err = lib.resolve().unwrap_err();
            assert_eq!(
                err.field(),
                Some("environments.fixed.boundary"),
                "{value:?}: {err}"
            );
        }
    }

    #[test]
    fn save_then_load_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let lib = shipped();
        lib.save(dir.path()).unwrap();
        assert_eq!(Library::load(dir.path()).unwrap(), lib);
    }
}
