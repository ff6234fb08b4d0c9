//! One instant of a reference trajectory and the kinematics of a planar curve,
//! equations (2.19)-(2.20) of the thesis.
//!
//! A differential-drive robot moves along its body x axis, so a curve `p(t) = (x(t), y(t))`
//! fixes the heading, speed and turn rate it must have (no lateral slip):
//!
//! * θ = atan2(ẏ, ẋ)
//! * v = √(ẋ² + ẏ²)                                    (2.19)
//! * ω = (ÿ ẋ − ẏ ẍ) / (ẋ² + ẏ²)                       (2.20; code E.3 divides by v, a bug)
//! * v̇ = (ẋ ẍ + ẏ ÿ) / v
//! * ω̇ = (ẋ y⃛ − ẏ x⃛) / v² − 2 (ÿ ẋ − ẏ ẍ)(ẋ ẍ + ẏ ÿ) / v⁴
//!
//! all from exact derivatives (no finite differences, unlike E.3).

use rumbo_math::{Point2, Pose2, Real, Vec2, wrap_angle};

/// A reference state at time `t`: position (m), heading θ (rad), speed v (m/s), turn rate ω
/// (rad/s), the curve's first and second derivatives (m/s, m/s²) and v̇ (m/s²), ω̇ (rad/s²).
/// Positions are in the frame the curve was given in (the `map` frame for rumbo).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Time (s).
    pub t: Real,
    /// Position x (m).
    pub x: Real,
    /// Position y (m).
    pub y: Real,
    /// Heading θ (rad).
    pub theta: Real,
    /// Speed v (m/s).
    pub v: Real,
    /// Turn rate ω (rad/s).
    pub omega: Real,
    /// ẋ (m/s).
    pub dx: Real,
    /// ẏ (m/s).
    pub dy: Real,
    /// ẍ (m/s²).
    pub ddx: Real,
    /// ÿ (m/s²).
    pub ddy: Real,
    /// v̇ (m/s²).
    pub dv: Real,
    /// ω̇ (rad/s²).
    pub domega: Real,
}

impl Sample {
    /// The position `(x, y)`.
    pub fn position(&self) -> Point2 {
        Point2::new(self.x, self.y)
    }

    /// The pose `(x, y, θ)`.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x, self.y, self.theta)
    }

    /// The velocity vector `(ẋ, ẏ)`.
    pub fn velocity(&self) -> Vec2 {
        Vec2::new(self.dx, self.dy)
    }

    /// The acceleration vector `(ẍ, ÿ)`.
    pub fn acceleration(&self) -> Vec2 {
        Vec2::new(self.ddx, self.ddy)
    }
}

/// Position and the first four time derivatives of a planar curve at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derivatives {
    /// Position p (m).
    pub position: Point2,
    /// Velocity ṗ (m/s).
    pub d1: Vec2,
    /// Acceleration p̈ (m/s²).
    pub d2: Vec2,
    /// Jerk p⃛ (m/s³).
    pub d3: Vec2,
    /// Used only for ω̇ at a rest point; zero for a cubic.
    pub d4: Vec2,
}

/// From which side a rest point (v = 0) is approached; decides its heading and v̇.
///
/// Near a rest point at `t*` with first non-zero derivative `p⁽ᵏ⁾`, the velocity is
/// `p⁽ᵏ⁾ (t − t*)^(k−1) / (k−1)!`: after it the robot moves along `p⁽ᵏ⁾`, before it (k = 2)
/// along `−p⁽ᵏ⁾` (a robot braking to a stop at the clamped end decelerates backwards).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The right limit t → t*⁺ (the start of a curve, and any interior point).
    After,
    /// The left limit t → t*⁻ (the end of a curve).
    Before,
}

/// The curve counts as at rest when `v ≤ REST_TIME · |p̈|`, i.e. when the rest point is
/// closer than `REST_TIME` seconds. At that distance the limit formulas are off by
/// O(REST_TIME) and the direct formulas lose O(ε/REST_TIME) to cancellation; √ε balances
/// both at about 1.5e-8 relative.
pub const REST_TIME: Real = 1.490_116_119_384_765_6e-8;

/// Whether the velocity `d1` is at rest in the sense of [`REST_TIME`].
pub fn is_at_rest(d1: Vec2, d2: Vec2, d3: Vec2) -> bool {
    let v = d1.norm();
    v <= REST_TIME * d2.norm() + 0.5 * REST_TIME * REST_TIME * d3.norm()
}

