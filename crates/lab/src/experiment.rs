//! The thesis's experiments through a [`Lab`] (docs/design.md, "The thesis's experiments"): E1
//! (De Luca) and E2 (potential) track the epicycle (4.1)-(4.2) with `ControllerService.Follow`;
//! E3 runs the whole mission with `PlannerService.Navigate`. Every result carries the metrics,
//! the thesis's figures, the constants used and the time series for the figures.

use std::path::Path;
use std::time::Instant;

use futures::StreamExt;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::planner::v1 as plan;
use rumbo_proto::simulator::v1 as sim;
use serde::Serialize;

use crate::scenario::{ControllerChoice, MissionScenario, NoiseSpec, RobotSpec, TrackingScenario};
use crate::stack::{Lab, LabError, LabRobot};

/// Which settings a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Settings {
    /// rumbo's best settings (the default).
    Rumbo,
    /// The thesis's exact laws and gains.
    Thesis,
}

impl Settings {
    /// The settings' name in reports and scenario files (`rumbo`, `thesis`).
    pub fn key(self) -> &'static str {
        match self {
            Settings::Rumbo => "rumbo",
            Settings::Thesis => "thesis",
        }
    }
}

/// The figures of a run (errors in m and rad, torque in N·m).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Metrics {
    /// Largest distance from the robot to its reference point (m).
    pub max_position_error: f64,
    /// Root mean square of that distance (m).
    pub rms_position_error: f64,
    /// Largest heading error (rad).
    pub max_heading_error: f64,
    /// Mean distance from the robot to the reference (m).
    pub mean_distance: f64,
    /// Largest wheel torque commanded or applied (N·m).
    pub max_wheel_torque: f64,
}

/// One control step, for the figures.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Step {
    /// Robot time (s).
    pub t: f64,
    /// The robot's x (m, map frame).
    pub x: f64,
    /// The robot's y (m, map frame).
    pub y: f64,
    /// The robot's heading (rad).
    pub theta: f64,
    /// The reference's x (m, map frame).
    pub ref_x: f64,
    /// The reference's y (m, map frame).
    pub ref_y: f64,
    /// The reference's heading (rad).
    pub ref_theta: f64,
    /// The reference's speed (m/s).
    pub ref_v: f64,
    /// The reference's turn rate (rad/s).
    pub ref_omega: f64,
    /// The commanded twist (from the wheel speeds it sent).
    pub cmd_v: f64,
    /// The commanded turn rate (rad/s), like `cmd_v`.
    pub cmd_omega: f64,
    /// The left wheel's command: speed (rad/s) or torque (N·m), as the robot takes it.
    pub cmd_left: f64,
    /// The right wheel's command: speed (rad/s) or torque (N·m), as the robot takes it.
    pub cmd_right: f64,
    /// Distance from the robot to the reference point (m).
    pub position_error: f64,
    /// Heading error (rad).
    pub heading_error: f64,
}

/// A mission's plan, for the workspace figure.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PlanFigure {
    /// The workspace bounds (m, map frame).
    pub bounds: Vec<[f64; 2]>,
    /// The obstacles as given (m, map frame).
    pub obstacles: Vec<Vec<[f64; 2]>>,
    /// The obstacles grown by the footprint (m, map frame).
    pub grown: Vec<Vec<[f64; 2]>>,
    /// The visibility graph's edges, each as two end points (m, map frame).
    pub graph_edges: Vec<[[f64; 2]; 2]>,
    /// The planned path's corners, start to goal (m, map frame).
    pub path: Vec<[f64; 2]>,
    /// The planned path's length (m).
    pub length: f64,
}

/// A check of a result against what the issue asks.
#[derive(Debug, Clone, Serialize)]
pub struct Expectation {
    /// What is checked, e.g. `max_position_error`.
    pub name: String,
    /// The value the run produced.
    pub value: f64,
    /// The bound it is checked against.
    pub bound: f64,
    /// Whether the value meets the bound.
    pub ok: bool,
}

