//! Analytic reference curves with exact derivatives, for the tracking experiments.
//!
//! * [`Epicycle`], the thesis's test curve (4.1)-(4.2):
//!   `x = A1 cos(ω1 t + φ1) + A2 cos(ω2 t + φ2) + cx`,
//!   `y = A1 sin(ω1 t + φ1) + A2 sin(ω2 t + φ2) + cy` (the thesis has ω1 < ω2 and the
//!   centre at the origin; neither is required here);
//! * [`Circle`]: one such term; [`Line`]: constant speed along a heading.
//!
//! Each k-th derivative is exact: the k-th derivative of `A e^{i(ωt+φ)}` is
//! `A ωᵏ e^{i(ωt+φ+kπ/2)}`. All are defined on `[0, duration]` and clamp outside it, and give
//! [`Sample`]s through the same (2.19)-(2.20) as the spline ([`kinematics`]), so ω, v̇ and ω̇
//! are exact too. Where an epicycle stops (A1 ω1 = A2 ω2, a cusp) the rest-point limits apply
//! at the cusp itself; within about 1e-4 s of it the direct formulas lose digits (the
//! velocity is a difference of two nearly opposite phasors), down to ε/τ³ for ω̇. The
//! thesis's curves (A1 ω1 ≠ A2 ω2) never stop.

use crate::curve::Curve;
use crate::error::CurveError;
use crate::sample::{Derivatives, Sample, Side, kinematics};
use crate::timing::MAX_DURATION;
use rumbo_math::check::{self, finite, positive_at_most};
use rumbo_math::{Point2, Real, Vec2};
use std::f64::consts::FRAC_PI_2;

/// A point with finite coordinates; the error names the component.
fn finite_point(field: &'static str, p: Point2) -> Result<Point2, CurveError> {
    for (component, value) in [("x", p.x), ("y", p.y)] {
        check::finite(field, value).map_err(|e| CurveError::NonFinite {
            field,
            index: 0,
            component,
            value: e.value,
        })?;
    }
    Ok(p)
}

/// The derivatives 0..=4 of the phasor `A e^{i(ωt+φ)}` at t.
fn phasor(amplitude: Real, w: Real, phase: Real, t: Real) -> [Vec2; 5] {
    let angle = w * t + phase;
    let mut out = [Vec2::zeros(); 5];
    let mut scale = amplitude;
    for (k, d) in out.iter_mut().enumerate() {
        let a = angle + k as Real * FRAC_PI_2;
        *d = Vec2::new(scale * a.cos(), scale * a.sin());
        scale *= w;
    }
    out
}

fn side(t: Real, duration: Real) -> Side {
    if t >= duration {
        Side::Before
    } else {
        Side::After
    }
}

/// The thesis's epicycle (4.1)-(4.2) about `center`, on `[0, duration]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Epicycle {
    /// Radius of the first rotating term (m).
    pub a1: Real,
    /// Radius of the second rotating term (m).
    pub a2: Real,
    /// Angular rate of the first term (rad/s).
    pub w1: Real,
    /// Angular rate of the second term (rad/s).
    pub w2: Real,
    /// Phase of the first term at t = 0 (rad).
    pub phi1: Real,
    /// Phase of the second term at t = 0 (rad).
    pub phi2: Real,
    /// Centre the epicycle turns about (m).
    pub center: Point2,
    /// Length of the run (s).
    pub duration: Real,
}

impl Epicycle {
    /// Checks every number is finite and the duration positive.
    pub fn validated(self) -> Result<Self, CurveError> {
        for (field, v) in [
            ("epicycle.a1", self.a1),
            ("epicycle.a2", self.a2),
            ("epicycle.w1", self.w1),
            ("epicycle.w2", self.w2),
            ("epicycle.phi1", self.phi1),
            ("epicycle.phi2", self.phi2),
        ] {
            finite(field, v)?;
        }
        finite_point("epicycle.center", self.center)?;
        positive_at_most("duration", self.duration, MAX_DURATION, "s")?;
        Ok(self)
    }
}

