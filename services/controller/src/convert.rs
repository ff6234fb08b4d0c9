//! Conversions between the contract (`rumbo.controller.v1`, `rumbo.common.v1`) and the
//! domain, with the field-naming checks of the service edge. Every message is
//! destructured, so a new proto field breaks the build until it is handled here.

use rumbo_curve::Sample;
use rumbo_edge::check;
use rumbo_math::{Pose2, Real};
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as pb;
use rumbo_robot::{Actuation, RobotParams};

use rumbo_pilot::de_luca::DeLucaParams;
use rumbo_pilot::follow::{Feedback, FollowMetrics, Observation, WheelReport};
use rumbo_pilot::kanayama::KanayamaParams;
use rumbo_pilot::law::{ControllerSpec, Law, StepOutput};
use rumbo_pilot::potential::PotentialParams;
use rumbo_pilot::vocabulary::{ControllerState, LawError, Measurement, Output, TrackingError};

use crate::error::ControllerError;

/// The largest dt (s): the contract's hold limit of a `MotionCommand`.
pub const MAX_DT: Real = 10.0;

/// An optional number: unset takes `default`, set must pass `rule` (a [`check`]).
fn or_default(
    field: &str,
    value: Option<Real>,
    default: Real,
    rule: fn(&str, Real) -> Result<Real, check::Invalid<'_>>,
) -> Result<Real, ControllerError> {
    Ok(value.map_or(Ok(default), |v| rule(field, v))?)
}

/// Robot parameters (unset: the AmigoBot), read as the simulator and gateway read them.
pub fn robot_params(
    p: Option<&common::RobotParams>,
    prefix: &str,
) -> Result<RobotParams, ControllerError> {
    Ok(rumbo_edge::robot::robot_params(p, prefix)?)
}

fn potential(law: &pb::PotentialLaw) -> Result<PotentialParams, ControllerError> {
    let pb::PotentialLaw {
        k1p,
        k1d,
        k2p,
        k2d,
        lookahead,
        max_force,
        max_torque,
        damp_speed_error,
        linear_gain,
        feedforward,
        control_point,
        lag_lookahead,
        preset,
    } = *law;
    let base = match pb::PotentialPreset::try_from(preset) {
        Ok(pb::PotentialPreset::Unspecified | pb::PotentialPreset::Rumbo) => {
            PotentialParams::rumbo()
        }
        Ok(pb::PotentialPreset::Thesis) => PotentialParams::thesis(),
        Err(_) => {
            return Err(ControllerError::invalid(
                "controller.potential.preset",
                format!("{preset} is not a known PotentialPreset"),
            ));
        }
    };
    let f = |name: &str| format!("controller.potential.{name}");
    Ok(PotentialParams {
        k1p: or_default(&f("k1p"), k1p, base.k1p, check::non_negative)?,
        k1d: or_default(&f("k1d"), k1d, base.k1d, check::non_negative)?,
        k2p: or_default(&f("k2p"), k2p, base.k2p, check::non_negative)?,
        k2d: or_default(&f("k2d"), k2d, base.k2d, check::non_negative)?,
        lookahead: or_default(
            &f("lookahead"),
            lookahead,
            base.lookahead,
            check::non_negative,
        )?,
        lag_lookahead: lag_lookahead.unwrap_or(base.lag_lookahead),
        max_force: or_default(
            &f("max_force"),
            max_force,
            base.max_force,
            check::positive_or_unlimited,
        )?,
        max_torque: or_default(
            &f("max_torque"),
            max_torque,
            base.max_torque,
            check::positive_or_unlimited,
        )?,
        damp_speed_error: damp_speed_error.unwrap_or(base.damp_speed_error),
        linear_gain: or_default(
            &f("linear_gain"),
            linear_gain,
            base.linear_gain,
            check::non_negative,
        )?,
        feedforward: feedforward.unwrap_or(base.feedforward),
        control_point: or_default(
            &f("control_point"),
            control_point,
            base.control_point,
            check::non_negative,
        )?,
    })
}

