//! The fastest timing of a path under kinematic limits: a speed profile along the path's
//! parameter by forward and backward passes on `x = u̇²` (the robot starts and ends at
//! rest), certified on the whole continuous curve by interval bounds and tightened locally
//! where a bound fails, then composed into [`Pieces`]. docs/curve.md, "Time-optimal timing".

use crate::error::CurveError;
use crate::interval::Interval;
use crate::pieces::{Motion, Piece, Pieces};
use crate::piecewise::{PiecewiseCubic, Segment};
use crate::timing::{Limits, MAX_DURATION};
use rumbo_math::{Real, Vec2};

/// Tuning of [`time_optimal`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Largest step of the grid along the path's parameter (m of chord length).
    pub step: Real,
    /// Largest turn of the path's direction over one grid interval (rad): the grid is finer
    /// where the path bends.
    pub turn_step: Real,
    /// Fewest grid intervals per spline segment.
    pub min_per_segment: usize,
    /// The fraction of each limit the passes aim at (< 1: room for what happens between
    /// grid nodes, which the certificate bounds).
    pub margin: Real,
    /// Rounds of local tightening before giving up.
    pub max_rounds: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            step: 0.1,
            turn_step: 0.01,
            min_per_segment: 2,
            margin: 0.999,
            max_rounds: 40,
        }
    }
}

/// The largest values the timed motion reaches, seen at the grid nodes and the midpoints of
/// the grid intervals (the certificate bounds them by the limits everywhere).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Attained {
    /// Largest speed (m/s).
    pub speed: Real,
    /// Largest |ω| (rad/s).
    pub turn_rate: Real,
    /// Largest |p̈| (m/s²).
    pub acceleration: Real,
    /// Largest wheel rim speed |v ± bω| (m/s), when a wheel limit was given.
    pub rim_speed: Real,
}

/// The timed motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Timed {
    /// The motion from t = 0, one piece per grid interval.
    pub pieces: Pieces,
    /// Its duration (s).
    pub duration: Real,
    /// What it reaches.
    pub attained: Attained,
    /// Grid intervals.
    pub intervals: usize,
    /// Tightening rounds it took (0: the first profile was certified).
    pub rounds: usize,
}

/// The path's derivatives with respect to its parameter at one point.
#[derive(Debug, Clone, Copy)]
struct Local {
    /// p′.
    a: Vec2,
    /// p″.
    b: Vec2,
}

impl Local {
    fn at(seg: &Segment, w: Real) -> Self {
        let d = |c: &[Real; 4]| {
            (
                c[1] + w * (2.0 * c[2] + 3.0 * c[3] * w),
                2.0 * c[2] + 6.0 * c[3] * w,
            )
        };
        let (x, y) = (d(&seg.cx), d(&seg.cy));
        Self {
            a: Vec2::new(x.0, y.0),
            b: Vec2::new(x.1, y.1),
        }
    }

    /// |p′|².
    fn s(&self) -> Real {
        self.a.norm_squared()
    }

    /// p′ × p″.
    fn c(&self) -> Real {
        self.a.x * self.b.y - self.a.y * self.b.x
    }

    /// p′ · p″.
    fn p(&self) -> Real {
        self.a.dot(&self.b)
    }
}

/// One grid interval: `[wa, wb]` of segment `seg`'s local parameter.
#[derive(Debug, Clone, Copy)]
struct Span {
    seg: usize,
    wa: Real,
    wb: Real,
}

/// The limits in the form the passes use.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    v: Option<Real>,
    omega: Option<Real>,
    a: Real,
    /// (largest rim speed r·w_max, half track b).
    rim: Option<(Real, Real)>,
}

impl Bounds {
    fn of(limits: &Limits) -> Result<Self, CurveError> {
        limits.validate()?;
        let a = limits.a_max.ok_or_else(|| CurveError::Infeasible {
            field: "limits.max_acceleration",
            reason: "is required: a trajectory timed by its limits starts and ends at rest, \
                     and without an acceleration bound its speed would jump"
                .into(),
        })?;
        let rim = match (
            limits.wheel_speed_max,
            limits.wheel_radius,
            limits.half_track,
        ) {
            (Some(w), Some(r), Some(b)) => Some((w * r, b)),
            _ => None,
        };
        Ok(Self {
            v: limits.v_max,
            omega: limits.omega_max,
            a,
            rim,
        })
    }

