//! Connecting to a rumbo service: retry with exponential backoff within a deadline, and
//! waiting for a service to report SERVING.

use std::time::Duration;

use tokio::time::Instant;
use tonic::transport::{Channel, Endpoint};
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

/// How hard to try.
#[derive(Debug, Clone)]
pub struct ConnectOptions {
    /// Give up after this long in all (s).
    pub deadline: Duration,
    /// First wait between attempts; doubles up to `max_backoff`.
    pub initial_backoff: Duration,
    /// Longest wait between attempts.
    pub max_backoff: Duration,
    /// Timeout of one TCP connect.
    pub connect_timeout: Duration,
}

impl Default for ConnectOptions {
    fn default() -> Self {
        Self {
            deadline: Duration::from_secs(10),
            initial_backoff: Duration::from_millis(20),
            max_backoff: Duration::from_millis(500),
            connect_timeout: Duration::from_secs(1),
        }
    }
}

/// Errors of [`connect`] and [`wait_serving`].
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    #[error("{address:?} is not a valid address: {reason}")]
    BadAddress { address: String, reason: String },
    #[error("could not reach {address} within {deadline:?} ({attempts} attempts): {last}")]
    Unreachable {
        address: String,
        deadline: Duration,
        attempts: u32,
        last: String,
    },
    #[error("{address} did not report {service:?} SERVING within {deadline:?}: {last}")]
    NotServing {
        address: String,
        service: String,
        deadline: Duration,
        last: String,
    },
}

/// Normalises `host:port` or a URI to an `http://` URI.
pub fn endpoint(address: &str) -> Result<Endpoint, ConnectError> {
    let uri = if address.contains("://") {
        address.to_owned()
    } else {
        format!("http://{address}")
    };
    Endpoint::from_shared(uri).map_err(|e| ConnectError::BadAddress {
        address: address.to_owned(),
        reason: e.to_string(),
    })
}

/// Connects to `address`, retrying with exponential backoff until `options.deadline`.
pub async fn connect(address: &str, options: &ConnectOptions) -> Result<Channel, ConnectError> {
    let endpoint = endpoint(address)?
        .connect_timeout(options.connect_timeout)
        .tcp_nodelay(true);
    let give_up = Instant::now() + options.deadline;
    let mut backoff = options.initial_backoff;
    let mut attempts = 0;
    loop {
        attempts += 1;
        match endpoint.connect().await {
            Ok(channel) => return Ok(channel),
            Err(err) => {
                let now = Instant::now();
                if now + backoff > give_up {
                    return Err(ConnectError::Unreachable {
                        address: address.to_owned(),
                        deadline: options.deadline,
                        attempts,
                        last: error_chain(&err),
                    });
                }
                tracing::debug!(address, attempts, ?backoff, error = %err, "connect failed; retrying");
                tokio::time::sleep(backoff).await;
                backoff = (backoff * 2).min(options.max_backoff);
            }
        }
    }
}

/// Connects to `address` and waits until its health service reports `service` (`""` for
/// the whole server) SERVING, polling with backoff until `options.deadline`.
pub async fn wait_serving(
    address: &str,
    service: &str,
    options: &ConnectOptions,
) -> Result<Channel, ConnectError> {
    let started = Instant::now();
    let channel = connect(address, options).await?;
    let give_up = started + options.deadline;
    let mut health = HealthClient::new(channel.clone());
    let mut backoff = options.initial_backoff;
    loop {
        let mut request = tonic::Request::new(HealthCheckRequest {
            service: service.to_owned(),
        });
        request.set_timeout(options.connect_timeout);
        let last = match health.check(request).await {
            Ok(reply) if reply.get_ref().status == ServingStatus::Serving as i32 => {
                return Ok(channel);
            }
            Ok(reply) => format!("status {:?}", reply.get_ref().status()),
            Err(status) => status.to_string(),
        };
        if Instant::now() + backoff > give_up {
            return Err(ConnectError::NotServing {
                address: address.to_owned(),
                service: service.to_owned(),
                deadline: options.deadline,
                last,
            });
        }
        tokio::time::sleep(backoff).await;
        backoff = (backoff * 2).min(options.max_backoff);
    }
}

fn error_chain(err: &dyn std::error::Error) -> String {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}
