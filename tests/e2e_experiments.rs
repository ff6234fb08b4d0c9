//! E1 and E2 (docs/design.md, "The thesis's experiments"; thesis sections 4.2-4.3) through the
//! real processes, in lock-step: the simulator (robot spawned with the scenario's
//! motion-capture noise), the gateway, and the controller's `Follow` tracking the epicycle
//! (4.1)-(4.2) given as its analytic curve. The scenario files `scenarios/e1.toml` and
//! `scenarios/e2.toml` fix every constant; each is run with rumbo's defaults and with the
//! thesis's law, and the steady-state metrics (after `loop.steady_after`) are printed beside
//! the thesis's.
//!
//! `cargo test -p rumbo-contract-tests --test e2e_experiments -- --nocapture`
//! (after `cargo build --workspace --bins`).
//!
//! The errors are those the pilot measures: the motion-capture pose against the reference
//! at the pose's time — what the thesis's OptiTrack measured.

#[path = "e2e_stack.rs"]
mod stack;

use std::path::PathBuf;
use std::time::Instant;

use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::simulator::v1 as sim;
use stack::{Stack, epicycle, finish};
use toml::Value;

fn scenario(name: &str) -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.parse::<toml::Table>()
        .map(Value::Table)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn num(v: &Value, path: &str) -> f64 {
    let mut at = v;
    for key in path.split('.') {
        at = at
            .get(key)
            .unwrap_or_else(|| panic!("scenario lacks {path}"));
    }
    at.as_float()
        .or_else(|| at.as_integer().map(|i| i as f64))
        .unwrap_or_else(|| panic!("{path} is not a number"))
}

fn text<'a>(v: &'a Value, path: &str) -> &'a str {
    let mut at = v;
    for key in path.split('.') {
        at = at
            .get(key)
            .unwrap_or_else(|| panic!("scenario lacks {path}"));
    }
    at.as_str()
        .unwrap_or_else(|| panic!("{path} is not a string"))
}

fn curve(s: &Value) -> (common::Epicycle, f64) {
    let c = |k: &str| num(s, &format!("curve.epicycle.{k}"));
    let center = s["curve"]["epicycle"]["center"].as_array().unwrap();
    let e = common::Epicycle {
        a1: c("a1"),
        a2: c("a2"),
        w1: c("w1"),
        w2: c("w2"),
        phi1: c("phi1"),
        phi2: c("phi2"),
        center: Some(common::Vec2 {
            x: center[0].as_float().unwrap(),
            y: center[1].as_float().unwrap(),
        }),
    };
    (e, c("duration"))
}

/// The start: `start.offset` m to the right of the curve's start, with its heading.
fn start_pose(e: &common::Epicycle, offset: f64) -> common::Pose2 {
    let c = e.center.unwrap();
    let x = c.x + e.a1 * e.phi1.cos() + e.a2 * e.phi2.cos();
    let y = c.y + e.a1 * e.phi1.sin() + e.a2 * e.phi2.sin();
    let dx = -e.a1 * e.w1 * e.phi1.sin() - e.a2 * e.w2 * e.phi2.sin();
    let dy = e.a1 * e.w1 * e.phi1.cos() + e.a2 * e.w2 * e.phi2.cos();
    let theta = dy.atan2(dx);
    common::Pose2 {
        x: x + offset * theta.sin(),
        y: y - offset * theta.cos(),
        theta,
    }
}

fn spawn(s: &Value, robot_id: &str) -> sim::SpawnRobotRequest {
    let (e, _) = curve(s);
    let model = match text(s, "robot.model") {
        "kinematic" => sim::Model::Kinematic,
        _ => sim::Model::Dynamic,
    };
    let input_mode = match text(s, "robot.input_mode") {
        "torque" => sim::InputMode::Torque,
        _ => sim::InputMode::WheelSpeed,
    };
    sim::SpawnRobotRequest {
        robot_id: robot_id.into(),
        params: Some(common::RobotParams {
            mass: num(s, "robot.mass"),
            inertia: num(s, "robot.inertia"),
            com_offset: num(s, "robot.com_offset"),
            wheel_radius: num(s, "robot.wheel_radius"),
            half_track: num(s, "robot.half_track"),
            max_wheel_speed: 0.0,
            max_wheel_torque: 0.0,
            // The scenario's turn-rate cap (0: the AmigoBot's 0.87 rad/s).
            max_turn_rate: s
                .get("robot")
                .and_then(|r| r.get("max_turn_rate"))
                .map_or(0.0, |_| num(s, "robot.max_turn_rate")),
            ..Default::default()
        }),
        initial_pose: Some(start_pose(&e, num(s, "start.offset"))),
        model: model as i32,
        input_mode: input_mode as i32,
        noise: Some(sim::PoseNoise {
            position_stddev: num(s, "noise.position_stddev"),
            heading_stddev: num(s, "noise.heading_stddev"),
            latency: num(s, "noise.latency"),
            dropout_probability: num(s, "noise.dropout_probability"),
            rate_hz: num(s, "noise.rate_hz"),
            resolution: num(s, "noise.resolution"),
        }),
        clock: sim::Clock::Lockstep as i32,
        seed: num(s, "noise.seed") as u64,
        ..Default::default()
    }
}

