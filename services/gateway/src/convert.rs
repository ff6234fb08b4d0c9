//! Conversions between the contract (`rumbo.gateway.v1`, `rumbo.common.v1`) and the
//! domain, with the field-naming checks of the service edge.

use std::time::Duration;

use rumbo_edge::check;
use rumbo_proto::common::v1 as common;
use rumbo_proto::gateway::v1 as pb;
use rumbo_robot::Actuation;

use crate::error::GatewayError;
use crate::lease::Lease;
use crate::robot::RobotInfo;
use crate::state::{
    BackendKind, ClockMode, Command, CommandMode, FallbackReason, Health, Link, PoseHealth,
    PoseSource, RobotState, Update, Wheels,
};

/// Default lease time to live (s).
pub const DEFAULT_TTL: f64 = 5.0;

/// AcquireLease's holder and ttl.
pub fn lease_request(holder: &str, ttl: f64) -> Result<Duration, GatewayError> {
    let chars = holder.chars().count();
    if !(1..=128).contains(&chars) {
        return Err(GatewayError::invalid(
            "holder",
            format!("{holder:?}: must be 1-128 characters"),
        ));
    }
    if holder.chars().any(char::is_control) {
        return Err(GatewayError::invalid(
            "holder",
            format!("{holder:?}: no control characters"),
        ));
    }
    let ttl = check::positive_at_most_or("ttl", ttl, DEFAULT_TTL, 3600.0, "s")?;
    Ok(Duration::from_secs_f64(ttl))
}

/// A motion command; `field` names it (e.g. `command`).
pub fn command(c: Option<&common::MotionCommand>, field: &str) -> Result<Command, GatewayError> {
    use common::motion_command::Command as C;
    let Some(common::MotionCommand { command, hold }) = c else {
        return Err(GatewayError::invalid(field, "is required"));
    };
    let actuation = match command {
        None => {
            return Err(GatewayError::invalid(
                field,
                "one of wheel_torques, wheel_speeds, twist is required",
            ));
        }
        Some(C::WheelTorques(common::WheelPair { left, right })) => Actuation::WheelTorques {
            left: *left,
            right: *right,
        },
        Some(C::WheelSpeeds(common::WheelPair { left, right })) => Actuation::WheelSpeeds {
            left: *left,
            right: *right,
        },
        Some(C::Twist(common::Twist { v, omega })) => Actuation::Twist {
            v: *v,
            omega: *omega,
        },
    };
    if let Err((name, value)) = actuation.validate() {
        return Err(GatewayError::invalid(
            format!("{field}.{name}"),
            format!("{value} is not finite"),
        ));
    }
    let hold = check::positive_at_most(&format!("{field}.hold"), *hold, 10.0, "s")?;
    Ok(Command { actuation, hold })
}

fn wheels(w: Option<Wheels>) -> Option<common::WheelPair> {
    w.map(|Wheels { left, right }| common::WheelPair { left, right })
}

/// A robot's state on the contract, labelled with `robot_id`; an unknown pose source is
/// `POSE_SOURCE_UNSPECIFIED`.
pub fn state(robot_id: &str, s: &RobotState) -> common::RobotState {
    let RobotState {
        t,
        pose,
        v,
        omega,
        wheel_speeds,
        wheel_torques,
        source,
        pose_health,
        frame,
    } = *s;
    common::RobotState {
        robot_id: robot_id.to_owned(),
        t,
        pose: Some(common::Pose2 {
            x: pose.x,
            y: pose.y,
            theta: pose.theta,
        }),
        v,
        omega,
        wheel_speeds: wheels(wheel_speeds),
        wheel_torques: wheels(wheel_torques),
        source: match source {
            PoseSource::Unknown => common::PoseSource::Unspecified,
            PoseSource::Mocap => common::PoseSource::Mocap,
            PoseSource::Odometry => common::PoseSource::Odometry,
            PoseSource::Truth => common::PoseSource::Truth,
        } as i32,
        pose_health: pose_health.map(pose_health_pb),
        pose_frame: frame.map(|f| common::PoseFrame {
            placed: f.placed,
            reconnects: f.reconnects,
            since_placed: f.since_placed,
        }),
        ranges: Vec::new(),
    }
}

/// Why an external pose source fell back, for people.
pub fn fallback_message(reason: FallbackReason) -> &'static str {
    match reason {
        FallbackReason::NoValidPose => "no valid motion-capture pose yet",
        FallbackReason::NoFrames => "no motion-capture frames",
        FallbackReason::NotTracked => "the rigid body is not tracked",
        FallbackReason::NotStreamed => "the rigid body is not in the frames",
        FallbackReason::Degenerate => "the rigid body's pose has no heading",
    }
}

