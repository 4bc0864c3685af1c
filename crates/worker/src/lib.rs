//! The worker (docs/service.md#refine-jobs-and-workers): a loop that claims a job over HTTP and
//! runs it in the simulator built from the job's target features — a refine job fine-tunes the
//! base skill's actor and critic with local-MADDPG, evaluates the result and completes the job
//! with the new skill; a qualify job evaluates an uploaded skill at its class and reports the
//! figures (docs/service.md#admission) — heartbeating all along so the lease holds, and stopping
//! when the job is cancelled or the lease is lost. The same loop runs as `skillgraph worker`
//! and inside `serve` (embedded workers).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use reqwest::StatusCode;
use serde_json::{json, Value};
use tokio::sync::watch;

use skillgraph_wire::jobs::{
    ClaimResponse, CompletionResult, FailRequest, HeartbeatRequest, JobKindView, JobView,
    QualificationRequest,
};
use skillgraph_wire::{Client, ClientError};

use skillgraph_marl::qualification::qualify;
pub use skillgraph_marl::refine::Admission;
use skillgraph_marl::refine::{fine_tune, RefineSpec};
use skillgraph_marl::MarlError;

/// Attempts of a completion or failure report before the worker gives up on it (the server
/// treats repeated completions with the same lease as one).
const REPORT_ATTEMPTS: usize = 5;
/// Most reward points a heartbeat carries (the curve so far, thinned beyond that).
const MAX_CURVE_POINTS: usize = 2_000;

/// Where and how a worker runs.
#[derive(Clone, Debug)]
pub struct WorkerOptions {
    /// Base URL of the service, e.g. `http://127.0.0.1:8080`.
    pub server: String,
    /// Bearer token with the `worker` (or `operator`) role.
    pub token: Option<String>,
    /// Shown as the lease owner.
    pub name: String,
    /// Wait between claims while the queue is empty.
    pub poll: Duration,
    /// Stop after this many jobs (`None`: run until shut down).
    pub max_jobs: Option<usize>,
    /// Overrides of the fine-tuning run (smaller swarms and episodes for tests and demos).
    pub agents: Option<usize>,
    pub steps: Option<u32>,
    pub eval_episodes: Option<usize>,
    /// Which refined skills are uploaded (default: only one that beats its base at the target).
    pub admit: Admission,
}

impl WorkerOptions {
    pub fn new(server: impl Into<String>, token: Option<String>, name: impl Into<String>) -> Self {
        WorkerOptions {
            server: server.into().trim_end_matches('/').to_string(),
            token,
            name: name.into(),
            poll: Duration::from_secs(2),
            max_jobs: None,
            agents: None,
            steps: None,
            eval_episodes: None,
            admit: Admission::BeatsBase,
        }
    }
}

/// What happened to one claimed job.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum JobOutcome {
    /// Completed; the new skill's name (refine) or the qualified skill's (qualify).
    Completed(String),
    /// Reported as failed with this reason.
    Failed(String),
    /// Stopped: cancelled, or the lease was lost to another worker.
    Abandoned(String),
}

/// Retries a report a few times with a growing pause; a 4xx answer is final.
async fn with_retries<T, F, Fut>(mut report: F) -> Result<T, ClientError>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<T, ClientError>>,
{
    let mut last = None;
    for attempt in 0..REPORT_ATTEMPTS {
        match report().await {
            Ok(v) => return Ok(v),
            Err(e @ ClientError::Status { status, .. }) if status.is_client_error() => {
                return Err(e)
            }
            Err(e) => last = Some(e),
        }
        tokio::time::sleep(Duration::from_millis(200 << attempt)).await;
    }
    Err(last.expect("at least one attempt"))
}

/// Reports `job` as failed with `reason`, retrying.
async fn report_failure(
    client: &Client,
    job: i64,
    lease: &str,
    reason: &str,
) -> Result<(), ClientError> {
    let body = FailRequest {
        lease_token: lease.to_string(),
        reason: reason.to_string(),
    };
    with_retries(|| client.fail(job, &body)).await.map(|_| ())
}

