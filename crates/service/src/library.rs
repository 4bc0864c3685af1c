//! The skill library as the service keeps it: first-start import of the shipped library, the
//! feature schema (adding families), classes, and skills (upload, list, get, weights, retire).
//! Every change is one transaction and is validated as a whole library before it commits.

use std::collections::BTreeMap;
use std::path::Path;

use skillgraph_graph::manifest::{check_skill_name, ClassValue, EnvClass, SkillEntry, TaskClass};
use skillgraph_graph::schema::Family;
use skillgraph_graph::{GraphError, Library, Schema};

use super::{weights, Service, ServiceError};
use skillgraph_store::skills::{NewSkill, SkillAdmission, SkillFilter, SkillRecord, SkillStatus};
use skillgraph_store::{catalog as catalog_rows, skills as skill_rows, Conn};

/// An environment class for a new skill: an existing one by name, or a new one.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvRef {
    Named(String),
    /// A new class; `name` defaults to the skill's name.
    Inline {
        name: Option<String>,
        features: BTreeMap<String, ClassValue>,
    },
}

/// A task class for a new skill: an existing one by name, or a new one in a family.
#[derive(Clone, Debug, PartialEq)]
pub enum TaskRef {
    Named(String),
    /// A new class; `name` defaults to the skill's name.
    Inline {
        name: Option<String>,
        family: String,
        features: BTreeMap<String, ClassValue>,
    },
}

/// A skill upload: metadata plus the safetensors bytes (and optionally the reward curve CSV).
#[derive(Clone, Debug)]
pub struct SkillUpload {
    pub name: String,
    pub environment: EnvRef,
    pub task: TaskRef,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub metrics: Option<serde_json::Value>,
    pub provenance: Option<String>,
    pub weights: Vec<u8>,
    pub curve: Option<String>,
    /// Admit the skill without a qualification (an operator's decision, logged).
    pub force: bool,
}

/// Maps a field of a whole-library validation error onto the upload's own fields.
fn upload_field(err: GraphError, skill: &str, env: &str, task: &str) -> ServiceError {
    let GraphError::Input { field, message } = err else {
        return err.into();
    };
    let rewrites = [
        (
            format!("environments.{env}"),
            "environment.features".to_string(),
        ),
        (format!("tasks.{task}.family"), "task.family".to_string()),
        (format!("tasks.{task}"), "task.features".to_string()),
        (format!("skills.{skill}."), String::new()),
        (format!("skills.{skill}"), "name".to_string()),
    ];
    let field = rewrites
        .iter()
        .find_map(|(from, to)| {
            field
                .strip_prefix(from.as_str())
                .map(|rest| format!("{to}{rest}"))
        })
        .unwrap_or(field);
    ServiceError::Input { field, message }
}

/// Inserts `class` (new) or checks that the stored class of that name has the same features.
async fn ensure_env_class(
    conn: &mut Conn,
    class: &EnvClass,
    field: &str,
) -> Result<(), ServiceError> {
    match catalog_rows::env_classes(&mut *conn)
        .await?
        .into_iter()
        .find(|c| c.name == class.name)
    {
        Some(existing) if existing == *class => Ok(()),
        Some(_) => Err(ServiceError::conflict(
            field,
            format!(
                "environment class `{}` exists with other features",
                class.name
            ),
        )),
        None => Ok(catalog_rows::insert_env_class(conn, class).await?),
    }
}

async fn ensure_task_class(
    conn: &mut Conn,
    class: &TaskClass,
    field: &str,
) -> Result<(), ServiceError> {
    match catalog_rows::task_classes(&mut *conn)
        .await?
        .into_iter()
        .find(|c| c.name == class.name)
    {
        Some(existing) if existing == *class => Ok(()),
        Some(_) => Err(ServiceError::conflict(
            field,
            format!("task class `{}` exists with other features", class.name),
        )),
        None => Ok(catalog_rows::insert_task_class(conn, class).await?),
    }
}

