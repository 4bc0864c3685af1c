//! Admission by behaviour (docs/service.md#admission). An uploaded skill is stored `pending`
//! with a qualify job in the same transaction; a worker evaluates it in the simulator at its own
//! class (the class centre, the library's held-out evaluation seeds) and reports the figures;
//! the service checks them against the library's bar itself and admits the skill if it passes.
//! Only admitted (or forced) skills join the library the graph is trained on, so a pending one
//! is visible but never answered. An operator may force a pending skill; that is logged and
//! shown with the skill.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde_json::{json, Value};
use skillgraph_graph::manifest::ClassValue;
use skillgraph_graph::schema::Feature;
use skillgraph_marl::evaluate::{Evaluation, EVAL_EPISODES};
use skillgraph_marl::qualification::Qualification;
use skillgraph_marl::refine::RefineSpec;
use skillgraph_sim::Family;
use skillgraph_store::jobs::{self as job_rows, JobKind, JobRecord, JobStatus, NewJob};
use skillgraph_store::skills::{SkillAdmission, SkillRecord};
use skillgraph_store::{catalog as catalog_rows, commit, skills as skill_rows, Conn};

use super::{Service, ServiceError};

/// The dedupe key of a skill's qualify job (one open qualification per skill).
fn qualify_key(skill: &str) -> String {
    format!("qualify|{skill}")
}

/// The centre of a class in schema order: a range's midpoint, a value itself, a label's code.
fn class_centre(
    features: &[Feature],
    class: &BTreeMap<String, ClassValue>,
) -> Result<Vec<f64>, String> {
    features
        .iter()
        .map(|f| match class.get(&f.name) {
            Some(ClassValue::Number(x)) => Ok(*x),
            Some(ClassValue::Range([lo, hi])) => Ok(0.5 * (lo + hi)),
            Some(ClassValue::Label(label)) => f
                .categories
                .as_ref()
                .and_then(|c| c.get(label))
                .copied()
                .ok_or_else(|| format!("`{}` has no category `{label}`", f.name)),
            None => Err(format!("the class does not give `{}`", f.name)),
        })
        .collect()
}

/// What a worker reports for a qualify job.
#[derive(Clone, Debug)]
pub struct QualificationReport {
    pub lease_token: String,
    /// The evaluation figures ([`Evaluation`] as JSON).
    pub evaluation: Value,
    pub first_seed: u64,
    pub episodes: usize,
    pub worker: Option<String>,
}

impl Service {
    /// Queues the qualification of the just-inserted `skill` inside `tx`. A skill the simulator
    /// cannot evaluate (a family it does not run, a class without a centre) gets a job failed at
    /// once with the reason; the skill stays pending until an operator forces it.
    pub(super) async fn enqueue_qualification(
        &self,
        tx: &mut Conn,
        skill: &SkillRecord,
        requester: &str,
    ) -> Result<i64, ServiceError> {
        let schema = catalog_rows::schema(&mut *tx)
            .await?
            .ok_or_else(|| ServiceError::Internal("no schema".into()))?;
        let env_class = catalog_rows::env_classes(&mut *tx)
            .await?
            .into_iter()
            .find(|c| c.name == skill.environment);
        let task_class = catalog_rows::task_classes(&mut *tx)
            .await?
            .into_iter()
            .find(|c| c.name == skill.task);
        let (Some(env_class), Some(task_class)) = (env_class, task_class) else {
            return Err(ServiceError::Internal(format!(
                "the classes of `{}` are missing",
                skill.name
            )));
        };
        let family = schema.family_index(&skill.family)?;
        let env = class_centre(&schema.environment, &env_class.features);
        let task = class_centre(&schema.families[family].features, &task_class.features);
        let reason = match (&env, &task, Family::parse(&skill.family)) {
            (Err(e), _, _) | (_, Err(e), _) => Some(format!("the class has no centre: {e}")),
            (_, _, Err(e)) => Some(format!(
                "the simulator cannot evaluate this skill: {e}; an operator can force it"
            )),
            _ => None,
        };
        let key = qualify_key(&skill.name);
        let id = job_rows::insert(
            &mut *tx,
            &NewJob {
                kind: JobKind::Qualify,
                base_skill: &skill.name,
                family: &skill.family,
                environment: env.as_deref().unwrap_or_default(),
                task: task.as_deref().unwrap_or_default(),
                dedupe_key: &key,
                episodes: EVAL_EPISODES,
                failed: reason.as_deref(),
                requester,
            },
        )
        .await?;
        metrics::counter!("skillgraph_jobs_total", "event" => "qualify_queued").increment(1);
        tracing::info!(job_id = id, skill = %skill.name, failed = ?reason, "qualify job queued");
        Ok(id)
    }

