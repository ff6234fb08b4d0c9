//! `rumbo.common.v1.RobotParams` ⇄ the robot model's parameters, shared by the simulator,
//! the gateway and the pilot so that all three read a robot the same way.

use rumbo_proto::common::v1 as common;
use rumbo_robot::RobotParams;

use crate::FieldError;
use crate::check;

/// Robot parameters; unset is the AmigoBot ([`RobotParams::amigobot`]). Mass, inertia,
/// wheel radius and half track must be finite and positive, the CoM offset finite, and the
/// limits positive (0 = default: 0.5 m/s at the wheel's rim, and the AmigoBot's torque
/// limit). `prefix` names the field (`params`), e.g. `params.mass`.
pub fn robot_params(
    p: Option<&common::RobotParams>,
    prefix: &str,
) -> Result<RobotParams, FieldError> {
    let amigo = RobotParams::amigobot();
    let Some(&common::RobotParams {
        mass,
        inertia,
        com_offset,
        wheel_radius,
        half_track,
        max_wheel_speed,
        max_wheel_torque,
        max_speed,
        max_turn_rate,
        max_acceleration,
    }) = p
    else {
        return Ok(amigo);
    };
    let f = |name: &str| format!("{prefix}.{name}");
    let com_offset = check::finite(&f("com_offset"), com_offset)?;
    let wheel_radius = check::positive(&f("wheel_radius"), wheel_radius)?;
    Ok(RobotParams {
        mass: check::positive(&f("mass"), mass)?,
        inertia: check::positive(&f("inertia"), inertia)?,
        com_offset,
        wheel_radius,
        half_track: check::positive(&f("half_track"), half_track)?,
        max_wheel_speed: check::positive_or(
            &f("max_wheel_speed"),
            max_wheel_speed,
            0.5 / wheel_radius,
        )?,
        max_wheel_torque: check::positive_or(
            &f("max_wheel_torque"),
            max_wheel_torque,
            amigo.max_wheel_torque,
        )?,
        max_speed: check::positive_or(&f("max_speed"), max_speed, amigo.max_speed)?,
        max_turn_rate: check::positive_or(&f("max_turn_rate"), max_turn_rate, amigo.max_turn_rate)?,
        max_accel: check::positive_or(&f("max_acceleration"), max_acceleration, amigo.max_accel)?,
        ..amigo
    })
}

/// Robot parameters as the contract's message.
pub fn robot_params_pb(p: &RobotParams) -> common::RobotParams {
    common::RobotParams {
        mass: p.mass,
        inertia: p.inertia,
        com_offset: p.com_offset,
        wheel_radius: p.wheel_radius,
        half_track: p.half_track,
        max_wheel_speed: p.max_wheel_speed,
        max_wheel_torque: p.max_wheel_torque,
        max_speed: p.max_speed,
        max_turn_rate: p.max_turn_rate,
        max_acceleration: p.max_accel,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unset_is_the_amigobot_and_round_trips() {
        let amigo = robot_params(None, "params").unwrap();
        assert_eq!(amigo, RobotParams::amigobot());
        let back = robot_params(Some(&robot_params_pb(&amigo)), "params").unwrap();
        assert_eq!(back, amigo);
    }

    #[test]
    fn errors_name_the_field() {
        let good = robot_params_pb(&RobotParams::amigobot());
        type Spoil = fn(&mut common::RobotParams);
        let cases: [(Spoil, &str); 5] = [
            (|p| p.mass = 0.0, "params.mass"),
            (|p| p.inertia = -1.0, "params.inertia"),
            (|p| p.com_offset = f64::NAN, "params.com_offset"),
            (|p| p.wheel_radius = f64::INFINITY, "params.wheel_radius"),
            (|p| p.max_wheel_torque = -0.1, "params.max_wheel_torque"),
        ];
        for (spoil, field) in cases {
            let mut p = good;
            spoil(&mut p);
            assert_eq!(robot_params(Some(&p), "params").unwrap_err().field, field);
        }
        let mut zero_limits = good;
        zero_limits.max_wheel_speed = 0.0;
        assert!(
            (robot_params(Some(&zero_limits), "params")
                .unwrap()
                .max_wheel_speed
                - 10.0)
                .abs()
                < 1e-12
        );
    }
}
