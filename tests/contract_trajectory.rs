//! Contract tests of `rumbo-trajectory`, through the real binary.

use pb::trajectory_service_server::SERVICE_NAME;
use rumbo_contract_tests::maps::bench_map;
use rumbo_contract_tests::*;
use rumbo_proto::common::v1 as common;
use rumbo_proto::trajectory::v1 as pb;
use tonic::Code;
use tonic::transport::Channel;

const BIN: &str = "rumbo-trajectory";

fn client(channel: Channel) -> pb::trajectory_service_client::TrajectoryServiceClient<Channel> {
    pb::trajectory_service_client::TrajectoryServiceClient::new(channel)
}

async fn probe(channel: Channel) -> Result<(), tonic::Status> {
    client(channel)
        .reference(pb::ReferenceRequest::default())
        .await
        .map(drop)
}

fn v(x: f64, y: f64) -> common::Vec2 {
    common::Vec2 { x, y }
}

/// The thesis map's point-robot shortest path.
fn thesis_path() -> Vec<common::Vec2> {
    vec![
        v(1.2, 0.0),
        v(0.35, -0.3),
        v(-0.15, -0.25),
        v(-0.55, -0.2),
        v(-1.0, 0.0),
    ]
}

fn generate(waypoints: Vec<common::Vec2>, duration: f64) -> pb::GenerateRequest {
    pb::GenerateRequest {
        waypoints,
        timing: Some(pb::generate_request::Timing::Duration(duration)),
        ..Default::default()
    }
}

#[tokio::test]
async fn health_and_reflection() {
    let server = Server::start(BIN).await;
    assert_serving(&server, SERVICE_NAME).await;
    assert_reflection(&server, SERVICE_NAME, &["Generate", "Reference"]).await;
}

#[tokio::test]
async fn generates_a_clamped_trajectory_through_the_waypoints() {
    let server = Server::start(BIN).await;
    let reply = client(server.channel())
        .generate(generate(thesis_path(), 20.0))
        .await
        .unwrap()
        .into_inner();
    let t = reply.trajectory.unwrap();
    let summary = t.summary.unwrap();
    assert!((summary.duration - 20.0).abs() < 1e-12);
    assert_eq!(
        t.samples.len(),
        201,
        "0.1 s default period, last sample at the end"
    );
    assert_eq!(
        t.segments.len(),
        4,
        "one segment per interval between knots"
    );
    let first = &t.samples[0];
    let last = t.samples.last().unwrap();
    assert!((first.x - 1.2).abs() < 1e-12 && first.y.abs() < 1e-12);
    assert!((last.x + 1.0).abs() < 1e-12 && (last.t - 20.0).abs() < 1e-12);
    assert!(
        first.v.abs() < 1e-12 && last.v.abs() < 1e-12,
        "clamped: at rest at both ends"
    );
    for s in &t.segments {
        assert_eq!((s.cx.len(), s.cy.len()), (4, 4));
    }
    // The segments interpolate the waypoints at the knots.
    for (seg, w) in t.segments.iter().zip(thesis_path()) {
        assert!((seg.cx[0] - w.x).abs() < 1e-12 && (seg.cy[0] - w.y).abs() < 1e-12);
    }
    // v and ω agree with the derivatives in every sample, (2.19)-(2.20).
    for s in &t.samples {
        assert!(s.theta.is_finite() && s.omega.is_finite() && s.domega.is_finite());
        let v2 = s.dx * s.dx + s.dy * s.dy;
        assert!((s.v - v2.sqrt()).abs() < 1e-9);
        if v2 > 1e-6 {
            assert!((s.omega - (s.ddy * s.dx - s.dy * s.ddx) / v2).abs() < 1e-6);
        }
    }
    assert!(summary.max_speed >= t.samples.iter().map(|s| s.v).fold(0.0, f64::max) - 1e-12);
    assert!(summary.min_clearance.is_none(), "no map given");
}

