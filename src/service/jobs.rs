//! Refine jobs (SPEC §6): a refine decision enqueues a job for its base skill and the queried
//! features (or reuses the open one for the same query up to rounding); workers claim jobs with a
//! lease, extend it by heartbeat, and complete them with the fine-tuned skill, which joins the
//! library in the same transaction that closes the job. An expired lease puts the job back.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde_json::Value;
use skillgraph_graph::library::ClassValue;
use skillgraph_graph::schema::Feature;
use skillgraph_graph::{DecisionKind, Query, QueryResult, Schema};

use super::library::{EnvRef, SkillUpload, TaskRef};
use super::{weights, Service, ServiceError};
use crate::marl::train::{PAPER_EPISODES_ADVERSARIAL, PAPER_EPISODES_FLOCKING, REFINE_FRACTION};
use crate::sim::Family;
use crate::store::jobs::{self as job_rows, JobRecord, JobStatus, NewJob};
use crate::store::skills::SkillRecord;
use crate::store::{commit, skills as skill_rows, Conn};

/// Decimal places the queried features are rounded to when looking for an open job to reuse.
pub const DEDUPE_DECIMALS: i32 = 2;
/// Most reward points a heartbeat's progress may carry (the curve so far).
const MAX_PROGRESS_BYTES: usize = 256 << 10;

/// Job `id`, or a not-found error naming it.
async fn existing_job(conn: &mut Conn, id: i64) -> Result<JobRecord, ServiceError> {
    job_rows::get(conn, id)
        .await?
        .ok_or_else(|| ServiceError::not_found("job", id.to_string()))
}

/// A refine query's answer with the job that was queued (or reused) for it.
#[derive(Clone, Debug)]
pub struct Answer {
    pub result: QueryResult,
    pub job: Option<JobRecord>,
}

/// A job leased to a worker: the secret that its heartbeats and completion must present.
#[derive(Clone, Debug)]
pub struct Lease {
    pub job: JobRecord,
    pub lease_token: String,
}

/// What a heartbeat tells the worker.
#[derive(Clone, Debug)]
pub struct HeartbeatAck {
    pub job: JobRecord,
    /// False once the job was cancelled: the worker should stop and not complete it.
    pub proceed: bool,
}

/// The fine-tuned skill a worker delivers.
#[derive(Clone, Debug)]
pub struct Completion {
    pub lease_token: String,
    pub weights: Vec<u8>,
    pub metrics: Option<Value>,
    pub curve: Option<String>,
}