    /// The largest `x = u̇²` the speed, turn-rate, rim-speed and centripetal limits allow
    /// at `l`, each limit scaled by `k`, and the field of the one that binds.
    fn x_max(&self, l: &Local, k: Real) -> (Real, &'static str) {
        let (s, c) = (l.s(), l.c().abs());
        if s <= 0.0 {
            return (0.0, "waypoints");
        }
        let mut best = (Real::INFINITY, "limits.max_acceleration");
        let mut take = |x: Real, field| {
            if x < best.0 {
                best = (x, field);
            }
        };
        if let Some(v) = self.v {
            take((v * k) * (v * k) / s, "limits.max_speed");
        }
        if let Some(w) = self.omega
            && c > 0.0
        {
            let r = w * k * s / c;
            take(r * r, "limits.max_turn_rate");
        }
        if let Some((rim, b)) = self.rim {
            let r = rim * k / (s.sqrt() + b * c / s);
            take(r * r, "limits.max_wheel_speed");
        }
        if c > 0.0 {
            take(self.a * k * s.sqrt() / c, "limits.max_acceleration");
        }
        best
    }

    /// The range of `ü` the acceleration limit (scaled by `k`) allows at `l` with `u̇² = x`:
    /// `|p″ x + p′ ü| ≤ a`.
    fn u_accel(&self, l: &Local, x: Real, k: Real) -> (Real, Real) {
        let (s, c, p) = (l.s(), l.c(), l.p());
        let a = self.a * k;
        let d = (a * a * s - c * c * x * x).max(0.0).sqrt();
        ((-p * x - d) / s, (-p * x + d) / s)
    }
}

/// The path's grid: each segment cut into equal intervals no longer than `step` and over
/// which the direction turns by about `turn_step` at most. A segment's turn is the sum of
/// the angles between its tangents p′ at 17 points (a cusp counts about π, not the infinite
/// curvature at it), so the grid is at most a few hundred intervals per segment.
fn grid(path: &PiecewiseCubic, options: &Options) -> Result<Vec<Span>, CurveError> {
    const POINTS: usize = 16;
    let counts: Vec<usize> = path
        .segments()
        .iter()
        .map(|s| intervals(s, options, POINTS))
        .collect();
    let total: usize = counts.iter().sum();
    if total > MAX_INTERVALS {
        return Err(CurveError::Infeasible {
            field: "waypoints",
            reason: format!(
                "the path is too long to time: {total} grid intervals of at most {} m, above {MAX_INTERVALS}",
                options.step
            ),
        });
    }
    let mut spans = Vec::with_capacity(total);
    for (seg, (s, &n)) in path.segments().iter().zip(&counts).enumerate() {
        let h = s.duration();
        spans.extend((0..n).map(|i| Span {
            seg,
            wa: h * i as Real / n as Real,
            wb: if i + 1 == n {
                h
            } else {
                h * (i + 1) as Real / n as Real
            },
        }));
    }
    Ok(spans)
}

/// The grid intervals of one segment (see [`grid`]), from its tangents at `points + 1`
/// points.
fn intervals(s: &Segment, options: &Options, points: usize) -> usize {
    let h = s.duration();
    let tangents: Vec<Vec2> = (0..=points)
        .map(|i| Local::at(s, h * i as Real / points as Real).a)
        .collect();
    let turn: Real = tangents
        .windows(2)
        .map(|w| {
            (w[0].x * w[1].y - w[0].y * w[1].x)
                .atan2(w[0].dot(&w[1]))
                .abs()
        })
        .sum();
    ((h / options.step).ceil().min(1e9) as usize)
        .max((turn / options.turn_step).ceil() as usize)
        .max(options.min_per_segment.max(1))
}

/// The most grid intervals a timing may take (100 km at the default step).
pub const MAX_INTERVALS: usize = 1_000_000;

/// A span whose certificate exceeds a limit by more than this ratio is halved rather than
/// tightened.
const SPLIT_ABOVE: Real = 1.02;
/// Spans are not halved below this parameter length (m).
const MIN_SPAN: Real = 1e-6;