#[tokio::test]
async fn limits_give_the_fastest_timing_that_respects_them() {
    let server = Server::start(BIN).await;
    let request = pb::GenerateRequest {
        waypoints: thesis_path(),
        timing: Some(pb::generate_request::Timing::Limits(pb::Limits {
            max_speed: 0.3,
            max_acceleration: 0.3,
            max_turn_rate: 0.87,
            max_wheel_speed: 10.0,
            wheel_radius: 0.05,
            half_track: 0.09,
            ..Default::default()
        })),
        sample_period: 0.01,
        ..Default::default()
    };
    let t = client(server.channel())
        .generate(request)
        .await
        .unwrap()
        .into_inner()
        .trajectory
        .unwrap();
    let s = t.summary.unwrap();
    assert!(
        s.max_speed <= 0.3 + 1e-9
            && s.max_turn_rate <= 0.87 + 1e-9
            && s.max_acceleration <= 0.3 + 1e-9,
        "{s:?}"
    );
    let binding = [
        s.max_speed / 0.3,
        s.max_turn_rate / 0.87,
        (s.max_acceleration / 0.3).sqrt(),
    ];
    assert!(
        binding.iter().any(|r| *r > 0.99),
        "some limit is reached (shortest duration): {binding:?}"
    );
    assert!(
        t.segments.is_empty() && !t.pieces.is_empty(),
        "timed by limits: the exact form is pieces"
    );
    for x in &t.samples {
        assert!(x.v <= 0.3 + 1e-9 && x.omega.abs() <= 0.87 + 1e-9);
        let wheels = [(x.v + 0.09 * x.omega) / 0.05, (x.v - 0.09 * x.omega) / 0.05];
        assert!(wheels.iter().all(|w| w.abs() <= 10.0 + 1e-9));
    }
}

/// The AmigoBot's limits as the planner's default.
fn amigo_limits() -> pb::Limits {
    pb::Limits {
        max_speed: 0.3,
        max_acceleration: 0.3,
        max_turn_rate: 0.87,
        max_wheel_speed: 10.0,
        wheel_radius: 0.05,
        half_track: 0.09,
        ..Default::default()
    }
}

/// A limits-timed trajectory from a heading facing away (π) turns in place first, runs the
/// time-optimal motion, and turns in place to the end heading: pieces say so, samples have
/// v = 0 and ω ≠ 0 in the turns, ω within the limits, and the last heading is the asked one.
#[tokio::test]
async fn headings_turn_in_place_at_both_ends() {
    let server = Server::start(BIN).await;
    let request = pb::GenerateRequest {
        waypoints: thesis_path(),
        timing: Some(pb::generate_request::Timing::Limits(amigo_limits())),
        sample_period: 0.01,
        start_heading: Some(std::f64::consts::PI),
        end_heading: Some(std::f64::consts::FRAC_PI_2),
        ..Default::default()
    };
    let t = client(server.channel())
        .generate(request)
        .await
        .unwrap()
        .into_inner()
        .trajectory
        .unwrap();
    assert!(t.segments.is_empty() && !t.pieces.is_empty());
    let turns: Vec<_> = t.pieces.iter().filter(|p| !p.ctheta.is_empty()).collect();
    assert!(turns.len() >= 2, "{} turn pieces", turns.len());
    assert!(!t.pieces[0].ctheta.is_empty() && !t.pieces.last().unwrap().ctheta.is_empty());
    for p in &turns {
        assert_eq!((p.cx.len(), p.cy.len()), (1, 1));
    }
    let first = &t.samples[0];
    let start = thesis_path()[0];
    assert!((first.x - start.x).abs() < 1e-12 && (first.y - start.y).abs() < 1e-12);
    assert!((first.theta.rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI).abs() < 1e-9);
    let turning = t
        .samples
        .iter()
        .filter(|s| s.v == 0.0 && s.omega.abs() > 0.1)
        .count();
    assert!(turning > 100, "{turning} turning samples");
    assert!(
        t.samples
            .iter()
            .all(|s| s.omega.abs() <= 0.87 + 1e-9 && s.v <= 0.3 + 1e-9)
    );
    let last = t.samples.last().unwrap();
    let error = (last.theta - std::f64::consts::FRAC_PI_2 + std::f64::consts::PI)
        .rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    assert!(error.abs() < 1e-9, "final heading {}", last.theta);
    assert_eq!(last.v, 0.0);
    assert!(last.omega.abs() < 1e-9);
}

