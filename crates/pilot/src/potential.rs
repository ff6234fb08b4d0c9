//! The artificial-potential pilot, thesis section 2.5, equations (2.22)-(2.29) and code
//! E.2, with rumbo's improvements (damping on the speed error, a linear term, a control
//! point, a lag-derived lookahead) as options of the same law. The equations, the
//! misprints corrected ((2.26)'s sign, (2.28)'s 1/m, E.2's discarded limits) and why the
//! thesis's law lags are in `docs/pilot.md`.

use rumbo_curve::Sample;
use rumbo_math::{Pose2, Real, check};
use rumbo_robot::dynamics::{self, TwistRate};
use rumbo_robot::{Actuation, RobotParams, Twist};

use crate::turn;
use crate::vocabulary::{ControllerState, LawError, Measurement, Output, speed_command};

/// The longest lookahead [`PotentialParams::lookahead_time`] returns, s (a reference at
/// rest would otherwise ask for an infinite one).
pub const MAX_LOOKAHEAD: Real = 5.0;

/// Sub-steps of the pilot's own integration of (2.28) rows 1-2 over one period.
const SUBSTEPS: usize = 20;

/// Gains and options of the potential pilot. Presets: [`PotentialParams::thesis`] (the
/// thesis's exact law, table 2.1) and [`PotentialParams::rumbo`] (the default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PotentialParams {
    /// Gain k1p of the attractive force (1/(m·s²)): |force| = k1p r² (2.23). Table 2.1: 20.
    pub k1p: Real,
    /// Damping k1d of the speed (1/s). Table 2.1: 16.
    pub k1d: Real,
    /// Gain k2p of the lateral torque (1/m): τ ∝ k2p × the force's lateral part. Table 2.1:
    /// 2.25.
    pub k2p: Real,
    /// Damping k2d of the turn rate (1/s). Table 2.1: 4.5.
    pub k2d: Real,
    /// How far ahead of the robot's time the attracting reference point is taken, s
    /// (E.2: 1 s). Ignored when `lag_lookahead` is set.
    pub lookahead: Real,
    /// Improvement: derive the lookahead from the lag. With damping on v the robot
    /// settles a distance r behind the point it is attracted to, where the force balances
    /// the damping, (k1p r + k_lin) r = k1d v_r, i.e. r = √(k1d v_r/k1p) without the linear
    /// term. Taking the point T = r / v_r ahead puts that lagging equilibrium back on the
    /// current reference (on a straight line exactly; on a curve the chord cuts inside).
    /// T is capped at [`MAX_LOOKAHEAD`]. With `damp_speed_error` there is no lag and T = 0.
    pub lag_lookahead: bool,
    /// |F| limit, m/s² (> 0; +∞ for none). E.2: 1.4.
    pub max_force: Real,
    /// |τ| limit, rad/s² (> 0; +∞ for none). E.2: 4.
    pub max_torque: Real,
    /// Improvement: damp the speed error v − v_r (and Ω − Ω_r) instead of v (and Ω).
    /// Damping v itself makes the damping a drag the attraction must overcome, hence the
    /// lag; damping the error relative to the reference leaves the equilibrium at e = 0
    /// (with feedforward the reference motion is an exact solution of the closed loop).
    pub damp_speed_error: bool,
    /// Improvement: a linear attractive term, V = k1p r³/3 + k_lin r²/2, so the force is
    /// (k1p r + k_lin) e (1/s²). The cubic potential has zero stiffness at r = 0 (the
    /// force grows as r²), so near the reference nothing holds the robot on it; the linear
    /// term gives a stiffness k_lin there: the along-track error then obeys
    /// ë + k1d ė + k_lin e = 0. 0 = off.
    pub linear_gain: Real,
    /// Add the reference's v̇_r, Ω̇_r as feedforward (E.2's `Acc2mTorque`).
    pub feedforward: bool,
    /// Improvement: the potential acts between two points a distance d (m) ahead of the
    /// axle, one on the robot (p + d x̂′) and one on the reference (p_r + d t̂_r). Its lateral
    /// part becomes e·ŷ′ + d sin(θ_r − θ) to first order, a heading term. Without it the
    /// lateral loop e_y → τ → Ω → ψ → e_y is a triple integrator with damping only on Ω:
    /// s³ + k2d s² + 0·s + v_r k_y is unstable once the lag (which acted as a lookahead)
    /// is gone; with it the polynomial is s³ + k2d s² + k_y d s + v_r k_y, stable when
    /// k2d d > v_r. Both points coincide on the reference, so it adds no error. 0 = off.
    pub control_point: Real,
}