/// The largest value of each limited quantity on the part `[w0, w1]` of a span, by
/// mean-value interval bounds: (speed, |ω|, rim speed, |p̈|).
fn bounds_on(
    seg: &Segment,
    w0: Real,
    w1: Real,
    x: (Real, Real),
    y: Real,
    rim_b: Real,
) -> (Real, Real, Real, Real) {
    let m = 0.5 * (w0 + w1);
    let h = Interval::new(-(0.5 * (w1 - w0)), 0.5 * (w1 - w0));
    let (l0, l1, lm) = (Local::at(seg, w0), Local::at(seg, w1), Local::at(seg, m));
    let hull = |p: Real, q: Real| Interval::new(p.min(q), p.max(q));
    // p″ is linear in w: its range is that of its ends; p′ = p′(m) + p″(ξ)(w − m).
    let bx = hull(l0.b.x, l1.b.x);
    let by = hull(l0.b.y, l1.b.y);
    let ax = Interval::point(lm.a.x).add(bx.mul(h));
    let ay = Interval::point(lm.a.y).add(by.mul(h));
    let xs = hull(x.0, x.1);
    let sq = |i: Interval| {
        let m = i.mag();
        let lo = if i.lo <= 0.0 && i.hi >= 0.0 {
            0.0
        } else {
            i.lo.abs().min(i.hi.abs())
        };
        (lo * lo, m * m)
    };
    let (sxl, sxh) = sq(ax);
    let (syl, syh) = sq(ay);
    let (s_lo, s_hi) = (sxl + syl, sxh + syh);
    let cross = ax.mul(by).sub(ay.mul(bx)).mag();
    let speed = (s_hi * xs.hi).sqrt();
    let omega = if s_lo > 0.0 {
        cross * xs.hi.sqrt() / s_lo
    } else {
        Real::INFINITY
    };
    let acc_x = bx.mul(xs).add(ax.scale(y)).mag();
    let acc_y = by.mul(xs).add(ay.scale(y)).mag();
    (speed, omega, speed + rim_b * omega, acc_x.hypot(acc_y))
}

/// How far the worst certified bound of span `k` exceeds its limit (the largest ratio
/// bound/limit, ≤ 1 when certified), bisecting the span up to 2⁸ parts.
fn certify(seg: &Segment, span: &Span, x: (Real, Real), bounds: &Bounds) -> Real {
    const DEPTH: u32 = 8;
    let y = (x.1 - x.0) / (2.0 * (span.wb - span.wa));
    let at = |w: Real| x.0 + (x.1 - x.0) * (w - span.wa) / (span.wb - span.wa);
    let rim_b = bounds.rim.map_or(0.0, |(_, b)| b);
    let ratio = |b: (Real, Real, Real, Real)| {
        let mut r = b.3 / bounds.a;
        if let Some(v) = bounds.v {
            r = r.max(b.0 / v);
        }
        if let Some(w) = bounds.omega {
            r = r.max(b.1 / w);
        }
        if let Some((rim, _)) = bounds.rim {
            r = r.max(b.2 / rim);
        }
        r
    };
    let mut worst: Real = 0.0;
    let mut stack = vec![(span.wa, span.wb, 0)];
    while let Some((w0, w1, depth)) = stack.pop() {
        let r = ratio(bounds_on(seg, w0, w1, (at(w0), at(w1)), y, rim_b));
        if r <= 1.0 {
            worst = worst.max(r);
        } else if depth < DEPTH {
            let m = 0.5 * (w0 + w1);
            stack.push((w0, m, depth + 1));
            stack.push((m, w1, depth + 1));
        } else {
            worst = worst.max(r);
        }
    }
    worst
}

/// The values of z with `|p + q z| ≤ a`, an interval (`None` when empty).
fn within(p: Vec2, q: Vec2, a: Real) -> Option<(Real, Real)> {
    let (qq, pq, pp) = (q.norm_squared(), p.dot(&q), p.norm_squared() - a * a);
    if qq <= 0.0 {
        return (pp <= 0.0).then_some((Real::NEG_INFINITY, Real::INFINITY));
    }
    let disc = pq * pq - qq * pp;
    if disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    Some(((-pq - root) / qq, (-pq + root) / qq))
}

