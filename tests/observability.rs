//! Metrics and traces through the five real binaries (issue #9): every service serves
//! Prometheus metrics on `server.metrics_address`, and with an OTLP collector configured
//! one `Navigate` is one trace across planner → trajectory → controller → gateway.
//!
//! One lab for both (starting five processes is the expensive part): the services get
//! `RUMBO_<SVC>_SERVER__METRICS_ADDRESS=127.0.0.1:0` and `OTEL_EXPORTER_OTLP_ENDPOINT`
//! (an in-test OTLP/gRPC collector) through the environment the lab's children inherit.
//!
//! `cargo test -p rumbo-contract-tests --test observability -- --nocapture`
//! (after `cargo build --workspace --bins`).

use std::collections::{BTreeSet, HashMap};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::StreamExt;
use opentelemetry_proto::tonic::collector::trace::v1::trace_service_server::{
    TraceService, TraceServiceServer,
};
use opentelemetry_proto::tonic::collector::trace::v1::{
    ExportTraceServiceRequest, ExportTraceServiceResponse,
};
use opentelemetry_proto::tonic::common::v1::any_value::Value;
use rumbo_contract_tests::binary;
use rumbo_contract_tests::metrics::{self, scrape, value};
use rumbo_lab::experiment;
use rumbo_lab::scenario;
use rumbo_lab::stack::Lab;
use rumbo_proto::common::v1 as common;
use rumbo_proto::gateway::v1 as gw;
use rumbo_proto::planner::v1 as pb;
use tokio_stream::wrappers::ReceiverStream;

const SERVICES: [&str; 5] = [
    "planner",
    "trajectory",
    "controller",
    "gateway",
    "simulator",
];

fn scenarios() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn bin_dir() -> std::path::PathBuf {
    binary("rumbo-planner").parent().unwrap().to_path_buf()
}

/// One span as the collector received it.
#[derive(Debug, Clone)]
struct Span {
    service: String,
    name: String,
    trace: Vec<u8>,
    id: Vec<u8>,
    parent: Vec<u8>,
}

/// An OTLP/gRPC trace collector that keeps every span.
#[derive(Clone, Default)]
struct Collector {
    spans: Arc<Mutex<Vec<Span>>>,
}

#[tonic::async_trait]
impl TraceService for Collector {
    async fn export(
        &self,
        request: tonic::Request<ExportTraceServiceRequest>,
    ) -> Result<tonic::Response<ExportTraceServiceResponse>, tonic::Status> {
        let mut spans = self.spans.lock().unwrap();
        for rs in request.into_inner().resource_spans {
            let service = rs
                .resource
                .iter()
                .flat_map(|r| &r.attributes)
                .find(|kv| kv.key == "service.name")
                .and_then(|kv| match kv.value.as_ref()?.value.as_ref()? {
                    Value::StringValue(s) => Some(s.clone()),
                    _ => None,
                })
                .unwrap_or_default();
            for ss in rs.scope_spans {
                for s in ss.spans {
                    spans.push(Span {
                        service: service.clone(),
                        name: s.name,
                        trace: s.trace_id,
                        id: s.span_id,
                        parent: s.parent_span_id,
                    });
                }
            }
        }
        Ok(tonic::Response::new(ExportTraceServiceResponse::default()))
    }
}

