//! Serving a set of gRPC services with health, reflection, the global layer and a
//! graceful shutdown.

use std::convert::Infallible;
use std::future::Future;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio_stream::wrappers::TcpListenerStream;
use tonic::body::Body;
use tonic::server::NamedService;
use tonic::service::Routes;
use tonic_health::ServingStatus;
use tower::Service;

use crate::config::{ConfigError, ServerConfig};
use crate::layer::RpcLayer;
use crate::shutdown::Shutdown;

/// The gRPC services one server offers, besides health and reflection.
#[derive(Default)]
pub struct ServiceSet {
    routes: Routes,
    names: Vec<&'static str>,
    /// Health entries that follow a part of the service (`true`: SERVING).
    components: Vec<(String, tokio::sync::watch::Receiver<bool>)>,
}

impl ServiceSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a generated service server (e.g. `PlannerServiceServer::new(handler)`).
    #[allow(clippy::should_implement_trait)]
    pub fn add<S>(mut self, service: S) -> Self
    where
        S: Service<http::Request<Body>, Response = http::Response<Body>, Error = Infallible>
            + NamedService
            + Clone
            + Send
            + Sync
            + 'static,
        S::Future: Send + 'static,
    {
        self.names.push(S::NAME);
        self.routes = self.routes.add_service(service);
        self
    }

    /// Fully qualified names of the services added.
    pub fn names(&self) -> &[&'static str] {
        &self.names
    }

    /// A health entry `name` (e.g. `rumbo.planner.v1.PlannerService/store`) that reports
    /// SERVING while `up` holds `true` and NOT_SERVING while it holds `false`, for a part
    /// the service can run without (the server's own entry `""` is not affected); it
    /// turns NOT_SERVING with the rest when the server drains.
    pub fn component(
        mut self,
        name: impl Into<String>,
        up: tokio::sync::watch::Receiver<bool>,
    ) -> Self {
        self.components.push((name.into(), up));
        self
    }
}

fn serving(up: bool) -> ServingStatus {
    if up {
        ServingStatus::Serving
    } else {
        ServingStatus::NotServing
    }
}

/// Errors of [`serve`].
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The reflection service could not be built from the descriptor set.
    #[error("reflection: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
    /// The server failed to bind or serve.
    #[error("transport: {0}")]
    Transport(#[from] tonic::transport::Error),
    /// The TLS files could not be read or used (they are checked when the configuration
    /// is loaded, so this means they changed since).
    #[error("invalid configuration: {0}")]
    Config(#[from] ConfigError),
}

/// The accepted connections of `listener`, with Nagle's algorithm off: streamed replies
/// (robot states, feedback) go out at once instead of waiting for the peer's delayed ACK
/// (up to 40 ms on Linux).
fn incoming(
    listener: TcpListener,
) -> impl tokio_stream::Stream<Item = std::io::Result<tokio::net::TcpStream>> {
    use tokio_stream::StreamExt;
    TcpListenerStream::new(listener).map(|stream| {
        if let Ok(stream) = &stream {
            let _ = stream.set_nodelay(true);
        }
        stream
    })
}

/// Serves `services` on `listener` until `stop` completes, then drains.
///
/// Health (`grpc.health.v1.Health`) reports SERVING for each service and for the server
/// as a whole (`""`) from the start; when `stop` completes it reports NOT_SERVING,
/// `shutdown` fires (ending open streams through [`RpcLayer`]), the listener closes, and
/// open connections get `config.drain_timeout` to finish. Reflection v1 and v1alpha list
/// every service of [`rumbo_proto::FILE_DESCRIPTOR_SET`] plus health.
///
/// With `config.tls_cert` and `tls_key` every connection is TLS (health and reflection
/// too), and with `tls_client_ca` clients must present a certificate signed by that CA
/// ([`ServerConfig::tls`]).
pub async fn serve(
    listener: TcpListener,
    stop: impl Future<Output = ()> + Send,
    shutdown: Shutdown,
    config: &ServerConfig,
    services: ServiceSet,
) -> Result<(), ServeError> {
    let (reporter, health) = tonic_health::server::health_reporter();
    let reflection_v1 = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(rumbo_proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    let reflection_v1alpha = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(rumbo_proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1alpha()?;

    let mut names: Vec<String> = services.names.iter().map(|n| (*n).to_owned()).collect();
    let routes = services
        .routes
        .add_service(health)
        .add_service(reflection_v1)
        .add_service(reflection_v1alpha);
    for name in &names {
        reporter
            .set_service_status(name, ServingStatus::Serving)
            .await;
    }
    reporter
        .set_service_status("", ServingStatus::Serving)
        .await;
    let mut followers = tokio::task::JoinSet::new();
    for (name, mut up) in services.components {
        names.push(name.clone());
        let reporter = reporter.clone();
        let status = serving(*up.borrow_and_update());
        reporter.set_service_status(&name, status).await;
        followers.spawn(async move {
            while up.changed().await.is_ok() {
                let status = serving(*up.borrow_and_update());
                reporter.set_service_status(&name, status).await;
            }
        });
    }

    let max_deadline =
        (config.max_deadline > 0.0).then(|| Duration::from_secs_f64(config.max_deadline));
    let layer = RpcLayer::new(
        config.max_concurrent_requests,
        max_deadline,
        shutdown.clone(),
    );
    let drain = Duration::from_secs_f64(config.drain_timeout);

    let draining = {
        let shutdown = shutdown.clone();
        let reporter = reporter.clone();
        let names = names.clone();
        async move {
            stop.await;
            tracing::info!("draining");
            followers.abort_all();
            for name in &names {
                reporter
                    .set_service_status(name, ServingStatus::NotServing)
                    .await;
            }
            reporter
                .set_service_status("", ServingStatus::NotServing)
                .await;
            shutdown.trigger();
        }
    };
    let mut builder = tonic::transport::Server::builder();
    if let Some(tls) = config.tls()? {
        builder = builder.tls_config(tls)?;
    }
    let server = builder
        .layer(layer)
        .add_routes(routes)
        .serve_with_incoming_shutdown(incoming(listener), draining);
    tokio::pin!(server);
    tokio::select! {
        result = &mut server => result?,
        _ = async { shutdown.wait().await; tokio::time::sleep(drain).await } => {
            tracing::warn!(?drain, "connections still open after the drain timeout; closing them");
        }
    }
    tracing::info!("stopped");
    Ok(())
}
