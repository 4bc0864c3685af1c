//! The model registry: immutable graph model versions in the store and the active one in memory
//! behind an `ArcSwap`, so queries never wait for training or activation. Queries live here too.

use std::sync::Arc;

use arc_swap::ArcSwapOption;
use serde_json::json;
use skillgraph_graph::{DecisionKind, GraphModel, Query};
use tokio::sync::Mutex;

use super::auth::Caller;
use super::jobs::Answer;
use super::{Service, ServiceError};
use skillgraph_store::models::{ModelRecord, NewModel};
use skillgraph_store::{models as model_rows, Conn};

/// The active model, swapped atomically. `activation` orders concurrent activations so the
/// database row and the in-memory model always name the same version.
#[derive(Default)]
pub struct ModelRegistry {
    active: ArcSwapOption<GraphModel>,
    pub(super) activation: Mutex<()>,
}

impl ModelRegistry {
    pub fn active(&self) -> Option<Arc<GraphModel>> {
        self.active.load_full()
    }

    pub(super) fn swap(&self, model: Arc<GraphModel>) {
        self.active.store(Some(model));
    }
}

/// What the API shows of a model's metadata (not its tensors or library snapshot).
fn summary(model: &GraphModel) -> serde_json::Value {
    let meta = model.meta();
    json!({
        "config": meta.config,
        "stats": meta.stats,
        "quality": meta.quality,
        "skills": meta.skills.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
    })
}

fn kind_label(kind: DecisionKind) -> &'static str {
    match kind {
        DecisionKind::Select => "select",
        DecisionKind::Blend => "blend",
        DecisionKind::Refine => "refine",
    }
}

/// The graph's state as `GET /v1/graph` reports it.
#[derive(Clone, Debug)]
pub struct GraphStatus {
    pub active: Option<ModelRecord>,
    pub library_fingerprint: String,
    pub active_skills: usize,
    pub training: Option<super::training::LiveRun>,
}

impl GraphStatus {
    /// The active model was trained on another library than the current one.
    pub fn stale(&self) -> bool {
        self.active
            .as_ref()
            .is_some_and(|m| m.library_fingerprint != self.library_fingerprint)
    }
}

impl Service {
    /// Inserts a model version inside `conn`'s transaction.
    pub(super) async fn insert_model(
        conn: &mut Conn,
        model: &GraphModel,
        bytes: &[u8],
        run_id: Option<i64>,
    ) -> Result<(), ServiceError> {
        let summary = summary(model);
        let new = NewModel {
            version: model.version(),
            library_fingerprint: &model.meta().library_fingerprint,
            skills: model.n_skills(),
            summary: &summary,
            run_id,
            bytes,
        };
        model_rows::insert(&mut *conn, &new).await?;
        Ok(())
    }

    /// Deletes old versions (`graph.keep_versions`) in `tx`, swaps the model in and commits `tx`
    /// (which must have activated `model` already); a failed commit swaps the previous model back.
    pub(super) async fn commit_activation(
        &self,
        mut tx: skillgraph_store::Tx,
        model: GraphModel,
    ) -> Result<(), ServiceError> {
        let _order = self.models.activation.lock().await;
        let pruned = model_rows::prune(&mut tx, self.config.graph.keep_versions).await?;
        // The model answers queries before the transaction commits: once the commit is visible
        // (a run read as succeeded, a version read as active), every query sees the model. Were
        // the swap after the commit, a client could read the run as succeeded and still be
        // answered by the old model. A commit that fails puts the previous model back.
        let version = model.version().to_string();
        let previous = self.models.active.swap(Some(Arc::new(model)));
        if let Err(e) = skillgraph_store::commit(tx).await {
            self.models.active.store(previous);
            return Err(e.into());
        }
        if pruned > 0 {
            tracing::info!(versions = pruned, "deleted old graph model versions");
        }
        tracing::info!(%version, "graph model activated");
        Ok(())
    }

    /// Loads the version the database names active into memory.
    pub(super) async fn load_active_model(&self) -> Result<(), ServiceError> {
        let mut conn = self.store.read().await?;
        let Some(version) = model_rows::active_version(&mut conn).await? else {
            return Ok(());
        };
        let bytes = model_rows::bytes(&mut conn, &version)
            .await?
            .ok_or_else(|| ServiceError::Internal(format!("active model {version} is missing")))?;
        let model = GraphModel::from_bytes(&bytes).map_err(ServiceError::Graph)?;
        tracing::info!(%version, "loaded the active graph model");
        self.models.swap(Arc::new(model));
        Ok(())
    }

    /// On a database without models, imports `graph.import_model` (checked against the library),
    /// or else the library's shipped model (`<library_dir>/graph.safetensors`) when it was
    /// trained on exactly the imported library; a shipped model of another library is skipped
    /// with a warning (the first training run follows).
    pub(super) async fn import_model_if_none(&self) -> Result<(), ServiceError> {
        let configured = self.config.graph.import_model.clone();
        let shipped = self
            .config
            .library_dir
            .join(skillgraph_graph::model::SHIPPED_MODEL_FILE);
        let path = match &configured {
            Some(path) => path.clone(),
            None if shipped.is_file() => shipped,
            None => return Ok(()),
        };
        let mut tx = self.store.begin().await?;
        if model_rows::count(&mut tx).await? > 0 {
            return Ok(());
        }
        let library = skillgraph_store::catalog::snapshot(&mut tx)
            .await?
            .ok_or_else(|| ServiceError::Internal("no library".into()))?;
        let model = match GraphModel::load(&path, &library) {
            Ok(model) => model,
            Err(e) if configured.is_none() => {
                tracing::warn!(path = %path.display(), error = %e, "shipped graph model not used");
                return Ok(());
            }
            Err(e) => {
                return Err(ServiceError::Internal(format!(
                    "cannot import graph model {}: {e}",
                    path.display()
                )))
            }
        };
        let bytes = model.to_bytes().map_err(ServiceError::Graph)?;
        Self::insert_model(&mut tx, &model, &bytes, None).await?;
        model_rows::activate(&mut tx, model.version()).await?;
        tracing::info!(path = %path.display(), version = %model.version(), "imported graph model");
        self.commit_activation(tx, model).await
    }

