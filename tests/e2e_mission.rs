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
            assert!(
                mean > 0.1,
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
