//! A robot as the gateway lists it (`rumbo.gateway.v1.RobotInfo`), converted once, at the
//! edge, into what a Follow needs of it: its link, its clock, its model and the command
//! modes it takes.

use rumbo_pilot::vocabulary::Output;
use rumbo_proto::common::v1 as common;
use rumbo_proto::gateway::v1 as gw;
use rumbo_robot::RobotParams;

use crate::convert;
use crate::error::ControllerError;

/// A robot the gateway serves.
#[derive(Debug, Clone, PartialEq)]
pub struct GatewayRobot {
    /// The robot's id at the gateway.
    pub robot_id: String,
    /// Whether its link is up.
    pub connected: bool,
    /// The link's state as the contract names it, for messages.
    pub link: &'static str,
    /// Stepped in lock-step (each command answered by the state after its hold) rather
    /// than in real time.
    pub lockstep: bool,
    /// Its parameters as the model of the laws, already checked as the simulator and
    /// gateway check them; the error when they are unusable (a Follow fails on it only
    /// when its spec gives no model of its own).
    pub params: Result<RobotParams, String>,
    /// The command modes it takes, as outputs, in the gateway's order.
    pub takes: Vec<Output>,
    /// It touched an obstacle and stopped: no Follow drives it until it is cleared.
    pub collided: bool,
}

impl From<&gw::RobotInfo> for GatewayRobot {
    fn from(info: &gw::RobotInfo) -> Self {
        let gw::RobotInfo {
            robot_id,
            backend: _,
            capabilities,
            params,
            link,
            clock,
            lease_holder: _,
            watchdog: _,
            collided,
            // The pilot's laws are continuous; the steps are for people (rumbo robots).
            resolution: _,
            last_error: _,
            last_error_age: _,
        } = info;
        let link = gw::LinkStatus::try_from(*link).unwrap_or(gw::LinkStatus::Unspecified);
        let clock = gw::ClockMode::try_from(*clock).unwrap_or(gw::ClockMode::Unspecified);
        Self {
            robot_id: robot_id.clone(),
            connected: link == gw::LinkStatus::Connected,
            link: link.as_str_name(),
            lockstep: clock == gw::ClockMode::Lockstep,
            params: convert::robot_params(params.as_ref(), "params")
                .map_err(|e: ControllerError| e.to_string()),
            takes: capabilities
                .iter()
                .filter_map(|c| match common::CommandMode::try_from(*c) {
                    Ok(common::CommandMode::WheelTorques) => Some(Output::WheelTorques),
                    Ok(common::CommandMode::WheelSpeeds) => Some(Output::WheelSpeeds),
                    Ok(common::CommandMode::Twist) => Some(Output::Twist),
                    _ => None,
                })
                .collect(),
            collided: *collided,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_listed_robot_converts_once() {
        let info = gw::RobotInfo {
            robot_id: "amigo".into(),
            capabilities: vec![
                common::CommandMode::Twist as i32,
                common::CommandMode::Unspecified as i32,
                common::CommandMode::WheelSpeeds as i32,
            ],
            link: gw::LinkStatus::Connected as i32,
            clock: gw::ClockMode::Lockstep as i32,
            ..Default::default()
        };
        let robot = GatewayRobot::from(&info);
        assert!(robot.connected && robot.lockstep);
        assert_eq!(robot.takes, [Output::Twist, Output::WheelSpeeds]);
        assert_eq!(robot.params, Ok(RobotParams::amigobot()));
        let bad = gw::RobotInfo {
            params: Some(common::RobotParams {
                mass: -1.0,
                ..rumbo_edge::robot::robot_params_pb(&RobotParams::amigobot())
            }),
            link: gw::LinkStatus::Unavailable as i32,
            ..info
        };
        let robot = GatewayRobot::from(&bad);
        assert!(!robot.connected && robot.link == "LINK_STATUS_UNAVAILABLE");
        assert!(robot.params.unwrap_err().starts_with("params.mass"));
    }
}