/// The values of z with `|p1 + q1 z| ≤ a1` and `|p2 + q2 z| ≤ a2`.
fn both(c1: (Vec2, Vec2, Real), c2: (Vec2, Vec2, Real)) -> Option<(Real, Real)> {
    let (l1, h1) = within(c1.0, c1.1, c1.2)?;
    let (l2, h2) = within(c2.0, c2.1, c2.2)?;
    let (lo, hi) = (l1.max(l2), h1.min(h2));
    (lo <= hi).then_some((lo, hi))
}

/// The forward and backward passes: the largest `x = u̇²` at each node, starting and
/// ending at rest, under the limits scaled per node by `k`. On interval i the acceleration
/// `p̈ = p″ x + p′ (x_{i+1} − x_i)/(2Δ)` is kept within its bound at both ends (two convex
/// quadratic constraints on the free end's x); where they cannot both hold, the step falls
/// back to the one-sided bound and the certificate decides.
fn passes(locals: &[Local], spans: &[Span], bounds: &Bounds, k: &[Real]) -> Vec<Real> {
    let n = locals.len();
    let x_max: Vec<Real> = (0..n).map(|i| bounds.x_max(&locals[i], k[i]).0).collect();
    let mut f = vec![0.0; n];
    for i in 0..n - 1 {
        let e = 1.0 / (2.0 * (spans[i].wb - spans[i].wa));
        let (l0, l1) = (&locals[i], &locals[i + 1]);
        let (a0, a1) = (bounds.a * k[i], bounds.a * k[i + 1]);
        let x0 = f[i];
        // z = x_{i+1}: node i sees p″ x0 + p′ (z − x0) e, node i + 1 p″ z + p′ (z − x0) e.
        let reach = both(
            (l0.b * x0 - l0.a * (x0 * e), l0.a * e, a0),
            (-(l1.a * (x0 * e)), l1.b + l1.a * e, a1),
        );
        f[i + 1] = match reach {
            Some((_, hi)) => hi,
            None => x0 + 2.0 * (spans[i].wb - spans[i].wa) * bounds.u_accel(l0, x0, k[i]).1,
        }
        .min(x_max[i + 1])
        .max(0.0);
    }
    f[n - 1] = 0.0;
    for i in (0..n - 1).rev() {
        let e = 1.0 / (2.0 * (spans[i].wb - spans[i].wa));
        let (l0, l1) = (&locals[i], &locals[i + 1]);
        let (a0, a1) = (bounds.a * k[i], bounds.a * k[i + 1]);
        let x1 = f[i + 1];
        // z = x_i: node i sees p″ z + p′ (x1 − z) e, node i + 1 p″ x1 + p′ (x1 − z) e.
        let reach = both(
            (l0.a * (x1 * e), l0.b - l0.a * e, a0),
            (l1.b * x1 + l1.a * (x1 * e), -(l1.a * e), a1),
        );
        let back = match reach {
            Some((_, hi)) => hi,
            None => x1 - 2.0 * (spans[i].wb - spans[i].wa) * bounds.u_accel(l1, x1, k[i + 1]).0,
        };
        f[i] = f[i].min(back).max(0.0);
    }
    f
}