fn de_luca(law: &pb::DeLucaLaw) -> Result<DeLucaParams, ControllerError> {
    let pb::DeLucaLaw {
        k1,
        k2,
        k3,
        k4,
        min_speed,
    } = *law;
    let base = DeLucaParams::thesis();
    let f = |name: &str| format!("controller.de_luca.{name}");
    Ok(DeLucaParams {
        k1: or_default(&f("k1"), k1, base.k1, check::non_negative)?,
        k2: or_default(&f("k2"), k2, base.k2, check::non_negative)?,
        k3: or_default(&f("k3"), k3, base.k3, check::non_negative)?,
        k4: or_default(&f("k4"), k4, base.k4, check::non_negative)?,
        min_speed: or_default(&f("min_speed"), min_speed, base.min_speed, check::positive)?,
    })
}

fn kanayama(law: &pb::KanayamaLaw) -> Result<KanayamaParams, ControllerError> {
    let pb::KanayamaLaw { kx, ky, ktheta } = *law;
    let base = KanayamaParams::default();
    let f = |name: &str| format!("controller.kanayama.{name}");
    Ok(KanayamaParams {
        kx: or_default(&f("kx"), kx, base.kx, check::non_negative)?,
        ky: or_default(&f("ky"), ky, base.ky, check::non_negative)?,
        ktheta: or_default(&f("ktheta"), ktheta, base.ktheta, check::non_negative)?,
    })
}

/// The command mode as an output (unspecified: `None`, the law's default).
pub fn output(value: i32, field: &str) -> Result<Option<Output>, ControllerError> {
    match common::CommandMode::try_from(value) {
        Ok(common::CommandMode::Unspecified) => Ok(None),
        Ok(common::CommandMode::WheelTorques) => Ok(Some(Output::WheelTorques)),
        Ok(common::CommandMode::WheelSpeeds) => Ok(Some(Output::WheelSpeeds)),
        Ok(common::CommandMode::Twist) => Ok(Some(Output::Twist)),
        Err(_) => Err(ControllerError::invalid(
            field,
            format!("{value} is not a known CommandMode"),
        )),
    }
}

/// A controller spec (unset: rumbo's potential pilot on the AmigoBot), validated.
pub fn spec(s: Option<&pb::ControllerSpec>) -> Result<ControllerSpec, ControllerError> {
    let Some(pb::ControllerSpec {
        output: out,
        robot,
        law,
    }) = s
    else {
        return Ok(ControllerSpec {
            output: None,
            ..ControllerSpec::default()
        });
    };
    use pb::controller_spec::Law as L;
    let law = match law {
        None => Law::Potential(PotentialParams::rumbo()),
        Some(L::Potential(p)) => Law::Potential(potential(p)?),
        Some(L::DeLuca(p)) => Law::DeLuca(de_luca(p)?),
        Some(L::OpenLoop(pb::OpenLoopLaw {})) => Law::OpenLoop,
        Some(L::Kanayama(p)) => Law::Kanayama(kanayama(p)?),
    };
    let spec = ControllerSpec {
        law,
        output: output(*out, "controller.output")?,
        robot: robot_params(robot.as_ref(), "controller.robot")?,
    };
    spec.validate().map_err(|e| match e {
        LawError::Unsupported { law, output } => ControllerError::invalid(
            "controller.output",
            format!("the {law} law does not command {output}"),
        ),
        other => ControllerError::from_law(other),
    })?;
    Ok(spec)
}

/// A contract controller state (unset: uninitialised).
pub fn state(s: Option<&pb::ControllerState>) -> Result<ControllerState, ControllerError> {
    let Some(&pb::ControllerState {
        initialized,
        xi,
        v,
        omega,
        t,
    }) = s
    else {
        return Ok(ControllerState::default());
    };
    Ok(ControllerState {
        initialized,
        xi: check::finite("state.xi", xi)?,
        v: check::finite("state.v", v)?,
        omega: check::finite("state.omega", omega)?,
        t: check::finite("state.t", t)?,
    })
}

/// The domain state as the contract's.
pub fn pb_state(s: &ControllerState) -> pb::ControllerState {
    let ControllerState {
        initialized,
        xi,
        v,
        omega,
        t,
    } = *s;
    pb::ControllerState {
        initialized,
        xi,
        v,
        omega,
        t,
    }
}

