//! Issue #19, "no work for callers who left", through the real planner binary: on the
//! 32,400-vertex square grid, whose visibility graph an A* plan needs (a minute of build on
//! two cores; the default mesh search needs none and is done in a fraction of a second),
//! a `Plan` whose deadline
//! passes leaves the planner idle within a moment (its CPU time, from /proc, over the
//! following second), two callers of one stored map share one build that stops only when
//! both have left, and a `PutMap` of one 30,000-vertex polygon (8 s of O(n²) validation)
//! stops validating when its caller leaves. Docs: docs/planner.md, "Callers who leave".
//!
//! `cargo test -p rumbo-contract-tests --test e2e_cancel -- --nocapture`
//! (after `cargo build --workspace --bins`).

use std::time::{Duration, Instant};

use rumbo_contract_tests::*;
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;
use tonic::Code;

const BIN: &str = "rumbo-planner";

/// What the planner logs when a build stops for callers who left.
const CANCELLED: &str = "visibility-graph build cancelled";

/// The planner's CPU over the second after the caller left must stay below this (CPU-s):
/// a build still running on two cores would use up to 2.
const IDLE_CPU: f64 = 0.3;

/// One test at a time: each planner's CPU is measured with the machine to itself (as far
/// as the machine allows).
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// The most CPU-s the planner may use in the second after its callers left: [`IDLE_CPU`],
/// and less than a third of what the build used per second while it ran (on a machine so
/// busy that the build got little CPU, a build that went on would use as little), but not
/// below 0.05 CPU-s.
fn idle_bound(building_per_second: f64) -> f64 {
    IDLE_CPU.min((building_per_second / 3.0).max(0.05))
}

fn v(x: f64, y: f64) -> common::Vec2 {
    common::Vec2 { x, y }
}

fn rectangle(x0: f64, y0: f64, x1: f64, y1: f64) -> common::Polygon {
    common::Polygon {
        points: vec![v(x0, y0), v(x1, y0), v(x1, y1), v(x0, y1)],
    }
}

/// `rumbo_geometry::rooms::square_grid(columns, rows)` as a contract map: squares of 0.4 m
/// on a 1 m pitch, 4 · columns · rows obstacle vertices.
fn square_grid(id: &str, columns: usize, rows: usize) -> common::Map {
    let obstacles = (0..rows)
        .flat_map(|j| {
            (0..columns).map(move |i| {
                let (x, y) = (i as f64 + 0.3, j as f64 + 0.3);
                common::Obstacle {
                    id: format!("s{j}-{i}"),
                    polygon: Some(rectangle(x, y, x + 0.4, y + 0.4)),
                }
            })
        })
        .collect();
    common::Map {
        id: id.into(),
        bounds: Some(rectangle(0.0, 0.0, columns as f64, rows as f64)),
        obstacles,
    }
}

/// A planner with the 90 × 90 grid stored as "floor".
async fn planner_with_floor() -> Server {
    let server = Server::start(BIN).await;
    let mut c = pb::planner_service_client::PlannerServiceClient::new(server.channel());
    let info = c
        .put_map(pb::PutMapRequest {
            map: Some(square_grid("floor", 90, 90)),
        })
        .await
        .unwrap()
        .into_inner()
        .info
        .unwrap();
    assert_eq!(info.vertex_count, 32_400);
    server
}

/// An A* plan across the floor with a `grpc-timeout` only the server enforces.
async fn plan_with_deadline(server: &Server, timeout: &str) -> tonic::Status {
    let (raw, origin) = raw_channel(server.address());
    let request = pb::PlanRequest {
        map_source: Some(pb::plan_request::MapSource::MapId("floor".into())),
        start: Some(v(0.1, 0.1)),
        goal: Some(v(89.9, 89.9)),
        algorithm: pb::Algorithm::AStar as i32,
        ..Default::default()
    };
    pb::planner_service_client::PlannerServiceClient::with_origin(raw, origin)
        .plan(with_grpc_timeout(request, timeout))
        .await
        .expect_err("the build takes far longer than the deadline")
}

/// The planner's CPU time (s) so far.
fn cpu(server: &Server) -> f64 {
    server.cpu_seconds().expect("the planner's /proc stat")
}

