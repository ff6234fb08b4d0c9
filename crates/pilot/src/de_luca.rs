//! De Luca's dynamic feedback linearization, thesis section 2.6, equations (2.30)-(2.32)
//! (De Luca, Oriolo & Vendittelli): ξ̇ = u1 cos ψ + u2 sin ψ, v = ξ,
//! Ω = (u2 cos ψ − u1 sin ψ) / ξ, with the feedback's sign corrected to K (x_r − x) and ξ
//! kept away from 0 (`docs/pilot.md`).

use rumbo_curve::Sample;
use rumbo_math::{Real, check};
use rumbo_robot::{Actuation, RobotParams};

use crate::turn::{self, TurnGains};
use crate::vocabulary::{ControllerState, LawError, Measurement, Output, speed_command};

/// Gains of the De Luca pilot and its guard on ξ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeLucaParams {
    /// Position gain on x, 1/s². Table 2.2: 3.0.
    pub k1: Real,
    /// Velocity gain on x, 1/s. Table 2.2: 1.5.
    pub k2: Real,
    /// Position gain on y, 1/s². Table 2.2: 3.0.
    pub k3: Real,
    /// Velocity gain on y, 1/s. Table 2.2: 1.5.
    pub k4: Real,
    /// Smallest |ξ|, m/s (> 0).
    pub min_speed: Real,
}

impl DeLucaParams {
    /// Table 2.2, min_speed 0.05 m/s.
    pub fn thesis() -> Self {
        Self {
            k1: 3.0,
            k2: 1.5,
            k3: 3.0,
            k4: 1.5,
            min_speed: 0.05,
        }
    }

    /// Fields named `de_luca.<field>`.
    pub fn validate(&self) -> Result<(), LawError> {
        check::non_negative("de_luca.k1", self.k1)?;
        check::non_negative("de_luca.k2", self.k2)?;
        check::non_negative("de_luca.k3", self.k3)?;
        check::non_negative("de_luca.k4", self.k4)?;
        check::positive("de_luca.min_speed", self.min_speed)?;
        Ok(())
    }

    /// The decay rate (1/s) of the slower axis' error that the closed-loop poles of
    /// s² + k2 s + k1 (and s² + k4 s + k3) predict: the smallest −Re(s). O(1).
    pub fn predicted_decay_rate(&self) -> Real {
        let axis = |kp: Real, kd: Real| {
            let disc = kd * kd - 4.0 * kp;
            if disc < 0.0 {
                0.5 * kd
            } else {
                0.5 * (kd - disc.sqrt())
            }
        };
        axis(self.k1, self.k2).min(axis(self.k3, self.k4))
    }
}

impl Default for DeLucaParams {
    fn default() -> Self {
        Self::thesis()
    }
}

/// ξ kept at |ξ| ≥ `min_speed`, its sign preserved (0 counts as forward).
pub fn guard(xi: Real, min_speed: Real) -> Real {
    if xi.abs() >= min_speed {
        xi
    } else if xi < 0.0 {
        -min_speed
    } else {
        min_speed
    }
}

/// ξ at the first step: the reference speed v_r, guarded.
pub fn initial_xi(p: &DeLucaParams, reference: &Sample) -> Real {
    guard(reference.v, p.min_speed)
}

/// (u1, u2, ξ̇, Ω) at the measured pose, for the state's ξ. O(1).
pub fn inputs(
    p: &DeLucaParams,
    xi: Real,
    robot: &Measurement,
    r: &Sample,
) -> (Real, Real, Real, Real) {
    let (s, c) = robot.pose.theta.sin_cos();
    let (dx, dy) = (xi * c, xi * s);
    let u1 = r.ddx + p.k1 * (r.x - robot.pose.x) + p.k2 * (r.dx - dx);
    let u2 = r.ddy + p.k3 * (r.y - robot.pose.y) + p.k4 * (r.dy - dy);
    let dxi = u1 * c + u2 * s;
    let omega = (u2 * c - u1 * s) / xi;
    (u1, u2, dxi, omega)
}

