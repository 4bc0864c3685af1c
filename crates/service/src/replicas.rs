//! Replicas on one PostgreSQL. Each `serve` process answers queries from its in-memory active
//! model; the database says which version is active. An activation anywhere commits the
//! `active_model` row with a NOTIFY on [`ACTIVATION_CHANNEL`]; every replica LISTENs and loads
//! the version at once, and also re-reads the row every [`POLL_INTERVAL`], so a replica whose
//! listening connection was lost (notifications are not queued for it) still switches within that
//! interval. The same tick looks for training runs left `running` by a replica that died: the
//! training lock (a session advisory lock) is free then, so the run is marked interrupted and,
//! unless `graph.retrain` is off, the retrain runs again here.
//!
//! On SQLite (one process) none of this runs.

use std::sync::{Arc, Weak};
use std::time::Duration;

use skillgraph_graph::GraphModel;
use sqlx::postgres::PgListener;

use super::training::{self, INTERRUPTED_BY_REPLICA_LOSS};
use super::{Service, ServiceError};
use crate::config::RetrainPolicy;
use skillgraph_store::postgres::ACTIVATION_CHANNEL;
use skillgraph_store::{commit, models as model_rows, runs as run_rows};

/// How often a replica re-reads the active version (the fallback of notifications).
pub const POLL_INTERVAL: Duration = Duration::from_secs(1);
/// How often a replica looks for a run whose replica died.
const ORPHAN_CHECK_INTERVAL: Duration = Duration::from_secs(3);
/// Wait before listening again after the listener failed.
const RELISTEN_DELAY: Duration = Duration::from_secs(1);

/// Starts the listener and the poller of a replica on PostgreSQL (nothing on SQLite).
pub(super) fn start(service: &Arc<Service>) {
    if !service.store.is_postgres() {
        return;
    }
    tokio::spawn(listen(Arc::downgrade(service)));
    tokio::spawn(poll(Arc::downgrade(service)));
}

async fn listen(service: Weak<Service>) {
    loop {
        let Some(pool) = service
            .upgrade()
            .and_then(|s| s.store.pg_pool().map(|(p, _)| p.clone()))
        else {
            return;
        };
        if pool.is_closed() {
            return;
        }
        let listener = async {
            let mut l = PgListener::connect_with(&pool).await?;
            l.listen(ACTIVATION_CHANNEL).await?;
            Ok::<_, sqlx::Error>(l)
        };
        let mut listener = match listener.await {
            Ok(l) => l,
            Err(e) => {
                tracing::warn!(error = %e, "cannot listen for activations; polling meanwhile");
                tokio::time::sleep(RELISTEN_DELAY).await;
                continue;
            }
        };
        drop(pool);
        loop {
            let next = listener.try_recv().await;
            let Some(svc) = service.upgrade() else { return };
            match next {
                Ok(Some(n)) => {
                    tracing::debug!(version = n.payload(), "activation notified");
                }
                // The connection was lost (and is re-made by the next call): a notification
                // may have been missed, so look at the row now.
                Ok(None) => tracing::warn!("the activation listener lost its connection"),
                Err(e) => {
                    if svc.store.is_closed() {
                        return;
                    }
                    tracing::warn!(error = %e, "the activation listener failed");
                    break;
                }
            }
            if let Err(e) = svc.follow_activation().await {
                tracing::warn!(error = %e, "cannot follow an activation");
            }
        }
        tokio::time::sleep(RELISTEN_DELAY).await;
    }
}

async fn poll(service: Weak<Service>) {
    let mut tick = tokio::time::interval(POLL_INTERVAL);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut since_orphan_check = Duration::ZERO;
    loop {
        tick.tick().await;
        let Some(svc) = service.upgrade() else { return };
        if svc.store.is_closed() {
            return;
        }
        if let Err(e) = svc.follow_activation().await {
            tracing::warn!(error = %e, "cannot read the active version");
        }
        since_orphan_check += POLL_INTERVAL;
        if since_orphan_check >= ORPHAN_CHECK_INTERVAL {
            since_orphan_check = Duration::ZERO;
            match svc.recover_orphaned_run().await {
                Ok(true) if svc.config.graph.retrain != RetrainPolicy::Off => {
                    let svc = Arc::clone(&svc);
                    tokio::spawn(async move { training::retrain_until_fresh(&svc).await });
                }
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "cannot check for interrupted runs"),
            }
        }
    }
}

impl Service {
    /// Loads the version the database names active, when it is not the one in memory.
    pub(super) async fn follow_activation(&self) -> Result<(), ServiceError> {
        let _order = self.models.activation.lock().await;
        let mut conn = self.store.read().await?;
        let Some(version) = model_rows::active_version(&mut conn).await? else {
            return Ok(());
        };
        if self.models.active().is_some_and(|m| m.version() == version) {
            return Ok(());
        }
        let bytes = model_rows::bytes(&mut conn, &version)
            .await?
            .ok_or_else(|| ServiceError::Internal(format!("active model {version} is missing")))?;
        drop(conn);
        let model = tokio::task::spawn_blocking(move || GraphModel::from_bytes(&bytes))
            .await
            .map_err(|e| ServiceError::Internal(format!("model load task failed: {e}")))?
            .map_err(ServiceError::Graph)?;
        tracing::info!(%version, "switched to the version activated by another replica");
        self.models.swap(Arc::new(model));
        Ok(())
    }

    /// Marks runs left `running` by a replica that no longer holds the training lock as
    /// interrupted; `true` when there were any.
    async fn recover_orphaned_run(&self) -> Result<bool, ServiceError> {
        if self.training.live_id().is_some() {
            return Ok(false);
        }
        let (runs, _) = run_rows::list(&mut *self.store.read().await?, 1, 0).await?;
        if !runs
            .first()
            .is_some_and(|r| r.status == skillgraph_store::runs::RunStatus::Running)
        {
            return Ok(false);
        }
        // Held by a live replica: its run is going on.
        let Some(_lock) = self.store.try_training_lock().await? else {
            return Ok(false);
        };
        let mut tx = self.store.begin().await?;
        let n = run_rows::fail_unfinished(&mut tx, INTERRUPTED_BY_REPLICA_LOSS).await?;
        commit(tx).await?;
        if n > 0 {
            tracing::warn!(
                runs = n,
                "a training run lost its replica; marked interrupted"
            );
        }
        Ok(n > 0)
    }
}
