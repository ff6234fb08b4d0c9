//! Prometheus metrics of a rumbo server, served as OpenMetrics text on `/metrics`
//! (`[server] metrics_address`, off when unset).
//!
//! One process-wide [`Registry`]: [`rpc_duration`] for every RPC, the controller's real-time
//! loops ([`init_control_loop`], [`control_loop_tick`], [`control_beat`], [`control_loops`]),
//! and the services' own counters ([`LabeledCounter`], [`counter_family`]). Names and costs:
//! docs/kit.md, "Metrics".

use std::convert::Infallible;
use std::sync::{LazyLock, Mutex};
use std::time::Duration;

use prometheus_client::encoding::{EncodeLabelSet, text};
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
pub use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::{Metric, Registry};
use tokio::net::TcpListener;

/// The process's registry.
static REGISTRY: LazyLock<Mutex<Registry>> = LazyLock::new(|| Mutex::new(Registry::default()));

/// Registers `metric` (a clone sharing its state) under `name` with `help`.
/// Counters get `_total` appended by the encoder.
pub fn register(name: &str, help: &str, metric: impl Metric) {
    REGISTRY
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .register(name, help, metric);
}

/// A registered gauge (`set`, `inc`, `dec`), e.g. a component's up (1) or down (0).
/// Keep it in a `LazyLock` static.
pub fn gauge(name: &str, help: &str) -> Gauge {
    let gauge = Gauge::default();
    register(name, help, gauge.clone());
    gauge
}

/// A registered family of counters, e.g. `counter_family::<[(&str, &str); 1]>(
/// "rumbo_gateway_lease_changes", "…")` counted with
/// `.get_or_create(&[("change", "acquire")]).inc()`. Keep it in a `LazyLock` static.
pub fn counter_family<L>(name: &str, help: &str) -> Family<L, Counter>
where
    L: EncodeLabelSet + Clone + std::hash::Hash + Eq + std::fmt::Debug + Send + Sync + 'static,
{
    let family = Family::<L, Counter>::default();
    register(name, help, family.clone());
    family
}

/// A counter with one label of a fixed set of values, each listed (at 0) from the
/// start: `LabeledCounter::new("rumbo_planner_cache_lookups", "…", "result", &["hit",
/// "miss"])`, counted with `.inc("hit")`, shown as
/// `rumbo_planner_cache_lookups_total{result="hit"}`. Keep it in a `LazyLock` static.
pub struct LabeledCounter {
    family: Family<[(&'static str, &'static str); 1], Counter>,
    label: &'static str,
    /// The counters of the declared values, shared with the family (no lookup to count).
    known: Vec<(&'static str, Counter)>,
}

impl LabeledCounter {
    /// Registers a counter family `name` with `help`, labelled `label`, one counter per `values`.
    pub fn new(name: &str, help: &str, label: &'static str, values: &[&'static str]) -> Self {
        let family = counter_family(name, help);
        let known = values
            .iter()
            .map(|v| (*v, family.get_or_create_owned(&[(label, *v)])))
            .collect();
        Self {
            family,
            label,
            known,
        }
    }

    fn counter(&self, value: &'static str) -> Counter {
        match self.known.iter().find(|(v, _)| *v == value) {
            Some((_, c)) => c.clone(),
            None => self.family.get_or_create_owned(&[(self.label, value)]),
        }
    }

    /// Adds one to the counter of `value`.
    pub fn inc(&self, value: &'static str) {
        match self.known.iter().find(|(v, _)| *v == value) {
            Some((_, c)) => {
                c.inc();
            }
            None => {
                self.family.get_or_create(&[(self.label, value)]).inc();
            }
        }
    }

    /// The count of `value` so far.
    pub fn get(&self, value: &'static str) -> u64 {
        self.counter(value).get()
    }
}

/// The whole registry as OpenMetrics text (ends with `# EOF`).
pub fn render() -> String {
    // Touch the kit's own metrics so that they are listed even before their first use.
    LazyLock::force(&RPC);
    let mut out = String::new();
    let registry = REGISTRY.lock().unwrap_or_else(|e| e.into_inner());
    // Writing to a String cannot fail.
    let _ = text::encode(&mut out, &registry);
    out
}

/// The content type of [`render`]'s text.
pub const CONTENT_TYPE: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