impl Service {
    /// Imports `library_dir` into an empty database (schema, classes, skills with their weight
    /// and curve files) in one transaction.
    pub(super) async fn import_library_if_new(&self) -> Result<(), ServiceError> {
        let mut tx = self.store.begin().await?;
        if catalog_rows::schema(&mut tx).await?.is_some() {
            return Ok(());
        }
        let dir = &self.config.library_dir;
        let library = Library::load(dir)
            .map_err(|e| ServiceError::Internal(format!("cannot import the skill library: {e}")))?;
        catalog_rows::set_schema(&mut tx, &library.schema).await?;
        for class in &library.environments {
            catalog_rows::insert_env_class(&mut tx, class).await?;
        }
        for class in &library.tasks {
            catalog_rows::insert_task_class(&mut tx, class).await?;
        }
        for skill in &library.skills {
            self.import_skill(&mut tx, dir, skill).await?;
        }
        skillgraph_store::commit(tx).await?;
        tracing::info!(library = %dir.display(), skills = library.skills.len(), "imported the skill library");
        Ok(())
    }

    async fn import_skill(
        &self,
        conn: &mut Conn,
        dir: &Path,
        skill: &SkillEntry,
    ) -> Result<(), ServiceError> {
        let read = |file: &str| {
            std::fs::read(dir.join(file)).map_err(|e| {
                ServiceError::Internal(format!("skill `{}`: cannot read {file}: {e}", skill.name))
            })
        };
        let weights = match &skill.weights {
            Some(file) => {
                let bytes = read(file)?;
                let info = weights::check(
                    &bytes,
                    skill.obs_dim,
                    skill.act_dim,
                    self.config.limits.weights_bytes,
                )
                .map_err(|e| {
                    ServiceError::Internal(format!("skill `{}`: {file}: {e}", skill.name))
                })?;
                Some((info.sha256, bytes))
            }
            None => None,
        };
        let curve = match &skill.curve {
            Some(file) => Some(String::from_utf8(read(file)?).map_err(|_| {
                ServiceError::Internal(format!("skill `{}`: {file} is not UTF-8 text", skill.name))
            })?),
            None => None,
        };
        let new = NewSkill {
            name: &skill.name,
            environment: &skill.environment,
            task: &skill.task,
            obs_dim: skill.obs_dim,
            act_dim: skill.act_dim,
            weights: weights
                .as_ref()
                .map(|(sha, bytes)| (sha.as_str(), bytes.as_slice())),
            metrics: skill.metrics.as_ref(),
            curve: curve.as_deref(),
            provenance: skill.provenance.as_deref(),
            admission: SkillAdmission::Admitted,
            forced_by: None,
        };
        Ok(skill_rows::insert(conn, &new).await?)
    }

    /// The active library (what the next training run trains on).
    pub async fn library(&self) -> Result<Library, ServiceError> {
        let mut conn = self.store.read().await?;
        catalog_rows::snapshot(&mut conn)
            .await?
            .ok_or_else(|| ServiceError::Internal("the library was never imported".into()))
    }

    pub async fn schema(&self) -> Result<Schema, ServiceError> {
        Ok(self.library().await?.schema)
    }

    /// Adds a task family to the schema.
    pub async fn add_family(&self, family: Family) -> Result<Schema, ServiceError> {
        let mut tx = self.store.begin().await?;
        let mut schema = catalog_rows::schema(&mut tx)
            .await?
            .ok_or_else(|| ServiceError::Internal("no schema".into()))?;
        if schema.families.iter().any(|f| f.name == family.name) {
            return Err(ServiceError::conflict(
                "name",
                format!("family `{}` exists already", family.name),
            ));
        }
        let prefix = format!("schema.families.{}", family.name);
        schema.families.push(family);
        schema.validate().map_err(|e| match e {
            GraphError::Input { field, message } => {
                let field = field
                    .strip_prefix(&prefix)
                    .map(|rest| rest.trim_start_matches('.'))
                    .unwrap_or(&field);
                ServiceError::input(if field.is_empty() { "features" } else { field }, message)
            }
            other => other.into(),
        })?;
        catalog_rows::set_schema(&mut tx, &schema).await?;
        skillgraph_store::commit(tx).await?;
        self.library_changed.notify_one();
        Ok(schema)
    }

