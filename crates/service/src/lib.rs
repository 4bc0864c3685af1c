//! Application logic shared by the HTTP API and the CLI: the skill library, the model registry
//! with atomic activation, background training runs, retrain scheduling and API tokens.

pub mod act;
pub mod admission;
pub mod auth;
mod batching;
pub mod config;
mod error;
pub mod jobs;
pub mod library;
pub mod models;
mod outcome;
mod replicas;
pub mod training;
pub mod weights;

use std::sync::Arc;

use tokio::sync::Notify;

pub use error::ServiceError;

use crate::config::Config;
use models::ModelRegistry;
use skillgraph_store::Store;
use training::{Training, Trigger};

/// The running service: configuration, database, active model and training state.
pub struct Service {
    config: Config,
    store: Store,
    models: ModelRegistry,
    training: Training,
    tokens: auth::TokenCache,
    batcher: batching::QueryBatcher,
    actors: act::ActorCache,
    /// Signalled on every library change; the retrain scheduler listens.
    library_changed: Arc<Notify>,
    /// The outcome atlas, when one was imported (docs/answers.md).
    atlas: arc_swap::ArcSwapOption<skillgraph_marl::atlas::Atlas>,
}

impl Service {
    /// Opens the database, imports the library on first start, loads (or imports) the active model,
    /// bootstraps the operator token and starts the first training run if no model exists.
    pub async fn start(config: Config) -> Result<Arc<Service>, ServiceError> {
        let service = Service::connect(config).await?;
        service.import_library_if_new().await?;
        service.import_atlas_if_none().await?;
        service.load_atlas().await?;
        service.fail_interrupted_runs().await?;
        // Imported first (under the write lock), so a replica starting beside the one that
        // imports loads the imported version instead of training one.
        service.import_model_if_none().await?;
        service.load_active_model().await?;
        service.bootstrap_operator_token().await?;
        tokio::spawn(training::retrain_loop(Arc::downgrade(&service)));
        tokio::spawn(jobs::upkeep_loop(Arc::downgrade(&service)));
        replicas::start(&service);
        if !service.is_ready() {
            match service.start_training(Trigger::Startup, None, true).await {
                // Another replica trains the first model; its activation reaches this one.
                Ok(_) | Err(ServiceError::TrainingInProgress { .. }) => {}
                Err(e) => return Err(e),
            }
        } else if service.is_stale().await? {
            service.library_changed.notify_one();
        }
        Ok(service)
    }

    /// The same database, library and models as [`Service::start`], for a command that works
    /// beside (or instead of) a server: imports the library and the shipped model on first use,
    /// loads the active model, and starts no background work, no training run and no upkeep.
    pub async fn open(config: Config) -> Result<Arc<Service>, ServiceError> {
        let service = Service::connect(config).await?;
        service.import_library_if_new().await?;
        service.import_atlas_if_none().await?;
        service.load_atlas().await?;
        service.import_model_if_none().await?;
        service.load_active_model().await?;
        Ok(service)
    }

    async fn connect(config: Config) -> Result<Arc<Service>, ServiceError> {
        std::fs::create_dir_all(&config.data_dir).map_err(|e| {
            ServiceError::Internal(format!(
                "cannot create data directory {}: {e}",
                config.data_dir.display()
            ))
        })?;
        let store = Store::open_at(&config.database().map_err(ServiceError::Internal)?).await?;
        let batcher = batching::QueryBatcher::start(config.graph.decision.clone());
        Ok(Arc::new(Service {
            config,
            store,
            models: ModelRegistry::default(),
            training: Training::default(),
            tokens: auth::TokenCache::default(),
            batcher,
            actors: act::ActorCache::default(),
            library_changed: Arc::new(Notify::new()),
            atlas: arc_swap::ArcSwapOption::empty(),
        }))
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    pub fn store(&self) -> &Store {
        &self.store
    }

    /// Whether a graph model is active (queries can be answered).
    pub fn is_ready(&self) -> bool {
        self.models.active().is_some()
    }

    /// Marks a run in progress as interrupted and closes the database.
    pub async fn shutdown(&self) {
        if let Some(id) = self.training.live_id() {
            let mut tx = match self.store.begin().await {
                Ok(tx) => tx,
                Err(e) => {
                    return tracing::warn!(error = %e, "cannot record the interrupted training run")
                }
            };
            let outcome = async {
                skillgraph_store::runs::fail(&mut tx, id, training::INTERRUPTED_BY_SHUTDOWN)
                    .await?;
                skillgraph_store::commit(tx).await
            };
            if let Err(e) = outcome.await {
                tracing::warn!(error = %e, run_id = id, "cannot record the interrupted training run");
            }
        }
        self.store.close().await;
    }
}