#[tokio::test]
async fn clearance_is_checked_and_repaired_on_a_map() {
    let server = Server::start(BIN).await;
    let map = bench_map("thesis").map;
    // A not-a-knot spline by chord length through the AmigoBot's E3 path (square footprint
    // of half-side 0.18 m plus a 5 cm margin) cuts deep into a grown triangle.
    let planner = Server::start("rumbo-planner").await;
    let footprint = common::Footprint {
        shape: Some(common::footprint::Shape::Polygon(common::Polygon {
            points: vec![
                v(-0.18, -0.18),
                v(0.18, -0.18),
                v(0.18, 0.18),
                v(-0.18, 0.18),
            ],
        })),
        margin: 0.05,
    };
    let plan = rumbo_proto::planner::v1::planner_service_client::PlannerServiceClient::new(
        planner.channel(),
    )
    .plan(rumbo_proto::planner::v1::PlanRequest {
        map_source: Some(rumbo_proto::planner::v1::plan_request::MapSource::Map(
            map.clone(),
        )),
        start: Some(v(1.2, 0.0)),
        goal: Some(v(-1.0, 0.0)),
        footprint: Some(footprint.clone()),
        ..Default::default()
    })
    .await
    .unwrap()
    .into_inner();
    let path = plan.path.unwrap().waypoints;
    let request = |policy: pb::ClearancePolicy| pb::GenerateRequest {
        waypoints: path.clone(),
        timing: Some(pb::generate_request::Timing::Duration(20.0)),
        spline: pb::SplineType::NotAKnot as i32,
        map: Some(map.clone()),
        footprint: Some(footprint.clone()),
        clearance_policy: policy as i32,
        ..Default::default()
    };
    let mut c = client(server.channel());
    let reported = c
        .generate(request(pb::ClearancePolicy::Report))
        .await
        .unwrap()
        .into_inner();
    let plain = reported
        .trajectory
        .unwrap()
        .summary
        .unwrap()
        .min_clearance
        .unwrap();
    assert!(plain < -0.01, "{plain}");
    let repaired = c
        .generate(request(pb::ClearancePolicy::Repair))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(repaired.unrepaired_min_clearance, Some(plain));
    assert!(repaired.repair_knots > 0);
    let fixed = repaired
        .trajectory
        .unwrap()
        .summary
        .unwrap()
        .min_clearance
        .unwrap();
    assert!(fixed >= -1e-6, "{fixed}");
    let rejected = c
        .generate(request(pb::ClearancePolicy::Reject))
        .await
        .unwrap_err();
    assert_eq!(rejected.code(), Code::FailedPrecondition, "{rejected}");
    assert!(
        rejected.message().contains("enters a grown obstacle"),
        "{}",
        rejected.message()
    );
}