/// The fastest motion along `path` (a curve whose "time" is a geometric parameter, e.g.
/// the chord length in m) from rest to rest that keeps every given limit at every instant:
/// speed, turn rate, wheel rim speed and the acceleration norm (tangential and centripetal
/// together). O(n) per round in the grid's size.
///
/// Errors: [`Limits::validate`]'s; `limits.max_acceleration` missing; a limit that forces
/// the robot to stop inside the path (a cusp), or a duration above [`MAX_DURATION`], naming
/// the binding limit; the certificate still failing after `max_rounds`.
pub fn time_optimal(
    path: &PiecewiseCubic,
    limits: &Limits,
    options: &Options,
) -> Result<Timed, CurveError> {
    let bounds = Bounds::of(limits)?;
    let segs = path.segments();
    let mut spans = grid(path, options)?;
    let node = |spans: &[Span], i: usize| match spans.get(i) {
        Some(s) => Local::at(&segs[s.seg], s.wa),
        None => {
            let s = spans[spans.len() - 1];
            Local::at(&segs[s.seg], s.wb)
        }
    };
    let mut locals: Vec<Local> = (0..=spans.len()).map(|i| node(&spans, i)).collect();
    let mut k = vec![options.margin; locals.len()];
    let mut rounds = 0;
    let x = loop {
        let n = locals.len();
        let x = passes(&locals, &spans, &bounds, &k);
        // The robot may stop at a node (a sharp corner), but not over a whole interval.
        if let Some(i) = (0..n - 1).find(|&i| x[i] <= 0.0 && x[i + 1] <= 0.0) {
            let (_, field) = bounds.x_max(&locals[i], k[i]);
            return Err(CurveError::Infeasible {
                field,
                reason: format!(
                    "the path cannot be followed without stopping at parameter {:.4} m (a cusp or a turn too sharp for the limit)",
                    path.segments()[spans[i].seg].t0 + spans[i].wa
                ),
            });
        }
        let failed: Vec<(usize, Real)> = spans
            .iter()
            .enumerate()
            .map(|(i, s)| (i, certify(&segs[s.seg], s, (x[i], x[i + 1]), &bounds)))
            .filter(|&(_, r)| r > 1.0)
            .collect();
        if failed.is_empty() {
            break x;
        }
        if rounds == options.max_rounds {
            return Err(CurveError::Infeasible {
                field: "limits",
                reason: format!(
                    "no certified timing after {rounds} rounds ({} intervals exceed a limit, by up to {:.2e} relative)",
                    failed.len(),
                    failed.iter().map(|f| f.1).fold(0.0, Real::max) - 1.0
                ),
            });
        }
        rounds += 1;
        // A span that fails by more than SPLIT_ABOVE is halved (its nodes then see more of
        // the path); one that fails by less has its nodes' limits tightened.
        let mut split = vec![false; spans.len()];
        for &(i, r) in &failed {
            if r > SPLIT_ABOVE && spans[i].wb - spans[i].wa > MIN_SPAN {
                split[i] = true;
            } else {
                let shrink = (0.995 / r).min(0.995);
                k[i] *= shrink;
                k[i + 1] *= shrink;
            }
        }
        if split.iter().any(|&s| s) {
            let (mut new_spans, mut new_k) = (Vec::new(), vec![k[0]]);
            for (i, s) in spans.iter().enumerate() {
                if split[i] {
                    let m = 0.5 * (s.wa + s.wb);
                    new_spans.push(Span { wb: m, ..*s });
                    new_spans.push(Span { wa: m, ..*s });
                    new_k.push(k[i].min(k[i + 1]));
                } else {
                    new_spans.push(*s);
                }
                new_k.push(k[i + 1]);
            }
            spans = new_spans;
            k = new_k;
            locals = (0..=spans.len()).map(|i| node(&spans, i)).collect();
        }
    };
    let n = locals.len();
    let mut pieces = Vec::with_capacity(spans.len());
    let mut t = 0.0;
    let mut attained = Attained::default();
    for (i, span) in spans.iter().enumerate() {
        let seg = &segs[span.seg];
        let d = span.wb - span.wa;
        let (ra, rb) = (x[i].sqrt(), x[i + 1].sqrt());
        let dt = 2.0 * d / (ra + rb);
        let y = (x[i + 1] - x[i]) / (2.0 * d);
        pieces.push(Piece {
            t0: t,
            t1: t + dt,
            motion: compose(seg, span.wa, ra, 0.5 * y),
        });
        t += dt;
        for w in [span.wa, 0.5 * (span.wa + span.wb), span.wb] {
            let l = Local::at(seg, w);
            let xw = x[i] + (x[i + 1] - x[i]) * (w - span.wa) / d;
            let speed = (l.s() * xw).sqrt();
            let omega = l.c().abs() * xw.sqrt() / l.s();
            attained.speed = attained.speed.max(speed);
            attained.turn_rate = attained.turn_rate.max(omega);
            attained.acceleration = attained.acceleration.max((l.b * xw + l.a * y).norm());
            if let Some((_, b)) = bounds.rim {
                attained.rim_speed = attained.rim_speed.max(speed + b * omega);
            }
        }
    }
    if !(t.is_finite() && t <= MAX_DURATION) {
        let (_, field) = (0..n)
            .map(|i| bounds.x_max(&locals[i], 1.0))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap_or((0.0, "limits"));
        return Err(CurveError::Infeasible {
            field,
            reason: format!("the fastest timing takes {t} s, longer than {MAX_DURATION} s"),
        });
    }
    Ok(Timed {
        pieces: Pieces::new(pieces)?,
        duration: t,
        attained,
        intervals: spans.len(),
        rounds,
    })
}

