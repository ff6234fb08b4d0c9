//! Configuration: defaults, then a TOML file, then environment variables, then flags; parsed
//! once at start and validated before anything is served.
//!
//! Tables `[server]` ([`ServerConfig`]), `[log]` ([`LogConfig`]), `[telemetry]`
//! ([`TelemetryConfig`]) and the service's own (`[planner]`, …); environment
//! `RUMBO_<SERVICE>_<KEY>` with `__` between nested keys (`RUMBO_PLANNER_SERVER__LISTEN`). TLS
//! is on when `[server]` names `tls_cert` and `tls_key` (`tls_client_ca`: mutual TLS). The
//! rules and an example: docs/kit.md, "Configuration".

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use figment::providers::{Format, Serialized, Toml};
use figment::value::{Dict, Map, Value};
use figment::{Figment, Metadata, Profile, Provider};
use rustls_pki_types::pem::{self, PemObject};
use rustls_pki_types::{CertificateDer, PrivateKeyDer};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// A configuration error: which setting, and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct ConfigError {
    /// The setting's dotted path, e.g. `server.max_deadline`.
    pub field: String,
    /// What is wrong, including the offending value.
    pub message: String,
}

impl ConfigError {
    /// An error naming `field` (dotted path) with `message`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// A service's own settings (the table named after the service).
pub trait ServiceConfig:
    Serialize + DeserializeOwned + Default + Clone + Send + Sync + 'static
{
    /// Checks the settings once at start; errors name the setting relative to the
    /// service's table (the caller prefixes the table name).
    fn validate(&self) -> Result<(), ConfigError> {
        Ok(())
    }
}

/// An empty settings table, for services that have none (yet).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoSettings {}
impl ServiceConfig for NoSettings {}

/// How a server listens and what it accepts. Shared by every service.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServerConfig {
    /// Address to bind, `host:port`; port 0 picks a free port.
    pub listen: String,
    /// Requests (including open streams) served at once; more are answered
    /// RESOURCE_EXHAUSTED. Health checks do not count.
    pub max_concurrent_requests: usize,
    /// Longest time (s) any RPC may take, streams included; the caller's `grpc-timeout`
    /// can only shorten it. 0 means no cap (for services whose streams last as long as a
    /// robot runs).
    pub max_deadline: f64,
    /// Largest request message (bytes).
    pub max_request_bytes: usize,
    /// How long (s) open connections get to finish after a shutdown signal.
    pub drain_timeout: f64,
    /// PEM certificate chain of the server (leaf first). With `tls_key` the server speaks
    /// TLS only (health and reflection included); unset, plaintext.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tls_cert: Option<PathBuf>,
    /// PEM private key of `tls_cert`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tls_key: Option<PathBuf>,
    /// PEM CA certificate(s) for mutual TLS: clients without a certificate signed by one of
    /// them are refused at the handshake. Needs `tls_cert`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tls_client_ca: Option<PathBuf>,
    /// Where to serve Prometheus metrics (`GET /metrics`, plain HTTP), `host:port`; port 0
    /// picks a free one. Unset (the default): no metrics endpoint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub metrics_address: Option<String>,
    /// Runs every thread of the service under `SCHED_FIFO` at this priority (1–99), so its
    /// loops wake on time on a busy machine (see [`crate::realtime`]); 0 (the default):
    /// the normal time-sharing policy. Needs root, `CAP_SYS_NICE` or `RLIMIT_RTPRIO`.
    pub realtime_priority: u8,
}

impl ServerConfig {
    /// The defaults of a service listening on `port` of the loopback interface.
    pub fn with_port(port: u16) -> Self {
        Self {
            listen: format!("127.0.0.1:{port}"),
            max_concurrent_requests: 1024,
            max_deadline: 0.0,
            max_request_bytes: 16 * 1024 * 1024,
            drain_timeout: 1.0,
            tls_cert: None,
            tls_key: None,
            tls_client_ca: None,
            metrics_address: None,
            realtime_priority: 0,
        }
    }

