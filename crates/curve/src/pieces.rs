//! The exact form of a trajectory timed along its path (`Trajectory.pieces`): motion pieces
//! whose coordinates are polynomials of degree ≤ 6 in time (a cubic path composed with a
//! quadratic time law, [`mod@crate::optimal`]), and in-place turns whose heading is a
//! polynomial in time while the position stands still. docs/curve.md, "Pieces".

use crate::curve::Curve;
use crate::error::CurveError;
use crate::sample::{Derivatives, Sample, Side, kinematics};
use rumbo_math::{Point2, Real, Vec2, wrap_angle};

/// Coefficients per polynomial: degree ≤ 6.
pub const COEFFICIENTS: usize = 7;

/// A polynomial in `τ = t − t0`, ascending powers, zero-padded.
pub type Poly = [Real; COEFFICIENTS];

/// What a piece does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// The robot moves along `x(τ) = Σ cx[k] τ^k`, `y(τ) = Σ cy[k] τ^k` (m); its heading is
    /// the direction of motion.
    Move {
        /// Coefficients of x (m, m/s, …).
        cx: Poly,
        /// Coefficients of y (m, m/s, …).
        cy: Poly,
    },
    /// The robot turns in place at `at`: v = 0, heading `θ(τ) = Σ heading[k] τ^k` (rad).
    Turn {
        /// Where it stands (m).
        at: Point2,
        /// Coefficients of θ (rad, rad/s, rad/s², …).
        heading: Poly,
    },
}

/// One piece on `[t0, t1]` (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// Start (s).
    pub t0: Real,
    /// End (s), after `t0`.
    pub t1: Real,
    /// What the robot does on it.
    pub motion: Motion,
}

/// `[f, f′, f″, f‴, f⁗]` of a polynomial at `tau`. O(COEFFICIENTS²), no allocation.
pub fn derivatives_at(c: &Poly, tau: Real) -> [Real; 5] {
    let mut out = [0.0; 5];
    for (d, o) in out.iter_mut().enumerate() {
        // Horner on the d-th derivative: Σ_k c[k] k!/(k−d)! τ^(k−d).
        let mut acc = 0.0;
        for k in (d..COEFFICIENTS).rev() {
            let falling: Real = ((k - d + 1)..=k).map(|j| j as Real).product();
            acc = acc * tau + c[k] * falling;
        }
        *o = acc;
    }
    out
}

impl Piece {
    /// `t1 − t0` (s).
    pub fn duration(&self) -> Real {
        self.t1 - self.t0
    }

    /// The piece moved `dt` later in time.
    pub fn shifted(self, dt: Real) -> Self {
        Self {
            t0: self.t0 + dt,
            t1: self.t1 + dt,
            ..self
        }
    }

    /// The sample at `t` (not clamped to the piece); `side` decides rest-point limits.
    pub fn sample(&self, t: Real, side: Side) -> Sample {
        let tau = t - self.t0;
        match &self.motion {
            Motion::Move { cx, cy } => {
                let (x, y) = (derivatives_at(cx, tau), derivatives_at(cy, tau));
                let d = Derivatives {
                    position: Point2::new(x[0], y[0]),
                    d1: Vec2::new(x[1], y[1]),
                    d2: Vec2::new(x[2], y[2]),
                    d3: Vec2::new(x[3], y[3]),
                    d4: Vec2::new(x[4], y[4]),
                };
                kinematics(t, &d, side)
            }
            Motion::Turn { at, heading } => {
                let h = derivatives_at(heading, tau);
                Sample {
                    t,
                    x: at.x,
                    y: at.y,
                    theta: wrap_angle(h[0]),
                    omega: h[1],
                    domega: h[2],
                    ..Sample::default()
                }
            }
        }
    }
}

/// Relative tolerance on the joints `pieces[i].t0 == pieces[i − 1].t1`.
const JOINT_SLACK: Real = 1e-9;

/// A time-contiguous sequence of pieces.
#[derive(Debug, Clone, PartialEq)]
pub struct Pieces {
    pieces: Vec<Piece>,
}

