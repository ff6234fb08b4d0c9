//! What every tracking law shares: the spec (which law, what it commands, which robot
//! model), the controller state carried between steps, the robot measurement, the
//! tracking error, and [`step`], the one pure function that runs a law for one period.
//!
//! A step is `step(spec, state, measurement, reference, lookahead reference, dt) ->
//! (command, next state, tracking error)`: no hidden state, so a caller can run its own
//! loop (the `Step` RPC) and the closed loop of [`crate::closed_loop`] is a fold over it.

use rumbo_curve::Sample;
use rumbo_math::{Pose2, Real, wrap_angle};
use rumbo_robot::{Actuation, ParamError, RobotParams};
use thiserror::Error;

use crate::de_luca::{self, DeLucaParams};
use crate::kanayama::{self, KanayamaParams};
use crate::open_loop;
use crate::potential::{self, PotentialParams};

/// A tracking law and its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// The artificial-potential pilot (2.22)-(2.29).
    Potential(PotentialParams),
    /// De Luca's dynamic feedback linearization (2.30)-(2.32).
    DeLuca(DeLucaParams),
    /// Open loop (2.21).
    OpenLoop,
    /// Kanayama et al. (1990).
    Kanayama(KanayamaParams),
}

impl Law {
    /// The law's name as the contract spells its oneof case.
    pub fn name(&self) -> &'static str {
        match self {
            Law::Potential(_) => "potential",
            Law::DeLuca(_) => "de_luca",
            Law::OpenLoop => "open_loop",
            Law::Kanayama(_) => "kanayama",
        }
    }

    /// The outputs the law can produce, in order of preference (the first is its default).
    ///
    /// The potential pilot and open loop compute accelerations, so they command torques
    /// natively (through the model, (2.29)/(2.21)) and speeds by integrating rows 1-2 of
    /// (2.28) (or the reference's v_r, Ω_r). De Luca and Kanayama are kinematic laws:
    /// they produce (v, Ω) and do not command torques.
    pub fn supported_outputs(&self) -> &'static [Output] {
        match self {
            Law::Potential(_) | Law::OpenLoop => {
                &[Output::WheelTorques, Output::WheelSpeeds, Output::Twist]
            }
            Law::DeLuca(_) | Law::Kanayama(_) => &[Output::WheelSpeeds, Output::Twist],
        }
    }

    /// Checks the law's parameters; the error names the field as `<law>.<field>`.
    pub fn validate(&self) -> Result<(), LawError> {
        match self {
            Law::Potential(p) => p.validate(),
            Law::DeLuca(p) => p.validate(),
            Law::OpenLoop => Ok(()),
            Law::Kanayama(p) => p.validate(),
        }
    }
}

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
    pub fn name(&self) -> &'static str {
        match self {
            Output::WheelTorques => "WHEEL_TORQUES",
            Output::WheelSpeeds => "WHEEL_SPEEDS",
            Output::Twist => "TWIST",
        }
    }
}

/// Which law to run, what it commands and the model it uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerSpec {
    pub law: Law,
    /// `None`: the law's first supported output ([`Law::supported_outputs`]).
    pub output: Option<Output>,
    /// The robot model of (2.29) and of the pilot's own integration of (2.28).
    pub robot: RobotParams,
}

impl Default for ControllerSpec {
    /// rumbo's potential pilot on the AmigoBot, commanding wheel speeds (what the AmigoBot
    /// takes).
    fn default() -> Self {
        Self {
            law: Law::Potential(PotentialParams::rumbo()),
            output: Some(Output::WheelSpeeds),
            robot: RobotParams::amigobot(),
        }
    }
}

impl ControllerSpec {
    /// The output the spec resolves to.
    pub fn resolved_output(&self) -> Output {
        self.output.unwrap_or(self.law.supported_outputs()[0])
    }

    /// Checks the law, the output and the robot model.
    pub fn validate(&self) -> Result<(), LawError> {
        self.law.validate()?;
        let out = self.resolved_output();
        if !self.law.supported_outputs().contains(&out) {
            return Err(LawError::Unsupported {
                law: self.law.name(),
                output: out.name(),
            });
        }
        self.robot.validate()?;
        Ok(())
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

/// The result of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// What to send to the robot, held for `dt`.
    pub command: Actuation,
    /// The state to pass to the next step.
    pub state: ControllerState,
    /// The tracking error at this step (against `reference`).
    pub error: TrackingError,
    /// How far ahead of the next step's time its lookahead reference should be taken, s
    /// (0 when the law takes none).
    pub next_lookahead: Real,
}

/// A law's input out of its domain.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LawError {
    /// `field` is the path below the spec, e.g. `potential.k1p`.
    #[error("`{field}` = {value} must be {requirement}")]
    Invalid {
        field: &'static str,
        value: Real,
        requirement: &'static str,
    },
    #[error("the {law} law does not command {output}")]
    Unsupported {
        law: &'static str,
        output: &'static str,
    },
    #[error(transparent)]
    Robot(#[from] ParamError),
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

/// `Ok` when `value` is finite and ≥ 0.
pub(crate) fn non_negative(field: &'static str, value: Real) -> Result<(), LawError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(LawError::Invalid {
            field,
            value,
            requirement: "finite and >= 0",
        })
    }
}

