//! Certified maxima over the whole continuous curve (not just at samples) of the speed v, the
//! acceleration |p̈|, the turn rate |ω| and the wheel rim speed |v ± b ω|.
//!
//! v and |p̈| exactly per segment (roots of a cubic; ends of a convex quadratic); ω and v ± bω
//! by branch and bound with mean-value interval bounds, to `PEAK_TOLERANCE`, with rest points
//! divided out exactly and interior cusps reported `certified: false`. The method in full:
//! docs/curve.md, "Certified peaks".

use crate::heap::Keyed;
use crate::interval::Interval;
use crate::piecewise::{PiecewiseCubic, Segment};
use crate::poly;
use rumbo_math::Real;
use std::collections::BinaryHeap;

/// Relative tolerance of the branch-and-bound maxima (ω and rim speed).
pub const PEAK_TOLERANCE: Real = 1e-9;
const ABS_TOLERANCE: Real = 1e-12;
/// Most intervals one maximisation bisects. Smooth curves need a few hundred; a path that
/// reverses along a line (a cusp where Ŝ has a double root, so that its enclosure reaches 0
/// in a neighbourhood) is not enclosable there and would bisect without end, so the search
/// stops, uncertified, with `bound` the largest bound left. (It was 2 000 000: found by
/// the `trajectory_request` fuzz target, one such `Generate` request took 1.4 s of CPU in
/// a release build, minutes with limits and repair.)
const MAX_NODES: usize = 100_000;

/// A maximum over the continuous curve: the true maximum lies in `[attained, bound]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Upper bound of the maximum (use this to check limits).
    pub bound: Real,
    /// The largest value found at a point of the curve.
    pub attained: Real,
    /// Where `attained` is reached (s).
    pub at_t: Real,
    /// False only if an interior rest point prevented an enclosure (see the module doc).
    pub certified: bool,
}

impl Peak {
    fn exact(value: Real, at_t: Real) -> Self {
        Self {
            bound: value,
            attained: value,
            at_t,
            certified: true,
        }
    }

    fn max(self, other: Self) -> Self {
        let (attained, at_t) = if other.attained > self.attained {
            (other.attained, other.at_t)
        } else {
            (self.attained, self.at_t)
        };
        Self {
            bound: self.bound.max(other.bound),
            attained,
            at_t,
            certified: self.certified && other.certified,
        }
    }
}

/// The four peaks of a curve. `rim_speed` (max |v ± bω|, m/s) only when a half track b is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peaks {
    /// Peak speed |v| (m/s).
    pub speed: Peak,
    /// Peak acceleration norm √(ẍ² + ÿ²) (m/s²).
    pub acceleration: Peak,
    /// Peak turn rate |ω| (rad/s).
    pub turn_rate: Peak,
    /// Peak rim speed max |v ± bω| (m/s); `None` without a half track.
    pub rim_speed: Option<Peak>,
}

/// All peaks. O(n) plus the branch and bound (a few extra intervals per segment).
pub fn peaks(curve: &PiecewiseCubic, half_track: Option<Real>) -> Peaks {
    Peaks {
        speed: peak_speed(curve),
        acceleration: peak_acceleration(curve),
        turn_rate: peak_turn_rate(curve),
        rim_speed: half_track.map(|b| peak_rim_speed(curve, b)),
    }
}

/// max v (m/s), exact (quartic per segment). O(n).
pub fn peak_speed(curve: &PiecewiseCubic) -> Peak {
    curve
        .segments()
        .iter()
        .map(|s| {
            let (t, v) = s.peak_speed();
            Peak::exact(v, t)
        })
        .reduce(Peak::max)
        .expect("a curve has a segment")
}

/// max |p̈| (m/s²) = max √(ẍ² + ÿ²), exact (at segment ends). O(n).
pub fn peak_acceleration(curve: &PiecewiseCubic) -> Peak {
    curve
        .segments()
        .iter()
        .flat_map(|s| [s.t0, s.t1].map(|t| Peak::exact(s.derivatives(t).d2.norm(), t)))
        .reduce(Peak::max)
        .expect("a curve has a segment")
}

/// max |ω| (rad/s), certified to [`PEAK_TOLERANCE`].
pub fn peak_turn_rate(curve: &PiecewiseCubic) -> Peak {
    let turns = prepare(curve);
    maximize(curve, &turns, 0.0, 1.0).max(maximize(curve, &turns, 0.0, -1.0))
}

/// max |v ± b ω| (m/s) for half track `b` (m): the larger wheel's rim speed, certified to
/// [`PEAK_TOLERANCE`]. Since v ≥ 0 this is max(v + b|ω|).
pub fn peak_rim_speed(curve: &PiecewiseCubic, half_track: Real) -> Peak {
    let turns = prepare(curve);
    maximize(curve, &turns, 1.0, half_track).max(maximize(curve, &turns, 1.0, -half_track))
}

/// The deflated polynomials of one segment (see the module doc), in τ = t − t0.
struct Turn {
    h: Real,
    r: Vec<Real>,
    r1: Vec<Real>,
    s: Vec<Real>,
    s1: Vec<Real>,
    c: Vec<Real>,
    c1: Vec<Real>,
}

