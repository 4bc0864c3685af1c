//! The listening server: binds the configured address, starts the service and serves the app
//! until the shutdown future resolves (in-flight requests finish first).

use std::future::Future;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::sync::Arc;

use axum::Router;
use tokio::net::TcpListener;

use skillgraph_service::config::Config;
use skillgraph_service::{Service, ServiceError};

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

    /// The address clients reach the server at: the bound address, with an unspecified IP
    /// (`0.0.0.0`, `::`) replaced by loopback.
    pub fn local_url(&self) -> String {
        let mut addr = self.local_addr();
        if addr.ip().is_unspecified() {
            addr.set_ip(match addr.ip() {
                IpAddr::V4(_) => IpAddr::V4(Ipv4Addr::LOCALHOST),
                IpAddr::V6(_) => IpAddr::V6(Ipv6Addr::LOCALHOST),
            });
        }
        format!("http://{addr}")
    }

    /// Serves until `shutdown` resolves, waits for `drain` (work started beside the server, such
    /// as embedded workers, finishing), then records an interrupted training run and closes the
    /// database.
    pub async fn run(
        self,
        shutdown: impl Future<Output = ()> + Send + 'static,
        drain: impl Future<Output = ()>,
    ) -> Result<(), ServerError> {
        let app = self.app.into_make_service_with_connect_info::<SocketAddr>();
        axum::serve(self.listener, app)
            .with_graceful_shutdown(shutdown)
            .await?;
        drain.await;
        self.service.shutdown().await;
        Ok(())
    }
}
