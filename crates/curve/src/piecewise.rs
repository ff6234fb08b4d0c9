//! The exact representation clients rely on (`Trajectory.segments`): one cubic per knot
//! interval, `x(t) = Σ cx[k] (t − t0)^k`, `y(t) = Σ cy[k] (t − t0)^k`, and its analytic
//! evaluation by (2.19)-(2.20).

use crate::curve::Curve;
use crate::error::CurveError;
use crate::sample::{Derivatives, Sample, Side, kinematics};
use rumbo_math::{Point2, Real, Vec2};

/// One cubic piece on `[t0, t1]` (s); coefficients in ascending powers of `t − t0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start of the piece (s).
    pub t0: Real,
    /// End of the piece (s).
    pub t1: Real,
    /// Coefficients of x (m, m/s, m/s², m/s³), ascending powers of `t − t0`.
    pub cx: [Real; 4],
    /// Coefficients of y (m, m/s, m/s², m/s³), ascending powers of `t − t0`.
    pub cy: [Real; 4],
}

impl Segment {
    /// `t1 − t0` (s).
    pub fn duration(&self) -> Real {
        self.t1 - self.t0
    }

    /// Position and derivatives at `t` (not clamped to the segment). O(1).
    pub fn derivatives(&self, t: Real) -> Derivatives {
        let tau = t - self.t0;
        let at = |c: &[Real; 4]| {
            [
                c[0] + tau * (c[1] + tau * (c[2] + tau * c[3])),
                c[1] + tau * (2.0 * c[2] + tau * 3.0 * c[3]),
                2.0 * c[2] + 6.0 * c[3] * tau,
                6.0 * c[3],
            ]
        };
        let (x, y) = (at(&self.cx), at(&self.cy));
        Derivatives {
            position: Point2::new(x[0], y[0]),
            d1: Vec2::new(x[1], y[1]),
            d2: Vec2::new(x[2], y[2]),
            d3: Vec2::new(x[3], y[3]),
            d4: Vec2::zeros(),
        }
    }

    /// The position at `t`.
    pub fn position(&self, t: Real) -> Point2 {
        self.derivatives(t).position
    }

    /// The velocity polynomials `(ẋ(τ), ẏ(τ))`, ascending powers of τ = t − t0.
    pub(crate) fn velocity_polys(&self) -> ([Real; 3], [Real; 3]) {
        let d = |c: &[Real; 4]| [c[1], 2.0 * c[2], 3.0 * c[3]];
        (d(&self.cx), d(&self.cy))
    }

    /// `v²(τ) = ẋ² + ẏ²`, a quartic in τ.
    pub(crate) fn speed_squared_poly(&self) -> Vec<Real> {
        let (p, q) = self.velocity_polys();
        crate::poly::add(&crate::poly::mul(&p, &p), &crate::poly::mul(&q, &q), 1.0)
    }

    /// The exact maximum speed on the segment (m/s): the square root of the largest value of
    /// the quartic `v²` at the ends and at the roots of its cubic derivative.
    pub fn peak_speed(&self) -> (Real, Real) {
        let (tau, s) = crate::poly::max_on(&self.speed_squared_poly(), 0.0, self.duration());
        (self.t0 + tau, s.max(0.0).sqrt())
    }
}

/// A time-contiguous sequence of cubic segments: the spline, in the form the trajectory
/// service returns and the controller evaluates.
#[derive(Debug, Clone, PartialEq)]
pub struct PiecewiseCubic {
    segments: Vec<Segment>,
    /// Per segment, the velocity with its rest-point factors divided out (see [`Deflated`]);
    /// `None` for segments that do not start or end at rest.
    deflated: Vec<Option<Deflated>>,
}

/// The velocity of a segment that starts and/or ends at rest (v = 0 up to rounding, as at
/// clamped-at-rest ends), factored as `ẋ = r(τ) P̂(τ)`, `ẏ = r(τ) Q̂(τ)` with `r = τ`,
/// `τ − h` or `τ (τ − h)`. Then `v = |r| √Ŝ`, `ω = Ĉ/Ŝ` with `Ŝ = P̂² + Q̂²`,
/// `Ĉ = P̂ Q̂′ − Q̂ P̂′`: no 0/0 at the rest point and no cancellation near it, so v, θ, ω,
/// v̇ and ω̇ are accurate on the whole segment and equal the limits at the rest point.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Deflated {
    /// `r(τ)`, ascending powers; its sign on the open segment is `sign`.
    pub r: Vec<Real>,
    pub sign: Real,
    pub p: Vec<Real>,
    pub q: Vec<Real>,
}