/// The sample of a curve at time `t` from its derivatives, by (2.19)-(2.20).
///
/// Cost O(1). θ is in (−π, π] (callers that sample in sequence unwrap it, see
/// [`crate::Cursor`]). Degenerate cases, never NaN for finite input:
/// * at rest ([`is_at_rest`]) with `p̈ ≠ 0`: the one-sided limits, θ = atan2(±ÿ, ±ẍ) (sign
///   by `side`), ω = (ẍ y⃛ − ÿ x⃛) / (2|p̈|²), v̇ = ±|p̈|,
///   ω̇ = (p̈ × p⁗)/(3|p̈|²) − (p̈ × p⃛)(p̈ · p⃛)/(2|p̈|⁴);
/// * at rest with `p̈ = 0`, `p⃛ ≠ 0`: θ = atan2(y⃛, x⃛), ω = v̇ = ω̇ = 0 (exact for a cubic,
///   whose velocity is then `p⃛ τ²/2`, a straight line);
/// * all derivatives zero (a curve standing still): θ = ω = v̇ = ω̇ = 0.
///
/// Accuracy near a rest point at distance τ (s): ω loses about ε/τ and ω̇ about ε/τ² to
/// cancellation when the velocity is computed without cancellation (a polynomial), ε/τ² and
/// ε/τ³ when it is a difference of nearly equal terms (an epicycle's cusp). The piecewise
/// spline avoids this at its rest ends by factoring the velocity (`piecewise::Deflated`).
pub fn kinematics(t: Real, d: &Derivatives, side: Side) -> Sample {
    // θ, ω, ω̇ and "at rest" are homogeneous of degree 0 in the derivatives, v and v̇ of
    // degree 1: for a curve far from metre scale (a 1e-108 m circle), where |ṗ|⁴ and |p̈|⁴
    // under- or overflow, compute on the derivatives divided by their largest component
    // and scale v and v̇ back. Inside the range nothing changes (bit for bit).
    let c = [d.d1, d.d2, d.d3]
        .iter()
        .map(|v| v.x.abs().max(v.y.abs()))
        .fold(0.0, Real::max);
    if c > 0.0 && c.is_finite() && !(KINEMATICS_SCALE_MIN..=KINEMATICS_SCALE_MAX).contains(&c) {
        let unit = Derivatives {
            position: d.position,
            d1: d.d1 / c,
            d2: d.d2 / c,
            d3: d.d3 / c,
            d4: d.d4 / c,
        };
        let u = kinematics_in_range(t, &unit, side);
        return Sample {
            v: u.v * c,
            dv: u.dv * c,
            dx: d.d1.x,
            dy: d.d1.y,
            ddx: d.d2.x,
            ddy: d.d2.y,
            ..u
        };
    }
    kinematics_in_range(t, d, side)
}

/// The derivative magnitudes within which [`kinematics`] computes directly: `|ṗ|⁴` and
/// the products of four derivative components neither underflow nor overflow.
const KINEMATICS_SCALE_MIN: Real = 1e-50;
const KINEMATICS_SCALE_MAX: Real = 1e50;

fn kinematics_in_range(t: Real, d: &Derivatives, side: Side) -> Sample {
    let Derivatives {
        position,
        d1,
        d2,
        d3,
        d4,
    } = *d;
    let s = d1.norm_squared();
    let v = s.sqrt();
    let (theta, omega, dv, domega) = if !is_at_rest(d1, d2, d3) {
        let cross = d1.perp(&d2);
        let dot = d1.dot(&d2);
        (
            d1.y.atan2(d1.x),
            cross / s,
            dot / v,
            d1.perp(&d3) / s - 2.0 * cross * dot / (s * s),
        )
    } else if d2.norm_squared() > 0.0 {
        let a2 = d2.norm_squared();
        let sign = match side {
            Side::After => 1.0,
            Side::Before => -1.0,
        };
        (
            (sign * d2.y).atan2(sign * d2.x),
            d2.perp(&d3) / (2.0 * a2),
            sign * a2.sqrt(),
            d2.perp(&d4) / (3.0 * a2) - d2.perp(&d3) * d2.dot(&d3) / (2.0 * a2 * a2),
        )
    } else if d3.norm_squared() > 0.0 {
        (d3.y.atan2(d3.x), 0.0, 0.0, 0.0)
    } else {
        (0.0, 0.0, 0.0, 0.0)
    };
    Sample {
        t,
        x: position.x,
        y: position.y,
        theta,
        v,
        omega,
        dx: d1.x,
        dy: d1.y,
        ddx: d2.x,
        ddy: d2.y,
        dv,
        domega,
    }
}