impl Curve for Epicycle {
    fn t_range(&self) -> (Real, Real) {
        (0.0, self.duration)
    }

    fn eval(&self, t: Real) -> Sample {
        let t = t.clamp(0.0, self.duration);
        let p = phasor(self.a1, self.w1, self.phi1, t);
        let q = phasor(self.a2, self.w2, self.phi2, t);
        let d = Derivatives {
            position: self.center + p[0] + q[0],
            d1: p[1] + q[1],
            d2: p[2] + q[2],
            d3: p[3] + q[3],
            d4: p[4] + q[4],
        };
        kinematics(t, &d, side(t, self.duration))
    }
}

/// A circle: `center + radius·(cos(ωt + φ), sin(ωt + φ))`; ω < 0 runs clockwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre (m).
    pub center: Point2,
    /// Radius (m).
    pub radius: Real,
    /// Angular speed ω (rad/s); negative runs clockwise.
    pub angular_speed: Real,
    /// Phase φ at t = 0 (rad).
    pub phase: Real,
    /// Length of the run (s).
    pub duration: Real,
}

impl Circle {
    /// Checks finiteness, radius > 0, angular speed ≠ 0, duration > 0.
    pub fn validated(self) -> Result<Self, CurveError> {
        finite_point("circle.center", self.center)?;
        positive_at_most("circle.radius", self.radius, 1e9, "m")?;
        finite("circle.phase", self.phase)?;
        positive_at_most(
            "circle.angular_rate",
            self.angular_speed.abs(),
            1e9,
            "rad/s",
        )
        .map_err(|_| CurveError::OutOfRange {
            field: "circle.angular_rate",
            value: self.angular_speed,
            expected: "finite and non-zero",
        })?;
        positive_at_most("duration", self.duration, MAX_DURATION, "s")?;
        Ok(self)
    }
}

impl Curve for Circle {
    fn t_range(&self) -> (Real, Real) {
        (0.0, self.duration)
    }

    fn eval(&self, t: Real) -> Sample {
        let t = t.clamp(0.0, self.duration);
        let p = phasor(self.radius, self.angular_speed, self.phase, t);
        let d = Derivatives {
            position: self.center + p[0],
            d1: p[1],
            d2: p[2],
            d3: p[3],
            d4: p[4],
        };
        kinematics(t, &d, side(t, self.duration))
    }
}

/// A straight line from `start` along `heading` (rad) at constant `speed` (m/s, > 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Position at t = 0 (m).
    pub start: Point2,
    /// Direction of travel (rad, counter-clockwise from x).
    pub heading: Real,
    /// Constant speed (m/s, > 0).
    pub speed: Real,
    /// Length of the run (s).
    pub duration: Real,
}

impl Line {
    /// Checks finiteness, speed > 0, duration > 0.
    pub fn validated(self) -> Result<Self, CurveError> {
        finite_point("line.start", self.start)?;
        finite("line.heading", self.heading)?;
        positive_at_most("line.speed", self.speed, 1e9, "m/s")?;
        positive_at_most("duration", self.duration, MAX_DURATION, "s")?;
        Ok(self)
    }
}

impl Curve for Line {
    fn t_range(&self) -> (Real, Real) {
        (0.0, self.duration)
    }