/// Whether the velocity at `tau` is zero up to the rounding of evaluating it.
fn stopped(p: &[Real; 3], q: &[Real; 3], tau: Real) -> bool {
    let size = |c: &[Real; 3]| c[0].abs() + c[1].abs() * tau + c[2].abs() * tau * tau;
    let v = crate::poly::eval(p, tau).hypot(crate::poly::eval(q, tau));
    v <= 64.0 * Real::EPSILON * (size(p) + size(q))
}

/// `a(τ) / (τ − h)`, the (rounding-level) remainder dropped.
pub(crate) fn divide_by_root(a: &[Real], h: Real) -> Vec<Real> {
    let n = a.len() - 1;
    let mut b = vec![0.0; n];
    b[n - 1] = a[n];
    for k in (1..n).rev() {
        b[k - 1] = a[k] + h * b[k];
    }
    b
}

impl Segment {
    /// The factored velocity if the segment starts or ends at rest.
    pub(crate) fn deflated(&self) -> Option<Deflated> {
        let h = self.duration();
        let (p, q) = self.velocity_polys();
        let (at_start, at_end) = (stopped(&p, &q, 0.0), stopped(&p, &q, h));
        if !(at_start || at_end) {
            return None;
        }
        let (mut p, mut q, mut r, mut sign) = (p.to_vec(), q.to_vec(), vec![1.0], 1.0);
        if at_start {
            p.remove(0);
            q.remove(0);
            r = crate::poly::mul(&r, &[0.0, 1.0]);
        }
        if at_end && p.len() > 1 {
            p = divide_by_root(&p, h);
            q = divide_by_root(&q, h);
            r = crate::poly::mul(&r, &[-h, 1.0]);
            sign = -1.0;
        }
        Some(Deflated { r, sign, p, q })
    }
}

/// Relative tolerance on the joints `segments[i].t0 == segments[i − 1].t1`.
const JOINT_SLACK: Real = 1e-9;

impl PiecewiseCubic {
    /// Validates and wraps segments: at least one, finite, each with `t1 > t0`, each starting
    /// where the previous one ends (to 1e-9 relative; the joint is then snapped exactly).
    pub fn new(mut segments: Vec<Segment>) -> Result<Self, CurveError> {
        if segments.is_empty() {
            return Err(CurveError::TooFewPoints {
                field: "segments",
                min: 1,
                got: 0,
            });
        }
        for index in 0..segments.len() {
            let s = segments[index];
            let numbers = [("t0", s.t0), ("t1", s.t1)]
                .into_iter()
                .chain(s.cx.iter().map(|&c| ("cx", c)))
                .chain(s.cy.iter().map(|&c| ("cy", c)));
            for (component, value) in numbers {
                if !value.is_finite() {
                    return Err(CurveError::NonFinite {
                        field: "segments",
                        index,
                        component,
                        value,
                    });
                }
            }
            if s.t1 <= s.t0 {
                return Err(CurveError::NonIncreasingTime {
                    field: "segments",
                    index,
                    value: s.t1,
                    previous: s.t0,
                });
            }
            if index > 0 {
                let previous_t1 = segments[index - 1].t1;
                let scale = previous_t1.abs().max(s.duration()).max(1.0);
                if (s.t0 - previous_t1).abs() > JOINT_SLACK * scale {
                    return Err(CurveError::Discontinuous {
                        index,
                        t0: s.t0,
                        previous_t1,
                    });
                }
                segments[index].t0 = previous_t1;
            }
        }
        let deflated = segments.iter().map(Segment::deflated).collect();
        Ok(Self { segments, deflated })
    }

    /// The pieces, in time order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The pieces, in time order, by value.
    pub fn into_segments(self) -> Vec<Segment> {
        self.segments
    }

    /// Start time (s).
    pub fn t_start(&self) -> Real {
        self.segments[0].t0
    }

    /// End time (s).
    pub fn t_end(&self) -> Real {
        self.segments[self.segments.len() - 1].t1
    }

    /// The knot times `t_0 < t_1 < … < t_n`.
    pub fn knot_times(&self) -> Vec<Real> {
        std::iter::once(self.t_start())
            .chain(self.segments.iter().map(|s| s.t1))
            .collect()
    }

