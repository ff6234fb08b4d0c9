//! The dynamic model of the differential drive, (2.11)-(2.13) and its level-floor form (2.15),
//! written consistently, and its inverse (2.21)/(2.29).
//!
//! ```text
//! v̇ = g_x' − a Ω² + (τ_L + τ_R) / (m r)                       (2.13) row 1
//! Ω̇ = (m a v Ω − m a g_y' + (b/r)(τ_R − τ_L)) / I_T          (2.13) row 2
//! ẋ = v cos ψ,  ẏ = v sin ψ,  ψ̇ = Ω                           (2.13) rows 3-5
//! ```
//!
//! SI units, parameters of [`RobotParams`]; g_x' = g_y' = 0 on a level floor. The printed rows
//! carry a spurious 1/m on a Ω² (and (2.21) lacks its m): docs/design.md, "Misprints and
//! corrections"; the derivation with the slope terms and its checks: docs/robot.md.

use crate::kinematics::Twist;
use crate::params::{GRAVITY, RobotParams};
use rumbo_math::{Real, Vec2};
use serde::{Deserialize, Serialize};

/// Torques of the two wheel motors, N·m, positive driving the robot forward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelTorques {
    /// Left motor torque (N·m).
    pub left: Real,
    /// Right motor torque (N·m).
    pub right: Real,
}

impl WheelTorques {
    /// The torques `left` and `right` (N·m).
    pub const fn new(left: Real, right: Real) -> Self {
        Self { left, right }
    }

    /// Each torque clamped to [−limit, limit] (a motor saturates on its own). `limit`
    /// must be non-negative; +∞ leaves the torques unchanged.
    pub fn saturated(self, limit: Real) -> Self {
        Self::new(
            self.left.clamp(-limit, limit),
            self.right.clamp(-limit, limit),
        )
    }

    /// The larger magnitude, N·m.
    pub fn max_abs(&self) -> Real {
        self.left.abs().max(self.right.abs())
    }
}

/// Time derivatives of the twist: v̇ (m/s²) and Ω̇ (rad/s²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TwistRate {
    /// v̇ (m/s²).
    pub dv: Real,
    /// Ω̇ (rad/s²).
    pub domega: Real,
}

impl TwistRate {
    /// The rates `dv` (m/s²) and `domega` (rad/s²).
    pub const fn new(dv: Real, domega: Real) -> Self {
        Self { dv, domega }
    }
}

/// A tilted floor: inclination `angle` α (rad, 0 ≤ α < π/2) and the direction
/// `downhill_heading` δ (rad) in which the floor descends, measured in the floor's frame
/// like a heading. `Slope::default()` is a level floor.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Slope {
    /// Inclination α (rad, 0 ≤ α < π/2).
    pub angle: Real,
    /// Direction δ in which the floor descends (rad).
    pub downhill_heading: Real,
}

impl Slope {
    /// A level floor.
    pub const LEVEL: Slope = Slope {
        angle: 0.0,
        downhill_heading: 0.0,
    };

    /// A floor inclined by `angle` (rad), descending towards `downhill_heading` (rad).
    pub const fn new(angle: Real, downhill_heading: Real) -> Self {
        Self {
            angle,
            downhill_heading,
        }
    }

    /// Gravity's component in the floor plane, g sin α (cos δ, sin δ), m/s², floor frame.
    pub fn gravity_in_plane(&self) -> Vec2 {
        let g = GRAVITY * self.angle.sin();
        let (s, c) = self.downhill_heading.sin_cos();
        Vec2::new(g * c, g * s)
    }

    /// `Err((field, value))` when the angle is not in [0, π/2) or a field is not finite.
    pub fn validate(&self) -> Result<(), (&'static str, Real)> {
        if !(self.angle.is_finite() && (0.0..std::f64::consts::FRAC_PI_2).contains(&self.angle)) {
            return Err(("angle", self.angle));
        }
        if !self.downhill_heading.is_finite() {
            return Err(("downhill_heading", self.downhill_heading));
        }
        Ok(())
    }
}

/// Body components (g_x', g_y') of the in-plane gravity `g_plane` (m/s², floor frame) for
/// heading ψ: the projections on x̂' = (cos ψ, sin ψ) and ŷ' = (−sin ψ, cos ψ).
pub fn gravity_body(g_plane: Vec2, psi: Real) -> (Real, Real) {
    let (s, c) = psi.sin_cos();
    (
        g_plane.x * c + g_plane.y * s,
        -g_plane.x * s + g_plane.y * c,
    )
}

/// The drift of rows 1-2 of (2.13): the twist rate with zero torque, from the
/// centrifugal/Coriolis coupling of the offset a and from gravity on a slope.
/// `gravity` is the body-frame (g_x', g_y') of [`gravity_body`] (m/s²). O(1).
pub fn drift(params: &RobotParams, twist: Twist, gravity: (Real, Real)) -> TwistRate {
    let a = params.com_offset;
    let m = params.mass;
    let (gx, gy) = gravity;
    TwistRate {
        dv: gx - a * twist.omega * twist.omega,
        domega: m * a * (twist.v * twist.omega - gy) / params.inertia_about_axle(),
    }
}

/// The input part of rows 1-2 of (2.13)/(2.15): B τ = ((τ_L + τ_R)/(m r),
/// (b/r)(τ_R − τ_L)/I_T), the twist rate the torques add to the drift. O(1).
pub fn input_rate(params: &RobotParams, tau: WheelTorques) -> TwistRate {
    let r = params.wheel_radius;
    TwistRate {
        dv: (tau.left + tau.right) / (params.mass * r),
        domega: params.half_track * (tau.right - tau.left) / (r * params.inertia_about_axle()),
    }
}