/// The required robot state as a measurement (pose, v, omega; the wheel fields are not
/// used by the laws).
pub fn measurement(r: Option<&common::RobotState>) -> Result<Measurement, ControllerError> {
    let Some(common::RobotState {
        robot_id: _,
        t,
        pose,
        v,
        omega,
        wheel_speeds: _,
        wheel_torques: _,
        source: _,
        pose_health: _,
        pose_frame: _,
        ranges: _,
    }) = r
    else {
        return Err(ControllerError::invalid("robot", "is required"));
    };
    let Some(&common::Pose2 { x, y, theta }) = pose.as_ref() else {
        return Err(ControllerError::invalid("robot.pose", "is required"));
    };
    Ok(Measurement {
        t: check::finite("robot.t", *t)?,
        pose: Pose2::new(
            check::finite("robot.pose.x", x)?,
            check::finite("robot.pose.y", y)?,
            check::finite("robot.pose.theta", theta)?,
        ),
        v: check::finite("robot.v", *v)?,
        omega: check::finite("robot.omega", *omega)?,
    })
}

/// A trajectory sample, every number finite; `field` names it.
pub fn sample(s: &common::TrajectorySample, field: &str) -> Result<Sample, ControllerError> {
    Ok(rumbo_edge::trajectory::sample(s, field)?)
}

/// A Step request, converted and validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepQuery {
    /// The law, its output and robot model (unset: rumbo's potential pilot).
    pub spec: ControllerSpec,
    /// The state the caller carried from the previous step.
    pub state: ControllerState,
    /// The robot's measured pose and twist.
    pub robot: Measurement,
    /// The reference at the robot's time.
    pub reference: Sample,
    /// The reference the potential pilot's lookahead time ahead (`reference` when unset).
    pub lookahead: Sample,
    /// Time to the next step, s, in (0, [`MAX_DT`]]: the command's hold.
    pub dt: Real,
}

impl TryFrom<&pb::StepRequest> for StepQuery {
    type Error = ControllerError;

    fn try_from(req: &pb::StepRequest) -> Result<Self, ControllerError> {
        let pb::StepRequest {
            controller,
            state: st,
            robot,
            reference,
            lookahead_reference,
            dt,
        } = req;
        let spec = spec(controller.as_ref())?;
        let state = state(st.as_ref())?;
        let robot = measurement(robot.as_ref())?;
        let reference = reference
            .as_ref()
            .ok_or_else(|| ControllerError::invalid("reference", "is required"))
            .and_then(|s| sample(s, "reference"))?;
        let lookahead = match lookahead_reference {
            None => reference,
            Some(s) => sample(s, "lookahead_reference")?,
        };
        let dt = check::positive_at_most("dt", *dt, MAX_DT, "s")?;
        Ok(Self {
            spec,
            state,
            robot,
            reference,
            lookahead,
            dt,
        })
    }
}

/// A command as the contract's, held for `hold` seconds.
pub fn pb_command(a: &Actuation, hold: Real) -> common::MotionCommand {
    use common::motion_command::Command;
    let command = match *a {
        Actuation::WheelTorques { left, right } => {
            Command::WheelTorques(common::WheelPair { left, right })
        }
        Actuation::WheelSpeeds { left, right } => {
            Command::WheelSpeeds(common::WheelPair { left, right })
        }
        Actuation::Twist { v, omega } => Command::Twist(common::Twist { v, omega }),
    };
    common::MotionCommand {
        command: Some(command),
        hold,
    }
}

/// The tracking error as the contract's.
pub fn pb_error(e: &TrackingError) -> pb::TrackingError {
    let TrackingError {
        position,
        along_track,
        cross_track,
        heading,
    } = *e;
    pb::TrackingError {
        position,
        along_track,
        cross_track,
        heading,
    }
}