    /// The index of the segment that holds `t` (clamped): the first whose `t1 > t`, or the
    /// last. Binary search, O(log n). At an interior knot the later segment is chosen.
    pub fn segment_index(&self, t: Real) -> usize {
        self.segments
            .partition_point(|s| s.t1 <= t)
            .min(self.segments.len() - 1)
    }

    /// As [`PiecewiseCubic::segment_index`], trying `hint` and `hint + 1` first: O(1) for
    /// monotone sampling.
    pub fn segment_index_hinted(&self, t: Real, hint: usize) -> usize {
        let last = self.segments.len() - 1;
        let holds = |i: usize| {
            let s = &self.segments[i];
            (t >= s.t0 || i == 0) && (t < s.t1 || i == last)
        };
        if hint <= last && holds(hint) {
            hint
        } else if hint < last && holds(hint + 1) {
            hint + 1
        } else {
            self.segment_index(t)
        }
    }

    /// The factored velocity of segment `index`, if it starts or ends at rest.
    pub(crate) fn deflated(&self, index: usize) -> Option<&Deflated> {
        self.deflated[index].as_ref()
    }

    /// The sample at `t` (clamped) from segment `index`.
    pub(crate) fn eval_in(&self, t: Real, index: usize) -> Sample {
        use crate::poly::{derivative, eval};
        let t = t.clamp(self.t_start(), self.t_end());
        let side = if t >= self.t_end() {
            Side::Before
        } else {
            Side::After
        };
        let seg = &self.segments[index];
        let mut s = kinematics(t, &seg.derivatives(t), side);
        if let Some(d) = &self.deflated[index] {
            let tau = t - seg.t0;
            let (p, q) = (eval(&d.p, tau), eval(&d.q, tau));
            let s_hat = p * p + q * q;
            if s_hat > 0.0 {
                let (dp, dq) = (derivative(&d.p), derivative(&d.q));
                let (p1, q1) = (eval(&dp, tau), eval(&dq, tau));
                let (p2, q2) = (eval(&derivative(&dp), tau), eval(&derivative(&dq), tau));
                let c = p * q1 - q * p1;
                let c1 = p * q2 - q * p2;
                let s1 = 2.0 * (p * p1 + q * q1);
                let (r, r1) = (eval(&d.r, tau), eval(&derivative(&d.r), tau));
                let root = s_hat.sqrt();
                s.theta = (d.sign * q).atan2(d.sign * p);
                s.v = r.abs() * root;
                s.omega = c / s_hat;
                s.dv = d.sign * (r1 * root + r * s1 / (2.0 * root));
                s.domega = (c1 * s_hat - c * s1) / (s_hat * s_hat);
            }
        }
        s
    }

    /// The same curve run `k` times slower: `p̃(t_start + k τ) = p(t_start + τ)`, so
    /// `c̃_j = c_j / k^j` and the segment times stretch by k. v, ω scale by 1/k, p̈ by 1/k².
    pub fn time_scaled(&self, k: Real) -> Result<Self, CurveError> {
        rumbo_math::check::positive_at_most("scale", k, 1e12, "")?;
        let t0 = self.t_start();
        let scale = |c: &[Real; 4]| [c[0], c[1] / k, c[2] / (k * k), c[3] / (k * k * k)];
        let segments = self
            .segments
            .iter()
            .map(|s| Segment {
                t0: t0 + k * (s.t0 - t0),
                t1: t0 + k * (s.t1 - t0),
                cx: scale(&s.cx),
                cy: scale(&s.cy),
            })
            .collect();
        Self::new(segments)
    }

    /// Arc length (m): ∫ v dt by adaptive 5-point Gauss–Legendre quadrature on each segment,
    /// to about 1e-12 relative. O(n).
    pub fn arc_length(&self) -> Real {
        self.segments
            .iter()
            .map(|s| {
                let v2 = s.speed_squared_poly();
                let f = |tau: Real| crate::poly::eval(&v2, tau).max(0.0).sqrt();
                adaptive_gauss(&f, 0.0, s.duration(), 20)
            })
            .sum()
    }
}

fn gauss5(f: &dyn Fn(Real) -> Real, a: Real, b: Real) -> Real {
    const X: [Real; 5] = [
        0.0,
        0.538_469_310_105_683_1,
        -0.538_469_310_105_683_1,
        0.906_179_845_938_664,
        -0.906_179_845_938_664,
    ];
    const W: [Real; 5] = [
        0.568_888_888_888_888_9,
        0.478_628_670_499_366_5,
        0.478_628_670_499_366_5,
        0.236_926_885_056_189_1,
        0.236_926_885_056_189_1,
    ];
    let (c, r) = (0.5 * (a + b), 0.5 * (b - a));
    r * X
        .iter()
        .zip(W)
        .map(|(&x, w)| w * f(c + r * x))
        .sum::<Real>()
}

