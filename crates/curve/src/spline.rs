//! Cubic interpolating splines, one per coordinate, parametrised by time: the navigator of
//! thesis section 2.7 (annex C (C.7)-(C.8), code E.3).
//!
//! Natural (annex C), not-a-knot (MATLAB's `spline`, what the thesis ran) or clamped ends
//! ([`EndCondition`]); the knot slopes solve a strictly diagonally dominant tridiagonal system
//! by the Thomas algorithm, O(n). The rows, the end conditions and the few-knot cases:
//! docs/curve.md, "Splines".

use crate::error::CurveError;
use crate::piecewise::{PiecewiseCubic, Segment};
use rumbo_math::{Point2, Real, Vec2};

/// How the spline ends. The same kind applies at both ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EndCondition {
    /// p̈ = 0 at both ends (annex C).
    Natural,
    /// Third derivative continuous at the second and the penultimate knot (MATLAB `spline`).
    NotAKnot,
    /// Given velocities (m/s) at the first and the last knot.
    Clamped {
        /// Velocity at the first knot (m/s).
        start: Vec2,
        /// Velocity at the last knot (m/s).
        end: Vec2,
    },
}

impl EndCondition {
    /// Clamped with zero velocity at both ends: the robot starts and ends at rest.
    pub fn at_rest() -> Self {
        EndCondition::Clamped {
            start: Vec2::zeros(),
            end: Vec2::zeros(),
        }
    }

    /// The condition on one coordinate (0 = x, 1 = y).
    fn component(&self, axis: usize) -> ScalarEnd {
        match *self {
            EndCondition::Natural => ScalarEnd::Natural,
            EndCondition::NotAKnot => ScalarEnd::NotAKnot,
            EndCondition::Clamped { start, end } => ScalarEnd::Clamped {
                start: start[axis],
                end: end[axis],
            },
        }
    }
}

/// The end condition of a scalar spline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScalarEnd {
    /// Second derivative zero at both ends.
    Natural,
    /// Third derivative continuous at the second and the penultimate knot.
    NotAKnot,
    /// Given first derivatives at the first and the last knot.
    Clamped {
        /// First derivative at the first knot.
        start: Real,
        /// First derivative at the last knot.
        end: Real,
    },
}

/// Checks knot times: at least two, finite, strictly increasing (the error names the index).
pub fn validate_times(times: &[Real]) -> Result<(), CurveError> {
    if times.len() < 2 {
        return Err(CurveError::TooFewPoints {
            field: "times",
            min: 2,
            got: times.len(),
        });
    }
    for (index, &value) in times.iter().enumerate() {
        if !value.is_finite() {
            return Err(CurveError::NonFinite {
                field: "times",
                index,
                component: "",
                value,
            });
        }
        if index > 0 && value <= times[index - 1] {
            return Err(CurveError::NonIncreasingTime {
                field: "times",
                index,
                value,
                previous: times[index - 1],
            });
        }
    }
    Ok(())
}

/// The planar spline through `points[i]` at `times[i]`, as a [`PiecewiseCubic`] with one
/// segment per knot interval. O(n).
///
/// Errors: fewer than 2 points, length mismatch, non-finite input (named by index and
/// component), times not strictly increasing, non-finite clamped velocities.
pub fn fit(
    times: &[Real],
    points: &[Point2],
    end: &EndCondition,
) -> Result<PiecewiseCubic, CurveError> {
    validate_times(times)?;
    if points.len() != times.len() {
        return Err(CurveError::LengthMismatch {
            field: "waypoints",
            expected: times.len(),
            got: points.len(),
        });
    }
    for (index, p) in points.iter().enumerate() {
        for (component, value) in [("x", p.x), ("y", p.y)] {
            if !value.is_finite() {
                return Err(CurveError::NonFinite {
                    field: "waypoints",
                    index,
                    component,
                    value,
                });
            }
        }
    }
    if let EndCondition::Clamped { start, end } = end {
        for (field, v) in [("start_velocity", start), ("end_velocity", end)] {
            for (component, value) in [("x", v.x), ("y", v.y)] {
                if !value.is_finite() {
                    return Err(CurveError::NonFinite {
                        field,
                        index: 0,
                        component,
                        value,
                    });
                }
            }
        }
    }
    let xs: Vec<Real> = points.iter().map(|p| p.x).collect();
    let ys: Vec<Real> = points.iter().map(|p| p.y).collect();
    let cx = coefficients(times, &xs, end.component(0));
    let cy = coefficients(times, &ys, end.component(1));
    let segments = times
        .windows(2)
        .zip(cx.into_iter().zip(cy))
        .map(|(t, (cx, cy))| Segment {
            t0: t[0],
            t1: t[1],
            cx,
            cy,
        })
        .collect();
    PiecewiseCubic::new(segments)
}