/// Rows 1-2 of (2.13) (of (2.15) with `gravity = (0, 0)`): v̇ and Ω̇ for the given twist,
/// body-frame gravity (m/s², from [`gravity_body`]) and wheel torques. O(1).
pub fn twist_rate(
    params: &RobotParams,
    twist: Twist,
    gravity: (Real, Real),
    tau: WheelTorques,
) -> TwistRate {
    let d = drift(params, twist, gravity);
    let u = input_rate(params, tau);
    TwistRate::new(d.dv + u.dv, d.domega + u.domega)
}

/// The inverse of the input matrix, (2.29): the torques whose input part
/// [`input_rate`] is `accel` = (F, τ) of (2.28) (m/s², rad/s²), with no drift
/// compensation. The pilot of (2.28) keeps the drift terms and adds F, τ on top. O(1).
pub fn torques_for_input_rate(params: &RobotParams, accel: TwistRate) -> WheelTorques {
    let r = params.wheel_radius;
    let sum = params.mass * r * accel.dv;
    let diff = r * params.inertia_about_axle() * accel.domega / params.half_track;
    WheelTorques::new(0.5 * (sum - diff), 0.5 * (sum + diff))
}

/// Inverse dynamics (2.21): the torques that give the twist rate `wanted` at the current
/// `twist` and body-frame `gravity` (m/s²), cancelling the drift. With (2.19)-(2.20)
/// substituted for v, Ω this is the open-loop law (2.21) (whose first line lacks the m on
/// a Ω², see the module doc). No saturation is applied. O(1).
pub fn inverse_dynamics(
    params: &RobotParams,
    twist: Twist,
    gravity: (Real, Real),
    wanted: TwistRate,
) -> WheelTorques {
    let d = drift(params, twist, gravity);
    torques_for_input_rate(
        params,
        TwistRate::new(wanted.dv - d.dv, wanted.domega - d.domega),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn offset(a: Real) -> RobotParams {
        RobotParams {
            com_offset: a,
            ..RobotParams::amigobot()
        }
    }

    #[test]
    fn level_floor_reduces_to_2_15() {
        let p = offset(0.03);
        let tw = Twist::new(0.3, 1.2);
        let tau = WheelTorques::new(0.1, -0.2);
        let r = twist_rate(&p, tw, (0.0, 0.0), tau);
        let it = 0.04 + 3.6 * 0.03 * 0.03;
        assert_relative_eq!(
            r.dv,
            -0.03 * 1.2 * 1.2 + (0.1 - 0.2) / (3.6 * 0.05),
            epsilon = 1e-14
        );
        assert_relative_eq!(
            r.domega,
            (3.6 * 0.03 * 0.3 * 1.2 + (0.09 / 0.05) * (-0.2 - 0.1)) / it,
            epsilon = 1e-14
        );
    }

    #[test]
    fn slope_acceleration_signs() {
        let a = 0.05;
        let p = offset(a);
        let slope = Slope::new(0.1, 0.7);
        let g = slope.gravity_in_plane();
        let gs = GRAVITY * 0.1f64.sin();
        assert_relative_eq!(g.norm(), gs, epsilon = 1e-14);
        let none = WheelTorques::default();
        let still = Twist::default();
        // Facing downhill: accelerates forward at g sin α; no turn.
        let down = twist_rate(&p, still, gravity_body(g, 0.7), none);
        assert_relative_eq!(down.dv, gs, epsilon = 1e-14);
        assert_relative_eq!(down.domega, 0.0, epsilon = 1e-14);
        // Facing uphill: rolls back.
        let up = twist_rate(&p, still, gravity_body(g, 0.7 + std::f64::consts::PI), none);
        assert_relative_eq!(up.dv, -gs, epsilon = 1e-14);
        // Facing across (downhill on its right): no speed change, nose turns uphill (CCW).
        let across = twist_rate(
            &p,
            still,
            gravity_body(g, 0.7 + std::f64::consts::FRAC_PI_2),
            none,
        );
        assert_relative_eq!(across.dv, 0.0, epsilon = 1e-14);
        assert_relative_eq!(
            across.domega,
            3.6 * a * gs / p.inertia_about_axle(),
            epsilon = 1e-13
        );
        assert!(across.domega > 0.0);
    }

    proptest! {
        #[test]
        fn inverse_dynamics_inverts_the_model(
            a in -0.1..0.1f64, v in -1.0..1.0f64, om in -3.0..3.0f64,
            dv in -2.0..2.0f64, dom in -5.0..5.0f64, psi in -4.0..4.0f64, alpha in 0.0..0.3f64,
        ) {
            let p = offset(a);
            let grav = gravity_body(Slope::new(alpha, 1.0).gravity_in_plane(), psi);
            let tw = Twist::new(v, om);
            let tau = inverse_dynamics(&p, tw, grav, TwistRate::new(dv, dom));
            let back = twist_rate(&p, tw, grav, tau);
            prop_assert!((back.dv - dv).abs() < 1e-10);
            prop_assert!((back.domega - dom).abs() < 1e-10);
        }

        #[test]
        fn input_matrix_inverse_2_29(a in -0.1..0.1f64, f in -2.0..2.0f64, t in -5.0..5.0f64) {
            let p = offset(a);
            let u = input_rate(&p, torques_for_input_rate(&p, TwistRate::new(f, t)));
            prop_assert!((u.dv - f).abs() < 1e-12);
            prop_assert!((u.domega - t).abs() < 1e-12);
        }
    }
}