    /// How connections are secured: `"off"`, `"tls"` or `"mutual"` (for logs).
    pub fn tls_mode(&self) -> &'static str {
        match (&self.tls_cert, &self.tls_client_ca) {
            (None, _) => "off",
            (Some(_), None) => "tls",
            (Some(_), Some(_)) => "mutual",
        }
    }

    /// The server's TLS configuration read from `tls_cert`, `tls_key` and `tls_client_ca`;
    /// `None` when TLS is off. Errors name the setting (`server.tls_key`).
    pub fn tls(&self) -> Result<Option<tonic::transport::ServerTlsConfig>, ConfigError> {
        use tonic::transport::{Certificate, Identity, ServerTlsConfig};
        let (cert, key) = match (&self.tls_cert, &self.tls_key) {
            (None, None) => {
                if self.tls_client_ca.is_some() {
                    return Err(ConfigError::new(
                        "server.tls_cert",
                        "required when server.tls_client_ca is set (mutual TLS needs the server's own certificate and key)",
                    ));
                }
                return Ok(None);
            }
            (None, Some(_)) => {
                return Err(ConfigError::new(
                    "server.tls_cert",
                    "required when server.tls_key is set",
                ));
            }
            (Some(_), None) => {
                return Err(ConfigError::new(
                    "server.tls_key",
                    "required when server.tls_cert is set",
                ));
            }
            (Some(cert), Some(key)) => (
                read_pem_certificates("server.tls_cert", cert)?,
                read_pem_private_key("server.tls_key", key)?,
            ),
        };
        let mut tls = ServerTlsConfig::new().identity(Identity::from_pem(cert, key));
        if let Some(ca) = &self.tls_client_ca {
            tls = tls.client_ca_root(Certificate::from_pem(read_pem_certificates(
                "server.tls_client_ca",
                ca,
            )?));
        }
        // Each file parses on its own; what is left to fail is the key not fitting the
        // certificate (or an unsupported algorithm).
        tonic::transport::Server::builder()
            .tls_config(tls.clone())
            .map_err(|err| {
                ConfigError::new(
                    "server.tls_key",
                    format!(
                        "{}: does not fit server.tls_cert or is not supported ({})",
                        self.tls_key.as_deref().unwrap_or(Path::new("")).display(),
                        error_chain(&err)
                    ),
                )
            })?;
        Ok(Some(tls))
    }

    /// The bind address, validated.
    pub fn listen_addr(&self) -> Result<SocketAddr, ConfigError> {
        self.listen.parse().map_err(|err| {
            ConfigError::new(
                "server.listen",
                format!("{:?} is not a host:port address ({err})", self.listen),
            )
        })
    }

    /// The metrics endpoint's bind address, validated; `None` when off.
    pub fn metrics_addr(&self) -> Result<Option<SocketAddr>, ConfigError> {
        let Some(address) = &self.metrics_address else {
            return Ok(None);
        };
        address.parse().map(Some).map_err(|err| {
            ConfigError::new(
                "server.metrics_address",
                format!("{address:?} is not a host:port address ({err})"),
            )
        })
    }

    /// Checks every setting of the table once at start; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.listen_addr()?;
        self.metrics_addr()?;
        if self.max_concurrent_requests == 0 {
            return Err(ConfigError::new(
                "server.max_concurrent_requests",
                "0: must be at least 1",
            ));
        }
        if !self.max_deadline.is_finite() || self.max_deadline < 0.0 {
            return Err(ConfigError::new(
                "server.max_deadline",
                format!(
                    "{}: must be a finite number of seconds >= 0 (0 = no cap)",
                    self.max_deadline
                ),
            ));
        }
        if self.max_request_bytes < 1024 {
            return Err(ConfigError::new(
                "server.max_request_bytes",
                format!("{}: must be at least 1024", self.max_request_bytes),
            ));
        }
        if !self.drain_timeout.is_finite() || self.drain_timeout < 0.0 || self.drain_timeout > 60.0
        {
            return Err(ConfigError::new(
                "server.drain_timeout",
                format!("{}: must be between 0 and 60 s", self.drain_timeout),
            ));
        }
        if self.realtime_priority > *crate::realtime::PRIORITIES.end() {
            return Err(ConfigError::new(
                "server.realtime_priority",
                format!(
                    "{}: must be 0 (off) or a SCHED_FIFO priority from 1 to 99",
                    self.realtime_priority
                ),
            ));
        }
        self.tls()?;
        Ok(())
    }
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self::with_port(0)
    }
}

