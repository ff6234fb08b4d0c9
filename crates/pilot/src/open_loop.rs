//! Open loop, thesis equation (2.21): the reference's own inputs, no feedback — the
//! inverse dynamics at the reference's twist and twist rate (with the m on Ω² that the
//! printed (2.21) lacks), or the reference's (v_r, Ω_r) for speed-commanded robots.

use rumbo_curve::Sample;
use rumbo_robot::dynamics::{self, TwistRate};
use rumbo_robot::{Actuation, RobotParams, Twist};

use crate::vocabulary::{Output, speed_command};

/// The open-loop command for the reference sample (at the robot's time). O(1). An
/// in-place turn needs nothing of its own: (v_r, Ω_r) = (0, θ̇_r), or the torques of
/// (0, θ̇_r) and (0, θ̈_r), turn the robot on the spot.
pub fn command(robot: &RobotParams, output: Output, reference: &Sample) -> Actuation {
    match output {
        Output::WheelTorques => {
            let tau = dynamics::inverse_dynamics(
                robot,
                Twist::new(reference.v, reference.omega),
                (0.0, 0.0),
                TwistRate::new(reference.dv, reference.domega),
            );
            Actuation::WheelTorques {
                left: tau.left,
                right: tau.right,
            }
        }
        _ => speed_command(robot, output, reference.v, reference.omega),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn torques_reproduce_the_reference_acceleration() {
        let p = RobotParams {
            com_offset: 0.03,
            ..RobotParams::amigobot()
        };
        let r = Sample {
            v: 0.3,
            omega: 0.5,
            dv: 0.1,
            domega: -0.2,
            ..Sample::default()
        };
        let Actuation::WheelTorques { left, right } = command(&p, Output::WheelTorques, &r) else {
            panic!("torques expected");
        };
        let rate = dynamics::twist_rate(
            &p,
            Twist::new(0.3, 0.5),
            (0.0, 0.0),
            dynamics::WheelTorques::new(left, right),
        );
        assert_relative_eq!(rate.dv, 0.1, epsilon = 1e-12);
        assert_relative_eq!(rate.domega, -0.2, epsilon = 1e-12);
    }
}