/// The result of one experiment.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentResult {
    /// The scenario's id (`E1`, `E2`, `E3`).
    pub id: String,
    /// The scenario's title.
    pub title: String,
    /// Which settings ran.
    pub settings: Settings,
    /// Whether the robot reached the end of its reference.
    pub arrived: bool,
    /// How the Follow ended, as the contract's status name.
    pub status: String,
    /// The Follow's reason for ending, in words.
    pub reason: String,
    /// The run's figures.
    pub metrics: Metrics,
    /// The thesis's figures for the same experiment, by metric name.
    pub thesis: std::collections::BTreeMap<String, f64>,
    /// The scenario as run (every constant), as JSON.
    pub constants: serde_json::Value,
    /// The checks of the run against the scenario's expectations.
    pub expectations: Vec<Expectation>,
    /// Wall time of the run through the services (s).
    pub wall_time: f64,
    /// Robot time of the run (s).
    pub duration: f64,
    /// The plan, for the workspace figure (E3 only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plan: Option<PlanFigure>,
    /// Every control step, for the figures (not serialised).
    #[serde(skip)]
    pub steps: Vec<Step>,
}

/// Errors of running an experiment.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// Starting or talking to the processes failed.
    #[error("{0}")]
    Lab(#[from] LabError),
    #[error("{what}: {status}")]
    /// An RPC failed.
    Rpc {
        /// Which call.
        what: String,
        /// The status it returned.
        status: tonic::Status,
    },
    /// The scenario cannot be run as written.
    #[error("{0}")]
    Scenario(String),
}

fn rpc(what: &str) -> impl FnOnce(tonic::Status) -> ExperimentError + '_ {
    move |status| ExperimentError::Rpc {
        what: what.to_owned(),
        status,
    }
}

fn params(r: &RobotSpec) -> common::RobotParams {
    common::RobotParams {
        mass: r.mass,
        inertia: r.inertia,
        com_offset: r.com_offset,
        wheel_radius: r.wheel_radius,
        half_track: r.half_track,
        max_turn_rate: r.max_turn_rate.unwrap_or(0.0),
        ..Default::default()
    }
}

fn model(r: &RobotSpec) -> Result<(sim::Model, sim::InputMode), ExperimentError> {
    let m = match r.model.as_str() {
        "dynamic" => sim::Model::Dynamic,
        "kinematic" => sim::Model::Kinematic,
        other => {
            return Err(ExperimentError::Scenario(format!(
                "robot.model {other:?}: dynamic or kinematic"
            )));
        }
    };
    let i = match r.input_mode.as_str() {
        "wheel_speed" => sim::InputMode::WheelSpeed,
        "torque" => sim::InputMode::Torque,
        other => {
            return Err(ExperimentError::Scenario(format!(
                "robot.input_mode {other:?}: wheel_speed or torque"
            )));
        }
    };
    Ok((m, i))
}

fn noise(n: &NoiseSpec) -> sim::PoseNoise {
    sim::PoseNoise {
        position_stddev: n.position_stddev,
        heading_stddev: n.heading_stddev,
        latency: n.latency,
        dropout_probability: n.dropout_probability,
        rate_hz: n.rate_hz,
        resolution: n.resolution,
    }
}

/// A lock-step robot for a scenario.
pub fn robot(
    id: &str,
    r: &RobotSpec,
    n: &NoiseSpec,
    pose: common::Pose2,
) -> Result<LabRobot, ExperimentError> {
    let (m, i) = model(r)?;
    Ok(LabRobot {
        spawn: sim::SpawnRobotRequest {
            robot_id: id.into(),
            params: Some(params(r)),
            initial_pose: Some(pose),
            model: m as i32,
            input_mode: i as i32,
            noise: Some(noise(n)),
            clock: sim::Clock::Lockstep as i32,
            seed: n.seed,
            ..Default::default()
        },
        pose_source: "mocap",
    })
}

/// The controller spec of a scenario's choice.
pub fn controller_spec(c: &ControllerChoice) -> Result<ctl::ControllerSpec, ExperimentError> {
    let law = match c.law.as_str() {
        "de_luca" => ctl::controller_spec::Law::DeLuca(ctl::DeLucaLaw {
            k1: c.k1,
            k2: c.k2,
            k3: c.k3,
            k4: c.k4,
            min_speed: None,
        }),
        "potential" => {
            let preset = match c.preset.as_deref() {
                None | Some("rumbo") => ctl::PotentialPreset::Rumbo,
                Some("thesis") => ctl::PotentialPreset::Thesis,
                Some(other) => {
                    return Err(ExperimentError::Scenario(format!(
                        "preset {other:?}: rumbo or thesis"
                    )));
                }
            };
            ctl::controller_spec::Law::Potential(ctl::PotentialLaw {
                preset: preset as i32,
                ..Default::default()
            })
        }
        "open_loop" => ctl::controller_spec::Law::OpenLoop(ctl::OpenLoopLaw {}),
        "kanayama" => ctl::controller_spec::Law::Kanayama(ctl::KanayamaLaw::default()),
        other => return Err(ExperimentError::Scenario(format!("law {other:?}"))),
    };
    let output = match c.output.as_deref() {
        None => common::CommandMode::Unspecified,
        Some("wheel_speeds") => common::CommandMode::WheelSpeeds,
        Some("wheel_torques") => common::CommandMode::WheelTorques,
        Some("twist") => common::CommandMode::Twist,
        Some(other) => return Err(ExperimentError::Scenario(format!("output {other:?}"))),
    };
    Ok(ctl::ControllerSpec {
        law: Some(law),
        output: output as i32,
        robot: None,
    })
}

