//! The listening server: binds the configured address, starts the service and serves the app
//! until the shutdown future resolves (in-flight requests finish first).

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;

use axum::Router;
use tokio::net::TcpListener;

use crate::config::Config;
use crate::service::{Service, ServiceError};

#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error("server failed: {0}")]
    Io(#[from] std::io::Error),
}

/// A bound, started server (port 0 in the config picks a free port; see [`Server::local_addr`]).
pub struct Server {
    listener: TcpListener,
    app: Router,
    service: Arc<Service>,
}

impl Server {
    pub async fn build(config: Config) -> Result<Server, ServerError> {
        let addr = config.listen;
        let listener = TcpListener::bind(addr)
            .await
            .map_err(|source| ServerError::Bind { addr, source })?;
        let service = Service::start(config).await?;
        let app = super::app(Arc::clone(&service));
        Ok(Server {
            listener,
            app,
            service,
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.listener
            .local_addr()
            .expect("a bound listener has an address")
    }

    pub fn service(&self) -> &Arc<Service> {
        &self.service
    }

    /// Serves until `shutdown` resolves, then records an interrupted training run and closes the
    /// database.
    pub async fn run(
        self,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> Result<(), ServerError> {
        axum::serve(self.listener, self.app)
            .with_graceful_shutdown(shutdown)
            .await?;
        self.service.shutdown().await;
        Ok(())
    }
}
