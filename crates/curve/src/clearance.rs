//! Certified clearance of the continuous curve against a distance field, and the repair of a
//! spline that cuts into an obstacle.
//!
//! Bound between samples. The field `d` is 1-Lipschitz and on a time interval `[a, b]` of a
//! segment the curve moves at most at `V = max v` there (exact: the root of the quartic
//! `v²`'s maximum on `[a, b]`), so `|p(t) − p(a)| ≤ V (t − a)` and
//! `d(p(t)) ≥ max(d_a − V (t − a), d_b − V (b − t))`, whose minimum over `[a, b]` is
//! `(d_a + d_b − V (b − a)) / 2` when `|d_a − d_b| ≤ V (b − a)` and `min(d_a, d_b)` otherwise.
//! Branch and bound bisects the interval with the lowest bound until that bound is within
//! `tolerance` of the lowest value seen, so the true minimum clearance lies in
//! `[lower_bound, min_clearance]` with `min_clearance − lower_bound ≤ tolerance`.

use crate::curve::Curve;
use crate::error::CurveError;
use crate::heap::Keyed;
use crate::piecewise::PiecewiseCubic;
use crate::poly;
use crate::spline::EndCondition;
use crate::timing::{
    Duplicates, MIN_SEPARATION, TimedSpline, Timing, fit_timed, prepare_waypoints,
};
use rumbo_math::check;
use rumbo_math::{Point2, Real};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// A signed distance field over the plane (the frame of the curve): 1-Lipschitz, positive
/// outside obstacles, negative inside (m).
pub trait DistanceField {
    /// The signed distance (m) from `p` to the nearest obstacle boundary: negative inside.
    fn signed_distance(&self, p: Point2) -> Real;
}

impl<F: Fn(Point2) -> Real> DistanceField for F {
    fn signed_distance(&self, p: Point2) -> Real {
        self(p)
    }
}

/// The certified minimum clearance of a curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceReport {
    /// The smallest signed distance found at a point of the curve (m).
    pub min_clearance: Real,
    /// Where it is found (s) and the point there.
    pub at_t: Real,
    /// The curve's point at `at_t` (m).
    pub point: Point2,
    /// A certified lower bound of the true minimum (≥ `min_clearance − tolerance`).
    pub lower_bound: Real,
    /// How many times the field was evaluated.
    pub evaluations: usize,
}

/// An interval `[a, b]` (s) of segment `seg` with the field's values at its ends (m);
/// queued by its lower bound, lowest first.
struct Node {
    seg: usize,
    a: Real,
    b: Real,
    da: Real,
    db: Real,
}

const MAX_EVALUATIONS: usize = 5_000_000;

/// The minimum of `field` along the continuous curve, certified to `tolerance` (m, > 0);
/// see the module doc. Cost: O(n) field evaluations plus O(log(V·T/tolerance)) per local
/// minimum near the global one. If more than 5·10⁶ evaluations would be needed the
/// report is returned with the (still certified, looser) `lower_bound` reached.
pub fn min_clearance<F: DistanceField + ?Sized>(
    curve: &PiecewiseCubic,
    field: &F,
    tolerance: Real,
) -> Result<ClearanceReport, CurveError> {
    check::positive_at_most("clearance_tolerance", tolerance, 1e9, "m")?;
    let segs = curve.segments();
    let speed2: Vec<Vec<Real>> = segs.iter().map(|s| s.speed_squared_poly()).collect();
    let mut best = ClearanceReport {
        min_clearance: Real::INFINITY,
        at_t: curve.t_start(),
        point: curve.eval(curve.t_start()).position(),
        lower_bound: Real::NEG_INFINITY,
        evaluations: 0,
    };
    let probe = |i: usize, tau: Real, best: &mut ClearanceReport| {
        let t = segs[i].t0 + tau;
        let p = segs[i].position(t);
        let d = field.signed_distance(p);
        best.evaluations += 1;
        if d < best.min_clearance {
            best.min_clearance = d;
            best.at_t = t;
            best.point = p;
        }
        d
    };
    let lower = |i: usize, a: Real, b: Real, da: Real, db: Real| {
        let v = poly::max_on(&speed2[i], a, b).1.max(0.0).sqrt();
        let reach = v * (b - a);
        if (da - db).abs() <= reach {
            0.5 * (da + db - reach)
        } else {
            da.min(db)
        }
    };
    let mut heap = BinaryHeap::new();
    // The lowest lower bound of the intervals dropped as already within tolerance.
    let mut dropped = Real::INFINITY;
    let mut start = probe(0, 0.0, &mut best);
    for (i, s) in segs.iter().enumerate() {
        let h = s.duration();
        let end = probe(i, h, &mut best);
        heap.push(Reverse(Keyed {
            key: lower(i, 0.0, h, start, end),
            item: Node {
                seg: i,
                a: 0.0,
                b: h,
                da: start,
                db: end,
            },
        }));
        start = end;
    }
    while let Some(Reverse(Keyed {
        key: node_lower,
        item: node,
    })) = heap.pop()
    {
        if node_lower >= best.min_clearance - tolerance || best.evaluations >= MAX_EVALUATIONS {
            best.lower_bound = node_lower.min(dropped).min(best.min_clearance);
            return Ok(best);
        }
        let m = 0.5 * (node.a + node.b);
        if m <= node.a || m >= node.b {
            continue;
        }
        let dm = probe(node.seg, m, &mut best);
        for (a, b, da, db) in [(node.a, m, node.da, dm), (m, node.b, dm, node.db)] {
            let lower = lower(node.seg, a, b, da, db);
            if lower < best.min_clearance - tolerance {
                heap.push(Reverse(Keyed {
                    key: lower,
                    item: Node {
                        seg: node.seg,
                        a,
                        b,
                        da,
                        db,
                    },
                }));
            } else {
                dropped = dropped.min(lower);
            }
        }
    }
    best.lower_bound = dropped.min(best.min_clearance);
    Ok(best)
}