/// Waits (at most 10 s) until the planner has logged `count` cancelled builds, and gives
/// each one's `stopped_ms` (the time from the cancel to the stop, as it measured).
async fn cancelled_builds(server: &Server, count: usize) -> Vec<f64> {
    let waited = Instant::now();
    loop {
        let log = server.stderr();
        let lines: Vec<&str> = log.lines().filter(|l| l.contains(CANCELLED)).collect();
        if lines.len() >= count {
            return lines
                .iter()
                .map(|l| {
                    let at = l.find("stopped_ms").expect("stopped_ms") + "stopped_ms".len();
                    let value: String = l[at..]
                        .trim_start_matches(['=', '"', ':', ' '])
                        .chars()
                        .take_while(|c| c.is_ascii_digit() || *c == '.')
                        .collect();
                    value.parse().expect("a number of ms")
                })
                .collect();
        }
        assert!(
            waited.elapsed() < Duration::from_secs(10),
            "{count} cancelled build(s) not logged; stderr:\n{log}"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test]
async fn the_planner_is_idle_a_moment_after_the_caller_leaves() {
    let _serial = SERIAL.lock().await;
    let server = planner_with_floor().await;
    let before = cpu(&server);
    let status = plan_with_deadline(&server, "1000m").await;
    assert_eq!(status.code(), Code::DeadlineExceeded, "{status}");
    let at_deadline = cpu(&server);
    let building = at_deadline - before;
    // The build ran during the deadline (on a quiet machine ≈ 2 CPU-s on two cores).
    assert!(
        building > 0.2,
        "the planner used only {building:.2} CPU-s building"
    );
    tokio::time::sleep(Duration::from_secs(1)).await;
    let after = cpu(&server) - at_deadline;
    eprintln!("1 s deadline: {building:.2} CPU-s building; {after:.3} CPU-s in the second after");
    let bound = idle_bound(building);
    assert!(
        after < bound,
        "{after:.3} CPU-s (bound {bound:.3}) in the second after the caller left; stderr:\n{}",
        server.stderr()
    );
    let stopped = cancelled_builds(&server, 1).await;
    eprintln!(
        "the build stopped {:.2} ms after the caller left",
        stopped[0]
    );
    assert!(stopped[0] < 1000.0, "{stopped:?} ms");
}

#[tokio::test]
async fn two_callers_share_one_build_until_both_have_left() {
    let _serial = SERIAL.lock().await;
    let server = planner_with_floor().await;
    let (early, late, building) = tokio::join!(
        plan_with_deadline(&server, "500m"),
        async {
            // The second caller comes while the first one's build runs, and stays longer.
            tokio::time::sleep(Duration::from_millis(200)).await;
            let status = plan_with_deadline(&server, "1500m").await;
            (status, Instant::now(), cpu(&server))
        },
        // Meanwhile: the build goes on after the first caller has left.
        async {
            tokio::time::sleep(Duration::from_millis(700)).await;
            let from = cpu(&server);
            tokio::time::sleep(Duration::from_millis(600)).await;
            let busy = cpu(&server) - from;
            assert!(
                busy > 0.05,
                "only {busy:.3} CPU-s while the second caller waited: its build stopped"
            );
            assert!(
                !server.stderr().contains(CANCELLED),
                "a build was cancelled while a caller waited for it"
            );
            busy / 0.6
        },
    );
    assert_eq!(early.code(), Code::DeadlineExceeded, "{early}");
    let (late, left, at_left) = late;
    assert_eq!(late.code(), Code::DeadlineExceeded, "{late}");
    tokio::time::sleep(Duration::from_secs(1).saturating_sub(left.elapsed())).await;
    let after = cpu(&server) - at_left;
    eprintln!(
        "two callers: {building:.2} CPU-s per s building for the second; {after:.3} CPU-s in \
         the second after the last left"
    );
    let bound = idle_bound(building);
    assert!(
        after < bound,
        "{after:.3} CPU-s (bound {bound:.3}) after both callers left"
    );
    let stopped = cancelled_builds(&server, 1).await;
    eprintln!(
        "two callers: one build, stopped {:.2} ms after the last left",
        stopped[0]
    );
    assert_eq!(stopped.len(), 1, "one shared build, cancelled once");
}

#[tokio::test]
async fn a_put_whose_caller_leaves_stops_validating() {
    let _serial = SERIAL.lock().await;
    let server = Server::start(BIN).await;
    // A star of 30,000 vertices: simple, and O(n²) to prove so.
    let n = 30_000;
    let star = (0..n)
        .map(|k| {
            let t = f64::from(k) * std::f64::consts::TAU / f64::from(n);
            let r = if k % 2 == 0 { 10.0 } else { 9.0 };
            v(50.0 + r * t.cos(), 50.0 + r * t.sin())
        })
        .collect();
    let map = common::Map {
        id: "star".into(),
        bounds: Some(rectangle(0.0, 0.0, 100.0, 100.0)),
        obstacles: vec![common::Obstacle {
            id: "star".into(),
            polygon: Some(common::Polygon { points: star }),
        }],
    };
    let (raw, origin) = raw_channel(server.address());
    let before = cpu(&server);
    let status = pb::planner_service_client::PlannerServiceClient::with_origin(raw, origin)
        .put_map(with_grpc_timeout(
            pb::PutMapRequest { map: Some(map) },
            "1000m",
        ))
        .await
        .expect_err("validation takes far longer than the deadline");
    assert_eq!(status.code(), Code::DeadlineExceeded, "{status}");
    let at_deadline = cpu(&server);
    let validating = at_deadline - before;
    tokio::time::sleep(Duration::from_secs(1)).await;
    let after = cpu(&server) - at_deadline;
    eprintln!("PutMap: {validating:.2} CPU-s validating; {after:.3} CPU-s in the second after");
    let bound = idle_bound(validating);
    assert!(
        after < bound,
        "{after:.3} CPU-s (bound {bound:.3}) in the second after the caller left"
    );
    // Nothing was stored.
    let maps = pb::planner_service_client::PlannerServiceClient::new(server.channel())
        .list_maps(pb::ListMapsRequest {})
        .await
        .unwrap()
        .into_inner()
        .maps;
    assert!(maps.is_empty(), "{maps:?}");
}