/// Reads a PEM file holding one or more certificates; returns its text. `field` names the
/// setting in errors.
pub(crate) fn read_pem_certificates(field: &str, path: &Path) -> Result<Vec<u8>, ConfigError> {
    let bytes = read_file(field, path)?;
    let mut count = 0;
    for cert in CertificateDer::pem_slice_iter(&bytes) {
        cert.map_err(|err| {
            ConfigError::new(field, format!("{}: {}", path.display(), pem_error(&err)))
        })?;
        count += 1;
    }
    if count == 0 {
        return Err(ConfigError::new(
            field,
            format!("{}: no PEM CERTIFICATE block", path.display()),
        ));
    }
    Ok(bytes)
}

/// Reads a PEM file holding a private key (PKCS#8, PKCS#1 or SEC1); returns its text.
pub(crate) fn read_pem_private_key(field: &str, path: &Path) -> Result<Vec<u8>, ConfigError> {
    let bytes = read_file(field, path)?;
    PrivateKeyDer::from_pem_slice(&bytes).map_err(|err| {
        let reason = match err {
            pem::Error::NoItemsFound => "no PEM PRIVATE KEY block".to_owned(),
            other => pem_error(&other),
        };
        ConfigError::new(field, format!("{}: {reason}", path.display()))
    })?;
    Ok(bytes)
}

fn read_file(field: &str, path: &Path) -> Result<Vec<u8>, ConfigError> {
    std::fs::read(path)
        .map_err(|err| ConfigError::new(field, format!("cannot read {}: {err}", path.display())))
}

fn pem_error(err: &pem::Error) -> String {
    format!("not valid PEM ({err})")
}

/// An error and its sources, joined by `: ` (what a transport error really was).
pub fn error_chain(err: &dyn std::error::Error) -> String {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}

/// Log output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    /// One readable line per event.
    #[default]
    Human,
    /// One JSON object per event.
    Json,
}

/// Logging settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// Output format.
    pub format: LogFormat,
    /// A `tracing` filter, e.g. `info` or `rumbo_planner=debug,info`.
    pub level: String,
}

impl Default for LogConfig {
    fn default() -> Self {
        Self {
            format: LogFormat::Human,
            level: "info".into(),
        }
    }
}

/// Trace export (OpenTelemetry over OTLP/gRPC). Off unless `otlp_endpoint` is set here
/// or the standard `OTEL_EXPORTER_OTLP_TRACES_ENDPOINT` / `OTEL_EXPORTER_OTLP_ENDPOINT`
/// variable is set (this setting wins over them).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TelemetryConfig {
    /// The OTLP/gRPC collector, e.g. `http://127.0.0.1:4317`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub otlp_endpoint: Option<String>,
}

impl TelemetryConfig {
    /// Checks the collector's endpoint is an `http://` or `https://` URI.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(endpoint) = &self.otlp_endpoint
            && !(endpoint.starts_with("http://") || endpoint.starts_with("https://"))
        {
            return Err(ConfigError::new(
                "telemetry.otlp_endpoint",
                format!("{endpoint:?}: must be an http:// or https:// URI"),
            ));
        }
        Ok(())
    }
}

