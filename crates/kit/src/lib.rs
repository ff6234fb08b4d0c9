//! What every rumbo server does the same way, and no domain code: [`serve`] (health,
//! reflection, the global [`layer::RpcLayer`], shutdown), [`config`] (file, environment, flags;
//! exit 64 on a bad one), [`telemetry`] (logs), [`metrics`] (Prometheus), [`trace`]
//! (OpenTelemetry, W3C trace context), [`realtime`] (`SCHED_FIFO`), [`client`] (retry, TLS,
//! authorised requests). See docs/kit.md; the contract decisions they serve: docs/design.md,
//! "Contract decisions".

pub mod alloc;
pub mod app;
pub mod auth;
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