    pub async fn env_classes(&self) -> Result<Vec<EnvClass>, ServiceError> {
        Ok(catalog_rows::env_classes(&mut *self.store.read().await?).await?)
    }

    pub async fn task_classes(&self) -> Result<Vec<TaskClass>, ServiceError> {
        Ok(catalog_rows::task_classes(&mut *self.store.read().await?).await?)
    }

    pub async fn list_skills(
        &self,
        filter: &SkillFilter,
    ) -> Result<(Vec<SkillRecord>, usize), ServiceError> {
        Ok(skill_rows::list(&mut *self.store.read().await?, filter).await?)
    }

    pub async fn skill(&self, name: &str) -> Result<SkillRecord, ServiceError> {
        skill_rows::get(&mut *self.store.read().await?, name)
            .await?
            .ok_or_else(|| ServiceError::not_found("skill", name))
    }

    /// The safetensors bytes of a skill's weights and their SHA-256.
    pub async fn skill_weights(&self, name: &str) -> Result<(Vec<u8>, String), ServiceError> {
        let skill = self.skill(name).await?;
        let Some(w) = skill.weights else {
            return Err(ServiceError::NoWeights {
                skill: name.to_string(),
                reason: "the skill was imported without a trained policy (its library entry names no weights file)".into(),
            });
        };
        let bytes = skill_rows::weights(&mut *self.store.read().await?, &w.sha256)
            .await?
            .ok_or_else(|| {
                ServiceError::Internal(format!("weights {} of `{name}` are missing", w.sha256))
            })?;
        Ok((bytes, w.sha256))
    }

    /// The training reward curve (CSV) of a skill.
    pub async fn skill_curve(&self, name: &str) -> Result<String, ServiceError> {
        self.skill(name).await?;
        skill_rows::curve(&mut *self.store.read().await?, name)
            .await?
            .ok_or_else(|| ServiceError::NotFound {
                what: "reward curve of skill",
                name: name.to_string(),
            })
    }

    /// Adds a skill (and its new classes) after checking the weights and the whole library. It
    /// is stored pending with its qualify job (docs/service.md#admission), or, forced by the
    /// uploader (`requester`), admitted at once.
    pub async fn upload_skill(
        &self,
        upload: SkillUpload,
        requester: &str,
    ) -> Result<SkillRecord, ServiceError> {
        check_skill_name(&upload.name)?;
        let info = weights::check(
            &upload.weights,
            upload.obs_dim,
            upload.act_dim,
            self.config.limits.weights_bytes,
        )?;
        let (admission, forced_by) = if upload.force {
            (SkillAdmission::Forced, Some(requester))
        } else {
            (SkillAdmission::Pending, None)
        };
        let mut tx = self.store.begin().await?;
        let record = self
            .insert_skill(&mut tx, &upload, &info.sha256, admission, forced_by)
            .await?;
        if !upload.force {
            self.enqueue_qualification(&mut tx, &record, requester)
                .await?;
        }
        skillgraph_store::commit(tx).await?;
        if upload.force {
            tracing::warn!(skill = %upload.name, sha256 = %info.sha256, forced_by = requester, "skill uploaded and forced into the library without a qualification");
            self.library_changed.notify_one();
        } else {
            tracing::info!(skill = %upload.name, sha256 = %info.sha256, "skill uploaded, pending its qualification");
        }
        Ok(record)
    }

