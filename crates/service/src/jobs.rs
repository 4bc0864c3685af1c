//! Refine jobs (docs/service.md#refine-jobs-and-workers): a refine decision enqueues a job for its base skill and the queried
//! features (or reuses the open one for the same query up to rounding); workers claim jobs with a
//! lease, extend it by heartbeat, and complete them with the fine-tuned skill, which joins the
//! library in the same transaction that closes the job. An expired lease puts the job back.

use std::collections::BTreeMap;
use std::sync::{Arc, Weak};
use std::time::Duration;

use serde_json::Value;
use skillgraph_graph::manifest::ClassValue;
use skillgraph_graph::schema::Feature;
use skillgraph_graph::{DecisionKind, Query, QueryResult, Schema};

use super::auth::Caller;
use super::library::{EnvRef, SkillUpload, TaskRef};
use super::{weights, Service, ServiceError};
use crate::config::EnqueuePolicy;
use skillgraph_marl::refine::refine_episodes;
use skillgraph_sim::Family;
use skillgraph_store::jobs::{self as job_rows, JobKind, JobRecord, JobStatus, NewJob};
use skillgraph_store::skills::SkillAdmission;
use skillgraph_store::skills::SkillRecord;
use skillgraph_store::{commit, skills as skill_rows, Conn};

/// Decimal places the queried features are rounded to when looking for an open job to reuse.
pub const DEDUPE_DECIMALS: i32 = 2;
/// Most reward points a heartbeat's progress may carry (the curve so far).
const MAX_PROGRESS_BYTES: usize = 256 << 10;
/// How often the upkeep task prunes finished jobs (leases expire on every tick).
const PRUNE_INTERVAL: Duration = Duration::from_secs(3600);

/// Job `id` as stored, or a not-found error naming it (inside a write transaction).
async fn existing_job(conn: &mut Conn, id: i64) -> Result<JobRecord, ServiceError> {
    job_rows::get(conn, id)
        .await?
        .ok_or_else(|| ServiceError::not_found("job", id.to_string()))
}

/// A query's answer with, for a refine decision, the job that was queued or reused for it, or
/// why there is none.
#[derive(Clone, Debug)]
pub struct Answer {
    pub result: QueryResult,
    pub job: Option<JobRecord>,
    /// For a refine decision: why no job was queued, or what the reused job's skill is waiting for.
    pub job_note: Option<String>,
    /// What the acting skill (or blend) is expected to do here, from the outcome atlas.
    pub expected: Option<skillgraph_marl::atlas::Expected>,
}

/// What a refine decision led to: a job (new, open or finished) and a note for the caller.
#[derive(Clone, Debug)]
pub struct Refinement {
    pub job: Option<JobRecord>,
    pub note: Option<String>,
}

impl Refinement {
    fn job(job: JobRecord) -> Refinement {
        Refinement {
            job: Some(job),
            note: None,
        }
    }