/// The scalar spline through `(times[i], values[i])`: per interval the coefficients of
/// `c0 + c1 τ + c2 τ² + c3 τ³`, τ = t − t_i. O(n).
pub fn fit_scalar(
    times: &[Real],
    values: &[Real],
    end: ScalarEnd,
) -> Result<Vec<[Real; 4]>, CurveError> {
    validate_times(times)?;
    if values.len() != times.len() {
        return Err(CurveError::LengthMismatch {
            field: "values",
            expected: times.len(),
            got: values.len(),
        });
    }
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(CurveError::NonFinite {
            field: "values",
            index,
            component: "",
            value,
        });
    }
    Ok(coefficients(times, values, end))
}

/// Hermite coefficients from the slopes (inputs already validated).
fn coefficients(t: &[Real], y: &[Real], end: ScalarEnd) -> Vec<[Real; 4]> {
    let m = slopes(t, y, end);
    (0..t.len() - 1)
        .map(|i| {
            let h = t[i + 1] - t[i];
            let d = (y[i + 1] - y[i]) / h;
            [
                y[i],
                m[i],
                (3.0 * d - 2.0 * m[i] - m[i + 1]) / h,
                (m[i] + m[i + 1] - 2.0 * d) / (h * h),
            ]
        })
        .collect()
}

/// The knot slopes `m_i` of the spline.
fn slopes(t: &[Real], y: &[Real], end: ScalarEnd) -> Vec<Real> {
    let n = t.len();
    let h: Vec<Real> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let d: Vec<Real> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    if n == 2 {
        return match end {
            ScalarEnd::Clamped { start, end } => vec![start, end],
            ScalarEnd::Natural | ScalarEnd::NotAKnot => vec![d[0], d[0]],
        };
    }
    if n == 3 && end == ScalarEnd::NotAKnot {
        // The parabola y0 + δ0 τ + c τ (τ − h0), c = (δ1 − δ0)/(h0 + h1).
        let c = (d[1] - d[0]) / (h[0] + h[1]);
        return vec![
            d[0] - c * h[0],
            d[0] + c * h[0],
            d[0] + c * (h[0] + 2.0 * h[1]),
        ];
    }
    // Interior rows i = 1..n−1 of the full system.
    let mut sub = vec![0.0; n];
    let mut diag = vec![0.0; n];
    let mut sup = vec![0.0; n];
    let mut rhs = vec![0.0; n];
    for i in 1..n - 1 {
        sub[i] = h[i];
        diag[i] = 2.0 * (h[i - 1] + h[i]);
        sup[i] = h[i - 1];
        rhs[i] = 3.0 * (h[i] * d[i - 1] + h[i - 1] * d[i]);
    }
    match end {
        ScalarEnd::Natural => {
            diag[0] = 2.0;
            sup[0] = 1.0;
            rhs[0] = 3.0 * d[0];
            sub[n - 1] = 1.0;
            diag[n - 1] = 2.0;
            rhs[n - 1] = 3.0 * d[n - 2];
            thomas(&sub, &mut diag, &sup, &mut rhs);
            rhs
        }
        ScalarEnd::Clamped { start, end } => {
            diag[0] = 1.0;
            rhs[0] = start;
            diag[n - 1] = 1.0;
            rhs[n - 1] = end;
            thomas(&sub, &mut diag, &sup, &mut rhs);
            rhs
        }
        ScalarEnd::NotAKnot => {
            // n ≥ 4. SciPy's first row h1 m0 + d0 m1 = r0 subtracted from interior row 1
            // leaves d0 m1 + h0 m2 = r1 − r0; likewise at the end. Solve for m1..m_{n−2}.
            let d0 = h[0] + h[1];
            let r0 = ((h[0] + 2.0 * d0) * h[1] * d[0] + h[0] * h[0] * d[1]) / d0;
            let de = h[n - 3] + h[n - 2];
            let re =
                (h[n - 2] * h[n - 2] * d[n - 3] + (2.0 * de + h[n - 2]) * h[n - 3] * d[n - 2]) / de;
            diag[1] = d0;
            sub[1] = 0.0;
            rhs[1] -= r0;
            diag[n - 2] = de;
            sup[n - 2] = 0.0;
            rhs[n - 2] -= re;
            let mut inner_diag = diag[1..n - 1].to_vec();
            let mut inner_rhs = rhs[1..n - 1].to_vec();
            thomas(
                &sub[1..n - 1],
                &mut inner_diag,
                &sup[1..n - 1],
                &mut inner_rhs,
            );
            let mut m = Vec::with_capacity(n);
            m.push((r0 - d0 * inner_rhs[0]) / h[1]);
            m.extend_from_slice(&inner_rhs);
            m.push((re - de * inner_rhs[n - 3]) / h[n - 3]);
            m
        }
    }
}

