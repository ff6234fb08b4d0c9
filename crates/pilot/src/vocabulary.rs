//! The pilot's shared vocabulary: what a law measures ([`Measurement`]), what it commands
//! ([`Output`], as wheel speeds by (2.4)-(2.5)), the state it carries between steps
//! ([`ControllerState`]), the tracking error ([`TrackingError`]), the errors of its inputs
//! ([`LawError`]) and the check of a step's inputs ([`validate_inputs`]). Its numeric rules
//! are [`rumbo_math::check`]'s, spelt as in every service. The laws and the dispatch of
//! [`crate::law`] depend on it; it depends on neither.

use rumbo_curve::Sample;
use rumbo_math::{Pose2, Real, check, wrap_angle};
use rumbo_robot::{Actuation, ParamError, RobotParams};
use thiserror::Error;

/// What a law sends to the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Output {
    /// Wheel torques (N·m).
    WheelTorques,
    /// Wheel speeds (rad/s), for robots that take only speeds (the AmigoBot).
    WheelSpeeds,
    /// A twist (v, Ω).
    Twist,
}

impl Output {
    /// The contract's name of the output (`CommandMode` without its prefix), for messages.
    pub fn name(&self) -> &'static str {
        match self {
            Output::WheelTorques => "WHEEL_TORQUES",
            Output::WheelSpeeds => "WHEEL_SPEEDS",
            Output::Twist => "TWIST",
        }
    }
}

/// The state a law carries between steps (the contract's `ControllerState`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerState {
    /// Whether the state has been initialised; an uninitialised state is initialised on
    /// the first step (ξ from the reference, v and Ω from the measurement).
    pub initialized: bool,
    /// De Luca's internal state ξ (the thesis's η), m/s.
    pub xi: Real,
    /// Forward speed integrated by the pilot for speed-commanded robots, m/s.
    pub v: Real,
    /// Turn rate integrated by the pilot for speed-commanded robots, rad/s.
    pub omega: Real,
    /// Time of the last step, s.
    pub t: Real,
}

/// The robot as the pilot measures it: the pose (motion capture) and the twist (the
/// robot's wheel encoders), at robot time `t`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Robot time of the measurement, s.
    pub t: Real,
    /// Axle-centre pose in the map frame.
    pub pose: Pose2,
    /// Forward speed, m/s.
    pub v: Real,
    /// Turn rate, rad/s.
    pub omega: Real,
}

/// Tracking errors of a pose against a reference sample (the contract's
/// `TrackingError`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingError {
    /// |p_r − p|, m.
    pub position: Real,
    /// (p_r − p)·t̂_r, t̂_r the reference's heading: positive when the robot is behind, m.
    pub along_track: Real,
    /// (p_r − p)·n̂_r, n̂_r = t̂_r turned +90°: positive when the robot is to the right, m.
    pub cross_track: Real,
    /// θ_r − θ wrapped to (−π, π], rad.
    pub heading: Real,
}

impl TrackingError {
    /// The errors of `pose` against `reference`. O(1).
    pub fn of(pose: &Pose2, reference: &Sample) -> Self {
        let ex = reference.x - pose.x;
        let ey = reference.y - pose.y;
        let (s, c) = reference.theta.sin_cos();
        Self {
            position: ex.hypot(ey),
            along_track: ex * c + ey * s,
            cross_track: -ex * s + ey * c,
            heading: wrap_angle(reference.theta - pose.theta),
        }
    }
}

/// A law's input out of its domain.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LawError {
    /// `field` is the path below the spec, e.g. `potential.k1p`.
    #[error("`{field}` = {value} must be {requirement}")]
    Invalid {
        /// The field's path below the spec (`potential.k1p`) or the step's input (`dt`).
        field: &'static str,
        /// The offending value.
        value: Real,
        /// What the value must be (a [`check::Rule::summary`]: `finite and > 0`).
        requirement: &'static str,
    },
    /// The spec asks a law for an output it cannot command (De Luca's torques).
    #[error("the {law} law does not command {output}")]
    Unsupported {
        /// The law's name (`de_luca`).
        law: &'static str,
        /// The output's name ([`Output::name`]).
        output: &'static str,
    },
    /// The spec's robot model is invalid.
    #[error(transparent)]
    Robot(#[from] ParamError),
}