/// A step's result as the response.
pub fn step_response(out: &StepOutput, dt: Real) -> pb::StepResponse {
    let StepOutput {
        command,
        state,
        error,
        next_lookahead,
    } = out;
    pb::StepResponse {
        command: Some(pb_command(command, dt)),
        state: Some(pb_state(state)),
        error: Some(pb_error(error)),
        next_lookahead: *next_lookahead,
    }
}

/// A Follow request, converted and validated at the edge (the robot-dependent parts —
/// default robot model and output — are resolved against the gateway's robot later).
pub struct FollowQuery {
    /// The robot, as the gateway names it (a checked id).
    pub robot_id: String,
    /// The reference to track, of finite positive duration.
    pub curve: std::sync::Arc<dyn rumbo_curve::Curve + Send + Sync>,
    /// The spec; its `robot` is the AmigoBot when `robot_given` is false.
    pub spec: ControllerSpec,
    /// Whether the request's spec gave a robot model.
    pub robot_given: bool,
    /// Loop rate, Hz, in (0, 1000] (default 10).
    pub rate_hz: Real,
    /// Arrival distance to the end point, m, in (0, 1000] (default 0.05).
    pub goal_tolerance: Real,
    /// Arrival heading tolerance, rad, in (0, π], when given.
    pub heading_tolerance: Option<Real>,
    /// Abort beyond this position error, m, in (0, 10⁶] (default 1).
    pub max_position_error: Real,
    /// How long after the end to wait for arrival, s, > 0 (default 5).
    pub settle_time: Real,
    /// Start of the metrics window, s of trajectory time, ≥ 0 (default 0).
    pub metrics_from: Real,
    /// Whether to predict each observed pose forward to the control time (default true).
    pub latency_compensation: bool,
    /// The run's MCAP recording in the controller's recording directory (checked, not
    /// yet created).
    pub recording: Option<rumbo_record::Target>,
    /// The free space the collision guard keeps the robot in, when a map was given, and
    /// the footprint's margin (m), which the guard allows into (see `admission::plan`).
    pub free_space: Option<(std::sync::Arc<rumbo_geometry::FreeSpace>, Real)>,
    /// Whether `max_position_error` was left unset with a map given: the pilot then aborts
    /// at the deviation the reference's clearance allows.
    pub deviation_from_clearance: bool,
    /// The reactive layer, when asked for.
    pub reactive: Option<ReactiveQuery>,
}

/// The reactive layer a Follow asked for.
#[derive(Debug, Clone)]
pub struct ReactiveQuery {
    /// Its gains (the robot's radius: the footprint's reach, or the AmigoBot's 0.18 m).
    pub params: rumbo_pilot::reactive::ReactiveParams,
    /// How close to the map an echo is the map's (m).
    pub map_tolerance: Real,
    /// The map as it is (not grown), when the Follow gave one.
    pub map: Option<std::sync::Arc<rumbo_geometry::FreeSpace>>,
}

/// The request's reactive layer, its zeros the defaults; each bad value named
/// `reactive.<field>`.
fn reactive_layer(
    r: &pb::ReactiveLayer,
    reach: Option<Real>,
    map: Option<std::sync::Arc<rumbo_geometry::FreeSpace>>,
) -> Result<ReactiveQuery, ControllerError> {
    use rumbo_pilot::reactive::{Damping, ReactiveParams, Repulsion};
    let d = ReactiveParams::default();
    let or = |v: Real, default: Real| if v == 0.0 { default } else { v };
    let repulsion = match pb::Repulsion::try_from(r.repulsion) {
        Ok(pb::Repulsion::Unspecified | pb::Repulsion::InverseSquared) => Repulsion::InverseSquared,
        Ok(pb::Repulsion::Inverse) => Repulsion::Inverse,
        Ok(pb::Repulsion::Linear) => Repulsion::Linear,
        Err(_) => {
            return Err(ControllerError::invalid(
                "reactive.repulsion",
                format!("{} is not a Repulsion", r.repulsion),
            ));
        }
    };
    let damping = match pb::Damping::try_from(r.damping) {
        Ok(pb::Damping::Unspecified | pb::Damping::Linear) => Damping::Linear,
        Ok(pb::Damping::Quadratic) => Damping::Quadratic,
        Err(_) => {
            return Err(ControllerError::invalid(
                "reactive.damping",
                format!("{} is not a Damping", r.damping),
            ));
        }
    };
    let params = ReactiveParams {
        repulsion,
        gain: or(r.gain, d.gain),
        influence: or(r.influence, d.influence),
        damping,
        damping_gain: or(r.damping_gain, d.damping_gain),
        horizon: or(r.horizon, d.horizon),
        lever: or(r.lever, d.lever),
        radius: reach.unwrap_or(d.radius),
        stop_margin: or(r.stop_margin, d.stop_margin),
        look_ahead: d.look_ahead,
        stuck_time: d.stuck_time,
    };
    params.validate().map_err(ControllerError::from_law)?;
    let map_tolerance = check::positive_or("reactive.map_tolerance", r.map_tolerance, 0.05)?;
    Ok(ReactiveQuery {
        params,
        map_tolerance,
        map,
    })
}