/// `Ok` when `value` is finite and > 0.
pub(crate) fn positive(field: &'static str, value: Real) -> Result<(), LawError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(LawError::Invalid {
            field,
            value,
            requirement: "finite and > 0",
        })
    }
}

fn finite(field: &'static str, value: Real) -> Result<(), LawError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(LawError::Invalid {
            field,
            value,
            requirement: "finite",
        })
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
        finite(field, value)?;
    }
    Ok(())
}

#[derive(Clone, Copy)]
enum Which {
    Reference,
    Lookahead,
}

/// Checks every input of [`step`] but the spec (see [`ControllerSpec::validate`]).
pub fn validate_inputs(
    state: &ControllerState,
    robot: &Measurement,
    reference: &Sample,
    lookahead: &Sample,
    dt: Real,
) -> Result<(), LawError> {
    positive("dt", dt)?;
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
        finite(field, value)?;
    }
    check_sample(Which::Reference, reference)?;
    check_sample(Which::Lookahead, lookahead)
}

/// One step of a law: the command to hold for `dt`, the next state and the tracking
/// error of `robot` against `reference` (the reference at the robot's time).
/// `lookahead` is the reference the potential pilot attracts to (taken its
/// `lookahead` seconds ahead; pass `reference` when there is none). O(1).
///
/// Errors: a malformed spec or input, named by field. Never NaN for valid input: the
/// laws' singular points (De Luca's ξ = 0, a reference at rest) are guarded in each law.
pub fn step(
    spec: &ControllerSpec,
    state: &ControllerState,
    robot: &Measurement,
    reference: &Sample,
    lookahead: &Sample,
    dt: Real,
) -> Result<StepOutput, LawError> {
    spec.validate()?;
    validate_inputs(state, robot, reference, lookahead, dt)?;
    let output = spec.resolved_output();
    let state = if state.initialized {
        *state
    } else {
        ControllerState {
            initialized: true,
            xi: match spec.law {
                Law::DeLuca(p) => de_luca::initial_xi(&p, reference),
                _ => 0.0,
            },
            v: robot.v,
            omega: robot.omega,
            t: robot.t,
        }
    };
    let (command, mut next, next_lookahead) = match &spec.law {
        Law::Potential(p) => {
            let (c, s) = potential::step(
                p,
                &spec.robot,
                output,
                &state,
                robot,
                reference,
                lookahead,
                dt,
            );
            (c, s, p.lookahead_time(reference))
        }
        Law::DeLuca(p) => {
            let (c, s) = de_luca::step(p, &spec.robot, output, &state, robot, reference, dt);
            (c, s, 0.0)
        }
        Law::OpenLoop => (
            open_loop::command(&spec.robot, output, reference),
            state,
            0.0,
        ),
        Law::Kanayama(p) => (
            kanayama::command(p, output, &spec.robot, robot, reference),
            state,
            0.0,
        ),
    };
    next.t = robot.t;
    Ok(StepOutput {
        command,
        state: next,
        error: TrackingError::of(&robot.pose, reference),
        next_lookahead,
    })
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

    #[test]
    fn unsupported_outputs_and_bad_dt_are_refused() {
        let spec = ControllerSpec {
            law: Law::DeLuca(DeLucaParams::default()),
            output: Some(Output::WheelTorques),
            robot: RobotParams::amigobot(),
        };
        let err = spec.validate().unwrap_err();
        assert_eq!(err.field(), "output");
        let ok = ControllerSpec::default();
        let r = Sample::default();
        let err = step(
            &ok,
            &ControllerState::default(),
            &Measurement::default(),
            &r,
            &r,
            0.0,
        )
        .unwrap_err();
        assert_eq!(err.field(), "dt");
        let bad_ref = Sample {
            ddy: Real::NAN,
            ..r
        };
        let err = step(
            &ok,
            &ControllerState::default(),
            &Measurement::default(),
            &bad_ref,
            &r,
            0.1,
        )
        .unwrap_err();
        assert_eq!(err.field(), "reference.ddy");
    }
}