fn choice(
    controllers: &std::collections::BTreeMap<String, ControllerChoice>,
    settings: Settings,
) -> Result<&ControllerChoice, ExperimentError> {
    controllers
        .get(settings.key())
        .ok_or_else(|| ExperimentError::Scenario(format!("no [controllers.{}]", settings.key())))
}

/// The pose E1/E2 start at: `offset` m to the right of the epicycle's start, facing along it.
pub fn tracking_start(s: &TrackingScenario) -> common::Pose2 {
    let e = &s.curve.epicycle;
    let x = e.center[0] + e.a1 * e.phi1.cos() + e.a2 * e.phi2.cos();
    let y = e.center[1] + e.a1 * e.phi1.sin() + e.a2 * e.phi2.sin();
    let dx = -e.a1 * e.w1 * e.phi1.sin() - e.a2 * e.w2 * e.phi2.sin();
    let dy = e.a1 * e.w1 * e.phi1.cos() + e.a2 * e.w2 * e.phi2.cos();
    let theta = dy.atan2(dx);
    common::Pose2 {
        x: x + s.start.offset * theta.sin(),
        y: y - s.start.offset * theta.cos(),
        theta,
    }
}

fn step_of(f: &ctl::FollowFeedback, r: f64, b: f64) -> Step {
    let pose = f.pose.unwrap_or_default();
    let reference = f.reference.unwrap_or_default();
    let error = f.error.unwrap_or_default();
    let (mut cmd_left, mut cmd_right, mut cmd_v, mut cmd_omega) = (0.0, 0.0, 0.0, 0.0);
    if let Some(cmd) = f.command.as_ref().and_then(|c| c.command.as_ref()) {
        match cmd {
            common::motion_command::Command::WheelSpeeds(w) => {
                (cmd_left, cmd_right) = (w.left, w.right);
                cmd_v = r * (w.right + w.left) / 2.0;
                cmd_omega = r * (w.right - w.left) / (2.0 * b);
            }
            common::motion_command::Command::Twist(t) => (cmd_v, cmd_omega) = (t.v, t.omega),
            common::motion_command::Command::WheelTorques(w) => {
                (cmd_left, cmd_right) = (w.left, w.right)
            }
        }
    }
    Step {
        t: f.t,
        x: pose.x,
        y: pose.y,
        theta: pose.theta,
        ref_x: reference.x,
        ref_y: reference.y,
        ref_theta: reference.theta,
        ref_v: reference.v,
        ref_omega: reference.omega,
        cmd_v,
        cmd_omega,
        cmd_left,
        cmd_right,
        position_error: error.position,
        heading_error: error.heading,
    }
}

fn metrics(m: Option<&ctl::FollowMetrics>) -> Metrics {
    let m = m.cloned().unwrap_or_default();
    Metrics {
        max_position_error: m.max_position_error,
        rms_position_error: m.rms_position_error,
        max_heading_error: m.max_heading_error,
        mean_distance: m.mean_distance,
        max_wheel_torque: m.max_wheel_torque,
    }
}

fn below(name: &str, value: f64, bound: f64) -> Expectation {
    Expectation {
        name: name.into(),
        value,
        bound,
        ok: value < bound,
    }
}