fn rpc_count(text: &str, method: &str) -> f64 {
    value(
        text,
        "rumbo_rpc_duration_seconds_count",
        &[("method", method)],
    )
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_per_service_and_one_trace_per_navigate() {
    let collector_socket = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    collector_socket.set_nonblocking(true).unwrap();
    let collector_addr = collector_socket.local_addr().unwrap();
    // Every service serves metrics on a port of its own and exports its spans here.
    let mut env: Vec<(String, String)> = SERVICES
        .iter()
        .map(|s| {
            (
                format!("RUMBO_{}_SERVER__METRICS_ADDRESS", s.to_ascii_uppercase()),
                "127.0.0.1:0".to_owned(),
            )
        })
        .collect();
    env.push((
        "OTEL_EXPORTER_OTLP_ENDPOINT".to_owned(),
        format!("http://{collector_addr}"),
    ));
    env.push(("OTEL_BSP_SCHEDULE_DELAY".to_owned(), "200".to_owned()));
    run(collector_socket, &env).await;
}

async fn run(collector_socket: std::net::TcpListener, env: &[(String, String)]) {
    let collector = Collector::default();
    let listener = tokio::net::TcpListener::from_std(collector_socket).unwrap();
    tokio::spawn(
        tonic::transport::Server::builder()
            .add_service(TraceServiceServer::new(collector.clone()))
            .serve_with_incoming(tokio_stream::wrappers::TcpListenerStream::new(listener)),
    );

    let s = scenario::mission(&scenarios()).unwrap();
    let start = experiment::mission_start(&s);
    let robot = experiment::robot("e3", &s.robot, &s.noise, start).unwrap();
    let lab = Lab::start_with_env(&bin_dir(), &[robot], "warn", env)
        .await
        .unwrap();
    let mut addresses = HashMap::new();
    for p in [
        &lab.planner,
        &lab.trajectory,
        &lab.controller,
        &lab.gateway,
        &lab.simulator,
    ] {
        addresses.insert(p.name, metrics::address(p.name, || p.stderr()).await);
    }
    println!("metrics endpoints: {addresses:?}");

    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    let map = experiment::bench_map(&scenarios().join(&s.map), "e3").unwrap();
    planner
        .put_map(pb::PutMapRequest { map: Some(map) })
        .await
        .unwrap();

    // (1a) A repeated Plan on the stored map hits the configuration-space cache.
    let cache = |text: &str, result| {
        value(
            text,
            "rumbo_planner_cache_lookups_total",
            &[("result", result)],
        )
    };
    let before = scrape(&addresses["planner"]).await;
    let plan = pb::PlanRequest {
        map_source: Some(pb::plan_request::MapSource::MapId("e3".into())),
        start: Some(common::Vec2 {
            x: start.x,
            y: start.y,
        }),
        goal: Some(common::Vec2 { x: -1.0, y: 0.0 }),
        ..Default::default()
    };
    for _ in 0..2 {
        planner.plan(plan.clone()).await.unwrap();
    }
    let after = scrape(&addresses["planner"]).await;
    println!(
        "planner cache: hits {} → {}, misses {} → {}",
        cache(&before, "hit"),
        cache(&after, "hit"),
        cache(&before, "miss"),
        cache(&after, "miss")
    );
    assert!(
        cache(&after, "hit") >= cache(&before, "hit") + 1.0,
        "the repeated Plan hit the cache:\n{after}"
    );
    assert!(
        rpc_count(&after, "/rumbo.planner.v1.PlannerService/Plan")
            - rpc_count(&before, "/rumbo.planner.v1.PlannerService/Plan")
            == 2.0,
        "both Plans are in the latency histogram:\n{after}"
    );
    assert_eq!(
        value(
            &after,
            "rumbo_rpc_duration_seconds_count",
            &[
                ("method", "/rumbo.planner.v1.PlannerService/Plan"),
                ("code", "OK")
            ]
        ),
        2.0
    );

    // An error is timed under its code (a trailers-only response).
    let missing = planner
        .plan(pb::PlanRequest {
            map_source: Some(pb::plan_request::MapSource::MapId("no-such-map".into())),
            ..plan.clone()
        })
        .await
        .unwrap_err();
    assert_eq!(missing.code(), tonic::Code::NotFound, "{missing:?}");
    let text = scrape(&addresses["planner"]).await;
    assert_eq!(
        value(
            &text,
            "rumbo_rpc_duration_seconds_count",
            &[
                ("method", "/rumbo.planner.v1.PlannerService/Plan"),
                ("code", "NOT_FOUND")
            ]
        ),
        1.0,
        "{text}"
    );

    // (2) One Navigate (E3's mission to (-1, 0)), to its end.
    let navigate = pb::NavigateRequest {
        robot_id: "e3".into(),
        map_source: Some(pb::navigate_request::MapSource::MapId("e3".into())),
        goal: Some(common::Vec2 { x: -1.0, y: 0.0 }),
        ..Default::default()
    };
    let events: Vec<pb::NavigateResponse> = planner
        .navigate(navigate)
        .await
        .unwrap()
        .into_inner()
        .map(|e| e.unwrap())
        .collect()
        .await;
    use pb::mission_event::Event;
    assert!(
        matches!(
            events.last().and_then(|e| e.event.as_ref()?.event.as_ref()),
            Some(Event::Arrived(_))
        ),
        "the mission arrived: {:?}",
        events.last()
    );

    // (1b) A pilot whose Control stream ends while it holds the lease trips the watchdog.
    let mut gateway = gw::robot_gateway_service_client::RobotGatewayServiceClient::new(
        lab.gateway.channel.clone(),
    );
    let gateway_before = scrape(&addresses["gateway"]).await;
    let lease = gateway
        .acquire_lease(Lab::authed(gw::AcquireLeaseRequest {
            robot_id: "e3".into(),
            holder: "observability-test".into(),
            ttl: 5.0,
        }))
        .await
        .unwrap()
        .into_inner()
        .lease
        .unwrap();
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    let mut replies = gateway
        .control(Lab::authed(ReceiverStream::new(rx)))
        .await
        .unwrap()
        .into_inner();
    tx.send(gw::ControlRequest {
        robot_id: "e3".into(),
        lease: lease.token.clone(),
        command: Some(common::MotionCommand {
            command: Some(common::motion_command::Command::Twist(common::Twist {
                v: 0.0,
                omega: 0.0,
            })),
            hold: 0.05,
        }),
    })
    .await
    .unwrap();
    tokio::time::timeout(Duration::from_secs(5), replies.message())
        .await
        .expect("a Control reply")
        .unwrap()
        .expect("a Control reply");
    drop(tx);
    let _ = tokio::time::timeout(Duration::from_secs(5), replies.message()).await;
    gateway
        .release_lease(Lab::authed(gw::ReleaseLeaseRequest {
            robot_id: "e3".into(),
            token: lease.token,
        }))
        .await
        .ok();
    let stops = |t: &str| {
        value(
            t,
            "rumbo_gateway_watchdog_stops_total",
            &[("reason", "stream_end")],
        )
    };
    let leases = |t: &str, change| {
        value(
            t,
            "rumbo_gateway_lease_changes_total",
            &[("change", change)],
        )
    };
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    let gateway_after = loop {
        let text = scrape(&addresses["gateway"]).await;
        if stops(&text) > stops(&gateway_before) || tokio::time::Instant::now() > deadline {
            break text;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    println!(
        "gateway: watchdog stops (stream end) {} → {}, leases acquired {} released {}",
        stops(&gateway_before),
        stops(&gateway_after),
        leases(&gateway_after, "acquire"),
        leases(&gateway_after, "release")
    );
    assert!(
        stops(&gateway_after) >= stops(&gateway_before) + 1.0,
        "the ended Control stream is a watchdog stop:\n{gateway_after}"
    );
    assert!(
        leases(&gateway_after, "acquire") >= leases(&gateway_before, "acquire") + 1.0,
        "{gateway_after}"
    );
    assert!(
        leases(&gateway_after, "acquire") >= 2.0,
        "the pilot's and the test's"
    );

    // (1c) Every service's histogram has the methods it served.
    let expect = [
        ("planner", "/rumbo.planner.v1.PlannerService/Navigate"),
        (
            "trajectory",
            "/rumbo.trajectory.v1.TrajectoryService/Generate",
        ),
        (
            "controller",
            "/rumbo.controller.v1.ControllerService/Follow",
        ),
        (
            "gateway",
            "/rumbo.gateway.v1.RobotGatewayService/AcquireLease",
        ),
        ("gateway", "/rumbo.gateway.v1.RobotGatewayService/Control"),
        (
            "simulator",
            "/rumbo.simulator.v1.SimulatorService/SpawnRobot",
        ),
    ];
    for (service, method) in expect {
        let text = scrape(&addresses[service]).await;
        let n = rpc_count(&text, method);
        println!("{service}: {method} count {n}");
        assert!(n > 0.0, "{service} recorded {method}:\n{text}");
        let bucket_total = value(
            &text,
            "rumbo_rpc_duration_seconds_bucket",
            &[("method", method), ("le", "+Inf")],
        );
        assert_eq!(bucket_total, n, "the +Inf bucket holds every call");
    }

    // The control loop's period and jitter are the controller's (lock-step E3 has no
    // real-time ticks, so they are listed at 0).
    let controller = scrape(&addresses["controller"]).await;
    for name in [
        "rumbo_control_loop_period_seconds",
        "rumbo_control_loop_period_error_seconds",
        "rumbo_control_beat_duration_seconds",
    ] {
        assert!(
            controller.contains(&format!("# TYPE {name} histogram")),
            "{controller}"
        );
    }
    let trajectory = scrape(&addresses["trajectory"]).await;
    assert!(!trajectory.contains("rumbo_control_loop"), "{trajectory}");

    // Stop (SIGTERM: drain, then flush the spans) and read the trace.
    lab.stop().await;
    let navigate_span = {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
        loop {
            let found = collector
                .spans
                .lock()
                .unwrap()
                .iter()
                .find(|s| {
                    s.service == "rumbo-planner"
                        && s.name == "rumbo.planner.v1.PlannerService/Navigate"
                })
                .cloned();
            if let Some(span) = found {
                break span;
            }
            assert!(
                tokio::time::Instant::now() < deadline,
                "no Navigate span reached the collector; got {:?}",
                collector
                    .spans
                    .lock()
                    .unwrap()
                    .iter()
                    .map(|s| (&s.service, &s.name))
                    .collect::<BTreeSet<_>>()
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    };
    let spans = collector.spans.lock().unwrap().clone();
    assert!(
        navigate_span.parent.is_empty(),
        "the caller sent no context: Navigate is the root"
    );
    let trace: Vec<&Span> = spans
        .iter()
        .filter(|s| s.trace == navigate_span.trace)
        .collect();
    let by_id: HashMap<&[u8], &Span> = trace.iter().map(|s| (s.id.as_slice(), *s)).collect();
    let services: BTreeSet<&str> = trace.iter().map(|s| s.service.as_str()).collect();
    println!(
        "trace {}: {} spans from {services:?}",
        hex(&navigate_span.trace),
        trace.len()
    );
    for s in &trace {
        let parent = by_id.get(s.parent.as_slice());
        println!(
            "  {} {} ← {}",
            s.service,
            s.name,
            parent.map_or("(root)".to_owned(), |p| format!("{} {}", p.service, p.name))
        );
    }
    for service in [
        "rumbo-planner",
        "rumbo-trajectory",
        "rumbo-controller",
        "rumbo-gateway",
    ] {
        assert!(
            services.contains(service),
            "{service} in the trace: {services:?}"
        );
    }
    // Every span but the root hangs off a span of the same trace, and leads to Navigate.
    for s in &trace {
        if s.id == navigate_span.id {
            continue;
        }
        let mut at = *s;
        let mut hops = 0;
        while at.id != navigate_span.id {
            at = by_id.get(at.parent.as_slice()).unwrap_or_else(|| {
                panic!(
                    "{} {}: parent {} not in the trace",
                    at.service,
                    at.name,
                    hex(&at.parent)
                )
            });
            hops += 1;
            assert!(hops < 64, "a cycle of parents");
        }
    }
    // The hops: each server span's parent is the calling service's span.
    let called_by = |service: &str, name: &str, caller: &str| {
        let span = trace
            .iter()
            .find(|s| s.service == service && s.name == name)
            .unwrap_or_else(|| panic!("no {service} {name} span in the trace"));
        let parent = by_id[span.parent.as_slice()];
        assert_eq!(
            parent.service, caller,
            "{service} {name} is a child of {caller}'s span, not of {} {}",
            parent.service, parent.name
        );
        span
    };
    called_by(
        "rumbo-trajectory",
        "rumbo.trajectory.v1.TrajectoryService/Generate",
        "rumbo-planner",
    );
    let follow = called_by(
        "rumbo-controller",
        "rumbo.controller.v1.ControllerService/Follow",
        "rumbo-planner",
    );
    called_by(
        "rumbo-gateway",
        "rumbo.gateway.v1.RobotGatewayService/StreamState",
        "rumbo-planner",
    );
    let lease = called_by(
        "rumbo-gateway",
        "rumbo.gateway.v1.RobotGatewayService/AcquireLease",
        "rumbo-controller",
    );
    assert_eq!(
        lease.parent, follow.id,
        "the pilot's lease is taken in its Follow"
    );
    called_by(
        "rumbo-gateway",
        "rumbo.gateway.v1.RobotGatewayService/Control",
        "rumbo-controller",
    );
}
