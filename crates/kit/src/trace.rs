//! Distributed traces: OpenTelemetry spans over OTLP/gRPC, with the W3C trace context
//! (`traceparent`, `tracestate`) carried in gRPC metadata.
//!
//! Off unless configured (`[telemetry] otlp_endpoint` or `OTEL_EXPORTER_OTLP_TRACES_ENDPOINT` /
//! `OTEL_EXPORTER_OTLP_ENDPOINT`); then [`inject`] / [`extract`] do nothing. When on,
//! [`app::run`](crate::app::run) installs a `tracing-opentelemetry` layer (INFO and above,
//! named by `otel.name`), the W3C propagator and a batch exporter that [`Tracing::shutdown`]
//! flushes. Server spans are children of the caller's `traceparent`
//! ([`RpcLayer`](crate::layer::RpcLayer)); clients carry it through [`traced`] channels or [`inject`].

use std::sync::atomic::{AtomicBool, Ordering};

use opentelemetry::propagation::{Extractor, Injector};
use opentelemetry::trace::TracerProvider as _;
use opentelemetry_otlp::WithExportConfig;
use opentelemetry_sdk::propagation::TraceContextPropagator;
use opentelemetry_sdk::trace::SdkTracerProvider;
use tonic::metadata::{MetadataKey, MetadataMap, MetadataValue};
use tonic::service::Interceptor;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Channel;
use tracing_opentelemetry::OpenTelemetrySpanExt;

use crate::config::TelemetryConfig;

/// Longest wait for the last spans at shutdown (an unreachable collector must not hold up
/// a stopping server for long).
const FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// Whether spans are exported (set once at start).
static ENABLED: AtomicBool = AtomicBool::new(false);

/// Whether traces are on in this process.
pub fn enabled() -> bool {
    ENABLED.load(Ordering::Relaxed)
}

/// The collector's endpoint: the setting, else the standard environment variables.
pub fn endpoint(config: &TelemetryConfig) -> Option<String> {
    config.otlp_endpoint.clone().or_else(|| {
        [
            "OTEL_EXPORTER_OTLP_TRACES_ENDPOINT",
            "OTEL_EXPORTER_OTLP_ENDPOINT",
        ]
        .iter()
        .find_map(|k| std::env::var(k).ok().filter(|v| !v.trim().is_empty()))
    })
}

/// The running exporter; flush it with [`Tracing::shutdown`] before the process ends.
#[derive(Debug, Default)]
pub struct Tracing {
    provider: Option<SdkTracerProvider>,
}

impl Tracing {
    /// No exporter (traces off).
    pub fn off() -> Self {
        Self::default()
    }

    /// Whether spans are exported.
    pub fn is_on(&self) -> bool {
        self.provider.is_some()
    }

    /// Exports what is buffered and stops the exporter, waiting at most 2 s. Runs the
    /// blocking flush off the async workers.
    pub async fn shutdown(self) {
        let Some(provider) = self.provider else {
            return;
        };
        ENABLED.store(false, Ordering::Relaxed);
        let result =
            tokio::task::spawn_blocking(move || provider.shutdown_with_timeout(FLUSH_TIMEOUT))
                .await;
        match result {
            Ok(Ok(())) => tracing::debug!("spans flushed"),
            Ok(Err(err)) => eprintln!("traces: flushing spans failed: {err}"),
            Err(err) => eprintln!("traces: flushing spans failed: {err}"),
        }
    }
}

/// Makes the OTLP exporter and tracer for `service` when an endpoint is configured
/// (`Ok(None)` when traces are off). Must run inside a tokio runtime (the tonic exporter's
/// channel lives there). Sets the global W3C trace-context propagator.
pub fn start(
    service: &str,
    config: &TelemetryConfig,
) -> Result<Option<(Tracing, opentelemetry_sdk::trace::SdkTracer)>, String> {
    let Some(endpoint) = endpoint(config) else {
        return Ok(None);
    };
    let exporter = opentelemetry_otlp::SpanExporter::builder()
        .with_tonic()
        .with_endpoint(endpoint.clone())
        .build()
        .map_err(|e| format!("OTLP exporter for {endpoint}: {e}"))?;
    let resource = opentelemetry_sdk::Resource::builder()
        .with_service_name(service.to_owned())
        .build();
    let provider = SdkTracerProvider::builder()
        .with_batch_exporter(exporter)
        .with_resource(resource)
        .build();
    let tracer = provider.tracer("rumbo");
    opentelemetry::global::set_text_map_propagator(TraceContextPropagator::new());
    ENABLED.store(true, Ordering::Relaxed);
    Ok(Some((
        Tracing {
            provider: Some(provider),
        },
        tracer,
    )))
}

