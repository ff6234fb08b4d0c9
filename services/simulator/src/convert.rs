//! Conversions between the contract (`rumbo.simulator.v1`, `rumbo.common.v1`) and the
//! domain, with the field-naming checks of the service edge. Every request message is
//! destructured, so a new proto field breaks the build until it is handled here.

use std::sync::Arc;

use rumbo_geometry::{ConfigSpace, Footprint, Polygon, WorkspaceMap};
use rumbo_math::{Point2, Pose2, Real};
use rumbo_proto::common::v1 as common;
use rumbo_proto::simulator::v1 as pb;
use rumbo_robot::{
    Actuation, InputMode, MocapConfig, Model, Mount, OdometryConfig, RangingConfig, RangingError,
    Reading, RobotParams, Scene, SensorKind, SimConfig, Slope, Source, Tolerances,
};

use rumbo_edge::check;

use crate::error::Error;
use crate::world::{ClockMode, Report, RobotInfo, RobotSpec};

/// The default footprint: a disc of the AmigoBot's swing radius, m.
pub const DEFAULT_FOOTPRINT_RADIUS: Real = 0.18;
/// The default motion-capture rate, Hz (the thesis's OptiTrack).
pub const DEFAULT_RATE_HZ: Real = 120.0;

/// Robot parameters (unset: the AmigoBot; read by the shared edge) and the velocity-loop
/// bandwidth (0: default).
pub fn params(p: Option<&common::RobotParams>, bandwidth: Real) -> Result<RobotParams, Error> {
    let mut out = rumbo_edge::robot::robot_params(p, "params")?;
    out.wheel_loop_bandwidth = check::positive_or(
        "velocity_loop_bandwidth",
        bandwidth,
        RobotParams::amigobot().wheel_loop_bandwidth,
    )?;
    Ok(out)
}

/// A required-or-defaulted pose; `field` names it.
pub fn pose(p: Option<&common::Pose2>, field: &str) -> Result<Option<Pose2>, Error> {
    Ok(p.map(|p| rumbo_edge::pose(Some(p), field)).transpose()?)
}

/// The motion-capture model (unset: exact at 120 Hz) and the matching odometry.
pub fn noise(n: Option<&pb::PoseNoise>, seed: u64) -> Result<(MocapConfig, OdometryConfig), Error> {
    let Some(&pb::PoseNoise {
        position_stddev,
        heading_stddev,
        latency,
        dropout_probability,
        rate_hz,
        resolution,
    }) = n
    else {
        return Ok((
            MocapConfig {
                seed,
                ..MocapConfig::exact(DEFAULT_RATE_HZ)
            },
            OdometryConfig::exact(),
        ));
    };
    let mocap = MocapConfig {
        rate_hz: check::positive_at_most_or(
            "noise.rate_hz",
            rate_hz,
            DEFAULT_RATE_HZ,
            1000.0,
            "Hz",
        )?,
        position_sigma: check::non_negative("noise.position_stddev", position_stddev)?,
        heading_sigma: check::non_negative("noise.heading_stddev", heading_stddev)?,
        latency: check::non_negative_at_most("noise.latency", latency, 10.0, "s")?,
        dropout: check::half_open(
            "noise.dropout_probability",
            dropout_probability,
            0.0,
            1.0,
            "",
        )?,
        resolution: check::non_negative("noise.resolution", resolution)?,
        seed,
    };
    Ok((mocap, OdometryConfig::default()))
}

/// A map, validated as the planner does (convex bounds, simple obstacles).
pub fn map(m: &common::Map) -> Result<WorkspaceMap, Error> {
    Ok(rumbo_edge::map(m, "map")?)
}

/// The collision footprint (unset: a disc of 0.18 m), checked as the planner checks it.
pub fn footprint(f: Option<&common::Footprint>) -> Result<Footprint, Error> {
    match f {
        None => Ok(Footprint::disc(DEFAULT_FOOTPRINT_RADIUS)),
        Some(f) => Ok(rumbo_edge::footprint(Some(f), "footprint")?),
    }
}

