//! The global tower layer in front of every rumbo server.
//!
//! [`RpcLayer`] does, for every RPC, in one place: the **deadline** (the caller's, capped by
//! `server.max_deadline`, over the whole call and stream; [`Deadline`] in the extensions),
//! **load shedding** (`server.max_concurrent_requests`, health exempt), **shutdown** (new RPCs
//! and open streams answered UNAVAILABLE), **tracing** (one `rpc` span, an OpenTelemetry server
//! span when traces are on) and **metrics** (`rumbo_rpc_duration_seconds{method,code}`). Each in
//! detail, and why tower's own layers would not do: docs/kit.md, "The global layer".

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use bytes::Bytes;
use http_body::Frame;
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tokio::time::{Instant, Sleep};
use tonic::body::Body;
use tonic::{Code, Status};
use tower::{Layer, Service};
use tracing::Instrument;

use crate::shutdown::Shutdown;
use crate::{metrics, trace};

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The deadline of the current RPC, in the request's extensions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Deadline(pub Instant);

/// Path prefix of the health service, exempt from load shedding.
const HEALTH_PREFIX: &str = "/grpc.health.v1.Health/";

/// See the module documentation.
#[derive(Clone, Debug)]
pub struct RpcLayer {
    shared: Arc<Shared>,
}

#[derive(Debug)]
struct Shared {
    permits: Arc<Semaphore>,
    max_concurrent: usize,
    max_deadline: Option<Duration>,
    shutdown: Shutdown,
}

impl RpcLayer {
    /// `max_deadline` of `None` means no cap (only the caller's `grpc-timeout` applies).
    pub fn new(max_concurrent: usize, max_deadline: Option<Duration>, shutdown: Shutdown) -> Self {
        Self {
            shared: Arc::new(Shared {
                permits: Arc::new(Semaphore::new(max_concurrent)),
                max_concurrent,
                max_deadline,
                shutdown,
            }),
        }
    }
}

impl<S> Layer<S> for RpcLayer {
    type Service = RpcService<S>;
    fn layer(&self, inner: S) -> Self::Service {
        RpcService {
            inner,
            shared: self.shared.clone(),
        }
    }
}

/// The service [`RpcLayer`] makes.
#[derive(Clone, Debug)]
pub struct RpcService<S> {
    inner: S,
    shared: Arc<Shared>,
}

fn status_response(status: Status) -> http::Response<Body> {
    status.into_http::<Body>()
}