/// The angle equal to `theta` modulo 2π that is nearest to `reference`.
pub fn unwrap_near(theta: Real, reference: Real) -> Real {
    reference + wrap_angle(theta - reference)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn derivs(d1: Vec2, d2: Vec2, d3: Vec2) -> Derivatives {
        Derivatives {
            position: Point2::origin(),
            d1,
            d2,
            d3,
            d4: Vec2::zeros(),
        }
    }

    #[test]
    fn turn_rate_divides_by_speed_squared() {
        // Circle of radius 2 at angular speed 0.5: v = 1, ω = 0.5 (E.3 would give 1).
        let (r, w, phi): (Real, Real, Real) = (2.0, 0.5, 0.3);
        let d = derivs(
            Vec2::new(-r * w * phi.sin(), r * w * phi.cos()),
            Vec2::new(-r * w * w * phi.cos(), -r * w * w * phi.sin()),
            Vec2::new(r * w * w * w * phi.sin(), -r * w * w * w * phi.cos()),
        );
        let s = kinematics(0.0, &d, Side::After);
        assert_relative_eq!(s.v, 1.0, epsilon = 1e-14);
        assert_relative_eq!(s.omega, 0.5, epsilon = 1e-14);
        assert_relative_eq!(s.dv, 0.0, epsilon = 1e-14);
        assert_relative_eq!(s.domega, 0.0, epsilon = 1e-14);
    }

    #[test]
    fn rest_point_uses_one_sided_limits() {
        let a = Vec2::new(0.0, 2.0);
        let b = Vec2::new(1.0, 0.0);
        let start = kinematics(0.0, &derivs(Vec2::zeros(), a, b), Side::After);
        let end = kinematics(0.0, &derivs(Vec2::zeros(), a, b), Side::Before);
        assert_relative_eq!(start.theta, std::f64::consts::FRAC_PI_2, epsilon = 1e-15);
        assert_relative_eq!(end.theta, -std::f64::consts::FRAC_PI_2, epsilon = 1e-15);
        assert_relative_eq!(start.dv, 2.0, epsilon = 1e-15);
        assert_relative_eq!(end.dv, -2.0, epsilon = 1e-15);
        // ω → (a × b) / (2|a|²) = (0·0 − 2·1) / 8.
        assert_relative_eq!(start.omega, -0.25, epsilon = 1e-15);
        // Matches the direct formula a short time after the rest point.
        let tau = 1e-5;
        let near = kinematics(
            tau,
            &derivs(a * tau + b * (tau * tau / 2.0), a + b * tau, b),
            Side::After,
        );
        assert_relative_eq!(near.omega, start.omega, epsilon = 1e-4);
        assert_relative_eq!(near.domega, start.domega, epsilon = 1e-4);
        assert_relative_eq!(near.theta, start.theta, epsilon = 1e-4);
    }

    #[test]
    fn standing_still_is_finite() {
        let s = kinematics(
            0.0,
            &derivs(Vec2::zeros(), Vec2::zeros(), Vec2::zeros()),
            Side::After,
        );
        assert!(s.theta.is_finite() && s.omega.is_finite() && s.dv.is_finite());
    }

    /// Found by the `trajectory_request` fuzz target: a `Reference` circle of radius
    /// 2.66e-108 m gave ω̇ = NaN (|ṗ|⁴ underflowed to 0). Far from metre scale the
    /// sample is the metre-scale one with v and v̇ scaled.
    #[test]
    fn tiny_and_huge_curves_have_finite_scale_free_kinematics() {
        let (w, phi, dw): (Real, Real, Real) = (0.024, 0.7, 0.3);
        // A spiral-ish curve at rest nowhere: d1, d2, d3 of a circle plus a tangential push.
        let unit = derivs(
            Vec2::new(-w * phi.sin(), w * phi.cos()),
            Vec2::new(
                -w * w * phi.cos() - dw * phi.sin(),
                -w * w * phi.sin() + dw * phi.cos(),
            ),
            Vec2::new(w * w * w * phi.sin(), -w * w * w * phi.cos()),
        );
        let reference = kinematics(1.0, &unit, Side::After);
        assert!(reference.domega.abs() > 1e-3, "{reference:?}");
        for k in [2.66e-108, 1e-200, 1e-300, 1e120, 1e250] {
            let d = Derivatives {
                position: Point2::origin(),
                d1: unit.d1 * k,
                d2: unit.d2 * k,
                d3: unit.d3 * k,
                d4: Vec2::zeros(),
            };
            let s = kinematics(1.0, &d, Side::After);
            for v in [s.theta, s.v, s.omega, s.dv, s.domega] {
                assert!(v.is_finite(), "scale {k}: {s:?}");
            }
            assert_relative_eq!(s.theta, reference.theta, max_relative = 1e-12);
            assert_relative_eq!(s.omega, reference.omega, max_relative = 1e-12);
            assert_relative_eq!(s.domega, reference.domega, max_relative = 1e-12);
            assert_relative_eq!(s.v, reference.v * k, max_relative = 1e-12);
            assert_relative_eq!(s.dv, reference.dv * k, max_relative = 1e-12);
            assert_eq!(s.dx, d.d1.x);
        }
        // Inside the range the direct formulas are used, unchanged.
        let s = kinematics(1.0, &unit, Side::After);
        assert_eq!(s, reference);
    }
}