/// A service's whole configuration.
#[derive(Debug, Clone)]
pub struct Config<S> {
    /// The `[server]` table.
    pub server: ServerConfig,
    /// The `[log]` table.
    pub log: LogConfig,
    /// The `[telemetry]` table.
    pub telemetry: TelemetryConfig,
    /// The `[auth]` table: who may call, the same in every service (docs/security.md).
    pub auth: crate::auth::AuthSettings,
    /// The service's own table.
    pub service: S,
}

/// Overrides given as command-line flags (they win over file and environment).
#[derive(Debug, Clone, Default)]
pub struct FlagOverrides {
    /// `--listen`: the address to bind, `host:port`.
    pub listen: Option<String>,
    /// `--log-format`.
    pub log_format: Option<LogFormat>,
    /// `--log-level`: a `tracing` filter.
    pub log_level: Option<String>,
}

/// The process's environment variables, read once (names and values that are not UTF-8
/// are converted lossily), for [`load`].
pub fn process_env() -> Vec<(String, String)> {
    std::env::vars_os()
        .map(|(key, value)| {
            (
                key.to_string_lossy().into_owned(),
                value.to_string_lossy().into_owned(),
            )
        })
        .collect()
}

/// Loads and validates a service's configuration.
///
/// `section` names the service's table (`planner`), `env_prefix` its variables
/// (`RUMBO_PLANNER_`), `server_defaults` its defaults (port, deadline cap); `env` is the
/// environment (name, value) to read the variables from: [`process_env`] in a binary.
pub fn load<S: ServiceConfig>(
    section: &str,
    env_prefix: &str,
    server_defaults: ServerConfig,
    file: Option<&Path>,
    env: impl IntoIterator<Item = (String, String)>,
    flags: &FlagOverrides,
) -> Result<Config<S>, ConfigError> {
    let mut figment = Figment::new()
        .merge(Serialized::default("server", &server_defaults))
        .merge(Serialized::default("log", LogConfig::default()))
        .merge(Serialized::default("telemetry", TelemetryConfig::default()))
        .merge(Serialized::default(section, S::default()));
    if let Some(path) = file {
        if !path.is_file() {
            return Err(ConfigError::new(
                "--config",
                format!("{}: no such file", path.display()),
            ));
        }
        figment = figment.merge(Toml::file_exact(path));
    }
    figment = figment.merge(EnvVars::new(env_prefix, section, env));
    if let Some(listen) = &flags.listen {
        figment = figment.merge(Serialized::default("server.listen", listen));
    }
    if let Some(format) = flags.log_format {
        figment = figment.merge(Serialized::default("log.format", format));
    }
    if let Some(level) = &flags.log_level {
        figment = figment.merge(Serialized::default("log.level", level));
    }

    let top: std::collections::BTreeMap<String, figment::value::Value> =
        figment.extract().map_err(|e| figment_error(e, ""))?;
    for key in top.keys() {
        if key != "server" && key != "log" && key != "telemetry" && key != "auth" && key != section
        {
            return Err(ConfigError::new(
                key.clone(),
                format!(
                    "unknown table; expected [server], [log], [telemetry], [auth] or [{section}]"
                ),
            ));
        }
    }
    let server: ServerConfig = figment
        .extract_inner("server")
        .map_err(|e| figment_error(e, "server"))?;
    let log: LogConfig = figment
        .extract_inner("log")
        .map_err(|e| figment_error(e, "log"))?;
    let telemetry: TelemetryConfig = figment
        .extract_inner("telemetry")
        .map_err(|e| figment_error(e, "telemetry"))?;
    let auth: crate::auth::AuthSettings = if top.contains_key("auth") {
        figment
            .extract_inner("auth")
            .map_err(|e| figment_error(e, "auth"))?
    } else {
        crate::auth::AuthSettings::default()
    };
    let service: S = figment
        .extract_inner(section)
        .map_err(|e| figment_error(e, section))?;
    server.validate()?;
    telemetry.validate()?;
    service
        .validate()
        .map_err(|e| ConfigError::new(format!("{section}.{}", e.field), e.message))?;
    Ok(Config {
        server,
        log,
        telemetry,
        auth,
        service,
    })
}

