//! E3, the thesis's full mission (section 4.4; docs/design.md, "The thesis's experiments"), end
//! to end through all five processes in lock-step: `rumbo experiment e3 --json` and
//! `PlannerService. Navigate` directly (events in order, cancel stops the robot, re-plan on
//! deviation).
//!
//! `cargo test -p rumbo-contract-tests --test e2e_mission -- --nocapture`
//! (after `cargo build --workspace --bins`).

use std::time::Duration;

use futures::StreamExt;
use rumbo_contract_tests::binary;
use rumbo_lab::experiment;
use rumbo_lab::scenario;
use rumbo_lab::stack::Lab;
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::simulator::v1 as sim;

fn scenarios() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn bin_dir() -> std::path::PathBuf {
    binary("rumbo-planner").parent().unwrap().to_path_buf()
}

#[tokio::test]
async fn rumbo_experiment_e3_json_meets_the_issue_and_writes_figures() {
    let out = tempfile::tempdir().unwrap();
    for (flags, settings) in [(vec![], "rumbo"), (vec!["--thesis-gains"], "thesis")] {
        let output = tokio::process::Command::new(binary("rumbo"))
            .args(["experiment", "e3", "--json", "--out"])
            .arg(out.path())
            .args(&flags)
            .arg("--scenarios")
            .arg(scenarios())
            .output()
            .await
            .unwrap();
        let stdout = String::from_utf8_lossy(&output.stdout);
        let doc: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_else(|e| {
            panic!(
                "not JSON ({e}): {stdout}\n{}",
                String::from_utf8_lossy(&output.stderr)
            )
        });
        let e3 = &doc["experiments"][0];
        assert_eq!(e3["id"], "E3");
        assert_eq!(e3["settings"], settings);
        let m = &e3["metrics"];
        for key in [
            "max_position_error",
            "rms_position_error",
            "max_heading_error",
            "mean_distance",
            "max_wheel_torque",
        ] {
            assert!(m[key].as_f64().unwrap().is_finite(), "{key}: {m}");
        }
        assert_eq!(e3["thesis"]["mean_distance"], 0.18);
        assert!(
            e3["constants"]["goal"].is_array(),
            "the constants are printed"
        );
        let mean = m["mean_distance"].as_f64().unwrap();
        let torque = m["max_wheel_torque"].as_f64().unwrap();
        println!(
            "E3 {settings}: mean distance {mean:.4} m (thesis 0.18), max wheel torque {torque:.3} N·m, wall {:.2} s",
            e3["wall_time"]
        );
        assert!(torque < 0.5, "wheel torques stay under 0.5 N·m: {torque}");
        if settings == "rumbo" {
            assert!(output.status.success(), "every expectation met: {stdout}");
            assert_eq!(e3["arrived"], true);
            assert!(mean < 0.18 / 3.0, "beats the thesis's 0.18 m by 3x: {mean}");
            let path = e3["plan"]["path"].as_array().unwrap();
            assert_eq!(path.len(), 6, "start, four grown vertices, goal: {path:?}");
        } else {
            // Measured 0.086 m on the time-optimal trajectory (over 0.1 m on the uniformly
            // scaled one it had before), against rumbo's 0.006 m.
            assert!(
                mean > 0.05,
                "the thesis's law lags behind the moving reference: {mean}"
            );
        }
        // The figures exist and are well-formed SVG.
        for name in [
            "workspace",
            "trajectory",
            "speeds",
            "wheels",
            "errors",
            "summary",
        ] {
            let path = out.path().join(format!("e3-{settings}-{name}.svg"));
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let svg = roxmltree::Document::parse(&text)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!(svg.root_element().tag_name().name(), "svg");
        }
    }
}

async fn e3_lab() -> (Lab, scenario::MissionScenario) {
    let s = scenario::mission(&scenarios()).unwrap();
    let robot = experiment::robot("e3", &s.robot, &s.noise, experiment::mission_start(&s)).unwrap();
    let lab = Lab::start(&bin_dir(), &[robot], "warn").await.unwrap();
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    let map = experiment::bench_map(&scenarios().join(&s.map), "e3").unwrap();
    planner
        .put_map(pb::PutMapRequest { map: Some(map) })
        .await
        .unwrap();
    (lab, s)
}

