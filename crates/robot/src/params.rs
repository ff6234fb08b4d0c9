//! Physical parameters of a differential-drive robot (thesis section 2.2, figure 2.3) and
//! the AmigoBot defaults (docs/design.md, "Robot defaults: the AmigoBot").

use rumbo_math::Real;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Standard gravity, m/s².
pub const GRAVITY: Real = 9.80665;

/// Parameters of the rigid-body model (2.13)/(2.15) and of the robot's actuators.
///
/// Symbols are the thesis's: m, I33, a = a'1x, r = |a3|, b = |a2|. All SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotParams {
    /// Body mass m, kg (wheel masses neglected, as in the thesis: m_r/m → 0).
    pub mass: Real,
    /// Moment of inertia I33 about the vertical axis through the centre of mass G, kg·m².
    pub inertia: Real,
    /// Signed offset a (the thesis's a'1x) from the centre of mass G to the wheel-axle
    /// centre C along the body x axis, m: a > 0 puts G behind the axle.
    pub com_offset: Real,
    /// Wheel radius r (|a3|), m.
    pub wheel_radius: Real,
    /// Half the distance between the wheels, b (|a2|), m.
    pub half_track: Real,
    /// Largest wheel speed the robot accepts as a command, rad/s (+∞: no limit).
    pub max_wheel_speed: Real,
    /// Largest torque a wheel motor delivers, N·m (+∞: no limit).
    pub max_wheel_torque: Real,
    /// Bandwidth λ of the robot's own wheel-speed loop (critically damped PI, both poles
    /// at −λ), rad/s.
    pub wheel_loop_bandwidth: Real,
    /// Speed limit of the robot's motion profile, m/s (for planners and pilots; the
    /// simulator enforces only the wheel limits).
    pub max_speed: Real,
    /// Turn-rate limit of the motion profile, rad/s.
    pub max_turn_rate: Real,
    /// Acceleration limit of the motion profile, m/s².
    pub max_accel: Real,
}

impl RobotParams {
    /// The AmigoBot defaults (docs/design.md, "Robot defaults: the AmigoBot").
    ///
    /// - mass 3.6 kg, I33 0.04 kg·m² (uniform disc of 0.15 m radius), a = 0,
    ///   r = 0.05 m, b = 0.09 m;
    /// - wheel speed limit 0.5 m/s / r = 10 rad/s (MobileSim's profile speed);
    /// - wheel torque limit 0.8 N·m: just below the traction limit μ·(m g / 2)·r ≈
    ///   0.88 N·m for μ = 1 (rubber on dry concrete, thesis section 2.2), so the model's
    ///   rolling-without-slipping assumption holds at full torque, and above the 0.5 N·m
    ///   the thesis reports for experiment 4.4;
    /// - wheel-speed loop bandwidth 20 rad/s (settles in ≈ 0.3 s): an estimate;
    /// - profile limits 0.5 m/s, 0.87 rad/s, 0.3 m/s² (MobileSim's AmigoBot).
    pub fn amigobot() -> Self {
        let wheel_radius = 0.05;
        Self {
            mass: 3.6,
            inertia: 0.04,
            com_offset: 0.0,
            wheel_radius,
            half_track: 0.09,
            max_wheel_speed: 0.5 / wheel_radius,
            max_wheel_torque: 0.8,
            wheel_loop_bandwidth: 20.0,
            max_speed: 0.5,
            max_turn_rate: 0.87,
            max_accel: 0.3,
        }
    }

    /// I_T = I33 + m a², the moment of inertia about the axle centre C, kg·m² (thesis,
    /// after (2.14)).
    pub fn inertia_about_axle(&self) -> Real {
        self.inertia + self.mass * self.com_offset * self.com_offset
    }

    /// Checks that the body parameters are finite and positive (the offset finite, of
    /// either sign), the limits non-negative (+∞ allowed) and the loop bandwidth finite
    /// and positive. The error names the first offending field and its value.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive = [
            ("mass", self.mass),
            ("inertia", self.inertia),
            ("wheel_radius", self.wheel_radius),
            ("half_track", self.half_track),
            ("wheel_loop_bandwidth", self.wheel_loop_bandwidth),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamError::Invalid {
                    field,
                    value,
                    requirement: "finite and positive",
                });
            }
        }
        if !self.com_offset.is_finite() {
            return Err(ParamError::Invalid {
                field: "com_offset",
                value: self.com_offset,
                requirement: "finite",
            });
        }
        let limits = [
            ("max_wheel_speed", self.max_wheel_speed),
            ("max_wheel_torque", self.max_wheel_torque),
            ("max_speed", self.max_speed),
            ("max_turn_rate", self.max_turn_rate),
            ("max_accel", self.max_accel),
        ];
        for (field, value) in limits {
            if value.is_nan() || value < 0.0 {
                return Err(ParamError::Invalid {
                    field,
                    value,
                    requirement: "non-negative (+inf for no limit)",
                });
            }
        }
        Ok(())
    }
}

impl Default for RobotParams {
    fn default() -> Self {
        Self::amigobot()
    }
}

/// A robot parameter out of its domain.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// A parameter is not finite or outside its range.
    #[error("robot parameter `{field}` = {value} must be {requirement}")]
    Invalid {
        /// The parameter's name.
        field: &'static str,
        /// Its value (SI).
        value: Real,
        /// What it must be, in words.
        requirement: &'static str,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn amigobot_defaults_are_valid_and_match_design() {
        let p = RobotParams::amigobot();
        p.validate().unwrap();
        assert_relative_eq!(p.mass, 3.6);
        assert_relative_eq!(p.max_wheel_speed, 10.0, epsilon = 1e-12);
        assert_relative_eq!(p.inertia_about_axle(), 0.04, epsilon = 1e-15);
    }

    #[test]
    fn inertia_about_axle_adds_parallel_axis_term() {
        let p = RobotParams {
            com_offset: -0.1,
            ..RobotParams::amigobot()
        };
        assert_relative_eq!(p.inertia_about_axle(), 0.04 + 3.6 * 0.01, epsilon = 1e-15);
    }

    #[test]
    fn validate_names_field_and_value() {
        let bad = RobotParams {
            half_track: -0.09,
            ..RobotParams::amigobot()
        };
        let err = bad.validate().unwrap_err();
        let ParamError::Invalid { field, value, .. } = err.clone();
        assert_eq!(field, "half_track");
        assert_relative_eq!(value, -0.09);
        assert!(err.to_string().contains("half_track"));
        assert!(err.to_string().contains("-0.09"));

        let nan = RobotParams {
            com_offset: Real::NAN,
            ..RobotParams::amigobot()
        };
        assert!(nan.validate().is_err());
        let neg_limit = RobotParams {
            max_wheel_torque: -1.0,
            ..RobotParams::amigobot()
        };
        assert!(matches!(
            neg_limit.validate(),
            Err(ParamError::Invalid {
                field: "max_wheel_torque",
                ..
            })
        ));
        let unlimited = RobotParams {
            max_wheel_torque: Real::INFINITY,
            ..RobotParams::amigobot()
        };
        unlimited.validate().unwrap();
        let zero_mass = RobotParams {
            mass: 0.0,
            ..RobotParams::amigobot()
        };
        assert!(zero_mass.validate().is_err());
    }
}