/// A numeric check's failure, with the rule's summary as the requirement (the wording
/// of [`LawError::Invalid`] is the rule's: `finite and > 0`, `> 0 (+inf for no limit)`).
impl From<check::Invalid<'static>> for LawError {
    fn from(e: check::Invalid<'static>) -> Self {
        LawError::Invalid {
            field: e.field,
            value: e.value,
            requirement: e.rule.summary(),
        }
    }
}

impl LawError {
    /// The field the error names.
    pub fn field(&self) -> String {
        match self {
            LawError::Invalid { field, .. } => (*field).to_string(),
            LawError::Unsupported { .. } => "output".to_string(),
            LawError::Robot(ParamError::Invalid { field, .. }) => format!("robot.{field}"),
        }
    }
}

fn check_sample(prefix: Which, s: &Sample) -> Result<(), LawError> {
    let names: [&'static str; 12] = match prefix {
        Which::Reference => [
            "reference.t",
            "reference.x",
            "reference.y",
            "reference.theta",
            "reference.v",
            "reference.omega",
            "reference.dx",
            "reference.dy",
            "reference.ddx",
            "reference.ddy",
            "reference.dv",
            "reference.domega",
        ],
        Which::Lookahead => [
            "lookahead_reference.t",
            "lookahead_reference.x",
            "lookahead_reference.y",
            "lookahead_reference.theta",
            "lookahead_reference.v",
            "lookahead_reference.omega",
            "lookahead_reference.dx",
            "lookahead_reference.dy",
            "lookahead_reference.ddx",
            "lookahead_reference.ddy",
            "lookahead_reference.dv",
            "lookahead_reference.domega",
        ],
    };
    let values = [
        s.t, s.x, s.y, s.theta, s.v, s.omega, s.dx, s.dy, s.ddx, s.ddy, s.dv, s.domega,
    ];
    for (field, value) in names.into_iter().zip(values) {
        check::finite(field, value)?;
    }
    Ok(())
}

#[derive(Clone, Copy)]
enum Which {
    Reference,
    Lookahead,
}

/// Checks every input of [`crate::law::step`] but the spec (see
/// [`crate::law::ControllerSpec::validate`]).
pub fn validate_inputs(
    state: &ControllerState,
    robot: &Measurement,
    reference: &Sample,
    lookahead: &Sample,
    dt: Real,
) -> Result<(), LawError> {
    check::positive("dt", dt)?;
    for (field, value) in [
        ("robot.t", robot.t),
        ("robot.pose.x", robot.pose.x),
        ("robot.pose.y", robot.pose.y),
        ("robot.pose.theta", robot.pose.theta),
        ("robot.v", robot.v),
        ("robot.omega", robot.omega),
        ("state.xi", state.xi),
        ("state.v", state.v),
        ("state.omega", state.omega),
        ("state.t", state.t),
    ] {
        check::finite(field, value)?;
    }
    check_sample(Which::Reference, reference)?;
    check_sample(Which::Lookahead, lookahead)
}

/// A twist as the requested speed output (`Twist` or `WheelSpeeds`, by (2.4)-(2.5)).
pub(crate) fn speed_command(
    robot: &RobotParams,
    output: Output,
    v: Real,
    omega: Real,
) -> Actuation {
    match output {
        Output::Twist => Actuation::Twist { v, omega },
        _ => {
            let w = rumbo_robot::kinematics::wheels_from_twist(
                robot,
                rumbo_robot::Twist::new(v, omega),
            );
            Actuation::WheelSpeeds {
                left: w.left,
                right: w.right,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn tracking_error_signs_follow_the_contract() {
        // Reference at the origin heading +x; robot behind and to the right.
        let r = Sample::default();
        let e = TrackingError::of(&Pose2::new(-0.3, -0.4, 0.5), &r);
        assert_relative_eq!(e.position, 0.5, epsilon = 1e-15);
        assert_relative_eq!(e.along_track, 0.3, epsilon = 1e-15);
        assert_relative_eq!(e.cross_track, 0.4, epsilon = 1e-15);
        assert_relative_eq!(e.heading, -0.5, epsilon = 1e-15);
        let wrapped = TrackingError::of(&Pose2::new(0.0, 0.0, 3.0), &Sample { theta: -3.0, ..r });
        assert_relative_eq!(
            wrapped.heading,
            std::f64::consts::TAU - 6.0,
            epsilon = 1e-12
        );
    }
}
