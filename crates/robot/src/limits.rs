//! What the robot can do, and commands cut down to it: speed, turn rate and wheel speeds
//! (the robot's profile and wheel limits in [`RobotParams`]) and wheel torques. The pilot
//! passes every command through [`saturate`], so a robot never receives one beyond its
//! limits (docs/pilot.md, "Limits and anti-windup").

use crate::actuation::Actuation;
use crate::kinematics::{self, Twist, WheelSpeeds};
use crate::params::RobotParams;
use rumbo_math::Real;

/// The twist with |v| ≤ `max_speed` and |ω| ≤ `max_turn_rate` (each clamped on its own, as
/// the robot's firmware caps them, so a turn keeps its authority when the speed is cut),
/// then scaled by one factor so that both wheels' speeds are ≤ `max_wheel_speed` (keeping
/// that curvature), and whether it was cut. O(1).
pub fn saturate_twist(params: &RobotParams, t: Twist) -> (Twist, bool) {
    let clamped = Twist::new(
        t.v.clamp(-params.max_speed, params.max_speed),
        t.omega.clamp(-params.max_turn_rate, params.max_turn_rate),
    );
    let fastest = kinematics::wheels_from_twist(params, clamped).max_abs();
    let s: Real = if fastest > params.max_wheel_speed {
        params.max_wheel_speed / fastest
    } else {
        1.0
    };
    let out = Twist::new(clamped.v * s, clamped.omega * s);
    (out, out != t)
}

/// The command within the robot's limits, in the same form, and whether it was cut: a twist
/// or wheel speeds by [`saturate_twist`], torques each clamped to ±`max_wheel_torque`.
pub fn saturate(params: &RobotParams, act: Actuation) -> (Actuation, bool) {
    match act {
        Actuation::Twist { v, omega } => {
            let (t, cut) = saturate_twist(params, Twist::new(v, omega));
            (
                Actuation::Twist {
                    v: t.v,
                    omega: t.omega,
                },
                cut,
            )
        }
        Actuation::WheelSpeeds { left, right } => {
            let twist = kinematics::twist_from_wheels(params, WheelSpeeds::new(left, right));
            let (t, cut) = saturate_twist(params, twist);
            if !cut {
                return (act, false);
            }
            let w = kinematics::wheels_from_twist(params, t);
            (
                Actuation::WheelSpeeds {
                    left: w.left,
                    right: w.right,
                },
                true,
            )
        }
        Actuation::WheelTorques { left, right } => {
            let m = params.max_wheel_torque;
            let (l, r) = (left.clamp(-m, m), right.clamp(-m, m));
            (
                Actuation::WheelTorques { left: l, right: r },
                l != left || r != right,
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn twists_are_cut_to_every_limit() {
        let p = RobotParams::amigobot();
        for (v, w) in [
            (0.8, 0.2),
            (0.1, 3.0),
            (-0.6, -1.5),
            (0.45, 0.8),
            (0.0, 4.75),
        ] {
            let (t, cut) = saturate_twist(&p, Twist::new(v, w));
            assert!(cut, "({v}, {w})");
            assert!(t.v.abs() <= p.max_speed + 1e-12 && t.omega.abs() <= p.max_turn_rate + 1e-12);
            let wheels = kinematics::wheels_from_twist(&p, t);
            assert!(wheels.max_abs() <= p.max_wheel_speed + 1e-9);
            // Never reversed, never more than asked.
            assert!(t.v * v >= 0.0 && t.omega * w >= 0.0);
            assert!(t.v.abs() <= v.abs() && t.omega.abs() <= w.abs());
        }
        // (0.8, 0.2): v cut to 0.5, ω kept, then the outer wheel (0.5 + 0.018)/0.05 = 10.36
        // rad/s scales both by 10/10.36.
        let (t, _) = saturate_twist(&p, Twist::new(0.8, 0.2));
        let s = 10.0 / ((0.5 + 0.09 * 0.2) / 0.05);
        assert_relative_eq!(t.v, 0.5 * s, epsilon = 1e-12);
        assert_relative_eq!(t.omega, 0.2 * s, epsilon = 1e-12);
        let inside = Twist::new(0.2, 0.5);
        assert_eq!(saturate_twist(&p, inside), (inside, false));
        let (a, cut) = saturate(
            &p,
            Actuation::WheelTorques {
                left: 2.0,
                right: -0.1,
            },
        );
        assert!(cut);
        assert_eq!(
            a,
            Actuation::WheelTorques {
                left: p.max_wheel_torque,
                right: -0.1
            }
        );
        let (a, cut) = saturate(
            &p,
            Actuation::WheelSpeeds {
                left: -20.0,
                right: 20.0,
            },
        );
        assert!(cut);
        let Actuation::WheelSpeeds { left, right } = a else {
            panic!()
        };
        let t = kinematics::twist_from_wheels(&p, WheelSpeeds::new(left, right));
        assert_relative_eq!(t.omega, p.max_turn_rate, epsilon = 1e-12);
        assert_relative_eq!(t.v, 0.0, epsilon = 1e-12);
    }
}