fn model(value: i32) -> Result<Model, Error> {
    match pb::Model::try_from(value) {
        Ok(pb::Model::Unspecified | pb::Model::Dynamic) => Ok(Model::Dynamic),
        Ok(pb::Model::Kinematic) => Ok(Model::Kinematic),
        Err(_) => Err(Error::invalid("model", format!("{value} is not a Model"))),
    }
}

fn input_mode(value: i32) -> Result<InputMode, Error> {
    match pb::InputMode::try_from(value) {
        Ok(pb::InputMode::Unspecified | pb::InputMode::WheelSpeed) => Ok(InputMode::WheelSpeed),
        Ok(pb::InputMode::Torque) => Ok(InputMode::Torque),
        Err(_) => Err(Error::invalid(
            "input_mode",
            format!("{value} is not an InputMode"),
        )),
    }
}

fn clock(value: i32) -> Result<ClockMode, Error> {
    match pb::Clock::try_from(value) {
        Ok(pb::Clock::Unspecified | pb::Clock::Lockstep) => Ok(ClockMode::Lockstep),
        Ok(pb::Clock::Realtime) => Ok(ClockMode::Realtime),
        Err(_) => Err(Error::invalid("clock", format!("{value} is not a Clock"))),
    }
}

/// A spawn request as the robot id and its validated spec.
pub fn spawn(req: pb::SpawnRobotRequest) -> Result<(String, RobotSpec), Error> {
    let pb::SpawnRobotRequest {
        robot_id,
        params: p,
        initial_pose,
        model: m,
        input_mode: im,
        noise: n,
        clock: c,
        slope,
        seed,
        map: workspace,
        footprint: fp,
        velocity_loop_bandwidth,
        range_sensors,
    } = req;
    let params = params(p.as_ref(), velocity_loop_bandwidth)?;
    let initial_pose = pose(initial_pose.as_ref(), "initial_pose")?.unwrap_or_default();
    let model = model(m)?;
    let input_mode = input_mode(im)?;
    if model == Model::Kinematic && input_mode == InputMode::Torque {
        return Err(Error::invalid(
            "input_mode",
            "INPUT_MODE_TORQUE with MODEL_KINEMATIC: the kinematic model takes wheel speeds, use MODEL_DYNAMIC",
        ));
    }
    let slope = match slope {
        None => Slope::LEVEL,
        Some(pb::Slope { angle, downhill }) => {
            let angle = check::half_open(
                "slope.angle",
                angle,
                0.0,
                std::f64::consts::FRAC_PI_2,
                "rad",
            )?;
            Slope::new(angle, check::finite("slope.downhill", downhill)?)
        }
    };
    let (mocap, odometry) = noise(n.as_ref(), seed)?;
    let footprint = footprint(fp.as_ref())?;
    let (space, scene) = match workspace {
        None => (None, None),
        Some(m) => {
            let map = map(&m)?;
            let space = ConfigSpace::build(&map, &footprint)
                .map_err(|e| Error::invalid("map", e.to_string()))?;
            (Some(Arc::new(space)), Some(scene(&map)?))
        }
    };
    let ranging = ranging(range_sensors.as_ref(), scene.is_some(), seed)?;
    let spec = RobotSpec {
        sim: SimConfig {
            params,
            model,
            input_mode,
            slope,
            tolerances: Tolerances::default(),
            initial_pose,
        },
        mocap,
        odometry,
        clock: clock(c)?,
        space,
        ranging: ranging.map(|config| (config, scene.unwrap_or_default().into())),
        footprint,
    };
    Ok((robot_id, spec))
}

/// An obstacle put into a robot's world: its id and simple polygon, checked as a map's.
pub fn obstacle(o: Option<&common::Obstacle>) -> Result<(String, Polygon), Error> {
    let o = o.ok_or_else(|| Error::invalid("obstacle", "is required"))?;
    rumbo_edge::check::id("obstacle.id", &o.id)?;
    let points = o.polygon.as_ref().map_or(&[][..], |p| &p.points[..]);
    let points = rumbo_edge::points_of(points, "obstacle.polygon.points")?;
    let polygon = Polygon::new_validated(points)
        .map_err(|e| Error::invalid("obstacle.polygon", e.to_string()))?;
    Ok((o.id.clone(), polygon))
}