fn controller(s: &Value, preset: &str) -> ctl::ControllerSpec {
    use ctl::controller_spec::Law as L;
    let c = &s["controllers"][preset];
    let opt = |k: &str| c.get(k).and_then(Value::as_float);
    let law = match c["law"].as_str().unwrap() {
        "de_luca" => L::DeLuca(ctl::DeLucaLaw {
            k1: opt("k1"),
            k2: opt("k2"),
            k3: opt("k3"),
            k4: opt("k4"),
            min_speed: opt("min_speed"),
        }),
        "potential" => L::Potential(ctl::PotentialLaw {
            preset: match c.get("preset").and_then(Value::as_str) {
                Some("thesis") => ctl::PotentialPreset::Thesis as i32,
                _ => ctl::PotentialPreset::Rumbo as i32,
            },
            ..Default::default()
        }),
        other => panic!("unknown law {other}"),
    };
    let output = match c.get("output").and_then(Value::as_str) {
        Some("wheel_torques") => common::CommandMode::WheelTorques,
        Some("twist") => common::CommandMode::Twist,
        Some("wheel_speeds") => common::CommandMode::WheelSpeeds,
        _ => common::CommandMode::Unspecified,
    };
    ctl::ControllerSpec {
        law: Some(law),
        output: output as i32,
        robot: None,
    }
}

struct Row {
    id: String,
    preset: &'static str,
    status: ctl::FollowStatus,
    metrics: ctl::FollowMetrics,
    wall: f64,
    feedback: usize,
}

#[tokio::test]
async fn e1_and_e2_through_the_processes() {
    let scenarios = [scenario("e1.toml"), scenario("e2.toml")];
    let presets = ["rumbo", "thesis"];
    let mut robots = Vec::new();
    for s in &scenarios {
        for p in presets {
            robots.push(spawn(s, &format!("{}-{p}", text(s, "id").to_lowercase())));
        }
    }
    let stack = Stack::start(&robots).await;
    let mut rows = Vec::new();
    for s in &scenarios {
        let id = text(s, "id").to_owned();
        let (e, duration) = curve(s);
        for preset in presets {
            let robot_id = format!("{}-{preset}", id.to_lowercase());
            let request = ctl::FollowRequest {
                robot_id: robot_id.clone(),
                trajectory: Some(epicycle(e, duration)),
                controller: Some(controller(s, preset)),
                rate_hz: num(s, "loop.rate_hz"),
                metrics_from: num(s, "loop.steady_after"),
                latency_compensation: s["controllers"][preset]
                    .get("latency_compensation")
                    .and_then(Value::as_bool),
                ..Default::default()
            };
            let started = Instant::now();
            let mut stream = stack
                .controller()
                .follow(request)
                .await
                .unwrap_or_else(|e| panic!("{robot_id}: {e:?}"))
                .into_inner();
            let (feedback, result) = finish(&mut stream).await;
            let wall = started.elapsed().as_secs_f64();
            rows.push(Row {
                id: id.clone(),
                preset,
                status: result.status(),
                metrics: result.metrics.unwrap_or_default(),
                wall,
                feedback,
            });
            println!(
                "{id} {preset}: {} {}",
                result.status().as_str_name(),
                result.reason
            );
        }
    }

    println!();
    println!(
        "constants (scenarios/e1.toml, e2.toml): epicycle {:?}",
        curve(&scenarios[0])
    );
    println!(
        "robot AmigoBot, dynamic model, wheel-speed input; mocap σ = {} m / {} rad, latency {} s, {} Hz, dropout {}; loop {} Hz; steady state after {} s; lock-step",
        num(&scenarios[0], "noise.position_stddev"),
        num(&scenarios[0], "noise.heading_stddev"),
        num(&scenarios[0], "noise.latency"),
        num(&scenarios[0], "noise.rate_hz"),
        num(&scenarios[0], "noise.dropout_probability"),
        num(&scenarios[0], "loop.rate_hz"),
        num(&scenarios[0], "loop.steady_after"),
    );
    println!(
        "| exp | preset | status | max pos (m) | rms pos (m) | max heading (rad) | mean dist (m) | max torque (N·m) | steps | wall (s) | thesis max pos / heading |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        let s = scenarios.iter().find(|s| text(s, "id") == r.id).unwrap();
        let m = &r.metrics;
        println!(
            "| {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.3} | {} | {:.3} | {} / {} |",
            r.id,
            r.preset,
            r.status.as_str_name().trim_start_matches("FOLLOW_STATUS_"),
            m.max_position_error,
            m.rms_position_error,
            m.max_heading_error,
            m.mean_distance,
            m.max_wheel_torque,
            m.steps,
            r.wall,
            num(s, "thesis.max_position_error"),
            num(s, "thesis.max_heading_error"),
        );
        assert!(r.feedback >= m.steps as usize);
    }
    // E1 (thesis 4.2): the steady heading error stays below the thesis's 0.15 rad, with
    // rumbo's gains and with the thesis's.
    for r in rows.iter().filter(|r| r.id == "E1") {
        let s = scenarios.iter().find(|s| text(s, "id") == r.id).unwrap();
        let bound = num(s, "thesis.max_heading_error");
        assert!(
            r.metrics.max_heading_error < bound,
            "{} {}: max heading error {} rad, not below the thesis's {bound} rad",
            r.id,
            r.preset,
            r.metrics.max_heading_error
        );
    }
    for r in rows.iter().filter(|r| r.preset == "rumbo") {
        let s = scenarios.iter().find(|s| text(s, "id") == r.id).unwrap();
        let bound = num(s, "expect.max_position_error_below");
        assert_eq!(r.status, ctl::FollowStatus::Arrived, "{} rumbo", r.id);
        assert!(
            r.metrics.max_position_error < bound,
            "{} with rumbo's defaults: max position error {} m, not below {bound} m",
            r.id,
            r.metrics.max_position_error
        );
        assert!(
            r.metrics.steps >= 600,
            "{}: {} steps",
            r.id,
            r.metrics.steps
        );
    }
}