/// One step (see [`crate::law::step`]): v = ξ and Ω of (2.32) at the step's start, held
/// for dt; ξ advanced by (2.30) over dt (forward Euler, exact for the held input) and
/// guarded. Outputs `WheelSpeeds` (by (2.4)-(2.5)) or `Twist`. While the reference turns
/// in place ([`turn::is_turn`]), or holds at rest with the robot near it
/// ([`turn::is_hold`]: a trajectory's end), [`turn_step`] instead.
pub fn step(
    p: &DeLucaParams,
    robot_params: &RobotParams,
    output: Output,
    state: &ControllerState,
    robot: &Measurement,
    reference: &Sample,
    dt: Real,
) -> (Actuation, ControllerState) {
    if turn::is_turn(reference) || turn::is_hold(reference, &robot.pose) {
        return turn_step(p, robot_params, output, state, robot, reference, dt);
    }
    let xi = guard(state.xi, p.min_speed);
    let (_, _, dxi, omega) = inputs(p, xi, robot, reference);
    // The speed held over the period: its mean under (2.30) with the input held.
    let v = xi + 0.5 * dt * dxi;
    let next = ControllerState {
        xi: guard(xi + dt * dxi, p.min_speed),
        v,
        omega,
        ..*state
    };
    (speed_command(robot_params, output, v, omega), next)
}

/// One step while the reference turns in place, where (2.32) is singular (v_r = 0: ξ
/// would sit at the guard and drive the robot on at `min_speed`, and the position
/// feedback has nothing to turn it by): the kinematic turn sub-law [`turn::twist`] with
/// the default gains ([`TurnGains::default`]). ξ is not advanced: the state's `xi` is set
/// to [`initial_xi`] of the reference, guard(v_r = 0) = +`min_speed`, the value a fresh
/// state would start from, so the motion after the turn starts from rest exactly as a
/// trajectory starting from rest does. The state's v, Ω are the twist sent.
pub fn turn_step(
    p: &DeLucaParams,
    robot_params: &RobotParams,
    output: Output,
    state: &ControllerState,
    robot: &Measurement,
    reference: &Sample,
    dt: Real,
) -> (Actuation, ControllerState) {
    let (v, omega) = if turn::is_turn(reference) {
        turn::twist(
            &TurnGains::default(),
            robot_params,
            &robot.pose,
            reference,
            dt,
        )
    } else {
        turn::hold_twist(&turn::HOLD_GAINS, &robot.pose, reference)
    };
    let next = ControllerState {
        xi: initial_xi(p, reference),
        v,
        omega,
        ..*state
    };
    (speed_command(robot_params, output, v, omega), next)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn guard_keeps_sign_and_magnitude() {
        assert_relative_eq!(guard(0.01, 0.05), 0.05);
        assert_relative_eq!(guard(-0.01, 0.05), -0.05);
        assert_relative_eq!(guard(0.0, 0.05), 0.05);
        assert_relative_eq!(guard(-0.3, 0.05), -0.3);
    }

    #[test]
    fn table_2_2_poles() {
        // s² + 1.5 s + 3: −0.75 ± 1.56i.
        assert_relative_eq!(DeLucaParams::thesis().predicted_decay_rate(), 0.75);
        let over = DeLucaParams {
            k1: 1.0,
            k2: 4.0,
            ..DeLucaParams::thesis()
        };
        assert_relative_eq!(
            over.predicted_decay_rate(),
            2.0 - 3f64.sqrt(),
            epsilon = 1e-12
        );
    }

    #[test]
    fn error_enters_with_the_stabilising_sign() {
        // Reference ahead on +x, robot at rest facing +x: u1 > 0 speeds the robot up.
        let p = DeLucaParams::thesis();
        let r = Sample {
            x: 1.0,
            ..Sample::default()
        };
        let (u1, _, dxi, _) = inputs(&p, 0.05, &Measurement::default(), &r);
        assert!(u1 > 0.0 && dxi > 0.0);
    }
}