fn navigate(goal: (f64, f64)) -> pb::NavigateRequest {
    pb::NavigateRequest {
        robot_id: "e3".into(),
        map_source: Some(pb::navigate_request::MapSource::MapId("e3".into())),
        goal: Some(common::Vec2 {
            x: goal.0,
            y: goal.1,
        }),
        ..Default::default()
    }
}

/// The robot's true forward speed (m/s) and turn rate (rad/s).
async fn truth_twist(lab: &Lab) -> (f64, f64) {
    let robots =
        sim::simulator_service_client::SimulatorServiceClient::new(lab.simulator.channel.clone())
            .list_robots(sim::ListRobotsRequest::default())
            .await
            .unwrap()
            .into_inner()
            .robots;
    let truth = robots
        .iter()
        .find(|r| r.robot_id == "e3")
        .and_then(|r| r.truth.clone())
        .unwrap();
    (truth.v, truth.omega)
}

fn kind(e: &pb::NavigateResponse) -> &'static str {
    use pb::mission_event::Event;
    match e.event.as_ref().and_then(|e| e.event.as_ref()) {
        Some(Event::Planned(_)) => "planned",
        Some(Event::TrajectoryReady(_)) => "ready",
        Some(Event::Following(_)) => "following",
        Some(Event::Replanning(_)) => "replanning",
        Some(Event::Arrived(_)) => "arrived",
        Some(Event::Failed(_)) => "failed",
        None => "none",
    }
}