/// The segment's cubic from `wa` composed with the time law `w(τ) = wa + a1 τ + a2 τ²`:
/// polynomials of degree 6 in τ, expanded about `wa` so that no large constant cancels.
fn compose(seg: &Segment, wa: Real, a1: Real, a2: Real) -> Motion {
    let coefficients = |c: &[Real; 4]| {
        // Taylor coefficients of the cubic at wa.
        let x0 = c[0] + wa * (c[1] + wa * (c[2] + wa * c[3]));
        let x1 = c[1] + wa * (2.0 * c[2] + 3.0 * c[3] * wa);
        let x2 = c[2] + 3.0 * c[3] * wa;
        let x3 = c[3];
        [
            x0,
            x1 * a1,
            x1 * a2 + x2 * a1 * a1,
            2.0 * x2 * a1 * a2 + x3 * a1 * a1 * a1,
            x2 * a2 * a2 + 3.0 * x3 * a1 * a1 * a2,
            3.0 * x3 * a1 * a2 * a2,
            x3 * a2 * a2 * a2,
        ]
    };
    Motion::Move {
        cx: coefficients(&seg.cx),
        cy: coefficients(&seg.cy),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curve::Curve;
    use crate::spline::{EndCondition, fit};
    use approx::assert_relative_eq;
    use rumbo_math::Point2;

    fn limits() -> Limits {
        Limits {
            v_max: Some(0.3),
            a_max: Some(0.3),
            omega_max: Some(0.87),
            ..Limits::default()
        }
    }

    /// A straight line of length L from rest to rest: bang–coast–bang, T = L/v + v/a.
    #[test]
    fn a_straight_line_is_trapezoidal() {
        let line = fit(
            &[0.0, 2.0],
            &[Point2::new(0.0, 0.0), Point2::new(2.0, 0.0)],
            &EndCondition::Clamped {
                start: Vec2::new(1.0, 0.0),
                end: Vec2::new(1.0, 0.0),
            },
        )
        .unwrap();
        let timed = time_optimal(&line, &limits(), &Options::default()).unwrap();
        let exact = 2.0 / 0.3 + 0.3 / 0.3;
        assert!(timed.duration >= exact, "{} < {exact}", timed.duration);
        assert!(
            timed.duration <= exact * 1.01,
            "{} vs {exact}",
            timed.duration
        );
        let samples = timed.pieces.sample(0.01, 100_000).unwrap();
        for s in &samples {
            assert!(
                s.v <= 0.3 + 1e-12 && s.ddx.hypot(s.ddy) <= 0.3 + 1e-9,
                "{s:?}"
            );
        }
        let end = timed.pieces.eval(timed.duration);
        assert_relative_eq!(end.x, 2.0, epsilon = 1e-9);
        assert_relative_eq!(end.v, 0.0, epsilon = 1e-12);
        // The samples' derivatives are those of the positions.
        let h = 1e-6;
        for t in [0.3, 1.7, 4.4, 7.2] {
            let (a, b, c) = (
                timed.pieces.eval(t - h),
                timed.pieces.eval(t),
                timed.pieces.eval(t + h),
            );
            assert_relative_eq!((c.x - a.x) / (2.0 * h), b.dx, epsilon = 1e-6);
            assert_relative_eq!((c.dx - a.dx) / (2.0 * h), b.ddx, epsilon = 1e-5);
        }
    }

    #[test]
    fn an_acceleration_bound_is_required() {
        let line = fit(
            &[0.0, 1.0],
            &[Point2::new(0.0, 0.0), Point2::new(1.0, 0.0)],
            &EndCondition::Natural,
        )
        .unwrap();
        let err = time_optimal(
            &line,
            &Limits {
                v_max: Some(1.0),
                ..Limits::default()
            },
            &Options::default(),
        )
        .unwrap_err();
        assert_eq!(err.field(), "limits.max_acceleration");
    }
}