/// Writes the current span's trace context into `metadata` (`traceparent`, and
/// `tracestate` when there is one). Does nothing when traces are off or there is no
/// current span.
pub fn inject(metadata: &mut MetadataMap) {
    if !enabled() {
        return;
    }
    let context = tracing::Span::current().context();
    opentelemetry::global::get_text_map_propagator(|p| {
        p.inject_context(&context, &mut MetadataInjector(metadata))
    });
}

/// The caller's trace context from a request's headers (an empty context when there is
/// none or traces are off).
pub fn extract(headers: &http::HeaderMap) -> opentelemetry::Context {
    if !enabled() {
        return opentelemetry::Context::new();
    }
    opentelemetry::global::get_text_map_propagator(|p| p.extract(&HeaderExtractor(headers)))
}

/// Makes `span` a child of the caller's span named in `headers`, if any (no-op when off).
pub fn set_parent_from(span: &tracing::Span, headers: &http::HeaderMap) {
    if !enabled() || !headers.contains_key("traceparent") {
        return;
    }
    let _ = span.set_parent(extract(headers));
}

struct MetadataInjector<'a>(&'a mut MetadataMap);

impl Injector for MetadataInjector<'_> {
    fn set(&mut self, key: &str, value: String) {
        if let (Ok(key), Ok(value)) = (
            MetadataKey::from_bytes(key.as_bytes()),
            MetadataValue::try_from(value.as_str()),
        ) {
            self.0.insert(key, value);
        }
    }
}

struct HeaderExtractor<'a>(&'a http::HeaderMap);

impl Extractor for HeaderExtractor<'_> {
    fn get(&self, key: &str) -> Option<&str> {
        self.0.get(key).and_then(|v| v.to_str().ok())
    }

    fn keys(&self) -> Vec<&str> {
        self.0.keys().map(|k| k.as_str()).collect()
    }
}

/// A tonic interceptor that [`inject`]s the current span's context into every request.
#[derive(Debug, Clone, Copy, Default)]
pub struct Propagate;

impl Interceptor for Propagate {
    fn call(
        &mut self,
        mut request: tonic::Request<()>,
    ) -> Result<tonic::Request<()>, tonic::Status> {
        inject(request.metadata_mut());
        Ok(request)
    }
}

/// A channel whose calls carry the caller's trace context.
pub type TracedChannel = InterceptedService<Channel, Propagate>;

/// Wraps `channel` so that every call on it carries the current span's trace context,
/// e.g. `TrajectoryServiceClient::new(rumbo_kit::trace::traced(channel))`.
pub fn traced(channel: Channel) -> TracedChannel {
    InterceptedService::new(channel, Propagate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_by_default_and_inject_is_a_no_op() {
        let config = TelemetryConfig::default();
        if std::env::var_os("OTEL_EXPORTER_OTLP_ENDPOINT").is_none()
            && std::env::var_os("OTEL_EXPORTER_OTLP_TRACES_ENDPOINT").is_none()
        {
            assert_eq!(endpoint(&config), None);
        }
        let set = TelemetryConfig {
            otlp_endpoint: Some("http://127.0.0.1:4317".into()),
        };
        assert_eq!(endpoint(&set).as_deref(), Some("http://127.0.0.1:4317"));
        let mut metadata = MetadataMap::new();
        inject(&mut metadata);
        assert!(
            metadata.is_empty(),
            "nothing is injected while traces are off"
        );
    }

    #[test]
    fn the_w3c_context_round_trips_through_metadata() {
        use opentelemetry::trace::{
            SpanContext, SpanId, TraceContextExt, TraceFlags, TraceId, TraceState,
        };
        let propagator = TraceContextPropagator::new();
        let trace_id = TraceId::from_hex("4bf92f3577b34da6a3ce929d0e0e4736").unwrap();
        let span_id = SpanId::from_hex("00f067aa0ba902b7").unwrap();
        let context = opentelemetry::Context::new().with_remote_span_context(SpanContext::new(
            trace_id,
            span_id,
            TraceFlags::SAMPLED,
            true,
            TraceState::default(),
        ));
        let mut metadata = MetadataMap::new();
        opentelemetry::propagation::TextMapPropagator::inject_context(
            &propagator,
            &context,
            &mut MetadataInjector(&mut metadata),
        );
        assert_eq!(
            metadata.get("traceparent").unwrap().to_str().unwrap(),
            "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01"
        );
        let headers = metadata.into_headers();
        let back = opentelemetry::propagation::TextMapPropagator::extract(
            &propagator,
            &HeaderExtractor(&headers),
        );
        let span = back.span();
        assert_eq!(span.span_context().trace_id(), trace_id);
        assert_eq!(span.span_context().span_id(), span_id);
        assert!(span.span_context().is_remote());
    }
}