/// Options of [`repair`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RepairOptions {
    /// The clearance the curve must keep (m); 0 = not inside any obstacle.
    pub required_clearance: Real,
    /// Rounds of knot insertion before giving up.
    pub max_rounds: usize,
    /// Tolerance of each [`min_clearance`] check (m).
    pub tolerance: Real,
}

impl Default for RepairOptions {
    fn default() -> Self {
        Self {
            required_clearance: 0.0,
            max_rounds: 12,
            tolerance: 1e-4,
        }
    }
}

/// A curve that keeps its clearance, and how it was obtained.
#[derive(Debug, Clone, PartialEq)]
pub struct Repaired {
    /// The repaired curve, re-timed.
    pub timed: TimedSpline,
    /// Its certified clearance.
    pub clearance: ClearanceReport,
    /// How many repair rounds it took (0 when the curve kept its clearance as given).
    pub rounds: usize,
    /// How many knots were added on the polyline.
    pub added_waypoints: usize,
}

/// Fits the spline through the polyline's vertices (with `timing` and `end`) and, while its
/// certified clearance is below `required_clearance`, adds knots on the polyline near the
/// violation and refits. Each round: the original vertex nearest the deepest point of the
/// violation gets a new knot halfway to each of its neighbouring knots (on the two legs
/// adjacent to it), and the knot interval that holds the violation is split at its middle
/// on the polyline if it does not end at that vertex. A spline through knots that crowd a
/// corner follows the corner's legs, so a polyline that is itself clear yields a clear curve
/// after a few rounds (each round at least halves the gaps next to the corner).
///
/// Errors: those of [`fit_timed`] and [`min_clearance`], and [`CurveError::Collision`] with
/// the remaining violation after `max_rounds`.
pub fn repair<F: DistanceField + ?Sized>(
    polyline: &[Point2],
    timing: &Timing,
    end: &EndCondition,
    duplicates: Duplicates,
    field: &F,
    options: &RepairOptions,
) -> Result<Repaired, CurveError> {
    let vertices = prepare_waypoints(polyline, duplicates)?;
    let mut arc = vec![0.0];
    for w in vertices.windows(2) {
        arc.push(arc.last().expect("non-empty") + (w[1] - w[0]).norm());
    }
    let at = |s: Real| -> Point2 {
        let j = arc.partition_point(|&a| a <= s).clamp(1, arc.len() - 1) - 1;
        if s <= arc[j] {
            return vertices[j];
        }
        let f = ((s - arc[j]) / (arc[j + 1] - arc[j])).min(1.0);
        vertices[j] + (vertices[j + 1] - vertices[j]) * f
    };
    let mut knots = arc.clone();
    let mut round = 0;
    loop {
        let points: Vec<Point2> = knots.iter().map(|&s| at(s)).collect();
        let timed = fit_timed(&points, timing, end, Duplicates::Reject)?;
        let report = min_clearance(&timed.curve, field, options.tolerance)?;
        if report.min_clearance >= options.required_clearance {
            return Ok(Repaired {
                timed,
                clearance: report,
                rounds: round,
                added_waypoints: knots.len() - arc.len(),
            });
        }
        if round == options.max_rounds {
            return Err(CurveError::Collision {
                rounds: round,
                required: options.required_clearance,
                min_clearance: report.min_clearance,
                t: report.at_t,
                x: report.point.x,
                y: report.point.y,
            });
        }
        round += 1;
        let before = knots.len();
        let j = (0..vertices.len())
            .min_by(|&a, &b| {
                (vertices[a] - report.point)
                    .norm()
                    .total_cmp(&(vertices[b] - report.point).norm())
            })
            .expect("two vertices");
        let k = knots.partition_point(|&s| s < arc[j]);
        let mut new = Vec::new();
        if k > 0 {
            new.push(0.5 * (knots[k - 1] + arc[j]));
        }
        if k + 1 < knots.len() {
            new.push(0.5 * (arc[j] + knots[k + 1]));
        }
        let i = timed.curve.segment_index(report.at_t);
        if i != k && i + 1 != k {
            new.push(0.5 * (knots[i] + knots[i + 1]));
        }
        for s in new {
            let p = at(s);
            let idx = knots.partition_point(|&x| x < s);
            let clear_of =
                |n: Option<&Real>| n.is_none_or(|&x| (at(x) - p).norm() > 1e3 * MIN_SEPARATION);
            if clear_of(knots.get(idx)) && clear_of(idx.checked_sub(1).and_then(|i| knots.get(i))) {
                knots.insert(idx, s);
            }
        }
        if knots.len() == before {
            return Err(CurveError::Collision {
                rounds: round,
                required: options.required_clearance,
                min_clearance: report.min_clearance,
                t: report.at_t,
                x: report.point.x,
                y: report.point.y,
            });
        }
    }
}