/// The walls a robot's range sensors see: its map's obstacles (by id) and bounds.
fn scene(map: &WorkspaceMap) -> Result<Scene, Error> {
    let mut scene = Scene::new();
    let invalid = |e: RangingError| Error::invalid("map", e.to_string());
    scene.add_bounds(map.bounds.vertices()).map_err(invalid)?;
    for (id, obstacle) in &map.obstacles {
        scene
            .add_polygon(id, obstacle.vertices())
            .map_err(invalid)?;
    }
    Ok(scene)
}

/// The range sensors of a spawn request: unset, the AmigoBot's sonar for a robot with a
/// map and none without; their noise drawn from the robot's seed (its own stream).
fn ranging(
    r: Option<&pb::RangeSensors>,
    has_map: bool,
    seed: u64,
) -> Result<Option<RangingConfig>, Error> {
    /// Keeps the sensors' noise apart from the motion capture's of the same seed.
    const STREAM: u64 = 0x5eed_50a4;
    let Some(r) = r else {
        return Ok(has_map.then(|| RangingConfig {
            seed: seed ^ STREAM,
            ..RangingConfig::amigo_sonar()
        }));
    };
    let defaults = RangingConfig::amigo_sonar();
    let or = |v: Real, default: Real| if v == 0.0 { default } else { v };
    let kind = match &r.kind {
        None => {
            return Err(Error::invalid(
                "range_sensors.kind",
                "one of sonar, lidar or none is required",
            ));
        }
        Some(pb::range_sensors::Kind::None(_)) => return Ok(None),
        Some(pb::range_sensors::Kind::Sonar(ring)) => {
            let SensorKind::Sonar {
                mounts,
                beam_width,
                rays,
            } = defaults.kind.clone()
            else {
                unreachable!("amigo_sonar is a sonar ring")
            };
            SensorKind::Sonar {
                mounts: if ring.mounts.is_empty() {
                    mounts
                } else {
                    ring.mounts
                        .iter()
                        .map(|m| {
                            let p = m.position.unwrap_or_default();
                            Mount {
                                position: Point2::new(p.x, p.y),
                                angle: m.angle,
                            }
                        })
                        .collect()
                },
                beam_width: or(ring.beam_width, beam_width),
                rays: if ring.rays == 0 { rays } else { ring.rays },
            }
        }
        Some(pb::range_sensors::Kind::Lidar(l)) => {
            let p = l.position.unwrap_or_default();
            SensorKind::Lidar {
                beams: l.beams,
                fov: or(l.fov, std::f64::consts::TAU),
                position: Point2::new(p.x, p.y),
            }
        }
    };
    let config = RangingConfig {
        kind,
        min_range: or(r.min_range, defaults.min_range),
        max_range: or(r.max_range, defaults.max_range),
        rate_hz: or(r.rate_hz, defaults.rate_hz),
        range_stddev: r.range_stddev,
        dropout_probability: r.dropout_probability,
        seed: seed ^ STREAM,
    };
    config
        .validate()
        .map_err(|e| Error::invalid(format!("range_sensors.{}", e.field()), e.to_string()))?;
    Ok(Some(config))
}

/// One Connect message: the robot it names (empty: the stream's), its command (none:
/// subscribe only) and the include_truth choice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConnectMessage {
    /// The actuation and how long to hold it (s); none: subscribe only.
    pub command: Option<(Actuation, Real)>,
    /// Whether the stream also carries ground-truth observations.
    pub include_truth: bool,
}

