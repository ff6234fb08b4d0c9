//! The robot's inputs: wheel torques, wheel speeds or a twist, and the wheel-speed loop
//! that the AmigoBot's firmware closes around its motors.
//!
//! - TORQUE input: the torques go to the motors of the dynamic model (2.15), each
//!   saturated at `max_wheel_torque`.
//! - WHEEL_SPEED input (the AmigoBot, which takes only speeds): a PI loop per wheel on the
//!   dynamic model, with torque saturation and back-calculation anti-windup; a twist maps
//!   to wheel speeds by inverse kinematics (2.4)-(2.5).
//! - The KINEMATIC model (2.17) applies the wheel speeds directly.
//!
//! Commanded wheel speeds are limited to `max_wheel_speed` by scaling both wheels by the
//! same factor (the curvature of the commanded path is kept), and then, as the AmigoBot's
//! firmware does, the turn rate is capped at `max_turn_rate` (the wheels' difference cut,
//! their mean kept).

use crate::dynamics::{self, TwistRate, WheelTorques};
use crate::kinematics::{self, Twist, WheelSpeeds};
use crate::params::RobotParams;
use rumbo_math::Real;

/// One command to the robot, held for a duration by the caller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuation {
    /// Motor torques, N·m, positive driving forward.
    WheelTorques {
        /// Left motor torque (N·m).
        left: Real,
        /// Right motor torque (N·m).
        right: Real,
    },
    /// Wheel speed set points, rad/s, positive rolling forward.
    WheelSpeeds {
        /// Left wheel speed (rad/s).
        left: Real,
        /// Right wheel speed (rad/s).
        right: Real,
    },
    /// Forward speed v (m/s) and turn rate omega (rad/s, counter-clockwise) of the axle
    /// centre, turned into wheel speeds by inverse kinematics.
    Twist {
        /// Forward speed (m/s).
        v: Real,
        /// Turn rate (rad/s).
        omega: Real,
    },
}

impl Actuation {
    /// Both wheels stopped (a wheel-speed command of zero).
    pub const STOP: Actuation = Actuation::WheelSpeeds {
        left: 0.0,
        right: 0.0,
    };

    /// The variant's name, for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Actuation::WheelTorques { .. } => "wheel_torques",
            Actuation::WheelSpeeds { .. } => "wheel_speeds",
            Actuation::Twist { .. } => "twist",
        }
    }

    /// `Err((field, value))` naming the first non-finite number.
    pub fn validate(&self) -> Result<(), (&'static str, Real)> {
        let fields = match *self {
            Actuation::WheelTorques { left, right } => {
                [("wheel_torques.left", left), ("wheel_torques.right", right)]
            }
            Actuation::WheelSpeeds { left, right } => {
                [("wheel_speeds.left", left), ("wheel_speeds.right", right)]
            }
            Actuation::Twist { v, omega } => [("twist.v", v), ("twist.omega", omega)],
        };
        for (field, value) in fields {
            if !value.is_finite() {
                return Err((field, value));
            }
        }
        Ok(())
    }

    /// The wheel-speed set point of a speed or twist command, limited to
    /// `max_wheel_speed` and to the turn rate `max_turn_rate`; `None` for torques.
    pub fn wheel_speed_target(&self, params: &RobotParams) -> Option<WheelSpeeds> {
        let w = match *self {
            Actuation::WheelTorques { .. } => return None,
            Actuation::WheelSpeeds { left, right } => WheelSpeeds::new(left, right),
            Actuation::Twist { v, omega } => {
                kinematics::wheels_from_twist(params, Twist::new(v, omega))
            }
        };
        let w = w.limited(params.max_wheel_speed);
        let t = kinematics::twist_from_wheels(params, w);
        if t.omega.abs() <= params.max_turn_rate {
            return Some(w);
        }
        let capped = Twist::new(
            t.v,
            t.omega.clamp(-params.max_turn_rate, params.max_turn_rate),
        );
        Some(kinematics::wheels_from_twist(params, capped))
    }
}

/// What a robot takes as commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InputMode {
    /// Raw motor torques (and, through its speed loop, wheel speeds and twists).
    Torque,
    /// Wheel speeds and twists only, like the AmigoBot.
    WheelSpeed,
}

impl InputMode {
    /// Whether a robot in this mode takes `act`: torque-mode robots take everything, a
    /// wheel-speed robot refuses torques.
    pub fn accepts(&self, act: &Actuation) -> bool {
        match self {
            InputMode::Torque => true,
            InputMode::WheelSpeed => !matches!(act, Actuation::WheelTorques { .. }),
        }
    }
}

/// Output of the wheel-speed loop at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopOutput {
    /// Torques sent to the motors, saturated, N·m.
    pub torques: WheelTorques,
    /// Time derivative of the loop's integrator states (left, right), rad/s.
    pub integral_rate: [Real; 2],
}

/// The wheel-speed loop: a PI controller per wheel, in I-P form, with both closed-loop
/// poles at −λ.
///
/// Per wheel, with ω* the set point, ω the wheel speed, e = ω* − ω (rad/s) and z the
/// integral of e (rad), the loop asks for the wheel acceleration α = λ² z − 2λ ω (rad/s²):
/// integral action on the error, proportional action on the measured speed only (set-point
/// weight 0), so that a step of the set point gives the critically damped response
/// ω/ω* = λ²/(s + λ)² without the overshoot a PI on the error would add. The two wheels'
/// α become a twist rate by the kinematics (2.4)-(2.5) and torques by the level-floor
/// inverse dynamics (2.21) (the loop knows the robot but not the floor's slope, which its
/// integral then rejects). Each torque saturates at `max_wheel_torque`. Anti-windup by
/// back-calculation (Åström & Hägglund) with tracking time 1/λ: ż = e + (α_sat − α)/λ,
/// α_sat the accelerations the saturated torques give on a level floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSpeedLoop {
    /// λ, rad/s.
    pub bandwidth: Real,
}

