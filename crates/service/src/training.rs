//! Training runs off the request path: one run at a time on a blocking thread, live progress and
//! loss curve in memory (persisted after the first iteration, then every second), the new
//! version stored and activated in one transaction; plus the retrain scheduler that follows
//! library changes (off / immediate / debounced).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

use serde_json::Value;
use skillgraph_graph::train::{train, train_warm, warm_start_blocker};
use skillgraph_graph::{
    CurvePoint, GraphError, GraphModel, Library, Losses, TrainProgress, TrainProtocol,
};
use tokio::runtime::Handle;
use tokio::sync::watch;

use super::{Service, ServiceError};
use crate::config::RetrainPolicy;
use skillgraph_store::runs::{NewRun, RunRecord, RunStatus};
use skillgraph_store::{commit, models as model_rows, runs as run_rows};

/// How often a running run's progress is written to the database.
const PROGRESS_PERSIST_INTERVAL: Duration = Duration::from_secs(1);
/// Reason recorded for runs that were running when the server stopped.
pub(super) const INTERRUPTED_BY_SHUTDOWN: &str =
    "interrupted: the server shut down during training";
const INTERRUPTED_BY_RESTART: &str = "interrupted: the server stopped during training";
/// Reason recorded by another replica for a run whose replica died (its training lock was freed).
pub(super) const INTERRUPTED_BY_REPLICA_LOSS: &str =
    "interrupted: the replica running it stopped during training";
/// How often a replica waiting for another replica's run looks again.
const REMOTE_RUN_POLL: Duration = Duration::from_secs(1);

/// Upper bounds on a requested training protocol, so one request cannot occupy the machine for
/// days or exhaust its memory.
const MAX_ITERATIONS: usize = 20_000;
const MAX_STEPS_PER_ITERATION: usize = 100;
const MAX_BATCH: usize = 8_192;
const MAX_SAMPLE_COUNT: usize = 500;
const MAX_WIDTH: usize = 1_024;
const MAX_HIDDEN_LAYERS: usize = 6;

/// Why a run was started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trigger {
    /// No model existed at start.
    Startup,
    /// `POST /v1/graph/train`.
    Manual,
    /// The retrain policy followed a library change.
    LibraryChange,
}

impl Trigger {
    pub fn as_str(self) -> &'static str {
        match self {
            Trigger::Startup => "startup",
            Trigger::Manual => "manual",
            Trigger::LibraryChange => "library_change",
        }
    }
}

/// The state of the run in progress, updated after every iteration.
#[derive(Clone, Debug)]
pub struct LiveRun {
    pub id: i64,
    pub trigger: Trigger,
    pub iteration: usize,
    pub iterations: usize,
    pub losses: Option<Losses>,
    pub curve: Vec<CurvePoint>,
}

/// The one run slot. `running` carries the id of the run in progress for those who wait.
pub struct Training {
    live: Mutex<Option<LiveRun>>,
    starting: tokio::sync::Mutex<()>,
    running: watch::Sender<Option<i64>>,
}

impl Default for Training {
    fn default() -> Self {
        Training {
            live: Mutex::new(None),
            starting: tokio::sync::Mutex::new(()),
            running: watch::Sender::new(None),
        }
    }
}

impl Training {
    pub fn live(&self) -> Option<LiveRun> {
        self.live.lock().expect("training state lock").clone()
    }

    pub fn live_id(&self) -> Option<i64> {
        self.live
            .lock()
            .expect("training state lock")
            .as_ref()
            .map(|r| r.id)
    }

    fn begin(&self, run: LiveRun) {
        let id = run.id;
        *self.live.lock().expect("training state lock") = Some(run);
        self.running.send_replace(Some(id));
        metrics::gauge!("skillgraph_training_in_progress").set(1.0);
    }

    fn record(&self, p: &TrainProgress) {
        if let Some(run) = self.live.lock().expect("training state lock").as_mut() {
            run.iteration = p.iteration;
            run.iterations = p.iterations;
            run.losses = Some(p.losses);
            run.curve.push(CurvePoint {
                iteration: p.iteration,
                losses: p.losses,
            });
        }
    }

    fn end(&self) {
        *self.live.lock().expect("training state lock") = None;
        self.running.send_replace(None);
        metrics::gauge!("skillgraph_training_in_progress").set(0.0);
    }

    /// Resolves once no run is in progress.
    pub async fn idle(&self) {
        let mut rx = self.running.subscribe();
        // The sender lives as long as `self`, so waiting cannot fail.
        let _ = rx.wait_for(Option::is_none).await;
    }
}