#[tokio::test]
async fn every_generate_error_names_its_field() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    let base = generate(thesis_path(), 20.0);
    let with = |f: &dyn Fn(&mut pb::GenerateRequest)| {
        let mut r = base.clone();
        f(&mut r);
        r
    };
    let cases: Vec<(pb::GenerateRequest, &[&str])> = vec![
        (
            with(&|r| r.waypoints.truncate(1)),
            &["waypoints", "at least 2"],
        ),
        (
            with(&|r| r.waypoints[2].y = f64::NAN),
            &["waypoints[2]", "not finite"],
        ),
        (
            with(&|r| r.waypoints.insert(2, r.waypoints[1])),
            &["waypoints[2]", "repeats"],
        ),
        (with(&|r| r.timing = None), &["timing"]),
        (
            with(&|r| r.timing = Some(pb::generate_request::Timing::Duration(0.0))),
            &["duration", "0"],
        ),
        (
            with(&|r| r.timing = Some(pb::generate_request::Timing::Duration(-5.0))),
            &["duration", "-5"],
        ),
        (
            with(&|r| r.timing = Some(pb::generate_request::Timing::Duration(1e9))),
            &["duration"],
        ),
        (
            with(&|r| r.timing = Some(pb::generate_request::Timing::Limits(pb::Limits::default()))),
            &["limits", "at least one"],
        ),
        (
            with(&|r| {
                r.timing = Some(pb::generate_request::Timing::Limits(pb::Limits {
                    max_speed: -1.0,
                    ..Default::default()
                }))
            }),
            &["limits.max_speed", "-1"],
        ),
        (
            with(&|r| {
                r.timing = Some(pb::generate_request::Timing::Limits(pb::Limits {
                    max_wheel_speed: 5.0,
                    ..Default::default()
                }))
            }),
            &["limits.wheel_radius"],
        ),
        (
            with(&|r| r.sample_period = -0.1),
            &["sample_period", "-0.1"],
        ),
        (with(&|r| r.sample_period = f64::NAN), &["sample_period"]),
        (
            with(&|r| r.sample_period = 1e-9),
            &["sample_period", "maximum"],
        ),
        (with(&|r| r.spline = 9), &["spline", "9"]),
        (
            with(&|r| r.start_heading = Some(0.5)),
            &["start_heading", "needs limits timing"],
        ),
        (
            with(&|r| {
                r.timing = Some(pb::generate_request::Timing::Limits(amigo_limits()));
                r.start_heading = Some(f64::NAN);
            }),
            &["start_heading", "NaN"],
        ),
        (
            with(&|r| {
                r.timing = Some(pb::generate_request::Timing::Limits(amigo_limits()));
                r.end_heading = Some(f64::INFINITY);
            }),
            &["end_heading"],
        ),
        (
            with(&|r| {
                r.timing = Some(pb::generate_request::Timing::Limits(pb::Limits {
                    max_speed: 0.3,
                    ..Default::default()
                }))
            }),
            &["limits.max_acceleration", "required"],
        ),
        (
            with(&|r| {
                r.timing = Some(pb::generate_request::Timing::Limits(pb::Limits {
                    max_speed: 0.3,
                    max_acceleration: 0.3,
                    ..Default::default()
                }));
                r.end_heading = Some(1.0);
            }),
            &["limits.max_turn_rate", "in-place turn"],
        ),
        (with(&|r| r.knot_spacing = 7), &["knot_spacing", "7"]),
        (
            with(&|r| r.clearance_policy = 5),
            &["clearance_policy", "5"],
        ),
        (
            with(&|r| r.footprint = Some(common::Footprint::default())),
            &["map", "footprint"],
        ),
        (
            with(&|r| {
                let mut m = bench_map("thesis").map;
                m.obstacles[1].polygon.as_mut().unwrap().points.truncate(2);
                r.map = Some(m);
            }),
            &["map.obstacles[1].polygon"],
        ),
        (
            with(&|r| {
                r.map = Some(bench_map("thesis").map);
                r.footprint = Some(common::Footprint {
                    shape: Some(common::footprint::Shape::Radius(-0.2)),
                    margin: 0.0,
                });
            }),
            &["footprint.radius"],
        ),
    ];
    for (request, needles) in cases {
        let status = c.generate(request.clone()).await.unwrap_err();
        assert_eq!(
            status.code(),
            Code::InvalidArgument,
            "{:?}: {status}",
            request.timing
        );
        for needle in needles {
            assert!(
                status.message().contains(needle),
                "{:?} lacks {needle:?}",
                status.message()
            );
        }
    }
    // Repeated waypoints can be merged on request.
    let mut merged = with(&|r| r.waypoints.insert(2, r.waypoints[1]));
    merged.merge_repeated_waypoints = true;
    let t = c
        .generate(merged)
        .await
        .unwrap()
        .into_inner()
        .trajectory
        .unwrap();
    assert_eq!(t.segments.len(), 4);
}

#[tokio::test]
async fn references_are_exact() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    // The thesis's E1/E2 epicycle (docs/design.md, "The thesis's experiments").
    let epicycle = common::Epicycle {
        a1: 1.0,
        a2: 0.25,
        w1: 0.2,
        w2: 0.6,
        phi1: 0.0,
        phi2: 0.0,
        center: Some(v(0.0, 0.0)),
    };
    let curve = common::ReferenceCurve {
        curve: Some(common::reference_curve::Curve::Epicycle(epicycle)),
    };
    let t = c
        .reference(pb::ReferenceRequest {
            curve: Some(curve),
            duration: 60.0,
            sample_period: 0.1,
        })
        .await
        .unwrap()
        .into_inner()
        .trajectory
        .unwrap();
    assert_eq!(t.samples.len(), 601);
    assert_eq!(t.curve, Some(curve));
    for s in &t.samples {
        let (a, b) = (0.2 * s.t, 0.6 * s.t);
        assert!((s.x - (a.cos() + 0.25 * b.cos())).abs() < 1e-12);
        assert!((s.y - (a.sin() + 0.25 * b.sin())).abs() < 1e-12);
        assert!((s.dx - (-0.2 * a.sin() - 0.15 * b.sin())).abs() < 1e-12);
        assert!((s.ddy - (-0.04 * a.sin() - 0.09 * b.sin())).abs() < 1e-12);
    }
    // A circle: v = rω, ω constant, length = v·T.
    let circle = common::ReferenceCurve {
        curve: Some(common::reference_curve::Curve::Circle(common::Circle {
            center: None,
            radius: 0.5,
            angular_rate: -0.4,
            phase: 0.3,
        })),
    };
    let t = c
        .reference(pb::ReferenceRequest {
            curve: Some(circle),
            duration: 10.0,
            sample_period: 0.5,
        })
        .await
        .unwrap()
        .into_inner()
        .trajectory
        .unwrap();
    let s = t.summary.unwrap();
    assert!((s.max_speed - 0.2).abs() < 1e-12 && (s.max_turn_rate - 0.4).abs() < 1e-12);
    assert!((s.length - 2.0).abs() < 1e-9);
    assert!(t.samples.iter().all(|x| (x.omega + 0.4).abs() < 1e-12));
}