impl<S, B> Service<http::Request<Body>> for RpcService<S>
where
    S: Service<http::Request<Body>, Response = http::Response<B>> + Clone + Send + 'static,
    S::Future: Send + 'static,
    S::Error: Into<BoxError>,
    B: http_body::Body<Data = Bytes> + Send + 'static,
    B::Error: Into<BoxError>,
{
    type Response = http::Response<Body>;
    type Error = BoxError;
    type Future = Pin<Box<dyn Future<Output = Result<Self::Response, BoxError>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx).map_err(Into::into)
    }

    fn call(&mut self, mut req: http::Request<Body>) -> Self::Future {
        let started = Instant::now();
        let shared = self.shared.clone();
        let method = req.uri().path().to_owned();
        let immediate = |status: Status| -> Self::Future {
            metrics::rpc_duration(&method, status.code(), started.elapsed());
            Box::pin(async move { Ok(status_response(status)) })
        };

        if shared.shutdown.is_triggered() {
            return immediate(Status::unavailable("the server is shutting down"));
        }
        let caller_timeout = match parse_grpc_timeout(req.headers()) {
            Ok(t) => t,
            Err(bad) => {
                return immediate(Status::invalid_argument(format!(
                    "grpc-timeout header {bad:?} is not a valid gRPC timeout"
                )));
            }
        };
        let timeout = match (caller_timeout, shared.max_deadline) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let deadline = timeout.map(|t| Instant::now() + t);
        let permit = if method.starts_with(HEALTH_PREFIX) {
            None
        } else {
            match shared.permits.clone().try_acquire_owned() {
                Ok(permit) => Some(permit),
                Err(_) => {
                    tracing::warn!(%method, limit = shared.max_concurrent, "shedding load");
                    return immediate(Status::resource_exhausted(format!(
                        "server busy: {} requests in flight (server.max_concurrent_requests); retry later",
                        shared.max_concurrent
                    )));
                }
            }
        };
        if let Some(d) = deadline {
            req.extensions_mut().insert(Deadline(d));
        }

        let span = tracing::info_span!(
            "rpc",
            %method,
            otel.name = method.strip_prefix('/').unwrap_or(&method),
            otel.kind = "server",
            rpc.system = "grpc",
            rpc.grpc.status_code = tracing::field::Empty,
            otel.status_code = tracing::field::Empty,
        );
        trace::set_parent_from(&span, req.headers());
        // The clone is ready (tower's readiness contract moves to the clone we keep).
        let clone = self.inner.clone();
        let mut inner = std::mem::replace(&mut self.inner, clone);
        let fut = inner.call(req);
        let shutdown = shared.shutdown.clone();
        let mut finish = Finish {
            method,
            started,
            span: span.clone(),
            header_code: None,
            done: false,
        };
        Box::pin(
            async move {
                let result = match deadline {
                    Some(d) => match tokio::time::timeout_at(d, fut).await {
                        Ok(r) => r,
                        Err(_) => {
                            tracing::info!(elapsed = ?started.elapsed(), "deadline exceeded");
                            finish.record(Code::DeadlineExceeded);
                            return Ok(status_response(deadline_status(timeout)));
                        }
                    },
                    None => fut.await,
                };
                let response = match result {
                    Ok(response) => response,
                    Err(err) => {
                        finish.record(Code::Internal);
                        return Err(err.into());
                    }
                };
                tracing::debug!(elapsed = ?started.elapsed(), "rpc answered");
                let (parts, body) = response.into_parts();
                // A trailers-only response (an error from the handler) has its status here.
                finish.header_code = grpc_status(&parts.headers);
                // Such a body is empty and already ended: no one will poll it.
                if let Some(code) = finish.header_code
                    && http_body::Body::is_end_stream(&body)
                {
                    finish.record(code);
                }
                let body = GuardedBody {
                    inner: Box::pin(body),
                    deadline: deadline.map(|d| Box::pin(tokio::time::sleep_until(d))),
                    timeout,
                    shutdown: Box::pin(shutdown.wait_owned()),
                    permit,
                    done: false,
                    finish,
                };
                Ok(http::Response::from_parts(parts, Body::new(body)))
            }
            .instrument(span),
        )
    }
}

fn deadline_status(timeout: Option<Duration>) -> Status {
    let secs = timeout.map(|t| t.as_secs_f64()).unwrap_or_default();
    Status::deadline_exceeded(format!("deadline of {secs:.3} s exceeded"))
}

/// The `grpc-status` in `headers`, if any.
fn grpc_status(headers: &http::HeaderMap) -> Option<Code> {
    headers
        .get("grpc-status")
        .map(|v| Code::from_bytes(v.as_bytes()))
}

/// The end of one RPC: records its duration and status code once (in the metrics and on
/// its span), and holds the span open until then. Dropped unrecorded — the client went
/// away mid-stream — it records CANCELLED.
struct Finish {
    method: String,
    started: Instant,
    span: tracing::Span,
    /// The status of a trailers-only response.
    header_code: Option<Code>,
    done: bool,
}

impl Finish {
    fn record(&mut self, code: Code) {
        if std::mem::replace(&mut self.done, true) {
            return;
        }
        metrics::rpc_duration(&self.method, code, self.started.elapsed());
        self.span.record("rpc.grpc.status_code", code as i64);
        // Server errors by OpenTelemetry's gRPC conventions.
        if matches!(
            code,
            Code::Unknown
                | Code::DeadlineExceeded
                | Code::Unimplemented
                | Code::Internal
                | Code::Unavailable
                | Code::DataLoss
        ) {
            self.span.record("otel.status_code", "ERROR");
        }
    }
}

impl Drop for Finish {
    fn drop(&mut self) {
        self.record(Code::Cancelled);
    }
}

/// A response body that ends itself at the deadline or on shutdown, holds the
/// concurrency permit until it ends, and records the call when it ends.
struct GuardedBody<B> {
    inner: Pin<Box<B>>,
    deadline: Option<Pin<Box<Sleep>>>,
    timeout: Option<Duration>,
    shutdown: Pin<Box<tokio_util::sync::WaitForCancellationFutureOwned>>,
    permit: Option<OwnedSemaphorePermit>,
    done: bool,
    finish: Finish,
}