fn prepare(curve: &PiecewiseCubic) -> Vec<Turn> {
    (0..curve.segments().len())
        .map(|i| prepare_segment(curve, i))
        .collect()
}

fn prepare_segment(curve: &PiecewiseCubic, i: usize) -> Turn {
    let seg: &Segment = &curve.segments()[i];
    let h = seg.duration();
    let (p, q, r) = match curve.deflated(i) {
        Some(d) => {
            // |r| = sign · r on the segment.
            let r: Vec<Real> = d.r.iter().map(|c| d.sign * c).collect();
            (d.p.clone(), d.q.clone(), r)
        }
        None => {
            let (p, q) = seg.velocity_polys();
            (p.to_vec(), q.to_vec(), vec![1.0])
        }
    };
    let s = poly::add(&poly::mul(&p, &p), &poly::mul(&q, &q), 1.0);
    let c = poly::add(
        &poly::mul(&p, &poly::derivative(&q)),
        &poly::mul(&q, &poly::derivative(&p)),
        -1.0,
    );
    Turn {
        h,
        r1: poly::derivative(&r),
        r,
        s1: poly::derivative(&s),
        s,
        c1: poly::derivative(&c),
        c,
    }
}

/// f = α v + β ω at time `t` of segment `i`, from the same kinematics as evaluation.
fn point_value(curve: &PiecewiseCubic, i: usize, tau: Real, alpha: Real, beta: Real) -> Real {
    let k = curve.eval_in(curve.segments()[i].t0 + tau, i);
    alpha * k.v + beta * k.omega
}

/// Upper bound of f = α R√Ŝ + β Ĉ/Ŝ over τ ∈ [lo, hi], given f at the midpoint.
fn upper_bound(
    turn: &Turn,
    lo: Real,
    hi: Real,
    f_mid: Real,
    alpha: Real,
    beta: Real,
) -> Option<Real> {
    let x = Interval::new(lo, hi);
    let s = Interval::poly(&turn.s, x);
    if s.lo.is_nan() || s.lo <= 0.0 {
        return None;
    }
    let root = s.sqrt();
    let c = Interval::poly(&turn.c, x);
    let r = Interval::poly(&turn.r, x);
    let r = Interval::new(r.lo.max(0.0), r.hi.max(0.0));
    let omega = c.div_pos(s)?;
    let natural = r.mul(root).scale(alpha).add(omega.scale(beta));
    let s1 = Interval::poly(&turn.s1, x);
    let c1 = Interval::poly(&turn.c1, x);
    let r1 = Interval::poly(&turn.r1, x);
    let dv = r1.mul(root).add(r.mul(s1).div_pos(root.scale(2.0))?);
    let domega = c1.mul(s).sub(c.mul(s1)).div_pos(s.mul(s))?;
    let derivative = dv.scale(alpha).add(domega.scale(beta));
    let mean_value = f_mid + derivative.mag() * 0.5 * (hi - lo);
    Some(natural.hi.min(mean_value))
}

/// An interval `[lo, hi]` (s, from the segment's start) of segment `seg`; queued by the
/// upper bound of the objective on it, highest first.
#[derive(Debug)]
struct Node {
    seg: usize,
    lo: Real,
    hi: Real,
}

/// Branch and bound for max of α v + β ω over the whole curve.
fn maximize(curve: &PiecewiseCubic, turns: &[Turn], alpha: Real, beta: Real) -> Peak {
    search(curve, turns, alpha, beta).0
}