impl PotentialParams {
    /// The thesis's law exactly: table 2.1's gains, damping on v and Ω, E.2's 1 s
    /// lookahead and its (now acting) limits 1.4 and 4, feedforward, no improvement.
    pub fn thesis() -> Self {
        Self {
            k1p: 20.0,
            k1d: 16.0,
            k2p: 2.25,
            k2d: 4.5,
            lookahead: 1.0,
            lag_lookahead: false,
            max_force: 1.4,
            max_torque: 4.0,
            damp_speed_error: false,
            linear_gain: 0.0,
            feedforward: true,
            control_point: 0.0,
        }
    }

    /// rumbo's default: table 2.1's gains and E.2's limits, with damping on the speed
    /// error, a linear term, a control point ahead of the axle, no lookahead.
    pub fn rumbo() -> Self {
        Self {
            lookahead: 0.0,
            damp_speed_error: true,
            linear_gain: 20.0,
            control_point: 0.5,
            ..Self::thesis()
        }
    }

    /// Checks every gain (finite, ≥ 0) and limit (> 0). Fields are named
    /// `potential.<field>`.
    pub fn validate(&self) -> Result<(), LawError> {
        check::non_negative("potential.k1p", self.k1p)?;
        check::non_negative("potential.k1d", self.k1d)?;
        check::non_negative("potential.k2p", self.k2p)?;
        check::non_negative("potential.k2d", self.k2d)?;
        check::non_negative("potential.lookahead", self.lookahead)?;
        check::non_negative("potential.linear_gain", self.linear_gain)?;
        check::non_negative("potential.control_point", self.control_point)?;
        for (field, value) in [
            ("potential.max_force", self.max_force),
            ("potential.max_torque", self.max_torque),
        ] {
            check::positive_or_unlimited(field, value)?;
        }
        Ok(())
    }

    /// The steady lag r behind the attracting point at reference speed `v` (m/s): the
    /// root of (k1p r + k_lin) r = k1d v (0 with `damp_speed_error`, where there is none;
    /// +∞ when nothing attracts). O(1).
    pub fn steady_lag(&self, v: Real) -> Real {
        if self.damp_speed_error || v <= 0.0 {
            return 0.0;
        }
        let (a, b, c) = (self.k1p, self.linear_gain, self.k1d * v);
        if a > 0.0 {
            // r = (−b + √(b² + 4ac)) / 2a, written without cancellation.
            2.0 * c / (b + (b * b + 4.0 * a * c).sqrt())
        } else if b > 0.0 {
            c / b
        } else {
            Real::INFINITY
        }
    }

    /// How far ahead (s) the attracting point should be taken at this reference sample:
    /// `lookahead`, or with `lag_lookahead` the lag over the speed, capped at
    /// [`MAX_LOOKAHEAD`]. O(1).
    pub fn lookahead_time(&self, reference: &Sample) -> Real {
        if !self.lag_lookahead {
            return self.lookahead;
        }
        let v = reference.v.abs();
        let lag = self.steady_lag(v);
        if lag == 0.0 {
            0.0
        } else if v * MAX_LOOKAHEAD <= lag {
            MAX_LOOKAHEAD
        } else {
            lag / v
        }
    }