#[tokio::test]
async fn navigate_events_come_in_order_and_cancel_stops_the_robot() {
    let (lab, _) = e3_lab().await;
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    // A whole mission: planned, ready, following..., arrived.
    let events: Vec<pb::NavigateResponse> = planner
        .navigate(navigate((-1.0, 0.0)))
        .await
        .unwrap()
        .into_inner()
        .map(|e| e.unwrap())
        .collect()
        .await;
    let kinds: Vec<&str> = events.iter().map(kind).collect();
    assert_eq!(kinds[0], "planned");
    assert_eq!(kinds[1], "ready");
    assert_eq!(
        *kinds.last().unwrap(),
        "arrived",
        "{:?}",
        &kinds[kinds.len().saturating_sub(3)..]
    );
    assert!(kinds[2..kinds.len() - 1].iter().all(|k| *k == "following"));
    let elapsed: Vec<f64> = events
        .iter()
        .map(|e| e.event.as_ref().unwrap().elapsed)
        .collect();
    assert!(
        elapsed.windows(2).all(|w| w[0] <= w[1]),
        "elapsed times increase"
    );

    // Cancel mid-mission: the pilot's Follow is dropped and the robot is stopped.
    let mut stream = planner
        .navigate(navigate((1.2, 0.0)))
        .await
        .unwrap()
        .into_inner();
    let mut following = 0;
    while let Some(e) = stream.next().await {
        if kind(&e.unwrap()) == "following" {
            following += 1;
            if following == 30 {
                break;
            }
        }
    }
    assert_eq!(following, 30, "the robot moved before the cancel");
    let (v, omega) = truth_twist(&lab).await;
    let moving = v.abs() + omega.abs();
    assert!(
        moving > 0.05,
        "the robot was not moving: |v| + |ω| = {moving}"
    );
    drop(stream);
    // At rest as the multi-host test defines it (|v| < 5 mm/s, |ω| < 0.02 rad/s): in
    // lock-step a stop advances the robot by its stop hold (0.5 s) with zero wheel speeds,
    // which leaves about 1 mm/s of a 0.3 m/s cruise (the wheels' velocity loop decays with
    // a time constant near 0.1 s), and then its time stands still.
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    loop {
        let (v, omega) = truth_twist(&lab).await;
        if v.abs() < 0.005 && omega.abs() < 0.02 {
            break;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "robot still moving after the cancel: v = {v}, ω = {omega}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    lab.stop().await;
}

#[tokio::test]
async fn a_deviation_abort_replans_from_where_the_robot_is() {
    let (lab, _) = e3_lab().await;
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    // A deviation bound below the motion-capture noise: every follow aborts for deviation.
    let request = pb::NavigateRequest {
        max_position_error: 0.0005,
        max_replans: Some(1),
        ..navigate((-1.0, 0.0))
    };
    let events: Vec<pb::NavigateResponse> = planner
        .navigate(request)
        .await
        .unwrap()
        .into_inner()
        .map(|e| e.unwrap())
        .collect()
        .await;
    let kinds: Vec<&str> = events
        .iter()
        .map(kind)
        .filter(|k| *k != "following")
        .collect();
    assert_eq!(
        kinds,
        [
            "planned",
            "ready",
            "replanning",
            "planned",
            "ready",
            "failed"
        ],
        "{kinds:?}"
    );
    use pb::mission_event::Event;
    let attempts: Vec<u32> = events
        .iter()
        .filter_map(|e| match e.event.as_ref()?.event.as_ref()? {
            Event::Planned(p) => Some(p.attempt),
            _ => None,
        })
        .collect();
    assert_eq!(attempts, [0, 1]);
    let Some(Event::Replanning(r)) = events
        .iter()
        .find(|e| kind(e) == "replanning")
        .and_then(|e| e.event.clone()?.event)
    else {
        panic!("no replanning event")
    };
    assert!(r.reason.starts_with("tracking error"), "{}", r.reason);
    let Some(Event::Failed(f)) = events.last().and_then(|e| e.event.clone()?.event) else {
        panic!("no failure")
    };
    assert!(f.reason.contains("tracking error"), "{}", f.reason);
    lab.stop().await;
}

/// Issue #17/#18: from E3's start, a mission to (−1, 0) arriving facing +y, then back to
/// (1.2, 0) — where the robot now faces away from the path — arriving facing −x. Each
/// starts with an in-place turn from the robot's heading, ends with one to the goal
/// heading, and arrives within the heading tolerance, which the result reports.
#[tokio::test]
async fn navigate_to_a_pose_turns_in_place_at_both_ends() {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (lab, _) = e3_lab().await;
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    for (goal, heading) in [((-1.0, 0.0), FRAC_PI_2), ((1.2, 0.0), PI)] {
        let request = pb::NavigateRequest {
            goal_heading: Some(heading),
            heading_tolerance: Some(0.05),
            ..navigate(goal)
        };
        let events: Vec<pb::NavigateResponse> = planner
            .navigate(request)
            .await
            .unwrap()
            .into_inner()
            .map(|e| e.unwrap())
            .collect()
            .await;
        use pb::mission_event::Event;
        let last = events
            .last()
            .and_then(|e| e.event.as_ref())
            .and_then(|e| e.event.clone());
        let Some(Event::Arrived(arrived)) = last else {
            panic!("to {goal:?}, {heading}: {last:?}")
        };
        let m = arrived.result.unwrap().metrics.unwrap();
        println!(
            "to {goal:?} facing {heading:.3}: max error {:.4} m, final {:.4} m and {:.4} rad off",
            m.max_position_error, m.final_position_error, m.final_heading_error
        );
        assert!(m.final_heading_error.abs() <= 0.05, "{m:?}");
        assert!(m.final_position_error <= 0.05, "{m:?}");
        assert!(m.max_position_error < 0.1, "{m:?}");
        // The reference turned in place (v = 0, ω ≠ 0) at some steps.
        let turning = events
            .iter()
            .filter_map(|e| match e.event.as_ref()?.event.as_ref()? {
                Event::Following(f) => f.feedback.as_ref()?.reference,
                _ => None,
            })
            .filter(|r| r.v == 0.0 && r.omega.abs() > 0.1)
            .count();
        assert!(turning > 5, "{turning} turning steps");
    }
    // Bad goal poses are refused naming the field.
    for (request, field) in [
        (
            pb::NavigateRequest {
                goal_heading: Some(f64::NAN),
                ..navigate((-1.0, 0.0))
            },
            "goal_heading",
        ),
        (
            pb::NavigateRequest {
                goal_heading: Some(0.0),
                heading_tolerance: Some(0.0),
                ..navigate((-1.0, 0.0))
            },
            "heading_tolerance",
        ),
        (navigate((9.0, 0.0)), "goal"),
        (
            pb::NavigateRequest {
                clearance: Some(-0.01),
                ..navigate((-1.0, 0.0))
            },
            "clearance",
        ),
        (
            pb::NavigateRequest {
                clearance: Some(f64::NAN),
                ..navigate((-1.0, 0.0))
            },
            "clearance",
        ),
        (
            pb::NavigateRequest {
                goal_escape: 2.0,
                ..navigate((-1.0, 0.0))
            },
            "goal_escape",
        ),
    ] {
        let status = planner.navigate(request).await.unwrap_err();
        assert_eq!(status.code(), tonic::Code::InvalidArgument, "{status}");
        assert!(status.message().contains(field), "{status}");
    }
    lab.stop().await;
}

/// Issue #18 item 7: a robot spawned with a map that holds a box the planner's map lacks
/// drives into it; the mission fails saying so, the gateway lists the robot as collided,
/// a new mission is refused with how to clear it, and after the simulator's Reset the
/// robot drives again.
#[tokio::test]
async fn a_collided_robot_is_listed_refused_and_cleared_by_a_reset() {
    use rumbo_proto::gateway::v1 as gw;
    let s = scenario::mission(&scenarios()).unwrap();
    let mut robot =
        experiment::robot("e3", &s.robot, &s.noise, experiment::mission_start(&s)).unwrap();
    let mut room = experiment::bench_map(&scenarios().join(&s.map), "room").unwrap();
    // A box across the straight leg from (1.2, 0) towards the first obstacle.
    room.obstacles.push(common::Obstacle {
        id: "box".into(),
        polygon: Some(common::Polygon {
            points: [(0.85, -0.6), (0.95, -0.6), (0.95, 0.6), (0.85, 0.6)]
                .iter()
                .map(|&(x, y)| common::Vec2 { x, y })
                .collect(),
        }),
    });
    robot.spawn.map = Some(room);
    let lab = Lab::start(&bin_dir(), &[robot], "warn").await.unwrap();
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    let map = experiment::bench_map(&scenarios().join(&s.map), "e3").unwrap();
    planner
        .put_map(pb::PutMapRequest { map: Some(map) })
        .await
        .unwrap();
    let last = |events: &[pb::NavigateResponse]| {
        events
            .last()
            .and_then(|e| e.event.as_ref())
            .and_then(|e| e.event.clone())
    };
    use pb::mission_event::Event;
    let events: Vec<pb::NavigateResponse> = planner
        .navigate(pb::NavigateRequest {
            max_replans: Some(0),
            ..navigate((-1.0, 0.0))
        })
        .await
        .unwrap()
        .into_inner()
        .map(|e| e.unwrap())
        .collect()
        .await;
    let Some(Event::Failed(failed)) = last(&events) else {
        panic!("{:?}", last(&events))
    };
    assert!(failed.reason.contains("collided"), "{}", failed.reason);
    let mut gateway = gw::robot_gateway_service_client::RobotGatewayServiceClient::new(
        lab.gateway.channel.clone(),
    );
    let listed = gateway
        .list_robots(Lab::authed(gw::ListRobotsRequest::default()))
        .await
        .unwrap()
        .into_inner()
        .robots;
    assert!(
        listed.iter().any(|r| r.robot_id == "e3" && r.collided),
        "{listed:?}"
    );
    // A new mission is refused, saying how to clear the robot.
    let refused: Vec<pb::NavigateResponse> = planner
        .navigate(navigate((-1.0, 0.0)))
        .await
        .unwrap()
        .into_inner()
        .map(|e| e.unwrap())
        .collect()
        .await;
    let Some(Event::Failed(refused)) = last(&refused) else {
        panic!("{:?}", last(&refused))
    };
    assert!(refused.reason.contains("rumbo reset"), "{}", refused.reason);
    // Reset clear of the box: a mission arrives (the goal is this side of it), and the
    // robot is listed clear (a lock-step robot's listing is as new as its last command).
    sim::simulator_service_client::SimulatorServiceClient::new(lab.simulator.channel.clone())
        .reset(sim::ResetRequest {
            robot_id: "e3".into(),
            pose: Some(common::Pose2 {
                x: 1.2,
                y: 0.0,
                theta: std::f64::consts::PI,
            }),
        })
        .await
        .unwrap();
    let events: Vec<pb::NavigateResponse> = planner
        .navigate(navigate((1.5, 1.0)))
        .await
        .unwrap()
        .into_inner()
        .map(|e| e.unwrap())
        .collect()
        .await;
    assert!(
        matches!(last(&events), Some(Event::Arrived(_))),
        "{:?}",
        last(&events)
    );
    let listed = gateway
        .list_robots(Lab::authed(gw::ListRobotsRequest::default()))
        .await
        .unwrap()
        .into_inner()
        .robots;
    assert!(
        listed.iter().any(|r| r.robot_id == "e3" && !r.collided),
        "{listed:?}"
    );
    lab.stop().await;
}

/// Issue #24: a 0.3 m box on the mission's path that only the simulated world has (a
/// 6 m × 3 m room, the robot going straight from (0.5, 1.5) to (5.5, 1.5)). With the
/// reactive layer the robot's sonar finds it, the pilot stops the robot short of it
/// ("obstacle sensed"), the mission adds it to its local layer (a Replanning event with the
/// sensed obstacle over the box's face) and arrives around it without touching it; without
/// the layer the robot drives into it.
#[tokio::test]
async fn an_unmapped_box_is_sensed_and_planned_around() {
    use pb::mission_event::Event;
    use rumbo_proto::controller::v1 as ctl;
    let s = scenario::mission(&scenarios()).unwrap();
    let v = |x: f64, y: f64| common::Vec2 { x, y };
    let rect = |(x0, y0): (f64, f64), (x1, y1): (f64, f64)| common::Polygon {
        points: vec![v(x0, y0), v(x1, y0), v(x1, y1), v(x0, y1)],
    };
    let room = common::Map {
        id: "room".into(),
        bounds: Some(rect((0.0, 0.0), (6.0, 3.0))),
        obstacles: Vec::new(),
    };
    let (lo, hi) = ((2.85, 1.35), (3.15, 1.65));
    for reactive in [true, false] {
        let start = common::Pose2 {
            x: 0.5,
            y: 1.5,
            theta: 0.0,
        };
        let mut robot = experiment::robot("r", &s.robot, &s.noise, start).unwrap();
        let mut world = room.clone();
        world.obstacles.push(common::Obstacle {
            id: "box".into(),
            polygon: Some(rect(lo, hi)),
        });
        robot.spawn.map = Some(world);
        let lab = Lab::start(&bin_dir(), &[robot], "warn").await.unwrap();
        let mut planner =
            pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
        planner
            .put_map(pb::PutMapRequest {
                map: Some(room.clone()),
            })
            .await
            .unwrap();
        let events: Vec<pb::NavigateResponse> = planner
            .navigate(pb::NavigateRequest {
                robot_id: "r".into(),
                map_source: Some(pb::navigate_request::MapSource::MapId("room".into())),
                goal: Some(v(5.5, 1.5)),
                reactive: reactive.then(ctl::ReactiveLayer::default),
                ..Default::default()
            })
            .await
            .unwrap()
            .into_inner()
            .map(|e| e.unwrap())
            .collect()
            .await;
        let kinds: Vec<_> = events.iter().map(kind).collect();
        let last = events
            .last()
            .and_then(|e| e.event.as_ref())
            .and_then(|e| e.event.clone());
        let sensed: Vec<common::Polygon> = events
            .iter()
            .filter_map(|e| match e.event.as_ref().and_then(|e| e.event.as_ref()) {
                Some(Event::Replanning(r)) => r.sensed_obstacle.clone(),
                _ => None,
            })
            .collect();
        if reactive {
            assert!(
                matches!(last, Some(Event::Arrived(_))),
                "{kinds:?} {last:?} {sensed:?}"
            );
            assert_eq!(sensed.len(), 1, "{kinds:?} {sensed:?}");
            // The sensed obstacle covers the box's face towards the robot (x = 2.85, y from
            // 1.35 to 1.65) and reaches behind it; its near side is the sonar arcs, which lie
            // in front of the face.
            let points = &sensed[0].points;
            let (min_x, max_x) = points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                    (a.min(p.x), b.max(p.x))
                });
            let (min_y, max_y) = points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                    (a.min(p.y), b.max(p.y))
                });
            assert!(
                (lo.0 - 0.3..=lo.0).contains(&min_x) && max_x > lo.0 + 0.2,
                "{points:?}"
            );
            assert!(min_y <= lo.1 && max_y >= hi.1, "{points:?}");
        } else {
            let Some(Event::Failed(failed)) = &last else {
                panic!("{kinds:?} {last:?}")
            };
            assert!(failed.reason.contains("collided"), "{}", failed.reason);
        }
        lab.stop().await;
    }
}