/// Progress shared between the training thread and the heartbeat loop.
#[derive(Default)]
struct Progress {
    episode: usize,
    reward: Option<f64>,
    curve: Vec<f64>,
}

impl Progress {
    fn json(&self, episodes: usize) -> Value {
        let step = self.curve.len().div_ceil(MAX_CURVE_POINTS).max(1);
        let curve: Vec<f64> = self.curve.iter().step_by(step).copied().collect();
        json!({
            "episode": self.episode,
            "episodes": episodes,
            "reward": self.reward,
            "curve": curve,
            "curve_stride": step,
        })
    }
}

/// Runs the blocking `work` while heartbeating job `job` with `progress()` every third of the
/// lease; sets `stop` (which `work` polls) on shutdown or when the job is cancelled or its lease
/// lost. Returns `work`'s result and, if it was stopped, why.
async fn with_heartbeats<T: Send + 'static>(
    client: &Client,
    job: i64,
    lease: &str,
    lease_seconds: f64,
    shutdown: &mut watch::Receiver<bool>,
    stop: &AtomicBool,
    work: tokio::task::JoinHandle<Result<T, MarlError>>,
    progress: impl Fn() -> Value,
) -> (Result<T, MarlError>, Option<String>) {
    tokio::pin!(work);
    // A third of the lease between heartbeats: two can be lost before the lease runs out.
    let every = Duration::from_secs_f64((lease_seconds / 3.0).max(0.05));
    let mut lost = None;
    let result = loop {
        tokio::select! {
            done = &mut work => break done,
            _ = shutdown.changed(), if lost.is_none() => {
                // The lease runs out and the job goes back to the queue for the next worker.
                lost = Some("the worker shut down".to_string());
                stop.store(true, Ordering::Relaxed);
            }
            _ = tokio::time::sleep(every) => {
                let body = HeartbeatRequest {
                    lease_token: lease.to_string(),
                    progress: progress(),
                };
                match client.heartbeat(job, &body).await.map(|ack| ack.proceed) {
                    Ok(true) => {}
                    // 409 or 404: the lease or the job is gone.
                    Ok(false) | Err(ClientError::Status { status: StatusCode::CONFLICT | StatusCode::NOT_FOUND, .. }) => {
                        lost = Some("the job was cancelled or its lease was taken over".to_string());
                        stop.store(true, Ordering::Relaxed);
                    }
                    // The service may be restarting; the lease allows for missed heartbeats.
                    Err(e) => tracing::warn!(job_id = job, error = %e, "heartbeat failed"),
                }
            }
        }
    };
    let result =
        result.unwrap_or_else(|e| Err(MarlError::Config(format!("the job panicked: {e}"))));
    (result, lost)
}

/// The simulator run a job describes, with the worker's overrides.
fn job_spec(job: &JobView, o: &WorkerOptions) -> RefineSpec {
    RefineSpec {
        episodes: Some(job.episodes),
        n_agents: o.agents,
        steps: o.steps,
        eval_episodes: o
            .eval_episodes
            .unwrap_or(skillgraph_marl::evaluate::EVAL_EPISODES),
        ..RefineSpec::new(
            job.environment.clone(),
            job.family.clone(),
            job.task.clone(),
        )
    }
}

/// Runs one claimed job to its end.
async fn run_job(
    client: &Client,
    o: &WorkerOptions,
    claimed: ClaimResponse,
    shutdown: &mut watch::Receiver<bool>,
) -> Result<JobOutcome, ClientError> {
    let base = match client
        .download("the base weights", &claimed.base_weights)
        .await
    {
        Ok(bytes) => bytes,
        Err(e) => {
            let reason = format!(
                "cannot download the skill `{}`: {e}",
                claimed.job.base_skill
            );
            report_failure(client, claimed.job.id, &claimed.lease_token, &reason).await?;
            return Ok(JobOutcome::Failed(reason));
        }
    };
    match claimed.job.kind {
        JobKindView::Refine => run_refine(client, o, claimed, base, shutdown).await,
        JobKindView::Qualify => run_qualify(client, o, claimed, base, shutdown).await,
    }
}