/// The variables `<prefix><KEY>` of an environment as a figment provider: what figment's
/// `Env::prefixed(prefix)` gives for the process's environment, read from an explicit list.
/// The prefix matches case-insensitively; the rest of the name, lowercased, is the key with
/// `__` between nested keys; keys not under `server`, `log` or `telemetry` belong to the
/// service's `section`. Values parse as figment's (numbers, booleans, arrays, strings).
struct EnvVars {
    /// The prefix, e.g. `RUMBO_PLANNER_`.
    prefix: String,
    /// (key, value) of each matching variable, in the environment's order, keys dotted.
    vars: Vec<(String, String)>,
}

impl EnvVars {
    fn new(prefix: &str, section: &str, env: impl IntoIterator<Item = (String, String)>) -> Self {
        let vars = env
            .into_iter()
            .filter_map(|(name, value)| {
                let name = name.trim();
                if name.is_empty()
                    || name.len() < prefix.len()
                    || !name.as_bytes()[..prefix.len()].eq_ignore_ascii_case(prefix.as_bytes())
                {
                    return None;
                }
                let key = name[prefix.len()..].to_ascii_lowercase().replace("__", ".");
                let key = if key.starts_with("server.")
                    || key.starts_with("auth.")
                    || key.starts_with("log.")
                    || key.starts_with("telemetry.")
                {
                    key
                } else {
                    format!("{section}.{key}")
                };
                let key = key.trim();
                if key.split('.').any(str::is_empty) {
                    return None;
                }
                Some((key.to_owned(), value))
            })
            .collect();
        Self {
            prefix: prefix.to_owned(),
            vars,
        }
    }
}

impl Provider for EnvVars {
    fn metadata(&self) -> Metadata {
        Metadata::named(format!(
            "`{}` environment variable(s)",
            self.prefix.to_ascii_uppercase()
        ))
        .interpolater(|_: &Profile, keys: &[&str]| {
            let keys: Vec<_> = keys.iter().map(|k| k.to_ascii_uppercase()).collect();
            keys.join(".")
        })
    }

    fn data(&self) -> Result<Map<Profile, Dict>, figment::Error> {
        let mut dict = Dict::new();
        for (key, value) in &self.vars {
            let value: Value = value.parse().unwrap_or_else(|never| match never {});
            if let Some(nested) = figment::util::nest(key, value).into_dict() {
                merge_dicts(&mut dict, nested);
            }
        }
        Ok(Profile::Default.collect(dict))
    }
}

/// Merges `later` into `dict` as figment merges providers: tables merge key by key, any
/// other value of `later` replaces the one in `dict`.
fn merge_dicts(dict: &mut Dict, later: Dict) {
    for (key, value) in later {
        match (dict.get_mut(&key), value) {
            (Some(Value::Dict(_, inner)), Value::Dict(_, value)) => merge_dicts(inner, value),
            (_, value) => {
                dict.insert(key, value);
            }
        }
    }
}