/// Issue #18 item 5: a new version of the mission's map that blocks the path ahead makes
/// the mission re-plan from where the robot is (a Replanning event naming the version,
/// within 0.2 s of the store), and it arrives around the new wall; a wall across the whole
/// room leaves no path: the robot stops and the mission fails with NO_PATH.
#[tokio::test]
async fn a_map_change_that_blocks_the_path_replans() {
    use pb::mission_event::Event;
    let (lab, s) = e3_lab().await;
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    let wall = |y0: f64, y1: f64| {
        let mut m = experiment::bench_map(&scenarios().join(&s.map), "e3").unwrap();
        m.obstacles.push(common::Obstacle {
            id: "wall".into(),
            polygon: Some(common::Polygon {
                points: [(-0.74, y0), (-0.70, y0), (-0.70, y1), (-0.74, y1)]
                    .iter()
                    .map(|&(x, y)| common::Vec2 { x, y })
                    .collect(),
            }),
        });
        m
    };
    for (blocking, arrives) in [(wall(-1.2, 1.2), true), (wall(-2.0, 2.0), false)] {
        let mut stream = planner
            .navigate(navigate((-1.0, 0.0)))
            .await
            .unwrap()
            .into_inner();
        let mut following = 0;
        let mut stored_at = None;
        let mut replanned = None;
        let mut last = None;
        while let Some(e) = stream.next().await {
            let e = e.unwrap();
            match e.event.as_ref().and_then(|e| e.event.as_ref()) {
                Some(Event::Following(_)) => {
                    following += 1;
                    if following == 20 && stored_at.is_none() {
                        planner
                            .put_map(pb::PutMapRequest {
                                map: Some(blocking.clone()),
                            })
                            .await
                            .unwrap();
                        stored_at = Some(std::time::Instant::now());
                    }
                }
                Some(Event::Replanning(r)) if replanned.is_none() => {
                    replanned = Some((r.reason.clone(), stored_at.unwrap().elapsed()));
                }
                _ => {}
            }
            last = e.event.and_then(|e| e.event);
        }
        let (reason, after) = replanned.expect("a re-plan after the map change");
        println!(
            "re-planning {:.1} ms after the store: {reason}",
            after.as_secs_f64() * 1e3
        );
        assert!(
            reason.contains("version") && reason.contains("blocked"),
            "{reason}"
        );
        assert!(after < Duration::from_millis(200), "{after:?}");
        if arrives {
            assert!(matches!(last, Some(Event::Arrived(_))), "{last:?}");
        } else {
            let Some(Event::Failed(f)) = last else {
                panic!("{last:?}")
            };
            assert!(f.reason.starts_with("no path to the goal"), "{f:?}");
        }
        // Put the original map back for the next round and send the robot home.
        let map = experiment::bench_map(&scenarios().join(&s.map), "e3").unwrap();
        planner
            .put_map(pb::PutMapRequest { map: Some(map) })
            .await
            .unwrap();
        sim::simulator_service_client::SimulatorServiceClient::new(lab.simulator.channel.clone())
            .reset(sim::ResetRequest {
                robot_id: "e3".into(),
                pose: None,
            })
            .await
            .unwrap();
    }
    lab.stop().await;
}