/// Labels of [`rpc_duration`].
#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct RpcLabels {
    /// The gRPC path, `/package.Service/Method` (`unknown` for paths no service has).
    pub method: String,
    /// The final gRPC status code, e.g. `OK`, `NOT_FOUND`, `CANCELLED`.
    pub code: &'static str,
}

type RpcFamily = Family<RpcLabels, Histogram, fn() -> Histogram>;

struct LoopMetrics {
    period: Histogram,
    error: Histogram,
    beat: Histogram,
    loops: Gauge,
}

/// Bucket bounds (s) of RPC durations: 0.5 ms to 5 min (streams last long).
const RPC_BUCKETS: [f64; 18] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0,
    60.0, 120.0, 300.0,
];
/// Bucket bounds (s) of control-loop periods: 1 ms to 1 s (rates of 1 to 1000 Hz).
const PERIOD_BUCKETS: [f64; 14] = [
    0.001, 0.002, 0.005, 0.01, 0.02, 0.025, 0.04, 0.05, 0.075, 0.1, 0.2, 0.25, 0.5, 1.0,
];
/// Bucket bounds (s) of control-loop period errors |actual − nominal|: 50 µs to 100 ms.
const JITTER_BUCKETS: [f64; 12] = [
    0.00005, 0.0001, 0.00025, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25,
];

fn rpc_histogram() -> Histogram {
    Histogram::new(RPC_BUCKETS)
}

static RPC: LazyLock<RpcFamily> = LazyLock::new(|| {
    let rpc = RpcFamily::new_with_constructor(rpc_histogram as fn() -> Histogram);
    register(
        "rumbo_rpc_duration_seconds",
        "Server-side duration of an RPC by method and final status code, from the request \
         until its status is sent (for streams: until the stream ends)",
        rpc.clone(),
    );
    rpc
});

/// Registered on first use (or by [`init_control_loop`]): only the controller has them.
static LOOP: LazyLock<LoopMetrics> = LazyLock::new(|| {
    let period = Histogram::new(PERIOD_BUCKETS);
    register(
        "rumbo_control_loop_period_seconds",
        "Actual period between consecutive ticks of a real-time control loop",
        period.clone(),
    );
    let error = Histogram::new(JITTER_BUCKETS);
    register(
        "rumbo_control_loop_period_error_seconds",
        "Jitter of a real-time control loop: |actual - nominal period| of each tick",
        error.clone(),
    );
    let beat = Histogram::new(JITTER_BUCKETS);
    register(
        "rumbo_control_beat_duration_seconds",
        "Time one beat took to step every real-time control loop of its rate; near the \
         period, the controller is at its capacity",
        beat.clone(),
    );
    let loops = Gauge::default();
    register(
        "rumbo_control_loops",
        "Real-time control loops stepped on the beats now",
        loops.clone(),
    );
    LoopMetrics {
        period,
        error,
        beat,
        loops,
    }
});

/// Registers the control-loop histograms, so that a controller lists them before its
/// first real-time loop runs.
pub fn init_control_loop() {
    LazyLock::force(&LOOP);
}

/// Records one RPC: its method path, final status code and duration.
pub fn rpc_duration(method: &str, code: tonic::Code, elapsed: Duration) {
    // Paths no service serves come back UNIMPLEMENTED from the router; one label for all
    // of them keeps a scanner from growing the label set without bound.
    let method = if code == tonic::Code::Unimplemented {
        "unknown"
    } else {
        method
    };
    RPC.get_or_create(&RpcLabels {
        method: method.to_owned(),
        code: code_name(code),
    })
    .observe(elapsed.as_secs_f64());
}

/// Records one tick of a real-time control loop: the time since the previous tick
/// (`actual`) against the loop's `nominal` period. Goes to
/// `rumbo_control_loop_period_seconds` and, as |actual − nominal|, to
/// `rumbo_control_loop_period_error_seconds`.
pub fn control_loop_tick(actual: Duration, nominal: Duration) {
    let actual_s = actual.as_secs_f64();
    LOOP.period.observe(actual_s);
    LOOP.error.observe((actual_s - nominal.as_secs_f64()).abs());
}

/// Records one beat of real-time loops: how long stepping them took
/// (`rumbo_control_beat_duration_seconds`).
pub fn control_beat(work: Duration) {
    LOOP.beat.observe(work.as_secs_f64());
}