/// Names the setting of a figment error. `extract_inner(table)` appends the table's name
/// after the key's own path, so the key is the path without that suffix.
fn figment_error(err: figment::Error, table: &str) -> ConfigError {
    let mut path = err.path.clone();
    if !table.is_empty() && path.last().map(String::as_str) == Some(table) {
        path.pop();
    }
    let mut field = table.to_owned();
    for part in path {
        if !field.is_empty() {
            field.push('.');
        }
        field.push_str(&part);
    }
    let source = err.metadata.as_ref().map(|m| m.name.to_string());
    let message = match source {
        Some(source) => format!("{} (from {source})", err.kind),
        None => err.kind.to_string(),
    };
    ConfigError::new(
        if field.is_empty() {
            "config".to_owned()
        } else {
            field
        },
        message,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, Default, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Demo {
        cache: usize,
    }
    impl ServiceConfig for Demo {
        fn validate(&self) -> Result<(), ConfigError> {
            if self.cache > 10 {
                return Err(ConfigError::new(
                    "cache",
                    format!("{}: at most 10", self.cache),
                ));
            }
            Ok(())
        }
    }

    /// An environment holding exactly `pairs`.
    fn vars(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
            .collect()
    }

    /// An empty environment.
    fn no_env() -> Vec<(String, String)> {
        Vec::new()
    }

    fn write(text: &str) -> tempfile::NamedTempFile {
        let file = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(file.path(), text).unwrap();
        file
    }

    #[test]
    fn file_then_flags_override_defaults() {
        let file = write("[server]\nmax_concurrent_requests = 7\n[demo]\ncache = 3\n");
        let flags = FlagOverrides {
            listen: Some("127.0.0.1:9".into()),
            ..Default::default()
        };
        let cfg: Config<Demo> = load(
            "demo",
            "RUMBO_TEST_NOPE_",
            ServerConfig::with_port(5),
            Some(file.path()),
            no_env(),
            &flags,
        )
        .unwrap();
        assert_eq!(cfg.server.max_concurrent_requests, 7);
        assert_eq!(cfg.server.listen, "127.0.0.1:9");
        assert_eq!(cfg.service.cache, 3);
        assert_eq!(cfg.log.format, LogFormat::Human);
    }

    #[test]
    fn environment_overrides_file() {
        let env = vars(&[
            ("RUMBO_ENVTEST_SERVER__MAX_DEADLINE", "2.5"),
            ("RUMBO_ENVTEST_CACHE", "4"),
            ("RUMBO_OTHER_CACHE", "11"),
        ]);
        let file = write("[server]\nmax_deadline = 9.0\n");
        let cfg: Config<Demo> = load(
            "demo",
            "RUMBO_ENVTEST_",
            ServerConfig::with_port(5),
            Some(file.path()),
            env,
            &FlagOverrides::default(),
        )
        .unwrap();
        assert_eq!(cfg.server.max_deadline, 2.5);
        assert_eq!(cfg.service.cache, 4);
        assert_eq!(
            cfg.server.metrics_address, None,
            "metrics are off by default"
        );
        assert_eq!(
            cfg.telemetry.otlp_endpoint, None,
            "traces are off by default"
        );
    }

    #[test]
    fn metrics_and_telemetry_from_file_and_environment() {
        let env = vars(&[(
            "RUMBO_OTELTEST_TELEMETRY__OTLP_ENDPOINT",
            "http://10.0.0.9:4317",
        )]);
        let file = write(
            "[server]\nmetrics_address = \"127.0.0.1:0\"\n[telemetry]\notlp_endpoint = \"http://127.0.0.1:4317\"\n",
        );
        let cfg: Config<Demo> = load(
            "demo",
            "RUMBO_OTELTEST_",
            ServerConfig::with_port(5),
            Some(file.path()),
            env,
            &FlagOverrides::default(),
        )
        .unwrap();
        assert_eq!(
            cfg.server.metrics_addr().unwrap(),
            Some("127.0.0.1:0".parse().unwrap())
        );
        assert_eq!(
            cfg.telemetry.otlp_endpoint.as_deref(),
            Some("http://10.0.0.9:4317"),
            "the environment wins over the file"
        );
    }

    /// On the process's own environment (every variable, empty prefix), the explicit
    /// provider yields what figment's `Env` provider with the same key mapping yields.
    #[test]
    fn environment_map_reads_as_figment_env() {
        let env = figment::providers::Env::prefixed("").map(|key| {
            let key = key.as_str().to_ascii_lowercase().replace("__", ".");
            if key.starts_with("server.")
                || key.starts_with("log.")
                || key.starts_with("telemetry.")
            {
                key.into()
            } else {
                format!("demo.{key}").into()
            }
        });
        let expected: Dict = Figment::from(env).extract().unwrap();
        assert!(
            !expected.is_empty(),
            "the test runs with some variables set"
        );
        let got: Dict = Figment::from(EnvVars::new("", "demo", process_env()))
            .extract()
            .unwrap();
        assert_eq!(got, expected);
    }

    #[test]
    fn errors_name_the_setting() {
        let cases = [
            ("[server]\nlisten = \"nowhere\"\n", "server.listen"),
            ("[server]\nmax_deadline = -1.0\n", "server.max_deadline"),
            (
                "[server]\nmax_concurrent_requests = \"many\"\n",
                "server.max_concurrent_requests",
            ),
            ("[server]\nlisten_on = \"x\"\n", "server"),
            (
                "[server]\nrealtime_priority = 100\n",
                "server.realtime_priority",
            ),
            (
                "[server]\nmetrics_address = \"nowhere\"\n",
                "server.metrics_address",
            ),
            (
                "[telemetry]\notlp_endpoint = \"127.0.0.1:4317\"\n",
                "telemetry.otlp_endpoint",
            ),
            ("[telemetry]\nendpoint = \"x\"\n", "telemetry"),
            ("[demo]\ncache = 11\n", "demo.cache"),
            ("[plannr]\n", "plannr"),
        ];
        for (text, field) in cases {
            let file = write(text);
            let err = load::<Demo>(
                "demo",
                "RUMBO_TEST_NOPE_",
                ServerConfig::with_port(5),
                Some(file.path()),
                no_env(),
                &FlagOverrides::default(),
            )
            .unwrap_err();
            assert!(err.field.starts_with(field), "{text:?}: got {err}");
        }
    }

    #[test]
    fn tls_errors_name_the_setting() {
        let cert = write("-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n");
        let key = write("-----BEGIN PRIVATE KEY-----\nAAAA\n-----END PRIVATE KEY-----\n");
        let junk = write("not pem at all\n");
        let (cert, key, junk) = (
            cert.path().display().to_string(),
            key.path().display().to_string(),
            junk.path().display().to_string(),
        );
        let cases = [
            (format!("tls_cert = {cert:?}"), "server.tls_key"),
            (format!("tls_key = {key:?}"), "server.tls_cert"),
            (format!("tls_client_ca = {cert:?}"), "server.tls_cert"),
            (
                format!("tls_cert = \"/nonexistent/c.pem\"\ntls_key = {key:?}"),
                "server.tls_cert",
            ),
            (
                format!("tls_cert = {junk:?}\ntls_key = {key:?}"),
                "server.tls_cert",
            ),
            (
                format!("tls_cert = {cert:?}\ntls_key = {cert:?}"),
                "server.tls_key",
            ),
            (
                format!("tls_cert = {cert:?}\ntls_key = {key:?}\ntls_client_ca = {junk:?}"),
                "server.tls_client_ca",
            ),
            // Both parse as PEM but are no certificate and key.
            (
                format!("tls_cert = {cert:?}\ntls_key = {key:?}"),
                "server.tls_key",
            ),
        ];
        for (text, field) in cases {
            let file = write(&format!("[server]\n{text}\n"));
            let err = load::<Demo>(
                "demo",
                "RUMBO_TEST_NOPE_",
                ServerConfig::with_port(5),
                Some(file.path()),
                no_env(),
                &FlagOverrides::default(),
            )
            .unwrap_err();
            assert_eq!(err.field, field, "{text:?}: got {err}");
        }
        let plain = ServerConfig::default();
        assert!(plain.tls().unwrap().is_none());
        assert_eq!(plain.tls_mode(), "off");
    }

    #[test]
    fn missing_file_is_an_error() {
        let err = load::<Demo>(
            "demo",
            "RUMBO_TEST_NOPE_",
            ServerConfig::default(),
            Some(Path::new("/nonexistent/rumbo.toml")),
            no_env(),
            &FlagOverrides::default(),
        )
        .unwrap_err();
        assert_eq!(err.field, "--config");
    }
}
