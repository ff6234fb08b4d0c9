//! Logging through `tracing`: human-readable by default, JSON on request, to stderr (stdout
//! is kept for the `listening on ADDR` line that supervisors read); and, when traces are
//! on ([`crate::trace`]), the same spans exported to OpenTelemetry.

use std::io::IsTerminal;

use tracing_subscriber::filter::{EnvFilter, filter_fn};
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{Layer, Registry};

use crate::config::{LogConfig, LogFormat};

/// Installs the global subscriber. `RUST_LOG`, when set, overrides `log.level`.
/// Calling it twice is harmless (the second call is ignored).
pub fn init(service: &str, log: &LogConfig) {
    init_with(service, log, None);
}

/// As [`init`], and with `tracer` (from [`crate::trace::start`]) every span at INFO or
/// above also becomes an OpenTelemetry span, whatever the log filter (the log filter only
/// decides what is printed).
pub fn init_with(
    service: &str,
    log: &LogConfig,
    tracer: Option<opentelemetry_sdk::trace::SdkTracer>,
) {
    let filter = EnvFilter::try_from_default_env()
        .or_else(|_| EnvFilter::try_new(&log.level))
        .unwrap_or_else(|_| EnvFilter::new("info"));
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(std::io::stderr().is_terminal());
    let fmt: Box<dyn Layer<Registry> + Send + Sync> = match log.format {
        LogFormat::Human => fmt.boxed(),
        LogFormat::Json => fmt
            .json()
            .flatten_event(true)
            .with_current_span(true)
            .boxed(),
    };
    let otel = tracer.map(|tracer| {
        tracing_opentelemetry::layer()
            .with_tracer(tracer)
            .with_location(false)
            .with_threads(false)
            .with_filter(filter_fn(|meta| {
                meta.is_span() && *meta.level() <= tracing::Level::INFO
            }))
    });
    let result = tracing_subscriber::registry()
        .with(fmt.with_filter(filter))
        .with(otel)
        .try_init();
    if result.is_ok() {
        tracing::debug!(service, "logging initialised");
    }
}