impl Pieces {
    /// Validates and wraps pieces: at least one, finite, each with `t1 > t0`, each starting
    /// where the previous one ends (to 1e-9 relative; the joint is then snapped exactly).
    pub fn new(mut pieces: Vec<Piece>) -> Result<Self, CurveError> {
        if pieces.is_empty() {
            return Err(CurveError::TooFewPoints {
                field: "pieces",
                min: 1,
                got: 0,
            });
        }
        for index in 0..pieces.len() {
            let p = pieces[index];
            let mut numbers: Vec<(&'static str, Real)> = vec![("t0", p.t0), ("t1", p.t1)];
            match &p.motion {
                Motion::Move { cx, cy } => {
                    numbers.extend(cx.iter().map(|&c| ("cx", c)));
                    numbers.extend(cy.iter().map(|&c| ("cy", c)));
                }
                Motion::Turn { at, heading } => {
                    numbers.extend([("cx", at.x), ("cy", at.y)]);
                    numbers.extend(heading.iter().map(|&c| ("ctheta", c)));
                }
            }
            if let Some(&(component, value)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
                return Err(CurveError::NonFinite {
                    field: "pieces",
                    index,
                    component,
                    value,
                });
            }
            if p.t1 <= p.t0 {
                return Err(CurveError::NonIncreasingTime {
                    field: "pieces",
                    index,
                    value: p.t1,
                    previous: p.t0,
                });
            }
            if index > 0 {
                let previous_t1 = pieces[index - 1].t1;
                let scale = previous_t1.abs().max(p.duration()).max(1.0);
                if (p.t0 - previous_t1).abs() > JOINT_SLACK * scale {
                    return Err(CurveError::Discontinuous {
                        index,
                        t0: p.t0,
                        previous_t1,
                    });
                }
                pieces[index].t0 = previous_t1;
            }
        }
        Ok(Self { pieces })
    }

    /// The pieces, in time order.
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// Start time (s).
    pub fn t_start(&self) -> Real {
        self.pieces[0].t0
    }

    /// End time (s).
    pub fn t_end(&self) -> Real {
        self.pieces[self.pieces.len() - 1].t1
    }

    /// The index of the piece that holds `t` (clamped); at a joint the later piece.
    pub fn piece_index(&self, t: Real) -> usize {
        self.pieces
            .partition_point(|p| p.t1 <= t)
            .min(self.pieces.len() - 1)
    }

    fn index_hinted(&self, t: Real, hint: usize) -> usize {
        let last = self.pieces.len() - 1;
        let holds = |i: usize| {
            let p = &self.pieces[i];
            (t >= p.t0 || i == 0) && (t < p.t1 || i == last)
        };
        if hint <= last && holds(hint) {
            hint
        } else if hint < last && holds(hint + 1) {
            hint + 1
        } else {
            self.piece_index(t)
        }
    }

    fn eval_in(&self, t: Real, index: usize) -> Sample {
        let t = t.clamp(self.t_start(), self.t_end());
        let side = if t >= self.t_end() {
            Side::Before
        } else {
            Side::After
        };
        self.pieces[index].sample(t, side)
    }
}

impl Curve for Pieces {
    fn t_range(&self) -> (Real, Real) {
        (self.t_start(), self.t_end())
    }

    /// Analytic evaluation in O(log n); clamps `t` to `[t_start, t_end]`.
    fn eval(&self, t: Real) -> Sample {
        self.eval_in(t, self.piece_index(t))
    }

    fn eval_hinted(&self, t: Real, hint: &mut usize) -> Sample {
        *hint = self.index_hinted(t, *hint);
        self.eval_in(t, *hint)
    }
}

/// Bounds of an in-place turn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnLimits {
    /// Largest |ω| (rad/s), > 0.
    pub omega_max: Real,
    /// Largest |ω̇| (rad/s²), > 0.
    pub alpha_max: Real,
}