fn round(x: f64) -> f64 {
    let scale = 10f64.powi(DEDUPE_DECIMALS);
    let r = (x * scale).round() / scale;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

/// Jobs for the same base skill and the same query up to [`DEDUPE_DECIMALS`] share this key.
pub fn dedupe_key(base: &str, family: &str, env: &[f64], task: &[f64]) -> String {
    let join = |v: &[f64]| {
        v.iter()
            .map(|x| round(*x).to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    format!("{base}|{family}|{}|{}", join(env), join(task))
}

/// The default episode budget of a refine job: 25 % of the family's from-scratch episodes.
pub fn default_episodes(family: Family) -> usize {
    let scratch = match family {
        Family::Flocking => PAPER_EPISODES_FLOCKING,
        Family::Adversarial => PAPER_EPISODES_ADVERSARIAL,
    };
    ((scratch as f64) * REFINE_FRACTION).round() as usize
}

/// A class feature map for a queried point: each value with the schema's tolerance around it
/// (categorical values by their label).
fn class_features(features: &[Feature], values: &[f64]) -> BTreeMap<String, ClassValue> {
    features
        .iter()
        .zip(values)
        .map(|(f, v)| {
            let label = f.categories.as_ref().and_then(|c| {
                c.iter()
                    .find(|(_, code)| **code == *v)
                    .map(|(label, _)| label.clone())
            });
            let value = match label {
                Some(label) => ClassValue::Label(label),
                None => ClassValue::Number(*v),
            };
            (f.name.clone(), value)
        })
        .collect()
}

/// The name of the skill job `id` produces from `base`.
pub fn refined_name(base: &str, id: i64) -> String {
    format!("{base}_r{id}")
}

impl Service {
    /// The query's answer plus, for a refine decision, its job (queued now or reused).
    pub(super) async fn with_job(
        &self,
        schema: &Schema,
        query: &Query,
        result: QueryResult,
    ) -> Result<Answer, ServiceError> {
        if result.decision.kind != DecisionKind::Refine || !self.config.jobs.enqueue_on_refine {
            return Ok(Answer { result, job: None });
        }
        let env = Schema::parse_features(&schema.environment, &query.environment, "environment")?;
        let family = schema.family_index(&query.family)?;
        let task = Schema::parse_features(&schema.families[family].features, &query.task, "task")?;
        let job = self
            .enqueue_refine(&result.decision.base, &query.family, &env, &task)
            .await?;
        Ok(Answer {
            result,
            job: Some(job),
        })
    }

    /// Queues a refine job, or returns the open one for the same base skill and rounded query. A
    /// family the simulator cannot run gets a job that is failed at once with the reason.
    pub async fn enqueue_refine(
        &self,
        base: &str,
        family: &str,
        env: &[f64],
        task: &[f64],
    ) -> Result<JobRecord, ServiceError> {
        let key = dedupe_key(base, family, env, task);
        let runnable = Family::parse(family);
        // The common case — the query was asked before — needs no write lock.
        if runnable.is_ok() {
            if let Some(job) = job_rows::open_by_key(&mut *self.store.read().await?, &key).await? {
                return Ok(job);
            }
        }
        let mut tx = self.store.begin().await?;
        // Checked again under the write lock: another query may have queued it meanwhile.
        let existing = match runnable {
            Ok(_) => job_rows::open_by_key(&mut tx, &key).await?,
            // Asking again will not make it runnable: keep the one failed job.
            Err(_) => job_rows::latest_by_key(&mut tx, &key).await?,
        };
        if let Some(job) = existing {
            return Ok(job);
        }
        let reason = runnable
            .as_ref()
            .err()
            .map(|e| format!("the simulator cannot run this job: {e}"));
        let episodes = match runnable {
            Ok(f) => self
                .config
                .jobs
                .episodes
                .unwrap_or_else(|| default_episodes(f)),
            Err(_) => 1,
        };
        let id = job_rows::insert(
            &mut tx,
            &NewJob {
                base_skill: base,
                family,
                environment: env,
                task,
                dedupe_key: &key,
                episodes,
                failed: reason.as_deref(),
            },
        )
        .await?;
        let job = existing_job(&mut tx, id).await?;
        commit(tx).await?;
        metrics::counter!("skillgraph_jobs_total", "event" => "queued").increment(1);
        tracing::info!(job_id = id, base, family, episodes, "refine job queued");
        Ok(job)
    }

    pub async fn job(&self, id: i64) -> Result<JobRecord, ServiceError> {
        self.expire_leases().await?;
        existing_job(&mut *self.store.read().await?, id).await
    }

    pub async fn jobs(
        &self,
        status: Option<JobStatus>,
        limit: usize,
        offset: usize,
    ) -> Result<(Vec<JobRecord>, usize), ServiceError> {
        self.expire_leases().await?;
        Ok(job_rows::list(&mut *self.store.read().await?, status, limit, offset).await?)
    }

    /// Re-queues (or fails, after too many attempts) jobs whose lease has run out.
    pub async fn expire_leases(&self) -> Result<(), ServiceError> {
        let mut tx = self.store.begin().await?;
        let changed = job_rows::expire_leases(&mut tx, self.config.jobs.max_attempts).await?;
        commit(tx).await?;
        if changed > 0 {
            metrics::counter!("skillgraph_jobs_total", "event" => "lease_expired")
                .increment(changed);
            tracing::info!(jobs = changed, "expired job leases");
        }
        Ok(())
    }

    /// Leases the oldest queued job to `worker`; `None` when the queue is empty.
    pub async fn claim_job(&self, worker: &str) -> Result<Option<Lease>, ServiceError> {
        if worker.is_empty() || worker.len() > 200 {
            return Err(ServiceError::input("worker", "must be 1 to 200 characters"));
        }
        self.expire_leases().await?;
        let lease_token = super::auth::generate_token();
        let mut tx = self.store.begin().await?;
        let job = job_rows::claim(
            &mut tx,
            worker,
            &lease_token,
            self.config.jobs.lease_seconds,
        )
        .await?;
        commit(tx).await?;
        Ok(job.map(|job| {
            metrics::counter!("skillgraph_jobs_total", "event" => "claimed").increment(1);
            tracing::info!(
                job_id = job.id,
                worker,
                attempt = job.attempts,
                "job claimed"
            );
            Lease { job, lease_token }
        }))
    }

    /// The job, if `lease_token` holds its current lease; otherwise why not.
    fn check_lease(job: &JobRecord, lease_token: &str) -> Result<(), ServiceError> {
        if job.lease_token.as_deref() != Some(lease_token) {
            return Err(ServiceError::conflict(
                "lease_token",
                format!(
                    "this lease of job {} is no longer valid (it expired and the job was re-queued or taken over)",
                    job.id
                ),
            ));
        }
        Ok(())
    }

    /// Extends the lease and records progress (an object, e.g. episode, reward, curve so far).
    pub async fn heartbeat(
        &self,
        id: i64,
        lease_token: &str,
        progress: Value,
    ) -> Result<HeartbeatAck, ServiceError> {
        if !progress.is_object() {
            return Err(ServiceError::input("progress", "must be a JSON object"));
        }
        if progress.to_string().len() > MAX_PROGRESS_BYTES {
            return Err(ServiceError::input(
                "progress",
                format!("must be at most {MAX_PROGRESS_BYTES} bytes of JSON"),
            ));
        }
        self.expire_leases().await?;
        let mut tx = self.store.begin().await?;
        let job = existing_job(&mut tx, id).await?;
        Self::check_lease(&job, lease_token)?;
        let proceed = match job.status {
            JobStatus::Running => {
                job_rows::heartbeat(&mut tx, id, self.config.jobs.lease_seconds, &progress).await?;
                true
            }
            JobStatus::Cancelled => false,
            other => {
                return Err(ServiceError::conflict(
                    "id",
                    format!("job {id} is {} already", other.as_str()),
                ))
            }
        };
        let job = existing_job(&mut tx, id).await?;
        commit(tx).await?;
        Ok(HeartbeatAck { job, proceed })
    }

    /// Adds the fine-tuned skill and closes the job, in one transaction. Completing again with
    /// the same lease returns the same result; a lease that was taken over is refused.
    pub async fn complete_job(
        self: &Arc<Self>,
        id: i64,
        completion: Completion,
    ) -> Result<(JobRecord, SkillRecord), ServiceError> {
        let job = self.job(id).await?;
        Self::check_lease(&job, &completion.lease_token)?;
        if job.status == JobStatus::Succeeded {
            let name = job.result_skill.clone().unwrap_or_default();
            let skill = self.skill(&name).await?;
            return Ok((job, skill));
        }
        if job.status != JobStatus::Running {
            return Err(ServiceError::conflict(
                "id",
                format!(
                    "job {id} is {} and cannot be completed",
                    job.status.as_str()
                ),
            ));
        }
        let base = self.skill(&job.base_skill).await?;
        let schema = self.schema().await?;
        let family = schema.family_index(&job.family)?;
        let name = refined_name(&job.base_skill, id);
        let provenance = format!(
            "refine job {id}: {} fine-tuned for {} {:?} in environment {:?} ({} episodes)",
            job.base_skill, job.family, job.task, job.environment, job.episodes
        );
        let upload = SkillUpload {
            name: name.clone(),
            environment: EnvRef::Inline {
                name: None,
                features: class_features(&schema.environment, &job.environment),
            },
            task: TaskRef::Inline {
                name: None,
                family: job.family.clone(),
                features: class_features(&schema.families[family].features, &job.task),
            },
            obs_dim: base.obs_dim,
            act_dim: base.act_dim,
            metrics: completion.metrics,
            provenance: Some(provenance),
            weights: completion.weights,
            curve: completion.curve,
        };
        let info = weights::check(
            &upload.weights,
            upload.obs_dim,
            upload.act_dim,
            self.config.limits.weights_bytes,
        )?;
        let mut tx = self.store.begin().await?;
        let current = existing_job(&mut tx, id).await?;
        // Re-checked inside the write lock: the lease may have moved since the read above.
        Self::check_lease(&current, &completion.lease_token)?;
        if current.status != JobStatus::Running {
            return Err(ServiceError::conflict(
                "id",
                format!(
                    "job {id} is {} and cannot be completed",
                    current.status.as_str()
                ),
            ));
        }
        let skill = self.insert_skill(&mut tx, &upload, &info.sha256).await?;
        job_rows::succeed(&mut tx, id, &name).await?;
        let job = existing_job(&mut tx, id).await?;
        commit(tx).await?;
        metrics::counter!("skillgraph_jobs_total", "event" => "succeeded").increment(1);
        tracing::info!(job_id = id, skill = %name, "refine job completed");
        self.library_changed.notify_one();
        if self.config.jobs.retrain_on_complete {
            let service = Arc::clone(self);
            tokio::spawn(async move { super::training::retrain_until_fresh(&service).await });
        }
        Ok((job, skill))
    }

    /// Records that the worker could not finish the job. Failing again with the same lease is
    /// harmless.
    pub async fn fail_job(
        &self,
        id: i64,
        lease_token: &str,
        reason: &str,
    ) -> Result<JobRecord, ServiceError> {
        let reason = reason.trim();
        if reason.is_empty() || reason.len() > 4096 {
            return Err(ServiceError::input(
                "reason",
                "must be 1 to 4096 characters",
            ));
        }
        let mut tx = self.store.begin().await?;
        let job = existing_job(&mut tx, id).await?;
        Self::check_lease(&job, lease_token)?;
        match job.status {
            JobStatus::Running => {
                job_rows::finish_unsuccessfully(&mut tx, id, JobStatus::Failed, reason).await?;
                metrics::counter!("skillgraph_jobs_total", "event" => "failed").increment(1);
                tracing::warn!(job_id = id, reason, "refine job failed");
            }
            JobStatus::Failed | JobStatus::Cancelled => {}
            other => {
                return Err(ServiceError::conflict(
                    "id",
                    format!("job {id} is {} and cannot fail", other.as_str()),
                ))
            }
        }
        let job = existing_job(&mut tx, id).await?;
        commit(tx).await?;
        Ok(job)
    }

    /// Cancels a queued or running job (its worker learns at the next heartbeat). Cancelling a
    /// cancelled job changes nothing; a finished one cannot be cancelled.
    pub async fn cancel_job(&self, id: i64) -> Result<JobRecord, ServiceError> {
        let mut tx = self.store.begin().await?;
        let job = existing_job(&mut tx, id).await?;
        match job.status {
            JobStatus::Queued | JobStatus::Running => {
                job_rows::finish_unsuccessfully(
                    &mut tx,
                    id,
                    JobStatus::Cancelled,
                    "cancelled by an operator",
                )
                .await?;
                metrics::counter!("skillgraph_jobs_total", "event" => "cancelled").increment(1);
            }
            JobStatus::Cancelled => {}
            other => {
                return Err(ServiceError::conflict(
                    "id",
                    format!("job {id} is {} and cannot be cancelled", other.as_str()),
                ))
            }
        }
        let job = existing_job(&mut tx, id).await?;
        commit(tx).await?;
        Ok(job)
    }

    /// Whether any skill row was produced by job `id` (used by tests and checks).
    pub async fn skills_from_job(&self, id: i64) -> Result<usize, ServiceError> {
        let job = self.job(id).await?;
        let mut conn = self.store.read().await?;
        Ok(
            match skill_rows::get(&mut conn, &refined_name(&job.base_skill, id)).await? {
                Some(_) => 1,
                None => 0,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn queries_equal_up_to_rounding_share_a_key() {
        let a = dedupe_key(
            "floc_4_fixed",
            "flocking",
            &[1.0, 6.0],
            &[1.0, 0.0, 1.0, 3.0],
        );
        let b = dedupe_key(
            "floc_4_fixed",
            "flocking",
            &[1.0, 6.001],
            &[1.0, -0.0001, 0.999, 3.0],
        );
        assert_eq!(a, b);
        assert_eq!(a, "floc_4_fixed|flocking|1,6|1,0,1,3");
        let c = dedupe_key(
            "floc_4_fixed",
            "flocking",
            &[1.0, 6.0],
            &[1.0, 0.0, 1.1, 3.0],
        );
        assert_ne!(a, c);
        let d = dedupe_key(
            "floc_3_fixed",
            "flocking",
            &[1.0, 6.0],
            &[1.0, 0.0, 1.0, 3.0],
        );
        assert_ne!(a, d);
    }

    #[test]
    fn the_default_budget_is_a_quarter_of_the_paper_episodes() {
        assert_eq!(default_episodes(Family::Flocking), 450);
        assert_eq!(default_episodes(Family::Adversarial), 300);
    }

    #[test]
    fn class_features_use_labels_for_categories_and_points_otherwise() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("skills");
        let schema = skillgraph_graph::Library::load(&dir).unwrap().schema;
        let env = class_features(&schema.environment, &[1.0, 6.0]);
        assert_eq!(env["boundary"], ClassValue::Label("fixed".into()));
        assert_eq!(env["length"], ClassValue::Number(6.0));
    }
}