/// A Connect message as the robot id and the domain message.
pub fn connect(req: pb::ConnectRequest) -> Result<(String, ConnectMessage), Error> {
    let pb::ConnectRequest {
        robot_id,
        command,
        include_truth,
    } = req;
    let command = match command {
        None => None,
        Some(common::MotionCommand { command, hold }) => {
            use common::motion_command::Command;
            let act = match command {
                None => {
                    return Err(Error::invalid(
                        "command.command",
                        "is unset: give wheel_torques, wheel_speeds or twist",
                    ));
                }
                Some(Command::WheelTorques(common::WheelPair { left, right })) => {
                    Actuation::WheelTorques { left, right }
                }
                Some(Command::WheelSpeeds(common::WheelPair { left, right })) => {
                    Actuation::WheelSpeeds { left, right }
                }
                Some(Command::Twist(common::Twist { v, omega })) => Actuation::Twist { v, omega },
            };
            Some((act, hold))
        }
    };
    Ok((
        robot_id,
        ConnectMessage {
            command,
            include_truth,
        },
    ))
}

fn pb_pose(p: Pose2) -> common::Pose2 {
    common::Pose2 {
        x: p.x,
        y: p.y,
        theta: p.theta,
    }
}

fn source(s: Source) -> common::PoseSource {
    match s {
        Source::Mocap => common::PoseSource::Mocap,
        Source::Odometry => common::PoseSource::Odometry,
        Source::Truth => common::PoseSource::Truth,
    }
}

/// An observation as the contract's RobotState.
pub fn observation(robot_id: &str, r: &Report) -> pb::ConnectResponse {
    let twist = r.obs.twist.unwrap_or_default();
    pb::ConnectResponse {
        observation: Some(common::RobotState {
            robot_id: robot_id.to_owned(),
            t: r.obs.t,
            pose: Some(pb_pose(r.obs.pose)),
            v: twist.v,
            omega: twist.omega,
            wheel_speeds: r.obs.wheel_speeds.map(|w| common::WheelPair {
                left: w.left,
                right: w.right,
            }),
            wheel_torques: r.torques.map(|w| common::WheelPair {
                left: w.left,
                right: w.right,
            }),
            source: source(r.obs.source) as i32,
            pose_health: None,
            pose_frame: None,
            ranges: r
                .ranges
                .iter()
                .flat_map(|r| r.iter())
                .map(range_reading)
                .collect(),
        }),
        collided: r.collided,
    }
}

/// A range reading on the contract.
fn range_reading(r: &Reading) -> common::RangeReading {
    common::RangeReading {
        sensor: r.sensor,
        position: Some(common::Vec2 {
            x: r.position.x,
            y: r.position.y,
        }),
        angle: r.angle,
        range: r.range,
        max_range: r.max_range,
        t: r.t,
        beam_width: r.beam_width,
    }
}

/// A listed robot.
pub fn robot_info(info: &RobotInfo) -> pb::RobotInfo {
    let s = &info.truth;
    pb::RobotInfo {
        robot_id: info.id.clone(),
        params: Some(rumbo_edge::robot::robot_params_pb(&info.params)),
        model: match info.model {
            Model::Dynamic => pb::Model::Dynamic,
            Model::Kinematic => pb::Model::Kinematic,
        } as i32,
        input_mode: match info.input_mode {
            InputMode::Torque => pb::InputMode::Torque,
            InputMode::WheelSpeed => pb::InputMode::WheelSpeed,
        } as i32,
        clock: match info.clock {
            ClockMode::Lockstep => pb::Clock::Lockstep,
            ClockMode::Realtime => pb::Clock::Realtime,
        } as i32,
        truth: Some(common::RobotState {
            robot_id: info.id.clone(),
            t: s.t,
            pose: Some(pb_pose(s.pose)),
            v: s.v,
            omega: s.omega,
            wheel_speeds: Some(common::WheelPair {
                left: s.wheel_speeds.left,
                right: s.wheel_speeds.right,
            }),
            wheel_torques: Some(common::WheelPair {
                left: s.torques.left,
                right: s.torques.right,
            }),
            source: common::PoseSource::Truth as i32,
            pose_health: None,
            pose_frame: None,
            ranges: Vec::new(),
        }),
        collided: info.collided,
    }
}