fn json<T: serde::Serialize>(value: &T) -> Value {
    serde_json::to_value(value).expect("training values serialise")
}

/// The first key of `overlay` (as a dotted path under `at`) that `base` does not have.
fn unknown_key(base: &Value, overlay: &Value, at: &str) -> Option<String> {
    let (Value::Object(b), Value::Object(o)) = (base, overlay) else {
        return None;
    };
    o.iter().find_map(|(k, v)| match b.get(k) {
        None => Some(format!("{at}.{k}")),
        Some(bv) => unknown_key(bv, v, &format!("{at}.{k}")),
    })
}

fn merge(base: &mut Value, overlay: Value) {
    match (base, overlay) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(bv) if bv.is_object() && v.is_object() => merge(bv, v),
                    _ => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

fn check_limits(cfg: &TrainProtocol) -> Result<(), ServiceError> {
    let bounds = [
        ("config.iterations", cfg.iterations, MAX_ITERATIONS),
        (
            "config.steps_per_iteration",
            cfg.steps_per_iteration,
            MAX_STEPS_PER_ITERATION,
        ),
        ("config.batch", cfg.batch, MAX_BATCH),
        ("config.sample_count", cfg.sample_count, MAX_SAMPLE_COUNT),
        ("config.encoder.dim", cfg.encoder.dim, MAX_WIDTH),
        (
            "config.encoder.hidden",
            cfg.encoder.hidden.len(),
            MAX_HIDDEN_LAYERS,
        ),
    ];
    for (field, value, max) in bounds {
        if value > max {
            return Err(ServiceError::input(field, format!("must be at most {max}")));
        }
    }
    if cfg.encoder.hidden.iter().any(|&w| w > MAX_WIDTH) {
        return Err(ServiceError::input(
            "config.encoder.hidden",
            format!("widths must be at most {MAX_WIDTH}"),
        ));
    }
    Ok(())
}

impl Service {
    /// The configured protocol with a request's overrides (a partial `TrainProtocol` object) applied.
    fn train_config(&self, overrides: Option<Value>) -> Result<TrainProtocol, ServiceError> {
        let mut cfg = json(&self.config.graph.train);
        if let Some(overlay) = overrides {
            if !overlay.is_object() {
                return Err(ServiceError::input(
                    "config",
                    "must be an object of training settings",
                ));
            }
            if let Some(field) = unknown_key(&cfg, &overlay, "config") {
                return Err(ServiceError::input(&field, "unknown training setting"));
            }
            merge(&mut cfg, overlay);
        }
        let cfg: TrainProtocol = serde_json::from_value(cfg)
            .map_err(|e| ServiceError::input("config", e.to_string()))?;
        cfg.validate()
            .map_err(|e| ServiceError::from(e.within("config")))?;
        check_limits(&cfg)?;
        Ok(cfg)
    }

    /// Starts a training run on the current library; fails if one is in progress. Unless `cold`,
    /// the run starts warm from the active model when it can (see [`Self::run_training`]).
    pub async fn start_training(
        self: &Arc<Self>,
        trigger: Trigger,
        overrides: Option<Value>,
        cold: bool,
    ) -> Result<LiveRun, ServiceError> {
        let cfg = self.train_config(overrides)?;
        let _starting = self.training.starting.lock().await;
        if let Some(run_id) = self.training.live_id() {
            return Err(ServiceError::TrainingInProgress { run_id });
        }
        let library = self.library().await?;
        library
            .resolve()
            .map_err(|e| ServiceError::conflict("library", e.to_string()))?;
        // One run at a time across all replicas: the lock is held until the run ends.
        let Some(lock) = self.store.try_training_lock().await? else {
            let (runs, _) = run_rows::list(&mut *self.store.read().await?, 1, 0).await?;
            let run_id = runs
                .first()
                .filter(|r| r.status == RunStatus::Running)
                .map_or(0, |r| r.id);
            return Err(ServiceError::TrainingInProgress { run_id });
        };
        let mut tx = self.store.begin().await?;
        if self.store.is_postgres() {
            // Holding the lock, any run still marked running lost its replica.
            run_rows::fail_unfinished(&mut tx, INTERRUPTED_BY_REPLICA_LOSS).await?;
        }
        let new = NewRun {
            trigger: trigger.as_str(),
            config: &json(&cfg),
            library_fingerprint: &library.fingerprint(),
            skills: library.skills.len(),
            iterations: cfg.iterations,
        };
        let id = run_rows::insert(&mut tx, &new).await?;
        commit(tx).await?;
        let live = LiveRun {
            id,
            trigger,
            iteration: 0,
            iterations: cfg.iterations,
            losses: None,
            curve: Vec::new(),
        };
        self.training.begin(live.clone());
        tracing::info!(
            run_id = id,
            trigger = trigger.as_str(),
            skills = library.skills.len(),
            "training run started"
        );
        let service = Arc::clone(self);
        let runtime = Handle::current();
        let from = if cold { None } else { self.models.active() };
        tokio::task::spawn_blocking(move || {
            service.run_training(&runtime, id, &library, &cfg, from.as_deref());
            drop(lock);
        });
        Ok(live)
    }

    /// The body of a run, on a blocking thread. With a model `from`, the run starts warm from it
    /// (its encoders and the vectors of unchanged skills, `TrainProtocol::warm`) unless the schema
    /// or encoder shape changed; a warm run that misses its bar (`Quality::holds_against` the
    /// model it started from) is followed by a cold one. Each fallback is logged with its reason.
    fn run_training(
        &self,
        runtime: &Handle,
        id: i64,
        library: &Library,
        cfg: &TrainProtocol,
        from: Option<&GraphModel>,
    ) {
        // The first iteration is written at once, later ones at most every interval.
        let mut persisted: Option<Instant> = None;
        let mut report = |p: &TrainProgress| {
            self.training.record(p);
            // After shutdown the run is recorded as interrupted; nothing more to write.
            let due = persisted.is_none_or(|t| t.elapsed() >= PROGRESS_PERSIST_INTERVAL);
            if due && !self.store.is_closed() {
                persisted = Some(Instant::now());
                if let Err(e) = runtime.block_on(self.persist_progress(id)) {
                    tracing::warn!(run_id = id, error = %e, "cannot record training progress");
                }
            }
        };
        let result = catch_unwind(AssertUnwindSafe(|| {
            let blocker = from.and_then(|m| warm_start_blocker(library, cfg, m));
            match (from, blocker) {
                (Some(m), None) => {
                    let warm = train_warm(library, &cfg.warm(), m, &mut report)?;
                    if warm.quality().holds_against(Some(m.quality())) {
                        return Ok(warm);
                    }
                    tracing::info!(
                        run_id = id,
                        from = %m.version(),
                        in_class_selected = warm.quality().in_class_selected,
                        in_class_points = warm.quality().in_class_points,
                        reference = m.quality().reference_fraction(),
                        "the warm start missed the quality bar; training cold"
                    );
                    train(library, cfg, &mut report)
                }
                (Some(m), Some(why)) => {
                    tracing::info!(run_id = id, from = %m.version(), reason = %why, "no warm start; training cold");
                    train(library, cfg, &mut report)
                }
                (None, _) => train(library, cfg, &mut report),
            }
        }))
        .unwrap_or_else(|_| Err(GraphError::Model("training panicked".into())));
        if self.store.is_closed() {
            return self.training.end();
        }
        if let Err(e) = runtime.block_on(self.finish_training(id, result)) {
            tracing::error!(run_id = id, error = %e, "cannot record the end of a training run");
        }
        self.training.end();
    }

    async fn persist_progress(&self, id: i64) -> Result<(), ServiceError> {
        let Some(run) = self.training.live().filter(|r| r.id == id) else {
            return Ok(());
        };
        let mut tx = self.store.begin().await?;
        run_rows::progress(
            &mut tx,
            id,
            run.iteration,
            &json(&run.losses),
            &json(&run.curve),
        )
        .await?;
        Ok(commit(tx).await?)
    }

    async fn finish_training(
        &self,
        id: i64,
        result: Result<GraphModel, GraphError>,
    ) -> Result<(), ServiceError> {
        let model = match result.and_then(|m| m.to_bytes().map(|b| (m, b))) {
            Ok(model) => model,
            Err(e) => {
                tracing::error!(run_id = id, error = %e, "training run failed");
                metrics::counter!("skillgraph_training_runs_total", "status" => RunStatus::Failed.as_str()).increment(1);
                let mut tx = self.store.begin().await?;
                run_rows::fail(&mut tx, id, &e.to_string()).await?;
                return Ok(commit(tx).await?);
            }
        };
        let (model, bytes) = model;
        let meta = model.meta();
        let mut tx = self.store.begin().await?;
        let last = meta.curve.last().map(|c| c.losses);
        run_rows::progress(
            &mut tx,
            id,
            meta.stats.iterations_run,
            &json(&last),
            &json(&meta.curve),
        )
        .await?;
        Self::insert_model(&mut tx, &model, &bytes, Some(id)).await?;
        run_rows::succeed(&mut tx, id, model.version()).await?;
        model_rows::activate(&mut tx, model.version()).await?;
        tracing::info!(
            run_id = id,
            version = %model.version(),
            seconds = meta.stats.seconds,
            iterations = meta.stats.iterations_run,
            all_centres_first = meta.quality.all_centres_first,
            "training run succeeded"
        );
        metrics::counter!("skillgraph_training_runs_total", "status" => RunStatus::Succeeded.as_str()).increment(1);
        self.commit_activation(tx, model).await
    }

    /// Runs left `running` by a process that is gone are recorded as failed.
    pub(super) async fn fail_interrupted_runs(&self) -> Result<(), ServiceError> {
        // On PostgreSQL a run may be going on in another replica: only the holder of the
        // training lock may call the runs marked running interrupted.
        let Some(_lock) = self.store.try_training_lock().await? else {
            return Ok(());
        };
        let mut tx = self.store.begin().await?;
        let n = run_rows::fail_unfinished(&mut tx, INTERRUPTED_BY_RESTART).await?;
        commit(tx).await?;
        if n > 0 {
            tracing::warn!(runs = n, "training runs were interrupted by the last stop");
        }
        Ok(())
    }

    /// A run, with the live iteration, losses and curve while it is in progress.
    pub async fn training_run(&self, id: i64) -> Result<RunRecord, ServiceError> {
        let mut record = run_rows::get(&mut *self.store.read().await?, id)
            .await?
            .ok_or_else(|| ServiceError::not_found("training run", id.to_string()))?;
        if let Some(live) = self
            .training
            .live()
            .filter(|r| r.id == id && record.status == RunStatus::Running)
        {
            record.iteration = live.iteration;
            record.losses = live.losses.map(|l| json(&l));
            record.curve = json(&live.curve);
        }
        Ok(record)
    }

    pub async fn training_runs(
        &self,
        limit: usize,
        offset: usize,
    ) -> Result<(Vec<RunRecord>, usize), ServiceError> {
        let (mut runs, total) =
            run_rows::list(&mut *self.store.read().await?, limit, offset).await?;
        if let Some(live) = self.training.live() {
            for run in runs
                .iter_mut()
                .filter(|r| r.id == live.id && r.status == RunStatus::Running)
            {
                run.iteration = live.iteration;
                run.losses = live.losses.map(|l| json(&l));
                run.curve = json(&live.curve);
            }
        }
        Ok((runs, total))
    }
}

/// Follows library changes with retrains according to `graph.retrain`; ends with the service.
pub(super) async fn retrain_loop(service: Weak<Service>) {
    let Some((changed, policy, debounce)) = service.upgrade().map(|s| {
        let g = &s.config.graph;
        (
            Arc::clone(&s.library_changed),
            g.retrain,
            Duration::from_secs_f64(g.retrain_debounce_seconds),
        )
    }) else {
        return;
    };
    if policy == RetrainPolicy::Off {
        return;
    }
    loop {
        changed.notified().await;
        if policy == RetrainPolicy::Debounced {
            while tokio::time::timeout(debounce, changed.notified())
                .await
                .is_ok()
            {}
        }
        let Some(svc) = service.upgrade() else { return };
        retrain_until_fresh(&svc).await;
    }
}

/// Starts a retrain once no run is in progress, unless the active model already covers the
/// current library.
pub(super) async fn retrain_until_fresh(service: &Arc<Service>) {
    loop {
        service.training.idle().await;
        match service.is_stale().await {
            Ok(false) => return,
            Ok(true) => {}
            Err(e) => {
                return tracing::warn!(error = %e, "cannot check whether the graph is stale");
            }
        }
        match service
            .start_training(Trigger::LibraryChange, None, false)
            .await
        {
            Ok(_) => return,
            Err(ServiceError::TrainingInProgress { .. }) => {
                // Another replica's run: look again once it may have ended.
                if service.training.live_id().is_none() {
                    tokio::time::sleep(REMOTE_RUN_POLL).await;
                }
                continue;
            }
            Err(e) => return tracing::warn!(error = %e, "cannot start a retrain"),
        }
    }
}