fn pose_health_pb(h: PoseHealth) -> common::PoseHealth {
    let PoseHealth {
        fallback,
        age,
        frame_number,
        frame_timestamp,
    } = h;
    common::PoseHealth {
        fallback: fallback.is_some(),
        age,
        frame_number,
        frame_timestamp,
        message: fallback
            .map(fallback_message)
            .unwrap_or_default()
            .to_owned(),
    }
}

fn link(l: Link) -> pb::LinkStatus {
    match l {
        Link::Connecting => pb::LinkStatus::Connecting,
        Link::Connected => pb::LinkStatus::Connected,
        Link::Unavailable => pb::LinkStatus::Unavailable,
    }
}

/// A robot's link, watchdog, collision and lease condition on the contract.
pub fn health(h: &Health) -> pb::RobotHealth {
    let Health {
        link: l,
        watchdog_stopped,
        collided,
        lease_holder,
        message,
        command_limited,
    } = h;
    pb::RobotHealth {
        link: link(*l) as i32,
        watchdog_stopped: *watchdog_stopped,
        collided: *collided,
        lease_holder: lease_holder.clone(),
        message: message.clone(),
        command_limited: *command_limited,
    }
}

/// An update's state on the contract, with the range sensors' latest readings.
fn update_state(robot_id: &str, u: &Update) -> Option<common::RobotState> {
    let mut message = state(robot_id, u.state.as_ref()?);
    message.ranges = u
        .ranges
        .iter()
        .flat_map(|r| r.iter())
        .map(|r| common::RangeReading {
            sensor: r.sensor,
            position: Some(common::Vec2 {
                x: r.position.0,
                y: r.position.1,
            }),
            angle: r.angle,
            range: r.range,
            max_range: r.max_range,
            t: r.t,
            beam_width: r.beam_width,
        })
        .collect();
    Some(message)
}

/// One StreamState message: the state (when there is one yet) and the health.
pub fn stream_update(robot_id: &str, u: &Update) -> pb::StreamStateResponse {
    pb::StreamStateResponse {
        state: update_state(robot_id, u),
        health: Some(health(&u.health)),
    }
}

/// One StreamFleet message for `robot_id`: its state (when there is one yet) and health,
/// with no error.
pub fn fleet_update(robot_id: &str, u: &Update) -> pb::FleetUpdate {
    pb::FleetUpdate {
        robot_id: robot_id.to_owned(),
        state: update_state(robot_id, u),
        health: Some(health(&u.health)),
        error: None,
    }
}

/// One Control reply: the state after the command (when there is one yet) and the health.
pub fn control_update(robot_id: &str, u: &Update) -> pb::ControlResponse {
    pb::ControlResponse {
        state: update_state(robot_id, u),
        health: Some(health(&u.health)),
    }
}

/// What ListRobots and GetRobot say about a robot: backend, command modes, parameters,
/// link, clock, lease holder and watchdog timeout (s).
pub fn robot_info(i: &RobotInfo) -> pb::RobotInfo {
    let RobotInfo {
        id,
        backend,
        capabilities,
        params: p,
        link: l,
        clock,
        lease_holder,
        watchdog,
        collided,
        resolution,
        last_error,
    } = i;
    pb::RobotInfo {
        robot_id: id.clone(),
        backend: match backend {
            BackendKind::Simulator => pb::Backend::Simulator,
            BackendKind::Arcos => pb::Backend::Arcos,
        } as i32,
        capabilities: capabilities
            .iter()
            .map(|c| {
                let mode = match c {
                    CommandMode::WheelTorques => common::CommandMode::WheelTorques,
                    CommandMode::WheelSpeeds => common::CommandMode::WheelSpeeds,
                    CommandMode::Twist => common::CommandMode::Twist,
                };
                mode as i32
            })
            .collect(),
        params: Some(rumbo_edge::robot::robot_params_pb(p)),
        link: link(*l) as i32,
        clock: match clock {
            None => pb::ClockMode::Unspecified,
            Some(ClockMode::Realtime) => pb::ClockMode::Realtime,
            Some(ClockMode::Lockstep) => pb::ClockMode::Lockstep,
        } as i32,
        lease_holder: lease_holder.clone(),
        watchdog: watchdog.as_secs_f64(),
        collided: *collided,
        resolution: Some(pb::CommandResolution {
            wheel_speed: resolution.wheel_speed,
            speed: resolution.speed,
            turn_rate: resolution.turn_rate,
        }),
        last_error: last_error
            .as_ref()
            .map(|(m, _)| m.clone())
            .unwrap_or_default(),
        last_error_age: last_error
            .as_ref()
            .map_or(0.0, |(_, at)| at.elapsed().as_secs_f64()),
    }
}

/// A granted lease on the contract, with its time to live (s).
pub fn lease(robot_id: &str, l: &Lease) -> pb::Lease {
    pb::Lease {
        robot_id: robot_id.to_owned(),
        holder: l.holder.clone(),
        token: l.token.clone(),
        ttl: l.ttl.as_secs_f64(),
    }
}
