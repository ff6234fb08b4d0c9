//! The law dispatch: the spec (which law, what it commands, which robot model) and
//! [`step`], the one pure function that runs a law for one period.
//!
//! A step is `step(spec, state, measurement, reference, lookahead reference, dt) ->
//! (command, next state, tracking error)`: no hidden state, so a caller can run its own
//! loop (the `Step` RPC) and the closed loop of [`crate::closed_loop`] is a fold over it.

use rumbo_curve::Sample;
use rumbo_math::Real;
use rumbo_robot::{Actuation, RobotParams};

use crate::de_luca::{self, DeLucaParams};
use crate::kanayama::{self, KanayamaParams};
use crate::open_loop;
use crate::potential::{self, PotentialParams};
use crate::vocabulary::{
    ControllerState, LawError, Measurement, Output, TrackingError, validate_inputs,
};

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

/// Which law to run, what it commands and the model it uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerSpec {
    /// The law and its gains.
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

/// One step of a law: the command to hold for `dt`, the next state and the tracking
/// error of `robot` against `reference` (the reference at the robot's time).
/// `lookahead` is the reference the potential pilot attracts to (taken its
/// `lookahead` seconds ahead; pass `reference` when there is none). O(1).
///
/// A reference turning in place ([`crate::turn::is_turn`]) is tracked by each law's turn
/// sub-law (`docs/pilot.md`, "In-place turns"); open loop replays it as it does any other.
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
    // At a reference at rest with the robot near it (a trajectory's end, held after it),
    // every law commanding speeds holds the robot with the hold law (De Luca does so in
    // its own step): the potential's force and Kanayama's feedback have no heading term
    // there, and an end turn's heading would not be kept.
    let holds = matches!(spec.law, Law::Potential(_) | Law::Kanayama(_))
        && output != Output::WheelTorques
        && crate::turn::is_hold(reference, &robot.pose);
    let (command, mut next, next_lookahead) = match &spec.law {
        _ if holds => {
            let (v, omega) =
                crate::turn::hold_twist(&crate::turn::HOLD_GAINS, &robot.pose, reference);
            let next = ControllerState { v, omega, ..state };
            (
                crate::vocabulary::speed_command(&spec.robot, output, v, omega),
                next,
                0.0,
            )
        }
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
            kanayama::command(p, output, &spec.robot, robot, reference, dt),
            state,
            0.0,
        ),
    };
    next.t = robot.t;
    let (command, cut) = rumbo_robot::limits::saturate(&spec.robot, command);
    if cut {
        next = anti_windup(&spec.robot, next, &command);
    }
    Ok(StepOutput {
        command,
        state: next,
        error: TrackingError::of(&robot.pose, reference),
        next_lookahead,
    })
}

/// The state after a command was cut to the robot's limits: the speed and turn rate a
/// speed-commanding law integrates become those of the command sent (so its integrators do
/// not run on past what the robot can do), and De Luca's ξ stays within ±max_speed, its sign
/// kept. Torque commands change nothing: the law's state follows the measurement.
fn anti_windup(
    robot: &rumbo_robot::RobotParams,
    mut next: ControllerState,
    command: &rumbo_robot::Actuation,
) -> ControllerState {
    use rumbo_robot::{Actuation, kinematics};
    let twist = match *command {
        Actuation::Twist { v, omega } => rumbo_robot::Twist::new(v, omega),
        Actuation::WheelSpeeds { left, right } => {
            kinematics::twist_from_wheels(robot, rumbo_robot::WheelSpeeds::new(left, right))
        }
        Actuation::WheelTorques { .. } => return next,
    };
    next.v = twist.v;
    next.omega = twist.omega;
    next.xi = next.xi.clamp(-robot.max_speed, robot.max_speed);
    next
}

#[cfg(test)]
mod tests {
    use super::*;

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