/// The fastest in-place turn at `at` from heading `from` to `to` (rad; the shorter way
/// round, |Δθ| ≤ π) starting at `t0`, at rest at both ends: ω ramps at `alpha_max`, cruises
/// at `omega_max` if it gets there, and ramps down (a trapezoid, or a triangle for a short
/// turn). Empty when the headings agree to 1e-12 rad. O(1).
pub fn turn_in_place(t0: Real, at: Point2, from: Real, to: Real, limits: TurnLimits) -> Vec<Piece> {
    let delta = wrap_angle(to - from);
    let (w, a) = (limits.omega_max, limits.alpha_max);
    if delta.abs() < 1e-12 {
        return Vec::new();
    }
    let s = delta.signum();
    let turn = |t0: Real, t1: Real, heading: [Real; 3]| Piece {
        t0,
        t1,
        motion: Motion::Turn {
            at,
            heading: [heading[0], heading[1], heading[2], 0.0, 0.0, 0.0, 0.0],
        },
    };
    let (ramp, cruise, peak) = if delta.abs() <= w * w / a {
        let ramp = (delta.abs() / a).sqrt();
        (ramp, 0.0, a * ramp)
    } else {
        (w / a, (delta.abs() - w * w / a) / w, w)
    };
    let mut out = Vec::with_capacity(3);
    let t1 = t0 + ramp;
    out.push(turn(t0, t1, [from, 0.0, 0.5 * s * a]));
    let mut theta = from + 0.5 * s * a * ramp * ramp;
    let mut t = t1;
    if cruise > 0.0 {
        out.push(turn(t, t + cruise, [theta, s * peak, 0.0]));
        theta += s * peak * cruise;
        t += cruise;
    }
    out.push(turn(t, t + ramp, [theta, s * peak, -0.5 * s * a]));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn derivatives_of_a_sextic() {
        let c = [1.0, -2.0, 0.5, 3.0, -1.0, 0.25, 0.125];
        let at = derivatives_at(&c, 0.7);
        let f = |t: Real| c.iter().rev().fold(0.0, |a, &k| a * t + k);
        assert_relative_eq!(at[0], f(0.7), epsilon = 1e-14);
        let h = 1e-5;
        assert_relative_eq!(at[1], (f(0.7 + h) - f(0.7 - h)) / (2.0 * h), epsilon = 1e-8);
        assert_relative_eq!(
            at[2],
            (f(0.7 + h) - 2.0 * f(0.7) + f(0.7 - h)) / (h * h),
            epsilon = 1e-4
        );
        // f⁗ = 24 c4 + 120 c5 τ + 360 c6 τ².
        assert_relative_eq!(
            at[4],
            -24.0 + 120.0 * 0.25 * 0.7 + 360.0 * 0.125 * 0.49,
            epsilon = 1e-12
        );
    }

    #[test]
    fn turns_are_trapezoids_within_their_limits() {
        let limits = TurnLimits {
            omega_max: 0.87,
            alpha_max: 2.0,
        };
        for (from, to) in [(0.0, 2.5), (0.3, -1.2), (3.0, -3.0), (0.0, 0.1)] {
            let pieces =
                Pieces::new(turn_in_place(1.0, Point2::new(0.5, -0.5), from, to, limits)).unwrap();
            let (t0, t1) = pieces.t_range();
            assert_relative_eq!(t0, 1.0);
            let start = pieces.eval(t0);
            let end = pieces.eval(t1);
            assert_relative_eq!(start.omega, 0.0);
            assert_relative_eq!(end.omega, 0.0, epsilon = 1e-12);
            assert_relative_eq!(wrap_angle(end.theta - to), 0.0, epsilon = 1e-12);
            assert_relative_eq!(wrap_angle(start.theta - from), 0.0, epsilon = 1e-15);
            let samples = pieces.sample(0.001, 100_000).unwrap();
            for s in &samples {
                assert!(s.omega.abs() <= 0.87 + 1e-12 && s.domega.abs() <= 2.0 + 1e-12);
                assert_eq!((s.v, s.x, s.y), (0.0, 0.5, -0.5));
            }
            // The unwrapped heading sweeps exactly Δθ, monotonically.
            let swept = samples.last().unwrap().theta - samples[0].theta;
            assert_relative_eq!(swept, wrap_angle(to - from), epsilon = 1e-9);
        }
        assert!(turn_in_place(0.0, Point2::new(0.0, 0.0), 1.0, 1.0, limits).is_empty());
    }
}
