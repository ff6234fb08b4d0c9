//! What every rumbo server does the same way (DESIGN.md sections 3, 6 and 8).
//!
//! - [`serve`]: serves a [`ServiceSet`] on an already-bound listener with
//!   `grpc.health.v1.Health` (SERVING once ready, NOT_SERVING while draining) and server
//!   reflection v1 and v1alpha, behind the global [`layer::RpcLayer`] (deadlines, load
//!   shedding, tracing spans) and ending every open stream on shutdown.
//! - [`config`]: configuration from a TOML file, environment overrides and flags,
//!   validated at start; [`app::run`] turns a bad configuration into exit code 64.
//! - [`telemetry`]: logs through `tracing`, human-readable or JSON.
//! - [`metrics`]: Prometheus metrics (RPC latency per method and code, control-loop
//!   period and jitter, the services' counters) on `server.metrics_address`.
//! - [`trace`]: OpenTelemetry spans over OTLP when `[telemetry] otlp_endpoint` is set, the
//!   W3C trace context carried in gRPC metadata ([`trace::traced`] channels, the server
//!   layer).
//! - [`realtime`]: `SCHED_FIFO` scheduling of a service's threads
//!   (`server.realtime_priority`), for control loops that must wake on time.
//! - [`client`]: connection with retry, backoff and a deadline; waiting for SERVING;
//!   TLS and mutual TLS from a serde-friendly [`client::ClientTls`]. Servers turn TLS on
//!   with `[server] tls_cert`/`tls_key` (and `tls_client_ca` for mutual TLS).
//!
//! No domain code lives here.

pub mod alloc;
pub mod app;
pub mod batch;
pub mod client;
pub mod config;
pub mod layer;
pub mod metrics;
// Calls pthread_setschedparam(3) and pthread_getschedparam(3) (each call says why it is sound).
#[allow(unsafe_code)]
pub mod realtime;
pub mod rpc;
pub mod serve;
pub mod shutdown;
pub mod telemetry;
pub mod trace;

pub use app::{ServiceContext, run};
pub use config::{LogFormat, ServerConfig, ServiceConfig, TelemetryConfig};
pub use serve::{ServiceSet, serve};
pub use shutdown::Shutdown;