fn adaptive_gauss(f: &dyn Fn(Real) -> Real, a: Real, b: Real, depth: u32) -> Real {
    let whole = gauss5(f, a, b);
    let m = 0.5 * (a + b);
    let halves = gauss5(f, a, m) + gauss5(f, m, b);
    if depth == 0 || (whole - halves).abs() <= 1e-13 * halves.abs().max(1e-300) {
        halves
    } else {
        adaptive_gauss(f, a, m, depth - 1) + adaptive_gauss(f, m, b, depth - 1)
    }
}

impl Curve for PiecewiseCubic {
    fn t_range(&self) -> (Real, Real) {
        (self.t_start(), self.t_end())
    }

    /// Analytic evaluation by (2.19)-(2.20) in O(log n); clamps `t` to `[t_start, t_end]`.
    fn eval(&self, t: Real) -> Sample {
        self.eval_in(t, self.segment_index(t))
    }

    fn eval_hinted(&self, t: Real, hint: &mut usize) -> Sample {
        *hint = self.segment_index_hinted(t, *hint);
        self.eval_in(t, *hint)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn line() -> PiecewiseCubic {
        PiecewiseCubic::new(vec![
            Segment {
                t0: 0.0,
                t1: 1.0,
                cx: [0.0, 1.0, 0.0, 0.0],
                cy: [0.0; 4],
            },
            Segment {
                t0: 1.0,
                t1: 3.0,
                cx: [1.0, 1.0, 0.0, 0.0],
                cy: [0.0, 0.0, 0.0, 0.0],
            },
        ])
        .unwrap()
    }

    #[test]
    fn lookup_and_clamping() {
        let c = line();
        assert_eq!(c.segment_index(-1.0), 0);
        assert_eq!(c.segment_index(1.0), 1);
        assert_eq!(c.segment_index(5.0), 1);
        assert_eq!(c.segment_index_hinted(2.0, 0), 1);
        let s = c.eval(10.0);
        assert_relative_eq!(s.x, 3.0, epsilon = 1e-15);
        assert_relative_eq!(s.t, 3.0, epsilon = 1e-15);
        assert_relative_eq!(c.arc_length(), 3.0, epsilon = 1e-12);
    }

    #[test]
    fn rest_ends_are_accurate_up_to_the_rest_point() {
        use crate::spline::{EndCondition, fit};
        let points = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.5),
            Point2::new(2.0, -0.5),
        ];
        let c = fit(&[0.0, 1.5, 3.0], &points, &EndCondition::at_rest()).unwrap();
        for (t_rest, dir) in [(0.0, 1.0), (3.0, -1.0)] {
            let at = c.eval(t_rest);
            assert_relative_eq!(at.v, 0.0, epsilon = 1e-14);
            for tau in [1e-12, 1e-9, 1e-6, 1e-4] {
                let near = c.eval(t_rest + dir * tau);
                // Lipschitz in τ with a modest constant: no cancellation blow-up.
                assert!(
                    (near.omega - at.omega).abs() <= 10.0 * tau,
                    "ω at {tau}: {near:?} vs {at:?}"
                );
                assert!((near.domega - at.domega).abs() <= 100.0 * tau, "ω̇ at {tau}");
                assert!((near.theta - at.theta).abs() <= 10.0 * tau, "θ at {tau}");
                assert!((near.dv - at.dv).abs() <= 10.0 * tau, "v̇ at {tau}");
            }
            // ω̇ agrees with the central difference of ω.
            let t = t_rest + dir * 0.2;
            let h = 1e-6;
            let fd = (c.eval(t + h).omega - c.eval(t - h).omega) / (2.0 * h);
            assert_relative_eq!(fd, c.eval(t).domega, epsilon = 1e-6, max_relative = 1e-6);
        }
    }

    #[test]
    fn rejects_gaps_and_reversed_segments() {
        let mut s = line().into_segments();
        s[1].t0 = 1.5;
        assert!(matches!(
            PiecewiseCubic::new(s),
            Err(CurveError::Discontinuous { index: 1, .. })
        ));
        let mut s = line().into_segments();
        s[0].t1 = -1.0;
        assert!(matches!(
            PiecewiseCubic::new(s),
            Err(CurveError::NonIncreasingTime { index: 0, .. })
        ));
    }
}
