//! Connecting to a rumbo service: retry with exponential backoff within a deadline, and
//! waiting for a service to report SERVING; plaintext by default, TLS (optionally with a
//! client certificate) for `https://` addresses or when [`ClientTls`] is set.

use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use tokio::time::Instant;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint, Identity};
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

use crate::config::{ConfigError, error_chain, read_pem_certificates, read_pem_private_key};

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
    /// TLS settings; empty (the default) connects in plaintext unless the address is an
    /// `https://` URI.
    pub tls: ClientTls,
}

impl Default for ConnectOptions {
    fn default() -> Self {
        Self {
            deadline: Duration::from_secs(10),
            initial_backoff: Duration::from_millis(20),
            max_backoff: Duration::from_millis(500),
            connect_timeout: Duration::from_secs(1),
            tls: ClientTls::default(),
        }
    }
}

/// A client's TLS settings, to embed in a service's table, e.g.
/// `gateway_tls = { ca = "ca.pem", cert = "planner.pem", key = "planner.key" }`.
///
/// Setting any field turns TLS on (for `host:port` addresses too). The server is trusted
/// only if its certificate is signed by `ca` (no system roots) and names `domain` (by
/// default the address's host, a name or an IP address). `cert` and `key` (both or
/// neither) are the client's own certificate, for servers that require mutual TLS.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClientTls {
    /// PEM CA certificate(s) the server's certificate must be signed by.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ca: Option<PathBuf>,
    /// The name the server's certificate must hold, instead of the address's host.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub domain: Option<String>,
    /// PEM certificate chain of the client (mutual TLS).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cert: Option<PathBuf>,
    /// PEM private key of `cert`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub key: Option<PathBuf>,
}

impl ClientTls {
    /// Whether any field is set (TLS on).
    pub fn is_set(&self) -> bool {
        self.ca.is_some() || self.domain.is_some() || self.cert.is_some() || self.key.is_some()
    }

    /// Reads the files into tonic's configuration. Errors name the field (`ca`, `key`, …)
    /// relative to the table holding these settings.
    pub fn config(&self) -> Result<ClientTlsConfig, ConfigError> {
        let Some(ca) = &self.ca else {
            return Err(ConfigError::new(
                "ca",
                "required for TLS: the CA certificate (PEM) the server's certificate is signed by",
            ));
        };
        let mut config = ClientTlsConfig::new()
            .ca_certificate(Certificate::from_pem(read_pem_certificates("ca", ca)?));
        if let Some(domain) = &self.domain {
            if domain.is_empty() || domain.chars().any(|c| c.is_whitespace() || c == '/') {
                return Err(ConfigError::new(
                    "domain",
                    format!("{domain:?} is not a host name"),
                ));
            }
            config = config.domain_name(domain.clone());
        }
        match (&self.cert, &self.key) {
            (None, None) => {}
            (Some(_), None) => {
                return Err(ConfigError::new("key", "required when cert is set"));
            }
            (None, Some(_)) => {
                return Err(ConfigError::new("cert", "required when key is set"));
            }
            (Some(cert), Some(key)) => {
                config = config.identity(Identity::from_pem(
                    read_pem_certificates("cert", cert)?,
                    read_pem_private_key("key", key)?,
                ));
            }
        }
        // Each file parses on its own; what is left to fail is a key that does not fit its
        // certificate (or an unsupported algorithm).
        Endpoint::from_static("https://localhost")
            .tls_config(config.clone())
            .map_err(|err| {
                ConfigError::new(
                    if self.key.is_some() { "key" } else { "ca" },
                    format!("unusable TLS settings: {}", error_chain(&err)),
                )
            })?;
        Ok(config)
    }

    /// Checks the settings (reads the files) when TLS is on; errors name the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.is_set() {
            self.config()?;
        }
        Ok(())
    }
}

/// Checks a peer's address setting and its TLS settings at start (the TLS files are read),
/// for a service's `validate`: errors name `address_field`, or `tls_field.<ca|key|...>`.
pub fn validate_peer(
    address: &str,
    address_field: &str,
    tls: &ClientTls,
    tls_field: &str,
) -> Result<(), ConfigError> {
    tls.validate()
        .map_err(|e| ConfigError::new(format!("{tls_field}.{}", e.field), e.message))?;
    endpoint_with(address, tls).map_err(|e| match e {
        ConnectError::Tls { field, message, .. } => {
            ConfigError::new(format!("{tls_field}.{field}"), message)
        }
        other => ConfigError::new(address_field, other.to_string()),
    })?;
    Ok(())
}