/// [`maximize`], with the number of intervals it popped (at most [`MAX_NODES`] + 1).
fn search(curve: &PiecewiseCubic, turns: &[Turn], alpha: Real, beta: Real) -> (Peak, usize) {
    let mut best = Real::NEG_INFINITY;
    let mut best_t = curve.t_start();
    let mut certified = true;
    let mut heap = BinaryHeap::new();
    let consider = |i: usize, tau: Real, best: &mut Real, best_t: &mut Real| {
        let f = point_value(curve, i, tau, alpha, beta);
        if f > *best {
            *best = f;
            *best_t = curve.segments()[i].t0 + tau;
        }
        f
    };
    for (i, turn) in turns.iter().enumerate() {
        consider(i, 0.0, &mut best, &mut best_t);
        consider(i, turn.h, &mut best, &mut best_t);
        let f_mid = consider(i, 0.5 * turn.h, &mut best, &mut best_t);
        let upper = upper_bound(turn, 0.0, turn.h, f_mid, alpha, beta).unwrap_or(Real::INFINITY);
        heap.push(Keyed {
            key: upper,
            item: Node {
                seg: i,
                lo: 0.0,
                hi: turn.h,
            },
        });
    }
    let mut bound = best;
    let mut nodes = 0;
    while let Some(Keyed {
        key: node_upper,
        item: node,
    }) = heap.pop()
    {
        nodes += 1;
        let tolerance = PEAK_TOLERANCE * best.abs() + ABS_TOLERANCE;
        if node_upper <= best + tolerance || nodes > MAX_NODES {
            // Out of budget with the bound still open: not certified to the tolerance.
            certified &= node_upper <= best + tolerance;
            bound = bound.max(node_upper);
            break;
        }
        let turn = &turns[node.seg];
        let m = 0.5 * (node.lo + node.hi);
        if node.hi - node.lo <= 1e-12 * turn.h {
            // Not enclosable (interior rest point): keep its point value only.
            certified = false;
            continue;
        }
        for (lo, hi) in [(node.lo, m), (m, node.hi)] {
            let f_mid = consider(node.seg, 0.5 * (lo + hi), &mut best, &mut best_t);
            let upper = upper_bound(turn, lo, hi, f_mid, alpha, beta).unwrap_or(Real::INFINITY);
            if upper > best {
                heap.push(Keyed {
                    key: upper,
                    item: Node {
                        seg: node.seg,
                        lo,
                        hi,
                    },
                });
            }
        }
    }
    let peak = Peak {
        bound: bound.max(best),
        attained: best,
        at_t: best_t,
        certified,
    };
    (peak, nodes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curve::Curve;
    use crate::spline::{EndCondition, fit};
    use approx::assert_relative_eq;
    use rumbo_math::Point2;

    fn zigzag() -> Vec<Point2> {
        vec![
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.5),
            Point2::new(1.5, 2.0),
            Point2::new(3.0, 2.2),
            Point2::new(3.2, 0.4),
        ]
    }

    fn dense_max(curve: &PiecewiseCubic, f: impl Fn(&crate::Sample) -> Real) -> Real {
        let (a, b) = curve.t_range();
        (0..=200_000)
            .map(|i| a + (b - a) * i as Real / 200_000.0)
            .chain(curve.knot_times())
            .map(|t| f(&curve.eval(t)))
            .fold(Real::NEG_INFINITY, Real::max)
    }

    #[test]
    fn peaks_bound_dense_samples_tightly() {
        for end in [
            EndCondition::NotAKnot,
            EndCondition::Natural,
            EndCondition::at_rest(),
        ] {
            let c = fit(&[0.0, 1.0, 2.2, 3.0, 4.5], &zigzag(), &end).unwrap();
            let p = peaks(&c, Some(0.2));
            let checks = [
                (p.speed, dense_max(&c, |s| s.v)),
                (p.acceleration, dense_max(&c, |s| s.acceleration().norm())),
                (p.turn_rate, dense_max(&c, |s| s.omega.abs())),
                (
                    p.rim_speed.unwrap(),
                    dense_max(&c, |s| s.v + 0.2 * s.omega.abs()),
                ),
            ];
            for (peak, dense) in checks {
                assert!(peak.certified);
                assert!(peak.bound >= dense * (1.0 - 1e-12), "{peak:?} vs {dense}");
                assert_relative_eq!(peak.bound, dense, max_relative = 1e-6, epsilon = 0.0);
                assert!(peak.bound <= peak.attained * (1.0 + 2.0 * PEAK_TOLERANCE) + 1e-12);
            }
        }
    }

    /// The `trajectory_request` fuzz target's slow input: waypoints that go up a line and
    /// straight back down (a cusp, ω = 0 elsewhere). The turn-rate search used to bisect
    /// 2·10⁶ intervals per sign; now it stops at [`MAX_NODES`], uncertified, with an honest
    /// bound. (The work is counted in intervals, not timed: a wall-clock limit failed on a
    /// busy CI machine.)
    #[test]
    fn a_cusp_stops_the_search_uncertified_at_its_budget() {
        use crate::timing::{Duplicates, Spacing, Timing, fit_timed};
        let w = [
            Point2::new(0.0, 0.5),
            Point2::new(0.0, 2.0),
            Point2::new(-1.2895062864549463e-117, -21.5),
        ];
        let timing = Timing::Duration {
            duration: 389.99,
            spacing: Spacing::ChordLength,
        };
        let t = fit_timed(&w, &timing, &EndCondition::at_rest(), Duplicates::Reject).unwrap();
        let p = peak_turn_rate(&t.curve);
        assert!(!p.certified, "{p:?}");
        assert!(p.bound >= p.attained, "{p:?}");
        // `attained` is |ω| at `at_t`, evaluated here independently of the search.
        let there = t.curve.eval(p.at_t).omega.abs();
        assert!(
            (p.attained - there).abs() <= 1e-15,
            "attained {} vs |ω({})| = {there}",
            p.attained,
            p.at_t
        );
        assert!(p.attained < 1e-6, "ω is 0 away from the cusp: {p:?}");
        // The honest bound covers every sample of |ω| (the cusp's own 0/0 aside).
        let dense = dense_max(&t.curve, |s| if s.v > 1e-6 { s.omega.abs() } else { 0.0 });
        assert!(p.bound >= dense, "bound {} below a sample {dense}", p.bound);
        // Each sign's search ran out of budget, and stopped there.
        let turns = prepare(&t.curve);
        for beta in [1.0, -1.0] {
            let (_, nodes) = search(&t.curve, &turns, 0.0, beta);
            assert_eq!(nodes, MAX_NODES + 1, "β = {beta}");
        }
    }
}