impl<B> GuardedBody<B> {
    fn end_with(&mut self, status: Status) -> Poll<Option<Result<Frame<Bytes>, BoxError>>> {
        self.done = true;
        self.permit = None;
        self.finish.record(status.code());
        Poll::Ready(Some(Ok(Frame::trailers(status_trailers(status)))))
    }
}

impl<B> http_body::Body for GuardedBody<B>
where
    B: http_body::Body<Data = Bytes> + Send + 'static,
    B::Error: Into<BoxError>,
{
    type Data = Bytes;
    type Error = BoxError;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, Self::Error>>> {
        let this = self.get_mut();
        if this.done {
            return Poll::Ready(None);
        }
        if let Poll::Ready(frame) = this.inner.as_mut().poll_frame(cx) {
            return match frame {
                None => {
                    this.done = true;
                    this.permit = None;
                    let code = this.finish.header_code.unwrap_or(Code::Unknown);
                    this.finish.record(code);
                    Poll::Ready(None)
                }
                Some(Ok(frame)) => {
                    if let Some(trailers) = frame.trailers_ref() {
                        this.done = true;
                        this.permit = None;
                        let code = grpc_status(trailers)
                            .or(this.finish.header_code)
                            .unwrap_or(Code::Unknown);
                        this.finish.record(code);
                    }
                    Poll::Ready(Some(Ok(frame)))
                }
                Some(Err(err)) => {
                    this.done = true;
                    this.permit = None;
                    this.finish.record(Code::Internal);
                    Poll::Ready(Some(Err(err.into())))
                }
            };
        }
        if let Some(sleep) = this.deadline.as_mut()
            && sleep.as_mut().poll(cx).is_ready()
        {
            tracing::info!("deadline exceeded while streaming");
            let status = deadline_status(this.timeout);
            return this.end_with(status);
        }
        if this.shutdown.as_mut().poll(cx).is_ready() {
            return this.end_with(Status::unavailable("the server is shutting down"));
        }
        Poll::Pending
    }

    fn is_end_stream(&self) -> bool {
        self.done || self.inner.is_end_stream()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}

/// The `grpc-status`, `grpc-message` (percent-encoded by tonic) and details of `status`,
/// as trailers.
fn status_trailers(status: Status) -> http::HeaderMap {
    let mut trailers = http::HeaderMap::new();
    for (name, value) in status.into_http::<()>().headers() {
        if name.as_str().starts_with("grpc-") {
            trailers.insert(name.clone(), value.clone());
        }
    }
    trailers
}

/// Parses a `grpc-timeout` header (`1*8DIGIT unit`, unit one of H M S m u n).
/// `Ok(None)` when absent, `Err(value)` when malformed.
pub fn parse_grpc_timeout(headers: &http::HeaderMap) -> Result<Option<Duration>, String> {
    let Some(value) = headers.get("grpc-timeout") else {
        return Ok(None);
    };
    let text = value.to_str().map_err(|_| format!("{value:?}"))?;
    let bad = || text.to_owned();
    if text.len() < 2 || text.len() > 9 {
        return Err(bad());
    }
    let (digits, unit) = text.split_at(text.len() - 1);
    if !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    let n: u64 = digits.parse().map_err(|_| bad())?;
    let d = match unit {
        "H" => Duration::from_secs(n * 3600),
        "M" => Duration::from_secs(n * 60),
        "S" => Duration::from_secs(n),
        "m" => Duration::from_millis(n),
        "u" => Duration::from_micros(n),
        "n" => Duration::from_nanos(n),
        _ => return Err(bad()),
    };
    Ok(Some(d))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(v: &str) -> http::HeaderMap {
        let mut h = http::HeaderMap::new();
        h.insert("grpc-timeout", v.parse().unwrap());
        h
    }

    #[test]
    fn parses_every_unit() {
        assert_eq!(
            parse_grpc_timeout(&headers("2H")).unwrap(),
            Some(Duration::from_secs(7200))
        );
        assert_eq!(
            parse_grpc_timeout(&headers("3M")).unwrap(),
            Some(Duration::from_secs(180))
        );
        assert_eq!(
            parse_grpc_timeout(&headers("4S")).unwrap(),
            Some(Duration::from_secs(4))
        );
        assert_eq!(
            parse_grpc_timeout(&headers("250m")).unwrap(),
            Some(Duration::from_millis(250))
        );
        assert_eq!(
            parse_grpc_timeout(&headers("99999999u")).unwrap(),
            Some(Duration::from_micros(99_999_999))
        );
        assert_eq!(
            parse_grpc_timeout(&headers("7n")).unwrap(),
            Some(Duration::from_nanos(7))
        );
        assert_eq!(parse_grpc_timeout(&http::HeaderMap::new()).unwrap(), None);
    }

    #[test]
    fn rejects_malformed_timeouts() {
        for bad in ["", "m", "12", "1x", "-1S", "123456789S", "1.5S"] {
            let mut h = http::HeaderMap::new();
            h.insert("grpc-timeout", http::HeaderValue::from_str(bad).unwrap());
            assert!(parse_grpc_timeout(&h).is_err(), "{bad:?} accepted");
        }
    }

    /// A body of fixed frames.
    struct Frames(std::collections::VecDeque<Frame<Bytes>>);

    impl http_body::Body for Frames {
        type Data = Bytes;
        type Error = BoxError;
        fn poll_frame(
            mut self: Pin<&mut Self>,
            _: &mut Context<'_>,
        ) -> Poll<Option<Result<Frame<Bytes>, BoxError>>> {
            Poll::Ready(self.0.pop_front().map(Ok))
        }
    }

    async fn drain(body: Body) {
        let mut body = std::pin::pin!(body);
        while let Some(frame) =
            futures::future::poll_fn(|cx| http_body::Body::poll_frame(body.as_mut(), cx)).await
        {
            frame.unwrap();
        }
    }

    fn count(text: &str, method: &str, code: &str) -> f64 {
        let series =
            format!("rumbo_rpc_duration_seconds_count{{method=\"{method}\",code=\"{code}\"}} ");
        text.lines()
            .find_map(|l| l.strip_prefix(&series))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.0)
    }

    #[tokio::test]
    async fn every_call_is_timed_with_its_final_status() {
        use tower::ServiceExt;
        let handler = tower::service_fn(|req: http::Request<Body>| async move {
            let response = match req.uri().path() {
                // An error from the handler: a trailers-only response.
                "/rumbo.test.v1.Layer/Missing" => Status::not_found("no such thing").into_http(),
                // A reply then OK trailers; or a stream that never ends.
                path => {
                    let mut trailers = http::HeaderMap::new();
                    trailers.insert("grpc-status", "0".parse().unwrap());
                    let mut frames = std::collections::VecDeque::from([Frame::data(
                        Bytes::from_static(b"\0\0\0\0\0"),
                    )]);
                    if path == "/rumbo.test.v1.Layer/Found" {
                        frames.push_back(Frame::trailers(trailers));
                    }
                    http::Response::new(Body::new(Frames(frames)))
                }
            };
            Ok::<_, std::convert::Infallible>(response)
        });
        let service = RpcLayer::new(8, None, Shutdown::new()).layer(handler);
        let call = |path: &'static str| {
            let service = service.clone();
            async move {
                let request = http::Request::builder()
                    .uri(format!("http://x{path}"))
                    .body(Body::empty())
                    .unwrap();
                service.oneshot(request).await.unwrap().into_body()
            }
        };
        drain(call("/rumbo.test.v1.Layer/Found").await).await;
        drain(call("/rumbo.test.v1.Layer/Missing").await).await;
        // The client goes away after the first message of a stream.
        let mut body = Box::pin(call("/rumbo.test.v1.Layer/Stream").await);
        futures::future::poll_fn(|cx| http_body::Body::poll_frame(body.as_mut(), cx))
            .await
            .unwrap()
            .unwrap();
        let text = crate::metrics::render();
        assert_eq!(
            count(&text, "/rumbo.test.v1.Layer/Stream", "CANCELLED"),
            0.0,
            "still open"
        );
        drop(body);
        let text = crate::metrics::render();
        assert_eq!(
            count(&text, "/rumbo.test.v1.Layer/Found", "OK"),
            1.0,
            "{text}"
        );
        assert_eq!(
            count(&text, "/rumbo.test.v1.Layer/Missing", "NOT_FOUND"),
            1.0,
            "{text}"
        );
        assert_eq!(
            count(&text, "/rumbo.test.v1.Layer/Stream", "CANCELLED"),
            1.0,
            "{text}"
        );
        assert_eq!(
            count(&text, "/rumbo.test.v1.Layer/Found", "UNKNOWN"),
            0.0,
            "{text}"
        );
    }
}