/// Solves the tridiagonal system (sub-, main and super-diagonal, right-hand side) in place;
/// the solution is left in `rhs`. `sub[0]` and `sup[n−1]` are ignored. O(n), no pivoting:
/// the caller guarantees strict diagonal dominance.
fn thomas(sub: &[Real], diag: &mut [Real], sup: &[Real], rhs: &mut [Real]) {
    let n = diag.len();
    for i in 1..n {
        let w = sub[i] / diag[i - 1];
        diag[i] -= w * sup[i - 1];
        rhs[i] -= w * rhs[i - 1];
    }
    rhs[n - 1] /= diag[n - 1];
    for i in (0..n - 1).rev() {
        rhs[i] = (rhs[i] - sup[i] * rhs[i + 1]) / diag[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poly;
    use approx::assert_relative_eq;

    fn second_derivative(c: &[Real; 4], tau: Real) -> Real {
        2.0 * c[2] + 6.0 * c[3] * tau
    }

    #[test]
    fn natural_ends_have_zero_curvature() {
        let t = [0.0, 1.0, 2.5, 3.0, 4.2];
        let y = [1.0, -2.0, 0.5, 3.0, 1.0];
        let c = fit_scalar(&t, &y, ScalarEnd::Natural).unwrap();
        assert_relative_eq!(second_derivative(&c[0], 0.0), 0.0, epsilon = 1e-12);
        assert_relative_eq!(second_derivative(&c[3], 1.2), 0.0, epsilon = 1e-12);
    }

    #[test]
    fn not_a_knot_through_four_points_is_one_cubic() {
        let t = [0.0, 0.7, 1.1, 2.0];
        let cubic = |x: Real| 1.0 - 2.0 * x + 0.5 * x * x + 0.8 * x * x * x;
        let y: Vec<Real> = t.iter().map(|&x| cubic(x)).collect();
        let c = fit_scalar(&t, &y, ScalarEnd::NotAKnot).unwrap();
        for (i, ci) in c.iter().enumerate() {
            for k in 0..=10 {
                let x = t[i] + (t[i + 1] - t[i]) * k as Real / 10.0;
                assert_relative_eq!(poly::eval(ci, x - t[i]), cubic(x), epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn few_knots_match_matlab() {
        // Two points: the straight line; three points not-a-knot: the parabola.
        let c = fit_scalar(&[0.0, 2.0], &[1.0, 5.0], ScalarEnd::NotAKnot).unwrap();
        assert_relative_eq!(c[0][1], 2.0, epsilon = 1e-15);
        assert_relative_eq!(c[0][2], 0.0, epsilon = 1e-15);
        let t = [0.0, 1.0, 3.0];
        let y: Vec<Real> = t.iter().map(|&x| 2.0 - x + 0.25 * x * x).collect();
        let c = fit_scalar(&t, &y, ScalarEnd::NotAKnot).unwrap();
        for ci in &c {
            assert_relative_eq!(ci[2], 0.25, epsilon = 1e-14);
            assert_relative_eq!(ci[3], 0.0, epsilon = 1e-14);
        }
        let c = fit_scalar(
            &[0.0, 1.0],
            &[0.0, 1.0],
            ScalarEnd::Clamped {
                start: 0.0,
                end: 0.0,
            },
        )
        .unwrap();
        assert_relative_eq!(c[0][2], 3.0, epsilon = 1e-15);
        assert_relative_eq!(c[0][3], -2.0, epsilon = 1e-15);
    }

    #[test]
    fn bad_times_name_the_index() {
        let err = fit_scalar(&[0.0, 1.0, 1.0], &[0.0, 1.0, 2.0], ScalarEnd::Natural).unwrap_err();
        assert!(matches!(
            err,
            CurveError::NonIncreasingTime { index: 2, .. }
        ));
        let err = fit(
            &[0.0, 1.0],
            &[Point2::new(0.0, 0.0), Point2::new(Real::NAN, 1.0)],
            &EndCondition::Natural,
        )
        .unwrap_err();
        assert!(matches!(
            err,
            CurveError::NonFinite {
                field: "waypoints",
                index: 1,
                component: "x",
                ..
            }
        ));
    }
}