/// Runs E1 or E2 on `robot_id` (spawned by [`robot`] at [`tracking_start`]; it is reset
/// there first).
pub async fn run_tracking(
    lab: &Lab,
    robot_id: &str,
    s: &TrackingScenario,
    settings: Settings,
) -> Result<ExperimentResult, ExperimentError> {
    let started = Instant::now();
    let start = tracking_start(s);
    sim::simulator_service_client::SimulatorServiceClient::new(lab.simulator.channel.clone())
        .reset(sim::ResetRequest {
            robot_id: robot_id.into(),
            pose: Some(start),
        })
        .await
        .map_err(rpc("simulator Reset"))?;
    let e = &s.curve.epicycle;
    let trajectory = common::Trajectory {
        summary: Some(common::TrajectorySummary {
            duration: e.duration,
            ..Default::default()
        }),
        curve: Some(common::ReferenceCurve {
            curve: Some(common::reference_curve::Curve::Epicycle(common::Epicycle {
                a1: e.a1,
                a2: e.a2,
                w1: e.w1,
                w2: e.w2,
                phi1: e.phi1,
                phi2: e.phi2,
                center: Some(common::Vec2 {
                    x: e.center[0],
                    y: e.center[1],
                }),
            })),
        }),
        ..Default::default()
    };
    let c = choice(&s.controllers, settings)?;
    let request = ctl::FollowRequest {
        robot_id: robot_id.into(),
        trajectory: Some(trajectory),
        controller: Some(controller_spec(c)?),
        rate_hz: s.loop_.rate_hz,
        goal_tolerance: s.loop_.goal_tolerance.unwrap_or(0.0),
        metrics_from: s.loop_.steady_after,
        latency_compensation: c.latency_compensation,
        ..Default::default()
    };
    let mut stream = ctl::controller_service_client::ControllerServiceClient::new(
        lab.controller.channel.clone(),
    )
    .follow(request)
    .await
    .map_err(rpc("controller Follow"))?
    .into_inner();
    let mut steps = Vec::new();
    let mut result = None;
    while let Some(msg) = stream.next().await {
        let msg = msg.map_err(rpc("controller Follow stream"))?;
        if let Some(f) = &msg.feedback {
            steps.push(step_of(f, s.robot.wheel_radius, s.robot.half_track));
        }
        if msg.result.is_some() {
            result = msg.result;
        }
    }
    let result =
        result.ok_or_else(|| ExperimentError::Scenario("Follow ended without a result".into()))?;
    let m = metrics(result.metrics.as_ref());
    let mut expectations = Vec::new();
    if let Some(&bound) = s.expect.get("max_position_error_below") {
        expectations.push(below("max_position_error", m.max_position_error, bound));
    }
    Ok(ExperimentResult {
        id: s.id.clone(),
        title: s.title.clone(),
        settings,
        arrived: result.status() == ctl::FollowStatus::Arrived,
        status: format!("{:?}", result.status()),
        reason: result.reason.clone(),
        duration: result
            .metrics
            .as_ref()
            .map(|m| m.duration)
            .unwrap_or_default(),
        metrics: m,
        thesis: s.thesis.clone(),
        constants: serde_json::to_value(s).unwrap_or_default(),
        expectations: if settings == Settings::Rumbo {
            expectations
        } else {
            Vec::new()
        },
        wall_time: started.elapsed().as_secs_f64(),
        plan: None,
        steps,
    })
}