/// Issue #18 item 6: a robot parked closer to a wall than its footprint allows (outside the
/// bounds shrunk by it) is sent somewhere: the mission first moves it to the nearest free
/// point, then on; and a goal a little outside them, with goal_escape, is reached at the
/// nearest free point.
#[tokio::test]
async fn a_robot_against_the_wall_escapes_and_arrives() {
    let s = scenario::mission(&scenarios()).unwrap();
    let start = common::Pose2 {
        x: 1.9,
        y: 0.0,
        theta: std::f64::consts::PI,
    };
    let robot = experiment::robot("e3", &s.robot, &s.noise, start).unwrap();
    let lab = Lab::start(&bin_dir(), &[robot], "warn").await.unwrap();
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    let map = experiment::bench_map(&scenarios().join(&s.map), "e3").unwrap();
    planner
        .put_map(pb::PutMapRequest { map: Some(map) })
        .await
        .unwrap();
    let events: Vec<pb::NavigateResponse> = planner
        .navigate(navigate((1.2, 1.2)))
        .await
        .unwrap()
        .into_inner()
        .map(|e| e.unwrap())
        .collect()
        .await;
    use pb::mission_event::Event;
    let planned = events
        .iter()
        .find_map(|e| match e.event.as_ref()?.event.as_ref()? {
            Event::Planned(p) => p.path.clone(),
            _ => None,
        });
    let path = planned.expect("a plan").waypoints;
    // From where the robot is (motion capture: 1 mm noise), first into the bounds shrunk by
    // the square footprint of half-side 0.18 m.
    assert!((path[0].x - 1.9).abs() < 0.005, "{path:?}");
    assert!(
        path[1].x <= 2.0 - 0.18 + 1e-9,
        "the first move is into the shrunk bounds: {path:?}"
    );
    let last = events
        .last()
        .and_then(|e| e.event.as_ref())
        .and_then(|e| e.event.clone());
    assert!(matches!(last, Some(Event::Arrived(_))), "{last:?}");
    // A goal 8 cm beyond the shrunk bounds, with goal_escape 0.15 m: the mission ends at
    // the nearest free point instead (planned without the clearance, which only joins goals
    // free for the footprint itself).
    let events: Vec<pb::NavigateResponse> = planner
        .navigate(pb::NavigateRequest {
            goal_escape: 0.15,
            ..navigate((1.9, 1.0))
        })
        .await
        .unwrap()
        .into_inner()
        .map(|e| e.unwrap())
        .collect()
        .await;
    let planned = events
        .iter()
        .find_map(|e| match e.event.as_ref()?.event.as_ref()? {
            Event::Planned(p) => Some(p.clone()),
            _ => None,
        })
        .expect("a plan");
    assert_eq!(planned.clearance, 0.0);
    let end = *planned.path.unwrap().waypoints.last().unwrap();
    // Free with 3 cm to spare (the guard's look-ahead), within the search's 5 mm.
    assert!(end.x <= 1.79 + 1e-9 && end.x >= 1.785, "{end:?}");
    assert!((end.y - 1.0).abs() < 0.01, "{end:?}");
    let last = events
        .last()
        .and_then(|e| e.event.as_ref())
        .and_then(|e| e.event.clone());
    assert!(matches!(last, Some(Event::Arrived(_))), "{last:?}");
    lab.stop().await;
}