/// Sets how many real-time loops the beats hold now (`rumbo_control_loops`).
pub fn control_loops(loops: usize) {
    LOOP.loops.set(i64::try_from(loops).unwrap_or(i64::MAX));
}

/// The canonical upper-case name of a gRPC status code.
pub fn code_name(code: tonic::Code) -> &'static str {
    use tonic::Code::*;
    match code {
        Ok => "OK",
        Cancelled => "CANCELLED",
        Unknown => "UNKNOWN",
        InvalidArgument => "INVALID_ARGUMENT",
        DeadlineExceeded => "DEADLINE_EXCEEDED",
        NotFound => "NOT_FOUND",
        AlreadyExists => "ALREADY_EXISTS",
        PermissionDenied => "PERMISSION_DENIED",
        ResourceExhausted => "RESOURCE_EXHAUSTED",
        FailedPrecondition => "FAILED_PRECONDITION",
        Aborted => "ABORTED",
        OutOfRange => "OUT_OF_RANGE",
        Unimplemented => "UNIMPLEMENTED",
        Internal => "INTERNAL",
        Unavailable => "UNAVAILABLE",
        DataLoss => "DATA_LOSS",
        Unauthenticated => "UNAUTHENTICATED",
    }
}

/// Serves `GET /metrics` (and `/`) on `listener` until the process ends: one small
/// HTTP/1.1 connection task per scraper; other paths are 404, other methods 405.
pub async fn serve(listener: TcpListener) {
    use hyper::service::service_fn;
    use hyper_util::rt::TokioIo;
    loop {
        let (stream, peer) = match listener.accept().await {
            Ok(c) => c,
            Err(err) => {
                tracing::warn!(error = %err, "metrics: accept failed");
                tokio::time::sleep(Duration::from_millis(100)).await;
                continue;
            }
        };
        tokio::spawn(async move {
            let service = service_fn(|req: http::Request<hyper::body::Incoming>| async move {
                Ok::<_, Infallible>(answer(req.method(), req.uri().path()))
            });
            if let Err(err) = hyper::server::conn::http1::Builder::new()
                .serve_connection(TokioIo::new(stream), service)
                .await
            {
                tracing::debug!(%peer, error = %err, "metrics connection ended");
            }
        });
    }
}