    /// The heading gain k_p (1/s²) of the turn sub-law, k2d²/4: with k2d as the damping of
    /// the turn-rate error, the heading error then obeys ë + k2d ė + k_p e = 0, critically
    /// damped, a double pole at −k2d/2 (−2.25/s with table 2.1's k2d). O(1).
    pub fn turn_heading_gain(&self) -> Real {
        0.25 * self.k2d * self.k2d
    }

    /// The parts of F and τ that do not depend on v and Ω respectively: F = c.dv − k1d v,
    /// τ = c.domega − k2d Ω before the limits. A reference turning in place
    /// ([`turn::is_turn`]) takes the turn's ([`Self::turn_offsets`]); any other, the
    /// potential's ([`Self::motion_offsets`]).
    fn offsets(&self, pose: &Pose2, reference: &Sample, target: &Sample) -> TwistRate {
        if turn::is_turn(reference) {
            self.turn_offsets(pose, reference)
        } else {
            self.motion_offsets(pose, reference, target)
        }
    }

    /// The offsets while the reference turns in place: F is the potential's, attracted to
    /// the reference itself (never to the lookahead point, which may already lie ahead on
    /// the path while the reference still turns) with the control point faded out (v_r =
    /// 0), i.e. (k1p r + k_lin) e·x̂′, damped by −k1d v; τ is the turn sub-law's
    /// acceleration form, ω̇_r + k2d (ω_r − Ω) + k_p wrap(θ_r − θ), the turn-rate error
    /// damped whether or not `damp_speed_error` is set (damping Ω itself would make the
    /// turn lag), k_p = [`Self::turn_heading_gain`].
    fn turn_offsets(&self, pose: &Pose2, reference: &Sample) -> TwistRate {
        let f = self.motion_offsets(pose, reference, reference).dv;
        let tau = turn::heading_acceleration(
            self.turn_heading_gain(),
            self.k2d,
            self.feedforward,
            pose,
            reference,
        );
        TwistRate::new(f, tau)
    }

    /// The offsets of the potential (2.25)-(2.26) with the options, attracted to `target`.
    fn motion_offsets(&self, pose: &Pose2, reference: &Sample, target: &Sample) -> TwistRate {
        let (s, c) = pose.theta.sin_cos();
        let (sr, cr) = target.theta.sin_cos();
        // The control point stabilises the lateral loop of a *moving* reference (it needs
        // k2d d > v_r, see `control_point`): it fades out as the reference slows below
        // CONTROL_POINT_SPEED (keeping k2d d > v_r while CONTROL_POINT_SPEED < k2d d/2),
        // so that a reference at rest is reached exactly whatever the heading, and while
        // the robot faces away from the reference's heading (cos < 0), where a point ahead
        // of the robot would pull it the wrong way.
        let fade = (reference.v.abs() / CONTROL_POINT_SPEED).min(1.0) * (c * cr + s * sr).max(0.0);
        let d = self.control_point * fade;
        let ex = (target.x + d * cr) - (pose.x + d * c);
        let ey = (target.y + d * sr) - (pose.y + d * s);
        let r = ex.hypot(ey);
        let g = self.k1p * r + self.linear_gain;
        let along = ex * c + ey * s;
        let lateral = -ex * s + ey * c;
        let mut f = g * along;
        let mut tau = self.k2p * g * lateral;
        if self.damp_speed_error {
            f += self.k1d * reference.v;
            tau += self.k2d * reference.omega;
        }
        if self.feedforward {
            f += reference.dv;
            tau += reference.domega;
        }
        TwistRate::new(f, tau)
    }

    /// F and τ of (2.25)-(2.26) (with the options), limited, at the robot's `pose` and
    /// `twist`, for the reference at the robot's time `reference` (speed error and
    /// feedforward) and the attracting point `target` (the reference `lookahead_time`
    /// ahead); while `reference` turns in place, the turn's (see `docs/pilot.md`, "In-place
    /// turns"). m/s², rad/s². O(1).
    pub fn accelerations(
        &self,
        pose: &Pose2,
        twist: Twist,
        reference: &Sample,
        target: &Sample,
    ) -> TwistRate {
        let o = self.offsets(pose, reference, target);
        TwistRate::new(
            (o.dv - self.k1d * twist.v).clamp(-self.max_force, self.max_force),
            (o.domega - self.k2d * twist.omega).clamp(-self.max_torque, self.max_torque),
        )
    }
}