#[tokio::test]
async fn every_reference_error_names_its_field() {
    let server = Server::start(BIN).await;
    let mut c = client(server.channel());
    let line = |speed: f64| common::ReferenceCurve {
        curve: Some(common::reference_curve::Curve::Line(common::Line {
            start: Some(v(0.0, 0.0)),
            heading: 0.0,
            speed,
        })),
    };
    let cases: Vec<(pb::ReferenceRequest, &[&str])> = vec![
        (
            pb::ReferenceRequest {
                curve: None,
                duration: 1.0,
                sample_period: 0.1,
            },
            &["curve", "required"],
        ),
        (
            pb::ReferenceRequest {
                curve: Some(line(1.0)),
                duration: 0.0,
                sample_period: 0.1,
            },
            &["duration"],
        ),
        (
            pb::ReferenceRequest {
                curve: Some(line(1.0)),
                duration: f64::NAN,
                sample_period: 0.1,
            },
            &["duration"],
        ),
        (
            pb::ReferenceRequest {
                curve: Some(line(0.0)),
                duration: 1.0,
                sample_period: 0.1,
            },
            &["curve.line.speed"],
        ),
        (
            pb::ReferenceRequest {
                curve: Some(line(1.0)),
                duration: 1.0,
                sample_period: -1.0,
            },
            &["sample_period"],
        ),
        (
            pb::ReferenceRequest {
                curve: Some(line(1.0)),
                duration: 86_000.0,
                sample_period: 1e-5,
            },
            &["sample_period", "maximum"],
        ),
        (
            pb::ReferenceRequest {
                curve: Some(common::ReferenceCurve {
                    curve: Some(common::reference_curve::Curve::Circle(common::Circle {
                        center: None,
                        radius: 0.0,
                        angular_rate: 1.0,
                        phase: 0.0,
                    })),
                }),
                duration: 1.0,
                sample_period: 0.1,
            },
            &["curve.circle.radius"],
        ),
        (
            pb::ReferenceRequest {
                curve: Some(common::ReferenceCurve {
                    curve: Some(common::reference_curve::Curve::Epicycle(common::Epicycle {
                        a1: f64::INFINITY,
                        ..Default::default()
                    })),
                }),
                duration: 1.0,
                sample_period: 0.1,
            },
            &["curve.epicycle.a1"],
        ),
    ];
    for (request, needles) in cases {
        let status = c.reference(request).await.unwrap_err();
        assert_eq!(
            status.code(),
            Code::InvalidArgument,
            "{request:?}: {status}"
        );
        for needle in needles {
            assert!(
                status.message().contains(needle),
                "{:?} lacks {needle:?}",
                status.message()
            );
        }
    }
}

#[tokio::test]
async fn sigterm_exits_zero_with_a_stream_open() {
    assert_sigterm_with_open_stream(BIN).await;
}

#[tokio::test]
async fn bad_config_exits_64() {
    assert_bad_config_exits_64(BIN, "trajectory").await;
}

#[tokio::test]
async fn deadlines_are_enforced() {
    assert_deadlines(BIN).await;
}

#[tokio::test]
async fn load_is_shed() {
    assert_load_shed(BIN, probe).await;
}