/// Evaluates an uploaded skill at its class and reports the figures; the service judges them.
async fn run_qualify(
    client: &Client,
    o: &WorkerOptions,
    claimed: ClaimResponse,
    weights: Vec<u8>,
    shutdown: &mut watch::Receiver<bool>,
) -> Result<JobOutcome, ClientError> {
    let ClaimResponse {
        job,
        lease_token: lease,
        lease_seconds,
        ..
    } = claimed;
    let spec = job_spec(&job, o);
    let stop = AtomicBool::new(false);
    let work = tokio::task::spawn_blocking(move || qualify(&weights, &spec));
    let progress = || json!({ "stage": "evaluating at the skill's class" });
    let (result, lost) = with_heartbeats(
        client,
        job.id,
        &lease,
        lease_seconds,
        shutdown,
        &stop,
        work,
        progress,
    )
    .await;
    match (result, lost) {
        (_, Some(why)) => Ok(JobOutcome::Abandoned(why)),
        (Ok(q), None) => {
            let body = QualificationRequest {
                lease_token: lease.clone(),
                evaluation: json!(q.evaluation),
                first_seed: q.first_seed,
                episodes: q.episodes,
            };
            match with_retries(|| client.qualification(job.id, &body)).await {
                Ok(done) => Ok(JobOutcome::Completed(done.skill.name)),
                Err(ClientError::Status { status, body, .. }) if status == StatusCode::CONFLICT => {
                    Ok(JobOutcome::Abandoned(format!(
                        "the report was refused: {body}"
                    )))
                }
                Err(e) => Err(e),
            }
        }
        (Err(e), None) => {
            let reason = format!("cannot evaluate the skill: {e}");
            report_failure(client, job.id, &lease, &reason).await?;
            Ok(JobOutcome::Failed(reason))
        }
    }
}