impl WheelSpeedLoop {
    /// The loop of the robot's wheel-speed controller, from its parameters.
    pub fn from_params(params: &RobotParams) -> Self {
        Self {
            bandwidth: params.wheel_loop_bandwidth,
        }
    }

    /// The loop's output for the current twist, integrator states `integral` (left,
    /// right) and set point `target`. O(1).
    pub fn control(
        &self,
        params: &RobotParams,
        twist: Twist,
        integral: [Real; 2],
        target: WheelSpeeds,
    ) -> LoopOutput {
        let lam = self.bandwidth;
        let w = kinematics::wheels_from_twist(params, twist);
        let e = [target.left - w.left, target.right - w.right];
        let alpha = [
            lam * lam * integral[0] - 2.0 * lam * w.left,
            lam * lam * integral[1] - 2.0 * lam * w.right,
        ];
        let level = (0.0, 0.0);
        let wanted = kinematics::twist_from_wheels(params, WheelSpeeds::new(alpha[0], alpha[1]));
        let raw = dynamics::inverse_dynamics(
            params,
            twist,
            level,
            TwistRate::new(wanted.v, wanted.omega),
        );
        let torques = raw.saturated(params.max_wheel_torque);
        let got = dynamics::twist_rate(params, twist, level, torques);
        let alpha_sat = kinematics::wheels_from_twist(params, Twist::new(got.dv, got.domega));
        LoopOutput {
            torques,
            integral_rate: [
                e[0] + (alpha_sat.left - alpha[0]) / lam,
                e[1] + (alpha_sat.right - alpha[1]) / lam,
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn wheel_speed_target_limits_and_maps_twists() {
        let p = RobotParams::amigobot();
        let t = Actuation::Twist { v: 0.2, omega: 0.5 }
            .wheel_speed_target(&p)
            .unwrap();
        assert_relative_eq!(t.left, (0.2 - 0.045) / 0.05, epsilon = 1e-12);
        assert_relative_eq!(t.right, (0.2 + 0.045) / 0.05, epsilon = 1e-12);
        // Beyond the turn-rate cap (0.87 rad/s) the difference is cut, the mean kept.
        let t = Actuation::Twist { v: 0.2, omega: 1.0 }
            .wheel_speed_target(&p)
            .unwrap();
        assert_relative_eq!(t.left, (0.2 - 0.09 * 0.87) / 0.05, epsilon = 1e-12);
        assert_relative_eq!(t.right, (0.2 + 0.09 * 0.87) / 0.05, epsilon = 1e-12);
        // Both wheels scaled to max_wheel_speed first: (30, 15) → (10, 5), whose turn rate
        // 0.05·(5 − 10)/0.18 = −1.39 rad/s is then capped.
        let fast = Actuation::WheelSpeeds {
            left: 30.0,
            right: 15.0,
        }
        .wheel_speed_target(&p)
        .unwrap();
        let mean = 7.5;
        let half = 0.87 * 0.09 / 0.05;
        assert_relative_eq!(fast.left, mean + half, epsilon = 1e-12);
        assert_relative_eq!(fast.right, mean - half, epsilon = 1e-12);
        assert!(
            Actuation::WheelTorques {
                left: 0.0,
                right: 0.0
            }
            .wheel_speed_target(&p)
            .is_none()
        );
    }

    #[test]
    fn modes_accept_what_the_robot_takes() {
        let tq = Actuation::WheelTorques {
            left: 0.1,
            right: 0.1,
        };
        assert!(InputMode::Torque.accepts(&tq));
        assert!(!InputMode::WheelSpeed.accepts(&tq));
        assert!(InputMode::WheelSpeed.accepts(&Actuation::STOP));
        assert!(InputMode::Torque.accepts(&Actuation::Twist { v: 0.1, omega: 0.0 }));
    }

    #[test]
    fn validate_names_the_non_finite_field() {
        let bad = Actuation::Twist {
            v: 0.1,
            omega: Real::NAN,
        };
        let (field, _) = bad.validate().unwrap_err();
        assert_eq!(field, "twist.omega");
    }

    #[test]
    fn loop_saturates_and_backs_off_its_integral() {
        let p = RobotParams::amigobot();
        let l = WheelSpeedLoop::from_params(&p);
        let out = l.control(
            &p,
            Twist::default(),
            [0.0, 0.0],
            WheelSpeeds::new(10.0, 10.0),
        );
        // From rest the I-P loop asks for no torque until its integral builds up.
        assert_relative_eq!(out.torques.max_abs(), 0.0);
        // With a wound-up integral it saturates, and back-calculation slows the
        // integration of the raw error (10 rad/s).
        let out = l.control(
            &p,
            Twist::default(),
            [0.5, 0.5],
            WheelSpeeds::new(10.0, 10.0),
        );
        assert_relative_eq!(out.torques.left, p.max_wheel_torque, epsilon = 1e-15);
        assert_relative_eq!(out.torques.right, p.max_wheel_torque, epsilon = 1e-15);
        assert!(out.integral_rate[0] < 10.0 - 1.0);
        // Small errors are not saturated and integrate the error itself.
        let small = l.control(
            &p,
            Twist::default(),
            [1e-4, 1e-4],
            WheelSpeeds::new(0.01, 0.01),
        );
        assert!(small.torques.max_abs() < p.max_wheel_torque);
        assert_relative_eq!(small.integral_rate[0], 0.01, epsilon = 1e-12);
    }
}
