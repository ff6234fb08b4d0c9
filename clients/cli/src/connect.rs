//! Reaching a service from the command line, with errors a newcomer can act on.

use std::time::Duration;

use anyhow::Context;
use rumbo_kit::client::{ConnectOptions, connect};
use tonic::transport::Channel;

/// Connects to the `service` (`"planner"`, `"gateway"`) at `address` within `timeout`
/// seconds, or says that none answers and how to start one.
pub(crate) async fn channel(
    service: &str,
    flag: &str,
    address: &str,
    timeout: f64,
) -> anyhow::Result<Channel> {
    anyhow::ensure!(
        timeout.is_finite() && timeout > 0.0,
        "--timeout {timeout}: must be > 0"
    );
    let options = ConnectOptions {
        deadline: Duration::from_secs_f64(timeout),
        connect_timeout: Duration::from_secs_f64(timeout.min(1.0)),
        ..Default::default()
    };
    connect(address, &options).await.with_context(|| {
        format!(
            "no {service} answers at {address}: start the stack with `rumbo up` (or `rumbo-{service}`), \
             or point {flag} at a running one"
        )
    })
}

/// A gRPC status as one line: `<service>: <CODE>: <message>`.
pub(crate) fn status(service: &str, status: tonic::Status) -> anyhow::Error {
    let status = rumbo_kit::client::connection_lost(status);
    anyhow::anyhow!("{service} said {:?}: {}", status.code(), status.message())
}

/// `request` with `authorization: Bearer <token>` when a token is given (`--token`,
/// `RUMBO_TOKEN`); a token that is not a valid header value is an error naming `--token`.
pub(crate) fn with_token<T>(
    mut request: tonic::Request<T>,
    token: Option<&str>,
) -> anyhow::Result<tonic::Request<T>> {
    if let Some(token) = token {
        let value = format!("Bearer {token}")
            .parse()
            .map_err(|_| anyhow::anyhow!("--token: not a valid header value"))?;
        request.metadata_mut().insert("authorization", value);
    }
    Ok(request)
}