impl FollowQuery {
    /// Converts and checks a Follow request; its `recording_path` against the
    /// controller's `recordings` (a plain name inside `controller.recording_dir`).
    pub fn check(
        req: &pb::FollowRequest,
        recordings: &rumbo_record::Recordings,
    ) -> Result<Self, ControllerError> {
        let pb::FollowRequest {
            robot_id: id,
            trajectory,
            controller,
            rate_hz,
            goal_tolerance,
            max_position_error,
            settle_time,
            recording_path,
            metrics_from,
            latency_compensation,
            heading_tolerance,
            map,
            footprint,
            reactive,
        } = req;
        check::id("robot_id", id)?;
        let trajectory = trajectory
            .as_ref()
            .ok_or_else(|| ControllerError::invalid("trajectory", "is required"))?;
        let curve = rumbo_edge::trajectory::trajectory_curve(trajectory, "trajectory")?;
        let duration = curve.duration();
        if !(duration.is_finite() && duration > 0.0) {
            return Err(ControllerError::invalid(
                "trajectory",
                format!("its duration {duration} s must be finite and > 0"),
            ));
        }
        let spec = spec(controller.as_ref())?;
        let robot_given = controller.as_ref().is_some_and(|c| c.robot.is_some());
        let recording = recordings
            .check(recording_path)
            .map_err(ControllerError::recording)?;
        let metrics_from = check::positive_or("metrics_from", *metrics_from, 0.0)?;
        let mut reach = None;
        let mut raw_map = None;
        let free_space = match (map, footprint) {
            (None, None) => None,
            (None, Some(_)) => {
                return Err(ControllerError::invalid(
                    "map",
                    "is required with footprint",
                ));
            }
            (Some(_), None) => {
                return Err(ControllerError::invalid(
                    "footprint",
                    "is required with map (the collision guard grows the map by it)",
                ));
            }
            (Some(m), Some(f)) => {
                let map = rumbo_edge::map(m, "map")?;
                let footprint = rumbo_edge::footprint(Some(f), "footprint")?;
                let space = rumbo_geometry::FreeSpace::build(&map, &footprint)
                    .map_err(|e| rumbo_edge::geometry_error(e, "map", "footprint"))?;
                if reactive.is_some() {
                    // The map itself, for telling its echoes from what it lacks.
                    let plain =
                        rumbo_geometry::FreeSpace::build(&map, &rumbo_geometry::Footprint::point())
                            .map_err(|e| rumbo_edge::geometry_error(e, "map", "footprint"))?;
                    raw_map = Some(std::sync::Arc::new(plain));
                    reach = Some(footprint.reach());
                }
                Some((std::sync::Arc::new(space), footprint.margin))
            }
        };
        Ok(Self {
            robot_id: id.clone(),
            curve: std::sync::Arc::from(curve),
            spec,
            robot_given,
            rate_hz: check::positive_at_most_or("rate_hz", *rate_hz, 10.0, 1000.0, "Hz")?,
            goal_tolerance: check::positive_at_most_or(
                "goal_tolerance",
                *goal_tolerance,
                0.05,
                1e3,
                "m",
            )?,
            heading_tolerance: heading_tolerance
                .map(|t| {
                    check::positive_at_most("heading_tolerance", t, std::f64::consts::PI, "rad")
                })
                .transpose()?,
            max_position_error: check::positive_at_most_or(
                "max_position_error",
                *max_position_error,
                1.0,
                1e6,
                "m",
            )?,
            settle_time: check::positive_or("settle_time", *settle_time, 5.0)?,
            metrics_from,
            latency_compensation: latency_compensation.unwrap_or(true),
            deviation_from_clearance: *max_position_error == 0.0 && free_space.is_some(),
            recording,
            free_space,
            reactive: reactive
                .as_ref()
                .map(|r| reactive_layer(r, reach, raw_map))
                .transpose()?,
        })
    }
}