fn answer(method: &http::Method, path: &str) -> http::Response<String> {
    let reply = |status: http::StatusCode, content_type: &str, body: String| {
        http::Response::builder()
            .status(status)
            .header(http::header::CONTENT_TYPE, content_type)
            .body(body)
            .expect("a valid response")
    };
    if path != "/metrics" && path != "/" {
        return reply(
            http::StatusCode::NOT_FOUND,
            "text/plain",
            "not found: metrics are on /metrics\n".into(),
        );
    }
    if method != http::Method::GET && method != http::Method::HEAD {
        return reply(
            http::StatusCode::METHOD_NOT_ALLOWED,
            "text/plain",
            "only GET\n".into(),
        );
    }
    reply(http::StatusCode::OK, CONTENT_TYPE, render())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The value of a sample line `name{labels} value` whose name and labels start with
    /// `prefix`.
    fn sample(text: &str, prefix: &str) -> Option<f64> {
        text.lines()
            .find(|l| l.starts_with(prefix))
            .and_then(|l| l.rsplit(' ').next())
            .and_then(|v| v.parse().ok())
    }

    #[test]
    fn rpcs_and_loop_ticks_show_in_the_text() {
        let method = "/rumbo.test.v1.Metrics/Unit";
        rpc_duration(method, tonic::Code::Ok, Duration::from_millis(3));
        rpc_duration(method, tonic::Code::Ok, Duration::from_millis(30));
        rpc_duration(method, tonic::Code::NotFound, Duration::from_millis(1));
        rpc_duration("/no.Such/Thing", tonic::Code::Unimplemented, Duration::ZERO);
        control_loop_tick(Duration::from_micros(100_700), Duration::from_millis(100));
        control_beat(Duration::from_micros(1_500));
        control_loops(500);
        let text = render();
        let count = format!("rumbo_rpc_duration_seconds_count{{method=\"{method}\",code=\"OK\"}}");
        assert_eq!(sample(&text, &count), Some(2.0), "{text}");
        let le = format!(
            "rumbo_rpc_duration_seconds_bucket{{le=\"0.005\",method=\"{method}\",code=\"OK\"}}"
        );
        assert_eq!(
            sample(&text, &le),
            Some(1.0),
            "3 ms is under 5 ms, 30 ms is not: {text}"
        );
        let nf =
            format!("rumbo_rpc_duration_seconds_count{{method=\"{method}\",code=\"NOT_FOUND\"}}");
        assert_eq!(sample(&text, &nf), Some(1.0), "{text}");
        assert!(
            !text.contains("/no.Such/Thing"),
            "unknown paths are folded: {text}"
        );
        assert!(
            text.contains("method=\"unknown\",code=\"UNIMPLEMENTED\""),
            "{text}"
        );
        // 0.7 ms of jitter falls in the 1 ms bucket, not the 0.5 ms one.
        assert!(
            sample(
                &text,
                "rumbo_control_loop_period_error_seconds_bucket{le=\"0.001\"}"
            )
            .unwrap()
                >= 1.0
        );
        assert!(sample(&text, "rumbo_control_loop_period_seconds_count").unwrap() >= 1.0);
        // 1.5 ms of beat work falls in the 2 ms bucket, not the 1 ms one.
        let beat = |le: &str| {
            sample(
                &text,
                &format!("rumbo_control_beat_duration_seconds_bucket{{le=\"{le}\"}}"),
            )
            .unwrap()
        };
        assert!(
            beat("0.002") >= 1.0 && beat("0.002") > beat("0.001"),
            "{text}"
        );
        assert_eq!(sample(&text, "rumbo_control_loops "), Some(500.0), "{text}");
        assert!(text.ends_with("# EOF\n"), "OpenMetrics text ends with EOF");
    }

    #[test]
    fn labeled_counters_list_every_value_from_the_start() {
        let c = LabeledCounter::new(
            "rumbo_test_lookups",
            "Lookups, for the test",
            "result",
            &["hit", "miss"],
        );
        let text = render();
        assert_eq!(
            sample(&text, "rumbo_test_lookups_total{result=\"hit\"}"),
            Some(0.0),
            "{text}"
        );
        c.inc("hit");
        c.inc("hit");
        c.inc("miss");
        assert_eq!((c.get("hit"), c.get("miss")), (2, 1));
        let text = render();
        assert_eq!(
            sample(&text, "rumbo_test_lookups_total{result=\"hit\"}"),
            Some(2.0),
            "{text}"
        );
        assert_eq!(
            sample(&text, "rumbo_test_lookups_total{result=\"miss\"}"),
            Some(1.0),
            "{text}"
        );
    }

    #[test]
    fn service_counters_register_once_and_count() {
        let family = counter_family::<[(&'static str, &'static str); 1]>(
            "rumbo_test_things",
            "Things, for the test",
        );
        family.get_or_create(&[("kind", "a")]).inc();
        family.get_or_create(&[("kind", "a")]).inc();
        let text = render();
        assert_eq!(
            sample(&text, "rumbo_test_things_total{kind=\"a\"}"),
            Some(2.0),
            "{text}"
        );
    }

    #[tokio::test]
    async fn the_endpoint_serves_the_text_over_http() {
        use tokio::io::{AsyncReadExt, AsyncWriteExt};
        rpc_duration(
            "/rumbo.test.v1.Metrics/Http",
            tonic::Code::Ok,
            Duration::from_millis(1),
        );
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        tokio::spawn(serve(listener));
        let get = |path: &'static str| async move {
            let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
            s.write_all(
                format!("GET {path} HTTP/1.1\r\nhost: x\r\nconnection: close\r\n\r\n").as_bytes(),
            )
            .await
            .unwrap();
            let mut out = String::new();
            s.read_to_string(&mut out).await.unwrap();
            out
        };
        let ok = get("/metrics").await;
        assert!(ok.starts_with("HTTP/1.1 200"), "{ok}");
        assert!(ok.contains("application/openmetrics-text"), "{ok}");
        assert!(
            ok.contains("method=\"/rumbo.test.v1.Metrics/Http\""),
            "{ok}"
        );
        let missing = get("/nope").await;
        assert!(missing.starts_with("HTTP/1.1 404"), "{missing}");
    }
}