impl Default for PotentialParams {
    fn default() -> Self {
        Self::rumbo()
    }
}

/// x after `dt` of ẋ = drift + clamp(c − k x, −limit, limit), the attraction frozen over
/// the period: backward Euler on [`SUBSTEPS`] sub-steps (exact in the limit, unconditionally
/// stable for any k ≥ 0). O(SUBSTEPS).
fn relax(x0: Real, drift: Real, c: Real, k: Real, limit: Real, dt: Real) -> Real {
    let h = dt / SUBSTEPS as Real;
    let mut x = x0;
    for _ in 0..SUBSTEPS {
        let implicit = (x + h * (drift + c)) / (1.0 + h * k);
        let rate = c - k * implicit;
        x = if rate.abs() <= limit {
            implicit
        } else {
            x + h * (drift + limit.copysign(rate))
        };
    }
    x
}

/// Reference speed (m/s) below which the control point fades out (see `offsets`).
pub const CONTROL_POINT_SPEED: Real = 0.1;

/// One step of the potential pilot (see [`crate::law::step`]).
///
/// * `WheelTorques`: F, τ at the measured twist, through (2.29) (the model's drift is left
///   to act, as in (2.28)), each wheel limited to the robot's `max_wheel_torque`.
/// * `WheelSpeeds` / `Twist`: the pilot integrates rows 1-2 of (2.28) from its own v, Ω
///   (the state) over the period, the attraction frozen at the measured pose, and sends
///   the v, Ω it reaches at the period's end.
///
/// While the reference turns in place ([`turn::is_turn`]) the torques are the turn's
/// acceleration form (see [`PotentialParams::accelerations`]), and the speeds the
/// kinematic turn sub-law [`turn::twist`] with its default gains, which become the state's
/// v, Ω the integration resumes from when the motion starts: integrated, the acceleration
/// form's heading loop has an effective gain of only k_p/k2d = k2d/4 (1.1/s) on the
/// pilot's own Ω, too slow for the wheel-speed loop's lag (`docs/pilot.md`).
#[allow(clippy::too_many_arguments)]
pub fn step(
    p: &PotentialParams,
    robot_params: &RobotParams,
    output: Output,
    state: &ControllerState,
    robot: &Measurement,
    reference: &Sample,
    target: &Sample,
    dt: Real,
) -> (Actuation, ControllerState) {
    match output {
        Output::WheelTorques => {
            let twist = Twist::new(robot.v, robot.omega);
            let acc = p.accelerations(&robot.pose, twist, reference, target);
            let tau = dynamics::torques_for_input_rate(robot_params, acc)
                .saturated(robot_params.max_wheel_torque);
            let next = ControllerState {
                v: robot.v,
                omega: robot.omega,
                ..*state
            };
            (
                Actuation::WheelTorques {
                    left: tau.left,
                    right: tau.right,
                },
                next,
            )
        }
        Output::WheelSpeeds | Output::Twist if turn::is_turn(reference) => {
            let (v, omega) = turn::twist(
                &turn::TurnGains::default(),
                robot_params,
                &robot.pose,
                reference,
                dt,
            );
            let next = ControllerState { v, omega, ..*state };
            (speed_command(robot_params, output, v, omega), next)
        }
        Output::WheelSpeeds | Output::Twist => {
            let twist = Twist::new(state.v, state.omega);
            let o = p.offsets(&robot.pose, reference, target);
            let drift = dynamics::drift(robot_params, twist, (0.0, 0.0));
            let v = relax(state.v, drift.dv, o.dv, p.k1d, p.max_force, dt);
            let omega = relax(state.omega, drift.domega, o.domega, p.k2d, p.max_torque, dt);
            let next = ControllerState { v, omega, ..*state };
            (speed_command(robot_params, output, v, omega), next)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn thesis_law_matches_code_e2() {
        // E.2: F = r|r|; Flin = 20 dot(F, vecx) − 16 v; Torque = 45 dot(F, vecy) − 4.5 Ω.
        let p = PotentialParams {
            feedforward: false,
            max_force: Real::INFINITY,
            max_torque: Real::INFINITY,
            ..PotentialParams::thesis()
        };
        let pose = Pose2::new(0.1, -0.2, 0.4);
        let target = Sample {
            x: 0.5,
            y: 0.3,
            ..Sample::default()
        };
        let acc = p.accelerations(&pose, Twist::new(0.2, -0.1), &target, &target);
        let (ex, ey) = (0.4, 0.5);
        let r: Real = (ex * ex + ey * ey as Real).sqrt();
        let (s, c) = 0.4f64.sin_cos();
        assert_relative_eq!(
            acc.dv,
            20.0 * r * (ex * c + ey * s) - 16.0 * 0.2,
            epsilon = 1e-12
        );
        assert_relative_eq!(
            acc.domega,
            45.0 * r * (-ex * s + ey * c) + 4.5 * 0.1,
            epsilon = 1e-12
        );
        // A reference to the left turns the robot counter-clockwise (the sign of E.2, not
        // of the printed (2.26)).
        assert!(acc.domega > 0.0);
    }

    #[test]
    fn limits_act() {
        let p = PotentialParams::thesis();
        let far = Sample {
            x: 10.0,
            y: 10.0,
            ..Sample::default()
        };
        let acc = p.accelerations(&Pose2::default(), Twist::default(), &far, &far);
        assert_relative_eq!(acc.dv, 1.4);
        assert_relative_eq!(acc.domega, 4.0);
        let relaxed = relax(0.0, 0.0, 1e3, 16.0, 1.4, 0.1);
        assert_relative_eq!(relaxed, 0.14, epsilon = 1e-12);
    }

    #[test]
    fn lag_formula_and_lookahead() {
        let p = PotentialParams::thesis();
        assert_relative_eq!(
            p.steady_lag(0.3),
            (16.0f64 * 0.3 / 20.0).sqrt(),
            epsilon = 1e-12
        );
        let lag = PotentialParams {
            lag_lookahead: true,
            ..p
        };
        let s = Sample {
            v: 0.3,
            ..Sample::default()
        };
        assert_relative_eq!(
            lag.lookahead_time(&s),
            (16.0f64 / (20.0 * 0.3)).sqrt(),
            epsilon = 1e-12
        );
        // Slow references are capped; at rest there is no lag and no lookahead.
        let slow = Sample {
            v: 0.01,
            ..Sample::default()
        };
        assert_relative_eq!(lag.lookahead_time(&slow), MAX_LOOKAHEAD);
        assert_relative_eq!(lag.lookahead_time(&Sample::default()), 0.0);
        assert_relative_eq!(PotentialParams::rumbo().steady_lag(0.3), 0.0);
        // The linear term shortens the lag: (20 r + 20) r = 4.8.
        let lin = PotentialParams {
            linear_gain: 20.0,
            ..p
        };
        let r = lin.steady_lag(0.3);
        assert_relative_eq!((20.0 * r + 20.0) * r, 4.8, epsilon = 1e-12);
    }

    #[test]
    fn validation_names_the_field() {
        let bad = PotentialParams {
            k2d: -1.0,
            ..PotentialParams::rumbo()
        };
        assert_eq!(bad.validate().unwrap_err().field(), "potential.k2d");
        let nan = PotentialParams {
            max_torque: Real::NAN,
            ..PotentialParams::rumbo()
        };
        assert_eq!(nan.validate().unwrap_err().field(), "potential.max_torque");
    }
}