/// One step's feedback as the contract's.
pub fn pb_feedback(f: &Feedback, hold: Real) -> pb::FollowFeedback {
    let Feedback {
        t,
        pose,
        reference,
        error,
        command,
        progress,
    } = f;
    pb::FollowFeedback {
        t: *t,
        pose: Some(common::Pose2 {
            x: pose.x,
            y: pose.y,
            theta: pose.theta,
        }),
        reference: Some(rumbo_edge::trajectory::sample_pb(reference)),
        error: Some(pb_error(error)),
        command: Some(pb_command(command, hold)),
        progress: *progress,
    }
}

/// A run's metrics as the contract's.
pub fn pb_metrics(m: &FollowMetrics) -> pb::FollowMetrics {
    let FollowMetrics {
        max_position_error,
        rms_position_error,
        max_heading_error,
        mean_distance,
        max_wheel_torque,
        max_along_track,
        max_cross_track,
        duration,
        steps,
        p99_period_error,
        max_period_error,
        final_position_error,
        final_heading_error,
    } = *m;
    pb::FollowMetrics {
        max_position_error,
        rms_position_error,
        max_heading_error,
        mean_distance,
        max_wheel_torque,
        duration,
        steps,
        max_along_track,
        max_cross_track,
        p99_period_error,
        max_period_error,
        final_position_error,
        final_heading_error,
    }
}

/// A robot's range readings as the pilot takes them.
pub type Ranges = std::sync::Arc<[rumbo_pilot::reactive::Range]>;

/// The range readings of a robot state from the gateway, those with finite values.
pub fn ranges(s: &common::RobotState) -> Ranges {
    s.ranges
        .iter()
        .filter_map(|r| {
            let p = r.position.unwrap_or_default();
            let values = [p.x, p.y, r.angle, r.range, r.max_range, r.beam_width, r.t];
            values
                .iter()
                .all(|v| v.is_finite())
                .then(|| rumbo_pilot::reactive::Range {
                    position: rumbo_math::Point2::new(p.x, p.y),
                    angle: r.angle,
                    range: r.range,
                    max_range: r.max_range,
                    beam_width: r.beam_width.max(0.0),
                    t: r.t,
                })
        })
        .collect()
}

/// A robot state from the gateway as an observation; `None` without a finite pose.
pub fn observation(s: &common::RobotState) -> Option<Observation> {
    let common::RobotState {
        robot_id: _,
        t,
        pose,
        v,
        omega,
        wheel_speeds,
        wheel_torques,
        source: _,
        pose_health: _,
        pose_frame: _,
        ranges: _,
    } = s;
    let p = pose.as_ref()?;
    let values = [*t, p.x, p.y, p.theta, *v, *omega];
    if values.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let wheel_torque = wheel_torques
        .as_ref()
        .map_or(0.0, |w| w.left.abs().max(w.right.abs()));
    Some(Observation {
        measurement: Measurement {
            t: *t,
            pose: Pose2::new(p.x, p.y, p.theta),
            v: *v,
            omega: *omega,
        },
        wheel_torque: if wheel_torque.is_finite() {
            wheel_torque
        } else {
            0.0
        },
        wheels: WheelReport {
            speeds: wheel_speeds.as_ref().map(|w| [w.left, w.right]),
            torques: wheel_torques.as_ref().map(|w| [w.left, w.right]),
        },
    })
}