    fn eval(&self, t: Real) -> Sample {
        let t = t.clamp(0.0, self.duration);
        let u = Vec2::new(self.heading.cos(), self.heading.sin());
        let d = Derivatives {
            position: self.start + u * (self.speed * t),
            d1: u * self.speed,
            d2: Vec2::zeros(),
            d3: Vec2::zeros(),
            d4: Vec2::zeros(),
        };
        kinematics(t, &d, side(t, self.duration))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn thesis_epicycle() -> Epicycle {
        Epicycle {
            a1: 1.0,
            a2: 0.25,
            w1: 0.2,
            w2: 1.0,
            phi1: 0.0,
            phi2: 0.5,
            center: Point2::new(0.5, -0.5),
            duration: 60.0,
        }
        .validated()
        .unwrap()
    }

    /// Central differences of the samples agree with the exact derivatives.
    fn check_derivatives(c: &dyn Curve) {
        let h = 1e-5;
        let (a, b) = c.t_range();
        for i in 1..50 {
            let t = a + (b - a) * i as Real / 50.0;
            let (m, s, p) = (c.eval(t - h), c.eval(t), c.eval(t + h));
            let d = |f: fn(&Sample) -> Real| (f(&p) - f(&m)) / (2.0 * h);
            assert_relative_eq!(d(|s| s.x), s.dx, epsilon = 1e-7);
            assert_relative_eq!(d(|s| s.y), s.dy, epsilon = 1e-7);
            assert_relative_eq!(d(|s| s.dy), s.ddy, epsilon = 1e-7);
            assert_relative_eq!(d(|s| s.dx), s.ddx, epsilon = 1e-7);
            assert_relative_eq!(d(|s| s.v), s.dv, epsilon = 1e-6);
            assert_relative_eq!(d(|s| s.omega), s.domega, epsilon = 1e-6);
            let dtheta = rumbo_math::wrap_angle(p.theta - m.theta) / (2.0 * h);
            assert_relative_eq!(dtheta, s.omega, epsilon = 1e-6);
        }
    }

    #[test]
    fn reference_curves_have_exact_derivatives() {
        check_derivatives(&thesis_epicycle());
        check_derivatives(
            &Circle {
                center: Point2::new(1.0, 2.0),
                radius: 0.8,
                angular_speed: -0.7,
                phase: 0.1,
                duration: 20.0,
            }
            .validated()
            .unwrap(),
        );
        check_derivatives(
            &Line {
                start: Point2::new(1.0, 2.0),
                heading: 2.5,
                speed: 0.3,
                duration: 10.0,
            }
            .validated()
            .unwrap(),
        );
    }

    #[test]
    fn circle_turn_rate_is_its_angular_speed() {
        let c = Circle {
            center: Point2::origin(),
            radius: 2.0,
            angular_speed: 0.5,
            phase: 0.0,
            duration: 30.0,
        };
        let s = c.eval(3.0);
        assert_relative_eq!(s.v, 1.0, epsilon = 1e-14);
        assert_relative_eq!(s.omega, 0.5, epsilon = 1e-14);
        assert!(Circle { radius: 0.0, ..c }.validated().is_err());
        assert!(
            Circle {
                angular_speed: 0.0,
                ..c
            }
            .validated()
            .is_err()
        );
    }

    #[test]
    fn epicycle_cusp_is_finite() {
        // A1 ω1 = A2 ω2 and the phasors opposed at t = 0: the curve stops there.
        let e = Epicycle {
            a1: 1.0,
            a2: 0.25,
            w1: 0.5,
            w2: 2.0,
            phi1: 0.0,
            phi2: std::f64::consts::PI,
            center: Point2::origin(),
            duration: 10.0,
        };
        let s = e.eval(0.0);
        assert_relative_eq!(s.v, 0.0, epsilon = 1e-15);
        assert!(s.theta.is_finite() && s.omega.is_finite() && s.domega.is_finite());
        // The rest-point limits (which use the exact fourth derivative for ω̇) agree with
        // the direct formulas shortly after the cusp (closer, these lose digits to
        // cancellation, see `sample::kinematics`).
        let near = e.eval(1e-3);
        assert_relative_eq!(near.omega, s.omega, epsilon = 1e-4);
        assert_relative_eq!(near.domega, s.domega, epsilon = 1e-3);
        assert_relative_eq!(near.theta, s.theta + s.omega * 1e-3, epsilon = 1e-5);
        assert_relative_eq!(near.dv, s.dv, epsilon = 1e-3);
    }
}