    fn declined(note: impl Into<String>) -> Refinement {
        Refinement {
            job: None,
            note: Some(note.into()),
        }
    }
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

/// Jobs for the same target — family, environment and task up to [`DEDUPE_DECIMALS`] — share
/// this key, whatever their base skill: one target gets one refined skill.
pub fn dedupe_key(family: &str, env: &[f64], task: &[f64]) -> String {
    let join = |v: &[f64]| {
        v.iter()
            .map(|x| round(*x).to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    format!("{family}|{}|{}", join(env), join(task))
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
    /// The query's answer plus, for a refine decision, its job (queued now or reused) or why
    /// there is none.
    pub(super) async fn with_job(
        &self,
        schema: &Schema,
        query: &Query,
        result: QueryResult,
        caller: &Caller,
    ) -> Result<Answer, ServiceError> {
        let expected = self.expected_outcome(schema, query, &result.decision);
        if result.decision.kind != DecisionKind::Refine {
            return Ok(Answer {
                result,
                job: None,
                job_note: None,
                expected,
            });
        }
        let refinement = match (self.config.jobs.enqueue, caller.role) {
            (EnqueuePolicy::Never, _) => {
                Refinement::declined("this server queues no refine jobs (jobs.enqueue = never)")
            }
            (EnqueuePolicy::Authenticated, None) => Refinement::declined(
                "anonymous callers cannot queue refine jobs (jobs.enqueue = authenticated): \
                 send a query, worker or operator token",
            ),
            _ => {
                let env =
                    Schema::parse_features(&schema.environment, &query.environment, "environment")?;
                let family = schema.family_index(&query.family)?;
                let task =
                    Schema::parse_features(&schema.families[family].features, &query.task, "task")?;
                self.enqueue_refine(
                    &result.decision.base,
                    &query.family,
                    &env,
                    &task,
                    &caller.key,
                )
                .await?
            }
        };
        Ok(Answer {
            result,
            job: refinement.job,
            job_note: refinement.note,
            expected,
        })
    }

    /// Whether the active model was trained with `skill`.
    fn active_model_knows(&self, skill: &str) -> bool {
        self.models
            .active()
            .is_some_and(|m| m.meta().skills.iter().any(|s| s.name == skill))
    }

    /// What a succeeded job of this target means for a refine answer: its skill is still waiting
    /// for a model trained with it, or that model is active and does not select it either.
    fn after_success(&self, job: JobRecord) -> Refinement {
        let skill = job.result_skill.clone().unwrap_or_default();
        let note = if self.active_model_knows(&skill) {
            format!(
                "job {} refined `{skill}` for this target and the active model, trained with it, \
                 still does not select it; no further job is queued for this target",
                job.id
            )
        } else {
            format!(
                "job {} has added `{skill}` for this target; the graph is retrained with it \
                 (use the base skill until a model trained with it is active)",
                job.id
            )
        };
        Refinement {
            job: Some(job),
            note: Some(note),
        }
    }

    /// Queues a refine job for a target, or returns the one it has: the open job, or the
    /// succeeded one whose skill is in the library (one refined skill per target). Beyond the
    /// quotas nothing is queued and the note says why. A family the simulator cannot run gets a
    /// job that is failed at once with the reason.
    pub async fn enqueue_refine(
        &self,
        base: &str,
        family: &str,
        env: &[f64],
        task: &[f64],
        requester: &str,
    ) -> Result<Refinement, ServiceError> {
        let jobs = &self.config.jobs;
        let key = dedupe_key(family, env, task);
        let runnable = Family::parse(family);
        // The common case — the target was asked for before — needs no write lock.
        if runnable.is_ok() {
            let mut conn = self.store.read().await?;
            if let Some(job) = job_rows::open_by_key(&mut conn, &key, jobs.max_attempts).await? {
                return Ok(Refinement::job(job));
            }
            if let Some(job) = job_rows::succeeded_by_key(&mut conn, &key).await? {
                return Ok(self.after_success(job));
            }
        }
        let mut tx = self.store.begin().await?;
        self.expire_leases_in(&mut tx).await?;
        // Checked again under the write lock: another query may have queued it meanwhile.
        match runnable {
            Ok(_) => {
                if let Some(job) = job_rows::open_by_key(&mut tx, &key, jobs.max_attempts).await? {
                    return Ok(Refinement::job(job));
                }
                if let Some(job) = job_rows::succeeded_by_key(&mut tx, &key).await? {
                    return Ok(self.after_success(job));
                }
            }
            // Asking again will not make it runnable: keep the one failed job.
            Err(_) => {
                if let Some(job) = job_rows::latest_by_key(&mut tx, &key).await? {
                    return Ok(Refinement::job(job));
                }
            }
        }
        let (open, mine) = job_rows::count_open(&mut tx, requester).await?;
        if open >= jobs.max_open {
            metrics::counter!("skillgraph_jobs_total", "event" => "refused_queue_full")
                .increment(1);
            return Ok(Refinement::declined(format!(
                "the job queue is full ({open} open jobs, jobs.max_open = {}); ask again later",
                jobs.max_open
            )));
        }
        if mine >= jobs.max_open_per_token {
            metrics::counter!("skillgraph_jobs_total", "event" => "refused_quota").increment(1);
            return Ok(Refinement::declined(format!(
                "you have {mine} open jobs (jobs.max_open_per_token = {}); ask again when one has finished",
                jobs.max_open_per_token
            )));
        }
        let reason = runnable
            .as_ref()
            .err()
            .map(|e| format!("the simulator cannot run this job: {e}"));
        let episodes = match runnable {
            Ok(f) => jobs.episodes.unwrap_or_else(|| refine_episodes(f)),
            Err(_) => 1,
        };
        let id = job_rows::insert(
            &mut tx,
            &NewJob {
                kind: JobKind::Refine,
                base_skill: base,
                family,
                environment: env,
                task,
                dedupe_key: &key,
                episodes,
                failed: reason.as_deref(),
                requester,
            },
        )
        .await?;
        let job = existing_job(&mut tx, id).await?;
        commit(tx).await?;
        metrics::counter!("skillgraph_jobs_total", "event" => "queued").increment(1);
        tracing::info!(
            job_id = id,
            base,
            family,
            episodes,
            requester,
            "refine job queued"
        );
        Ok(Refinement::job(job))
    }

    /// Job `id` as it is now (an expired lease reads as re-queued or failed); writes nothing.
    pub async fn job(&self, id: i64) -> Result<JobRecord, ServiceError> {
        job_rows::get_effective(
            &mut *self.store.read().await?,
            id,
            self.config.jobs.max_attempts,
        )
        .await?
        .ok_or_else(|| ServiceError::not_found("job", id.to_string()))
    }

    /// One page of jobs as they are now; writes nothing.
    pub async fn jobs(
        &self,
        status: Option<JobStatus>,
        limit: usize,
        offset: usize,
    ) -> Result<(Vec<JobRecord>, usize), ServiceError> {
        let max_attempts = self.config.jobs.max_attempts;
        Ok(job_rows::list(
            &mut *self.store.read().await?,
            status,
            limit,
            offset,
            max_attempts,
        )
        .await?)
    }

    /// Inside a write transaction: re-queues (or fails, after too many attempts) jobs whose
    /// lease has run out.
    pub(super) async fn expire_leases_in(&self, conn: &mut Conn) -> Result<(), ServiceError> {
        let changed = job_rows::expire_leases(conn, self.config.jobs.max_attempts).await?;
        if changed > 0 {
            metrics::counter!("skillgraph_jobs_total", "event" => "lease_expired")
                .increment(changed);
            tracing::info!(jobs = changed, "expired job leases");
        }
        Ok(())
    }

    /// Re-queues (or fails, after too many attempts) jobs whose lease has run out.
    pub async fn expire_leases(&self) -> Result<(), ServiceError> {
        let mut tx = self.store.begin().await?;
        self.expire_leases_in(&mut tx).await?;
        commit(tx).await?;
        Ok(())
    }

    /// Deletes finished jobs older than `jobs.keep_finished_days` (see
    /// [`job_rows::prune_finished`]); returns how many.
    pub async fn prune_finished_jobs(&self) -> Result<u64, ServiceError> {
        let age = self.config.jobs.keep_finished_days * 86_400.0;
        let mut tx = self.store.begin().await?;
        let pruned = job_rows::prune_finished(&mut tx, age).await?;
        commit(tx).await?;
        if pruned > 0 {
            tracing::info!(jobs = pruned, "pruned finished jobs");
        }
        Ok(pruned)
    }

    /// Leases the oldest queued job to `worker`; `None` when the queue is empty.
    pub async fn claim_job(&self, worker: &str) -> Result<Option<Lease>, ServiceError> {
        if worker.is_empty() || worker.len() > 200 {
            return Err(ServiceError::input("worker", "must be 1 to 200 characters"));
        }
        let lease_token = super::auth::generate_token();
        let mut tx = self.store.begin_claim().await?;
        self.expire_leases_in(&mut tx).await?;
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
    pub(super) fn check_lease(job: &JobRecord, lease_token: &str) -> Result<(), ServiceError> {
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
        let mut tx = self.store.begin().await?;
        self.expire_leases_in(&mut tx).await?;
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
        if job.kind != JobKind::Refine {
            return Err(ServiceError::conflict(
                "id",
                format!(
                    "job {id} is a {} job: report its figures to its qualification",
                    job.kind.as_str()
                ),
            ));
        }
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
            force: false,
        };
        let info = weights::check(
            &upload.weights,
            upload.obs_dim,
            upload.act_dim,
            self.config.limits.weights_bytes,
        )?;
        let mut tx = self.store.begin().await?;
        self.expire_leases_in(&mut tx).await?;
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
        // Judged at its target against its base by the worker (docs/service.md#admission).
        let skill = self
            .insert_skill(
                &mut tx,
                &upload,
                &info.sha256,
                SkillAdmission::Admitted,
                None,
            )
            .await?;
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
        self.expire_leases_in(&mut tx).await?;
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
    fn targets_equal_up_to_rounding_share_a_key() {
        let a = dedupe_key("flocking", &[1.0, 6.0], &[1.0, 0.0, 1.0, 3.0]);
        let b = dedupe_key("flocking", &[1.0, 6.001], &[1.0, -0.0001, 0.999, 3.0]);
        assert_eq!(a, b);
        assert_eq!(a, "flocking|1,6|1,0,1,3");
        let c = dedupe_key("flocking", &[1.0, 6.0], &[1.0, 0.0, 1.1, 3.0]);
        assert_ne!(a, c);
        let d = dedupe_key("adversarial", &[1.0, 6.0], &[1.0, 0.0, 1.0, 3.0]);
        assert_ne!(a, d);
    }

    #[test]
    fn class_features_use_labels_for_categories_and_points_otherwise() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills");
        let schema = skillgraph_graph::Library::load(&dir).unwrap().schema;
        let env = class_features(&schema.environment, &[1.0, 6.0]);
        assert_eq!(env["boundary"], ClassValue::Label("fixed".into()));
        assert_eq!(env["length"], ClassValue::Number(6.0));
    }
}

/// Expires leases every `lease_seconds / 4` (so a dead worker's job is claimable soon after its
/// lease ends even when no worker asks) and prunes finished jobs hourly, until the service is gone.
pub(super) async fn upkeep_loop(service: Weak<Service>) {
    let Some(lease) = service.upgrade().map(|s| s.config.jobs.lease_seconds) else {
        return;
    };
    let mut tick = tokio::time::interval(Duration::from_secs_f64((lease / 4.0).clamp(0.25, 30.0)));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut last_prune: Option<std::time::Instant> = None;
    loop {
        tick.tick().await;
        let Some(service) = service.upgrade() else {
            return;
        };
        if service.store.is_closed() {
            return;
        }
        if let Err(e) = service.expire_leases().await {
            tracing::warn!(error = %e, "cannot expire job leases");
        }
        if last_prune.is_none_or(|t| t.elapsed() >= PRUNE_INTERVAL) {
            last_prune = Some(std::time::Instant::now());
            if let Err(e) = service.prune_finished_jobs().await {
                tracing::warn!(error = %e, "cannot prune finished jobs");
            }
        }
    }
}