/// Loads a benchmark-format map (`{"bounds":[xmin,ymin,xmax,ymax], "obstacles":[[[x,y],…],…]}`).
pub fn bench_map(path: &Path, id: &str) -> Result<common::Map, ExperimentError> {
    let bad = |reason: String| ExperimentError::Scenario(format!("{}: {reason}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    #[derive(serde::Deserialize)]
    struct File {
        bounds: [f64; 4],
        obstacles: Vec<Vec<[f64; 2]>>,
    }
    let f: File = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let v = |p: [f64; 2]| common::Vec2 { x: p[0], y: p[1] };
    let [x0, y0, x1, y1] = f.bounds;
    Ok(common::Map {
        id: id.into(),
        bounds: Some(common::Polygon {
            points: vec![v([x0, y0]), v([x1, y0]), v([x1, y1]), v([x0, y1])],
        }),
        obstacles: f
            .obstacles
            .into_iter()
            .enumerate()
            .map(|(i, o)| common::Obstacle {
                id: format!("t{i}"),
                polygon: Some(common::Polygon {
                    points: o.into_iter().map(v).collect(),
                }),
            })
            .collect(),
    })
}

fn pts(p: Option<&common::Polygon>) -> Vec<[f64; 2]> {
    p.map(|p| p.points.iter().map(|v| [v.x, v.y]).collect())
        .unwrap_or_default()
}

/// The E3 robot's spawn pose.
pub fn mission_start(s: &MissionScenario) -> common::Pose2 {
    common::Pose2 {
        x: s.start.x,
        y: s.start.y,
        theta: s.start.theta,
    }
}

/// E3's planning footprint: the scenario's square.
fn mission_footprint(s: &MissionScenario) -> common::Footprint {
    let h = s.footprint.square_half_side;
    let v = |x, y| common::Vec2 { x, y };
    common::Footprint {
        shape: Some(common::footprint::Shape::Polygon(common::Polygon {
            points: vec![v(-h, -h), v(h, -h), v(h, h), v(-h, h)],
        })),
        margin: s.footprint.margin,
    }
}

fn mission_algorithm(s: &MissionScenario) -> Result<plan::Algorithm, ExperimentError> {
    match s.algorithm.as_str() {
        "dijkstra" => Ok(plan::Algorithm::Dijkstra),
        "a_star" => Ok(plan::Algorithm::AStar),
        other => Err(ExperimentError::Scenario(format!("algorithm {other:?}"))),
    }
}

/// E3's `Navigate` request for `robot_id`, on the map stored as `e3` (which
/// [`run_mission`] stores), without re-planning.
pub fn mission_request(
    s: &MissionScenario,
    robot_id: &str,
    settings: Settings,
) -> Result<plan::NavigateRequest, ExperimentError> {
    let c = choice(&s.controllers, settings)?;
    let l = &s.limits;
    Ok(plan::NavigateRequest {
        robot_id: robot_id.into(),
        map_source: Some(plan::navigate_request::MapSource::MapId("e3".into())),
        goal: Some(common::Vec2 {
            x: s.goal[0],
            y: s.goal[1],
        }),
        footprint: Some(mission_footprint(s)),
        algorithm: mission_algorithm(s)? as i32,
        limits: Some(rumbo_proto::trajectory::v1::Limits {
            max_speed: l.max_speed,
            max_acceleration: l.max_acceleration,
            max_turn_rate: l.max_turn_rate,
            max_wheel_speed: l.max_wheel_speed,
            wheel_radius: l.wheel_radius,
            half_track: l.half_track,
            ..Default::default()
        }),
        controller: Some(controller_spec(c)?),
        rate_hz: s.loop_.rate_hz,
        goal_tolerance: s.loop_.goal_tolerance.unwrap_or(0.0),
        max_position_error: s.loop_.max_position_error.unwrap_or(0.0),
        clearance: s.footprint.clearance,
        max_replans: Some(0),
        ..Default::default()
    })
}

/// Runs E3 on `robot_id` (spawned by [`robot`] at [`mission_start`]; reset there first):
/// stores the map, plans for the figure, and runs `Navigate`.
pub async fn run_mission(
    lab: &Lab,
    robot_id: &str,
    s: &MissionScenario,
    scenario_dir: &Path,
    settings: Settings,
) -> Result<ExperimentResult, ExperimentError> {
    let started = Instant::now();
    sim::simulator_service_client::SimulatorServiceClient::new(lab.simulator.channel.clone())
        .reset(sim::ResetRequest {
            robot_id: robot_id.into(),
            pose: Some(mission_start(s)),
        })
        .await
        .map_err(rpc("simulator Reset"))?;
    let map = bench_map(&scenario_dir.join(&s.map), "e3")?;
    let mut planner =
        plan::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    planner
        .put_map(plan::PutMapRequest {
            map: Some(map.clone()),
        })
        .await
        .map_err(rpc("planner PutMap"))?;
    let v = |x, y| common::Vec2 { x, y };
    let footprint = mission_footprint(s);
    let algorithm = mission_algorithm(s)?;
    // The plan with its graph, for the workspace figure (Navigate plans the same).
    let figure = planner
        .plan(plan::PlanRequest {
            map_source: Some(plan::plan_request::MapSource::MapId("e3".into())),
            start: Some(v(s.start.x, s.start.y)),
            goal: Some(v(s.goal[0], s.goal[1])),
            footprint: Some(footprint.clone()),
            algorithm: algorithm as i32,
            include_graph: true,
            omit_inflated_obstacles: false,
            known_map_version: 0,
        })
        .await
        .map_err(rpc("planner Plan"))?
        .into_inner();
    let graph = figure.graph.clone().unwrap_or_default();
    let plan_figure = PlanFigure {
        bounds: pts(map.bounds.as_ref()),
        obstacles: map
            .obstacles
            .iter()
            .map(|o| pts(o.polygon.as_ref()))
            .collect(),
        grown: figure
            .inflated_obstacles
            .iter()
            .flat_map(|g| g.parts.iter().map(|p| pts(Some(p))))
            .collect(),
        graph_edges: graph
            .edges
            .iter()
            .map(|e| {
                let (a, b) = (
                    &graph.nodes[e.from_node as usize],
                    &graph.nodes[e.to_node as usize],
                );
                [[a.x, a.y], [b.x, b.y]]
            })
            .collect(),
        path: figure
            .path
            .as_ref()
            .map(|p| p.waypoints.iter().map(|w| [w.x, w.y]).collect())
            .unwrap_or_default(),
        length: figure.path.as_ref().map(|p| p.length).unwrap_or_default(),
    };

    let request = mission_request(s, robot_id, settings)?;
    // With the lab's pilot token, which the planner passes on (a lab with auth off
    // ignores it).
    let mut events = planner
        .navigate(Lab::authed(request))
        .await
        .map_err(rpc("planner Navigate"))?
        .into_inner();
    let mut steps = Vec::new();
    let (mut arrived, mut status, mut reason, mut result, mut path) = (
        false,
        String::from("running"),
        String::new(),
        None,
        Vec::new(),
    );
    while let Some(msg) = events.next().await {
        let msg = msg.map_err(rpc("planner Navigate stream"))?;
        use plan::mission_event::Event;
        match msg.event.and_then(|e| e.event) {
            Some(Event::Planned(p)) => path = p.path.map(|p| p.waypoints).unwrap_or_default(),
            Some(Event::Following(f)) => {
                if let Some(f) = f.feedback {
                    steps.push(step_of(&f, s.robot.wheel_radius, s.robot.half_track));
                }
            }
            Some(Event::Arrived(a)) => {
                arrived = true;
                status = "ARRIVED".into();
                result = a.result;
            }
            Some(Event::Failed(f)) => {
                status = "FAILED".into();
                reason = f.reason;
                result = f.result;
            }
            _ => {}
        }
    }
    let m = metrics(result.as_ref().and_then(|r| r.metrics.as_ref()));
    let touched = path.len().saturating_sub(2) as f64;
    let mut expectations = Vec::new();
    if let Some(&bound) = s.expect.get("mean_distance_below") {
        expectations.push(below("mean_distance", m.mean_distance, bound));
    }
    if let Some(&bound) = s.expect.get("max_wheel_torque_below") {
        expectations.push(below("max_wheel_torque", m.max_wheel_torque, bound));
    }
    if let Some(&n) = s.expect.get("vertices_touched") {
        expectations.push(Expectation {
            name: "vertices_touched".into(),
            value: touched,
            bound: n,
            ok: touched == n,
        });
    }
    expectations.push(Expectation {
        name: "arrived".into(),
        value: f64::from(u8::from(arrived)),
        bound: 1.0,
        ok: arrived,
    });
    let mut constants = serde_json::to_value(s).unwrap_or_default();
    constants["path_length"] = serde_json::json!(plan_figure.length);
    Ok(ExperimentResult {
        id: s.id.clone(),
        title: s.title.clone(),
        settings,
        arrived,
        status,
        reason,
        duration: result
            .as_ref()
            .and_then(|r| r.metrics.as_ref())
            .map(|m| m.duration)
            .unwrap_or_default(),
        metrics: m,
        thesis: s.thesis.clone(),
        constants,
        expectations: if settings == Settings::Rumbo {
            expectations
        } else {
            Vec::new()
        },
        wall_time: started.elapsed().as_secs_f64(),
        plan: Some(plan_figure),
        steps,
    })
}

/// The lab for a set of experiments: one robot per experiment id (`e1`, `e2`, `e3`).
pub async fn lab_for(
    bin: &Path,
    scenario_dir: &Path,
    ids: &[&str],
    log_level: &str,
) -> Result<Lab, ExperimentError> {
    let mut robots = Vec::new();
    for id in ids {
        let r = match *id {
            "e3" => {
                let s = crate::scenario::mission(scenario_dir)
                    .map_err(|e| ExperimentError::Scenario(e.to_string()))?;
                robot(id, &s.robot, &s.noise, mission_start(&s))?
            }
            _ => {
                let s = crate::scenario::tracking(scenario_dir, id)
                    .map_err(|e| ExperimentError::Scenario(e.to_string()))?;
                robot(id, &s.robot, &s.noise, tracking_start(&s))?
            }
        };
        robots.push(r);
    }
    Ok(Lab::start(bin, &robots, log_level).await?)
}