    /// Makes a stored version the active one.
    pub async fn activate(&self, version: &str) -> Result<ModelRecord, ServiceError> {
        let mut tx = self.store.begin().await?;
        let bytes = model_rows::bytes(&mut tx, version)
            .await?
            .ok_or_else(|| ServiceError::not_found("model version", version))?;
        let model = GraphModel::from_bytes(&bytes).map_err(ServiceError::Graph)?;
        model_rows::activate(&mut tx, version).await?;
        self.commit_activation(tx, model).await?;
        self.model_version(version).await
    }

    pub async fn model_version(&self, version: &str) -> Result<ModelRecord, ServiceError> {
        model_rows::get(&mut *self.store.read().await?, version)
            .await?
            .ok_or_else(|| ServiceError::not_found("model version", version))
    }

    pub async fn model_versions(
        &self,
        limit: usize,
        offset: usize,
    ) -> Result<(Vec<ModelRecord>, usize), ServiceError> {
        Ok(model_rows::list(&mut *self.store.read().await?, limit, offset).await?)
    }

    /// Whether the active model was trained on another library than the current one.
    pub(super) async fn is_stale(&self) -> Result<bool, ServiceError> {
        let fingerprint = self.library().await?.fingerprint();
        Ok(self
            .models
            .active()
            .is_some_and(|m| m.meta().library_fingerprint != fingerprint))
    }

    pub async fn graph_status(&self) -> Result<GraphStatus, ServiceError> {
        let library = self.library().await?;
        let active = match self.models.active() {
            Some(m) => Some(self.model_version(m.version()).await?),
            None => None,
        };
        Ok(GraphStatus {
            active,
            library_fingerprint: library.fingerprint(),
            active_skills: library.skills.len(),
            training: self.training.live(),
        })
    }

    fn ready_model(&self) -> Result<Arc<GraphModel>, ServiceError> {
        self.models.active().ok_or_else(|| {
            ServiceError::NotReady(match self.training.live() {
                Some(run) => format!(
                    "the first graph model is being trained (run {}, iteration {} of {})",
                    run.id, run.iteration, run.iterations
                ),
                None => "no graph model is active: training failed; see GET /v1/graph/runs".into(),
            })
        })
    }

    /// The model that answers queries, if one is active.
    pub fn active_model(&self) -> Option<Arc<GraphModel>> {
        self.models.active()
    }

    /// Stores a model trained outside a training run (the command line's `graph train`) and
    /// makes it the active version, in one transaction. A model trained on another library than
    /// the stored one is refused; a version already stored is activated again.
    pub async fn add_model(&self, model: GraphModel) -> Result<(), ServiceError> {
        let mut tx = self.store.begin().await?;
        let library = skillgraph_store::catalog::snapshot(&mut tx)
            .await?
            .ok_or_else(|| ServiceError::Internal("the library was never imported".into()))?;
        if model.meta().library_fingerprint != library.fingerprint() {
            return Err(ServiceError::conflict(
                "model",
                format!(
                    "model {} was trained on library {}, the stored library is {}",
                    model.version(),
                    model.meta().library_fingerprint,
                    library.fingerprint()
                ),
            ));
        }
        if model_rows::get(&mut tx, model.version()).await?.is_none() {
            let bytes = model.to_bytes().map_err(ServiceError::Graph)?;
            Self::insert_model(&mut tx, &model, &bytes, None).await?;
        }
        model_rows::activate(&mut tx, model.version()).await?;
        self.commit_activation(tx, model).await
    }

    /// The version that answers queries.
    pub fn active_version(&self) -> Result<String, ServiceError> {
        Ok(self.ready_model()?.version().to_string())
    }

    /// Answers one query with the active model (batched with concurrent queries).
    pub async fn query(&self, query: Query, caller: &Caller) -> Result<Answer, ServiceError> {
        let model = self.ready_model()?;
        let result = self
            .batcher
            .query(Arc::clone(&model), query.clone())
            .await?;
        metrics::counter!("skillgraph_query_decisions_total", "kind" => kind_label(result.decision.kind))
            .increment(1);
        self.with_job(model.schema(), &query, result, caller).await
    }

    /// Answers a batch with one model; the first invalid query fails the batch, naming
    /// `queries[i].<field>`.
    pub async fn query_batch(
        &self,
        queries: Vec<Query>,
        caller: &Caller,
    ) -> Result<Vec<Answer>, ServiceError> {
        let model = self.ready_model()?;
        let defaults = self.config.graph.decision.clone();
        let (answers, queries, model) = tokio::task::spawn_blocking(move || {
            (model.query_batch(&queries, &defaults), queries, model)
        })
        .await
        .map_err(|e| ServiceError::Internal(format!("batch query task failed: {e}")))?;
        let results = answers
            .into_iter()
            .enumerate()
            .map(|(i, r)| r.map_err(|e| e.within(&format!("queries[{i}]"))))
            .collect::<Result<Vec<_>, _>>()?;
        let mut out = Vec::with_capacity(results.len());
        for (r, q) in results.into_iter().zip(&queries) {
            metrics::counter!("skillgraph_query_decisions_total", "kind" => kind_label(r.decision.kind)).increment(1);
            out.push(self.with_job(model.schema(), q, r, caller).await?);
        }
        Ok(out)
    }
}