/// Fine-tunes the base skill for the job's target, judges it against its base and completes the
/// job with it (or fails it with the judgement's figures).
async fn run_refine(
    client: &Client,
    o: &WorkerOptions,
    claimed: ClaimResponse,
    base: Vec<u8>,
    shutdown: &mut watch::Receiver<bool>,
) -> Result<JobOutcome, ClientError> {
    let ClaimResponse {
        job,
        lease_token: lease,
        lease_seconds,
        ..
    } = claimed;
    let spec = job_spec(&job, o);
    let progress = Arc::new(Mutex::new(Progress::default()));
    let stop = Arc::new(AtomicBool::new(false));
    let training = {
        let (progress, stop) = (Arc::clone(&progress), Arc::clone(&stop));
        tokio::task::spawn_blocking(move || {
            fine_tune(&base, &spec, |log| {
                let mut p = progress.lock().expect("progress lock");
                p.episode = log.episode;
                p.reward = Some(log.reward);
                p.curve.push(log.reward);
                !stop.load(Ordering::Relaxed)
            })
        })
    };
    let (result, lost) = with_heartbeats(
        client,
        job.id,
        &lease,
        lease_seconds,
        shutdown,
        &stop,
        training,
        || progress.lock().expect("progress lock").json(job.episodes),
    )
    .await;

    match (result, lost) {
        (_, Some(why)) => Ok(JobOutcome::Abandoned(why)),
        (Ok(refined), None) => {
            if let Some(judgement) = &refined.judgement {
                // The last progress report carries the judgement, so the job shows both
                // skills' figures whichever way it ends.
                let mut report = progress.lock().expect("progress lock").json(job.episodes);
                report["judgement"] = json!(judgement);
                let body = HeartbeatRequest {
                    lease_token: lease.clone(),
                    progress: report,
                };
                match with_retries(|| client.heartbeat(job.id, &body))
                    .await
                    .map(|ack| ack.proceed)
                {
                    Ok(true) => {}
                    // Cancelled, or the lease went to another worker, while the judgement ran.
                    Ok(false)
                    | Err(ClientError::Status {
                        status: StatusCode::CONFLICT | StatusCode::NOT_FOUND,
                        ..
                    }) => {
                        return Ok(JobOutcome::Abandoned(
                            "the job was cancelled or its lease was taken over".to_string(),
                        ))
                    }
                    Err(e) => {
                        tracing::warn!(job_id = job.id, error = %e, "the judgement was not reported")
                    }
                }
                if !o.admit.admits(judgement) {
                    let reason = format!(
                        "not admitted: the refined skill does not beat its base `{}` at the target; {}",
                        job.base_skill,
                        judgement.summary()
                    );
                    report_failure(client, job.id, &lease, &reason).await?;
                    return Ok(JobOutcome::Failed(reason));
                }
            }
            let mut metrics = refined.metrics.as_object().cloned().unwrap_or_default();
            metrics.insert("worker".into(), json!(o.name));
            let result = CompletionResult {
                lease_token: lease.clone(),
                metrics: Some(metrics),
            };
            let outcome = with_retries(|| {
                client.complete(job.id, &result, &refined.skill_bytes, &refined.curve_csv)
            })
            .await;
            match outcome {
                Ok(done) => Ok(JobOutcome::Completed(done.skill.name)),
                Err(ClientError::Status { status, body, .. }) if status == StatusCode::CONFLICT => {
                    Ok(JobOutcome::Abandoned(format!(
                        "the completion was refused: {body}"
                    )))
                }
                Err(e) => Err(e),
            }
        }
        (Err(e), None) => {
            let reason = e.to_string();
            report_failure(client, job.id, &lease, &reason).await?;
            Ok(JobOutcome::Failed(reason))
        }
    }
}

/// Claims and runs jobs until `shutdown` turns true (or `max_jobs` are done). Transient
/// service errors are logged and retried after the poll interval.
pub async fn run(
    options: WorkerOptions,
    mut shutdown: watch::Receiver<bool>,
) -> Result<Vec<JobOutcome>, ClientError> {
    let client = Client::new(
        reqwest::Client::new(),
        &options.server,
        options.token.clone(),
    );
    let mut outcomes = Vec::new();
    tracing::info!(worker = %options.name, server = %options.server, "worker started");
    while !*shutdown.borrow() {
        if options.max_jobs.is_some_and(|m| outcomes.len() >= m) {
            break;
        }
        match client.claim(&options.name).await {
            Ok(Some(claimed)) => {
                let id = claimed.job.id;
                tracing::info!(job_id = id, kind = ?claimed.job.kind, skill = %claimed.job.base_skill, "working on a job");
                let outcome = run_job(&client, &options, claimed, &mut shutdown).await;
                match &outcome {
                    Ok(o) => tracing::info!(job_id = id, outcome = ?o, "job done"),
                    Err(e) => tracing::warn!(job_id = id, error = %e, "job not reported"),
                }
                if let Ok(o) = outcome {
                    outcomes.push(o);
                }
                continue;
            }
            Ok(None) => {}
            Err(ClientError::Status { status, body, .. })
                if status == StatusCode::UNAUTHORIZED || status == StatusCode::FORBIDDEN =>
            {
                return Err(ClientError::Status {
                    what: "claim".into(),
                    status,
                    body,
                });
            }
            Err(e) => tracing::warn!(error = %e, "cannot claim a job"),
        }
        tokio::select! {
            _ = tokio::time::sleep(options.poll) => {}
            _ = shutdown.changed() => {}
        }
    }
    Ok(outcomes)
}