    /// Inserts a checked skill (weights with SHA-256 `sha256`) and its new classes inside `tx`,
    /// after validating the whole library with it.
    pub(super) async fn insert_skill(
        &self,
        tx: &mut Conn,
        upload: &SkillUpload,
        sha256: &str,
        admission: SkillAdmission,
        forced_by: Option<&str>,
    ) -> Result<SkillRecord, ServiceError> {
        check_skill_name(&upload.name)?;
        if skill_rows::get(&mut *tx, &upload.name).await?.is_some() {
            return Err(ServiceError::conflict(
                "name",
                format!(
                    "a skill named `{}` exists already (retired skills keep their names)",
                    upload.name
                ),
            ));
        }
        let mut library = catalog_rows::snapshot(&mut *tx)
            .await?
            .ok_or_else(|| ServiceError::Internal("no library".into()))?;
        let env = match &upload.environment {
            EnvRef::Named(name) => catalog_rows::env_classes(&mut *tx)
                .await?
                .into_iter()
                .find(|c| &c.name == name)
                .ok_or_else(|| {
                    ServiceError::input(
                        "environment",
                        format!("unknown environment class `{name}`"),
                    )
                })?,
            EnvRef::Inline { name, features } => EnvClass {
                name: name.clone().unwrap_or_else(|| upload.name.clone()),
                features: features.clone(),
            },
        };
        let task = match &upload.task {
            TaskRef::Named(name) => catalog_rows::task_classes(&mut *tx)
                .await?
                .into_iter()
                .find(|c| &c.name == name)
                .ok_or_else(|| {
                    ServiceError::input("task", format!("unknown task class `{name}`"))
                })?,
            TaskRef::Inline {
                name,
                family,
                features,
            } => TaskClass {
                name: name.clone().unwrap_or_else(|| upload.name.clone()),
                family: family.clone(),
                features: features.clone(),
            },
        };
        if !library.environments.iter().any(|c| c.name == env.name) {
            library.environments.push(env.clone());
        }
        if !library.tasks.iter().any(|c| c.name == task.name) {
            library.tasks.push(task.clone());
        }
        library.skills.push(SkillEntry {
            name: upload.name.clone(),
            environment: env.name.clone(),
            task: task.name.clone(),
            obs_dim: upload.obs_dim,
            act_dim: upload.act_dim,
            weights: Some(format!("{}.safetensors", upload.name)),
            metrics: upload.metrics.clone(),
            curve: None,
            provenance: upload.provenance.clone(),
        });
        library
            .resolve()
            .map_err(|e| upload_field(e, &upload.name, &env.name, &task.name))?;
        ensure_env_class(&mut *tx, &env, "environment.name").await?;
        ensure_task_class(&mut *tx, &task, "task.name").await?;
        let new = NewSkill {
            name: &upload.name,
            environment: &env.name,
            task: &task.name,
            obs_dim: upload.obs_dim,
            act_dim: upload.act_dim,
            weights: Some((sha256, &upload.weights)),
            metrics: upload.metrics.as_ref(),
            curve: upload.curve.as_deref(),
            provenance: upload.provenance.as_deref(),
            admission,
            forced_by,
        };
        skill_rows::insert(&mut *tx, &new).await?;
        skill_rows::get(&mut *tx, &upload.name)
            .await?
            .ok_or_else(|| ServiceError::not_found("skill", &upload.name))
    }

    /// Retires a skill: it leaves the library (and the graph at the next retrain) but keeps its
    /// name, weights and history. Retiring a retired skill changes nothing.
    pub async fn retire_skill(&self, name: &str) -> Result<SkillRecord, ServiceError> {
        let mut tx = self.store.begin().await?;
        let skill = skill_rows::get(&mut tx, name)
            .await?
            .ok_or_else(|| ServiceError::not_found("skill", name))?;
        if skill.status == SkillStatus::Retired {
            return Ok(skill);
        }
        if skill_rows::count_active(&mut tx).await? <= 1 {
            return Err(ServiceError::conflict(
                "name",
                "the last active skill cannot be retired",
            ));
        }
        skill_rows::retire(&mut tx, name).await?;
        let record = skill_rows::get(&mut tx, name)
            .await?
            .ok_or_else(|| ServiceError::not_found("skill", name))?;
        skillgraph_store::commit(tx).await?;
        tracing::info!(skill = %name, "skill retired");
        self.library_changed.notify_one();
        Ok(record)
    }
}