/// Errors of [`connect`] and [`wait_serving`].
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    #[error("{address:?} is not a valid address: {reason}")]
    /// The address is neither `host:port` nor a URI.
    BadAddress {
        /// The address as given.
        address: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A [`ClientTls`] setting is wrong; `field` is relative to the settings (`ca`, `key`).
    #[error("TLS for {address}: {field}: {message}")]
    Tls {
        /// The server's address.
        address: String,
        /// The setting at fault.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// No connection could be made before the deadline.
    #[error("could not reach {address} within {deadline:?} ({attempts} attempts): {last}")]
    Unreachable {
        /// The server's address.
        address: String,
        /// How long connecting was tried.
        deadline: Duration,
        /// How many connection attempts were made.
        attempts: u32,
        /// The last attempt's error.
        last: String,
    },
    /// The server was reached but its health service did not say SERVING before the deadline.
    #[error("{address} did not report {service:?} SERVING within {deadline:?}: {last}")]
    NotServing {
        /// The server's address.
        address: String,
        /// The service whose health was asked.
        service: String,
        /// How long it was polled.
        deadline: Duration,
        /// The last health answer or error.
        last: String,
    },
}

/// Normalises `host:port` or a URI to an `http://` URI (no TLS; see [`endpoint_with`]).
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

/// The endpoint of `address` with `tls`: plaintext (as [`endpoint`]) when `tls` is empty
/// and `address` is not `https://`; otherwise TLS, with `host:port` taken as
/// `https://host:port`. An `http://` URI with TLS settings is an error.
pub fn endpoint_with(address: &str, tls: &ClientTls) -> Result<Endpoint, ConnectError> {
    let https = address.starts_with("https://");
    if !https && !tls.is_set() {
        return endpoint(address);
    }
    if !https && address.contains("://") {
        return Err(ConnectError::BadAddress {
            address: address.to_owned(),
            reason: "TLS settings need an https:// URI or host:port".into(),
        });
    }
    let uri = if https {
        address.to_owned()
    } else {
        format!("https://{address}")
    };
    let config = tls.config().map_err(|err| ConnectError::Tls {
        address: address.to_owned(),
        field: err.field,
        message: err.message,
    })?;
    Endpoint::from_shared(uri)
        .map_err(|e| ConnectError::BadAddress {
            address: address.to_owned(),
            reason: e.to_string(),
        })?
        .tls_config(config)
        .map_err(|e| ConnectError::Tls {
            address: address.to_owned(),
            field: "ca".into(),
            message: error_chain(&e),
        })
}

/// A channel to `address` (with `tls`, see [`endpoint_with`]) that connects on first use
/// and reconnects when the connection is lost; for clients built at start whose servers
/// may come up later.
pub fn connect_lazy(address: &str, tls: &ClientTls) -> Result<Channel, ConnectError> {
    Ok(endpoint_with(address, tls)?
        .tcp_nodelay(true)
        .connect_lazy())
}

/// Connects to `address` (with `options.tls`), retrying with exponential backoff until
/// `options.deadline`. TLS handshake failures are retried like refused connections.
pub async fn connect(address: &str, options: &ConnectOptions) -> Result<Channel, ConnectError> {
    let endpoint = endpoint_with(address, &options.tls)?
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

/// Connects to `address` (with `options.tls`) and waits until its health service reports
/// `service` (`""` for the whole server) SERVING, polling with backoff until
/// `options.deadline`.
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

/// The `authorization` metadata value for a bearer `token` (`None` when it is empty), or
/// an error when the token is not printable ASCII.
pub fn bearer(
    token: &str,
) -> Result<Option<tonic::metadata::MetadataValue<tonic::metadata::Ascii>>, String> {
    if token.is_empty() {
        return Ok(None);
    }
    format!("Bearer {token}")
        .parse()
        .map(Some)
        .map_err(|_| "must be printable ASCII".to_owned())
}

/// A request from one rumbo service to another on its own authority: the caller's trace
/// context (W3C `traceparent`, see [`crate::trace::inject`]), the bearer `token` (from
/// [`bearer`]) when there is one, and the `timeout` when set.
pub fn authorized<T>(
    message: T,
    token: Option<&tonic::metadata::AsciiMetadataValue>,
    timeout: Option<Duration>,
) -> tonic::Request<T> {
    let mut request = tonic::Request::new(message);
    crate::trace::inject(request.metadata_mut());
    if let Some(token) = token {
        request
            .metadata_mut()
            .insert("authorization", token.clone());
    }
    if let Some(timeout) = timeout {
        request.set_timeout(timeout);
    }
    request
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_tls_is_plaintext_and_bad_tls_names_the_field() {
        let plain = endpoint_with("127.0.0.1:1", &ClientTls::default()).unwrap();
        assert_eq!(plain.uri().scheme_str(), Some("http"));
        ClientTls::default().validate().unwrap();

        let ca = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(
            ca.path(),
            "-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n",
        )
        .unwrap();
        let cases = [
            (ClientTls::default(), "https://127.0.0.1:1", "ca"),
            (
                ClientTls {
                    domain: Some("localhost".into()),
                    ..Default::default()
                },
                "127.0.0.1:1",
                "ca",
            ),
            (
                ClientTls {
                    ca: Some("/nonexistent/ca.pem".into()),
                    ..Default::default()
                },
                "127.0.0.1:1",
                "ca",
            ),
            (
                ClientTls {
                    ca: Some(ca.path().into()),
                    cert: Some(ca.path().into()),
                    ..Default::default()
                },
                "127.0.0.1:1",
                "key",
            ),
            (
                ClientTls {
                    ca: Some(ca.path().into()),
                    key: Some(ca.path().into()),
                    ..Default::default()
                },
                "127.0.0.1:1",
                "cert",
            ),
            (
                ClientTls {
                    ca: Some(ca.path().into()),
                    domain: Some(String::new()),
                    ..Default::default()
                },
                "127.0.0.1:1",
                "domain",
            ),
        ];
        for (tls, address, field) in cases {
            match endpoint_with(address, &tls) {
                Err(ConnectError::Tls { field: got, .. }) => assert_eq!(got, field, "{tls:?}"),
                other => panic!("{tls:?}: expected a TLS error on {field}, got {other:?}"),
            }
        }
        let err = endpoint_with(
            "http://127.0.0.1:1",
            &ClientTls {
                ca: Some(ca.path().into()),
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(matches!(err, ConnectError::BadAddress { .. }), "{err}");
    }
}

/// A status as gRPC's status codes define it for a call whose connection broke.
///
/// When the server's connection drops in the middle of a call (the server died, the link
/// was cut), tonic's client reports UNKNOWN "h2 protocol error: error reading a body from
/// connection"; gRPC's specification, and its C++, Java and Python clients, say UNAVAILABLE
/// (retryable). This returns UNAVAILABLE "connection lost: ..." for such a status and any
/// other status unchanged.
pub fn connection_lost(status: tonic::Status) -> tonic::Status {
    if status.code() == tonic::Code::Unknown && status.message().starts_with("h2 protocol error") {
        return tonic::Status::unavailable(format!("connection lost: {}", status.message()));
    }
    status
}

#[cfg(test)]
mod connection_lost_tests {
    use super::connection_lost;
    use tonic::{Code, Status};

    #[test]
    fn a_broken_connection_is_unavailable_and_other_statuses_are_kept() {
        let broken = connection_lost(Status::unknown(
            "h2 protocol error: error reading a body from connection",
        ));
        assert_eq!(broken.code(), Code::Unavailable);
        assert!(broken.message().contains("error reading a body"));
        for kept in [
            Status::unknown("the handler said so"),
            Status::internal("h2 protocol error: ..."),
            Status::invalid_argument("goal: outside the map"),
        ] {
            let (code, message) = (kept.code(), kept.message().to_owned());
            let after = connection_lost(kept);
            assert_eq!((after.code(), after.message()), (code, message.as_str()));
        }
    }
}