    /// Records a worker's qualification of job `id`'s skill: the figures are checked against
    /// the bar here, stored with the skill and the job, and a skill that passes is admitted
    /// (and the graph retrained with it). Reporting again with the same lease returns the same.
    pub async fn record_qualification(
        self: &Arc<Self>,
        id: i64,
        report: QualificationReport,
    ) -> Result<(JobRecord, SkillRecord), ServiceError> {
        let job = self.job(id).await?;
        if job.kind != JobKind::Qualify {
            return Err(ServiceError::conflict(
                "id",
                format!(
                    "job {id} is a {} job, not a qualification",
                    job.kind.as_str()
                ),
            ));
        }
        Self::check_lease(&job, &report.lease_token)?;
        if job.status == JobStatus::Succeeded {
            let skill = self.skill(&job.base_skill).await?;
            return Ok((job, skill));
        }
        let evaluation: Evaluation = serde_json::from_value(report.evaluation)
            .map_err(|e| ServiceError::input("evaluation", format!("not an evaluation: {e}")))?;
        if report.episodes == 0 {
            return Err(ServiceError::input("episodes", "must be at least 1"));
        }
        let spec = RefineSpec::new(
            job.environment.clone(),
            job.family.clone(),
            job.task.clone(),
        );
        let qualification =
            Qualification::judge(evaluation, report.first_seed, report.episodes, &spec)
                .map_err(|e| ServiceError::input("evaluation", e.to_string()))?;
        let passed = qualification.passed();
        let mut stored = json!(qualification);
        stored["job"] = json!(id);
        stored["worker"] = json!(report.worker);
        let mut tx = self.store.begin().await?;
        self.expire_leases_in(&mut tx).await?;
        let current = job_rows::get(&mut tx, id)
            .await?
            .ok_or_else(|| ServiceError::not_found("job", id.to_string()))?;
        Self::check_lease(&current, &report.lease_token)?;
        if current.status != JobStatus::Running {
            return Err(ServiceError::conflict(
                "id",
                format!(
                    "job {id} is {} and cannot be reported",
                    current.status.as_str()
                ),
            ));
        }
        skill_rows::qualify(&mut tx, &job.base_skill, &stored, passed).await?;
        job_rows::heartbeat(
            &mut tx,
            id,
            self.config.jobs.lease_seconds,
            &json!({ "qualification": stored }),
        )
        .await?;
        job_rows::succeed(&mut tx, id, &job.base_skill).await?;
        let job = job_rows::get(&mut tx, id)
            .await?
            .ok_or_else(|| ServiceError::not_found("job", id.to_string()))?;
        let skill = skill_rows::get(&mut tx, &job.base_skill)
            .await?
            .ok_or_else(|| ServiceError::not_found("skill", &job.base_skill))?;
        commit(tx).await?;
        metrics::counter!("skillgraph_jobs_total", "event" => if passed { "qualified" } else { "not_qualified" })
            .increment(1);
        tracing::info!(job_id = id, skill = %skill.name, passed, bar = %qualification.bar, "skill qualification recorded");
        if skill.admission == SkillAdmission::Admitted && passed {
            self.library_changed.notify_one();
            if self.config.jobs.retrain_on_complete {
                let service = Arc::clone(self);
                tokio::spawn(async move { super::training::retrain_until_fresh(&service).await });
            }
        }
        Ok((job, skill))
    }

    /// Forces a pending skill into the library without (or against) its qualification.
    pub async fn force_skill(
        self: &Arc<Self>,
        name: &str,
        by: &str,
    ) -> Result<SkillRecord, ServiceError> {
        let mut tx = self.store.begin().await?;
        let skill = skill_rows::get(&mut tx, name)
            .await?
            .ok_or_else(|| ServiceError::not_found("skill", name))?;
        if !skill_rows::force(&mut tx, name, by).await? {
            return Err(ServiceError::conflict(
                "name",
                format!(
                    "skill `{name}` is {} already; only a pending skill can be forced",
                    skill.admission.as_str()
                ),
            ));
        }
        let skill = skill_rows::get(&mut tx, name)
            .await?
            .ok_or_else(|| ServiceError::not_found("skill", name))?;
        commit(tx).await?;
        tracing::warn!(skill = %name, forced_by = ?skill.forced_by, "skill forced into the library without passing its qualification");
        self.library_changed.notify_one();
        Ok(skill)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_class_centre_is_the_midpoint_of_ranges_the_value_of_points_and_the_code_of_labels() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills");
        let schema = skillgraph_graph::Library::load(&dir).unwrap().schema;
        let env: BTreeMap<String, ClassValue> = [
            ("boundary".to_string(), ClassValue::Label("fixed".into())),
            ("length".to_string(), ClassValue::Number(6.0)),
        ]
        .into();
        assert_eq!(class_centre(&schema.environment, &env).unwrap(), [1.0, 6.0]);
        let flocking = &schema.families[schema.family_index("flocking").unwrap()].features;
        let task: BTreeMap<String, ClassValue> = [
            ("v_max".to_string(), ClassValue::Number(1.0)),
            ("v_min".to_string(), ClassValue::Number(0.0)),
            ("d_ref".to_string(), ClassValue::Range([0.55, 0.65])),
            ("r_perc".to_string(), ClassValue::Range([2.5, 3.5])),
        ]
        .into();
        let centre = class_centre(flocking, &task).unwrap();
        assert_eq!(centre.len(), 4);
        assert!((centre[2] - 0.6).abs() < 1e-12 && (centre[3] - 3.0).abs() < 1e-12);
        let missing: BTreeMap<String, ClassValue> = BTreeMap::new();
        assert!(class_centre(flocking, &missing)
            .unwrap_err()
            .contains("v_max"));
    }
}
