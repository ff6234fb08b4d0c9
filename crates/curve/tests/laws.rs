//! Property tests: the laws of the spline and of its evaluation.

mod strategies;

use approx::relative_eq;
use proptest::prelude::*;
use rumbo_curve::{Curve, EndCondition, PiecewiseCubic, fit};
use rumbo_math::{Real, Vec2, wrap_angle};
use strategies::{end_condition, knots, scale};

/// Derivatives at the end of segment `i − 1` and the start of segment `i`.
fn joint(curve: &PiecewiseCubic, i: usize) -> (rumbo_curve::Derivatives, rumbo_curve::Derivatives) {
    let (a, b) = (&curve.segments()[i - 1], &curve.segments()[i]);
    (a.derivatives(a.t1), b.derivatives(b.t0))
}

fn close(a: Vec2, b: Vec2, scale: Real) -> bool {
    (a - b).norm() <= 1e-8 * scale
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn interpolates_its_knots_and_is_c2((times, points) in knots(2..=30), end in end_condition()) {
        let curve = fit(&times, &points, &end).unwrap();
        for (t, p) in times.iter().zip(&points) {
            let q = curve.segments()[curve.segment_index(*t)].position(*t);
            prop_assert!((q - p).norm() <= 1e-9 * 20.0, "knot {p} reached {q}");
        }
        // Scale of the derivatives: |Δp| / h^k with the smallest gap.
        let h = times.windows(2).map(|w| w[1] - w[0]).fold(Real::INFINITY, Real::min);
        for i in 1..curve.segments().len() {
            let (l, r) = joint(&curve, i);
            prop_assert!((l.position - r.position).norm() <= 1e-9 * 40.0);
            prop_assert!(close(l.d1, r.d1, 40.0 / h), "ẋ jumps at knot {i}: {} vs {}", l.d1, r.d1);
            prop_assert!(close(l.d2, r.d2, 40.0 / (h * h)), "ẍ jumps at knot {i}: {} vs {}", l.d2, r.d2);
        }
    }

    #[test]
    fn meets_its_end_condition((times, points) in knots(2..=30), end in end_condition()) {
        let curve = fit(&times, &points, &end).unwrap();
        let segs = curve.segments();
        let (first, last) = (segs[0], segs[segs.len() - 1]);
        let (a, b) = (first.derivatives(first.t0), last.derivatives(last.t1));
        let h = times.windows(2).map(|w| w[1] - w[0]).fold(Real::INFINITY, Real::min);
        let n = times.len();
        match end {
            EndCondition::Natural => {
                prop_assert!(a.d2.norm() <= 1e-8 * 40.0 / (h * h));
                prop_assert!(b.d2.norm() <= 1e-8 * 40.0 / (h * h));
            }
            EndCondition::Clamped { start, end } => {
                prop_assert!(close(a.d1, start, 1.0));
                prop_assert!(close(b.d1, end, 1.0));
            }
            EndCondition::NotAKnot if n >= 4 => {
                for i in [1, n - 2] {
                    let (l, r) = joint(&curve, i);
                    prop_assert!(close(l.d3, r.d3, 40.0 / (h * h * h)), "third derivative jumps at {i}");
                }
            }
            EndCondition::NotAKnot => {
                // 2 knots: the line; 3 knots: the parabola (no cubic term anywhere).
                for s in segs {
                    prop_assert!(s.cx[3].abs() <= 1e-8 * 40.0 / (h * h * h));
                    prop_assert!(s.cy[3].abs() <= 1e-8 * 40.0 / (h * h * h));
                    if n == 2 {
                        prop_assert!(s.cx[2].abs() <= 1e-12 && s.cy[2].abs() <= 1e-12);
                    }
                }
            }
        }
    }

    #[test]
    fn time_scaling_divides_speed_and_turn_rate((times, points) in knots(2..=15), end in end_condition(), k in scale()) {
        let curve = fit(&times, &points, &end).unwrap();
        // Scaling time by k slows every velocity by k, so clamped velocities scale by 1/k.
        let scaled_end = match end {
            EndCondition::Clamped { start, end } => EndCondition::Clamped { start: start / k, end: end / k },
            other => other,
        };
        let scaled_times: Vec<Real> = times.iter().map(|t| times[0] + k * (t - times[0])).collect();
        let refit = fit(&scaled_times, &points, &scaled_end).unwrap();
        let stretched = curve.time_scaled(k).unwrap();
        let (t0, t1) = curve.t_range();
        for i in 0..=40 {
            let t = t0 + (t1 - t0) * i as Real / 40.0;
            let s = curve.eval(t);
            for other in [refit.eval(t0 + k * (t - t0)), stretched.eval(t0 + k * (t - t0))] {
                prop_assert!(relative_eq!(other.x, s.x, epsilon = 1e-8, max_relative = 1e-8));
                prop_assert!(relative_eq!(other.v, s.v / k, epsilon = 1e-8, max_relative = 1e-7));
                if s.v > 1e-3 {
                    prop_assert!(relative_eq!(other.omega, s.omega / k, epsilon = 1e-7, max_relative = 1e-6),
                        "ω {} vs {} / {k}", other.omega, s.omega);
                }
            }
        }
    }

    #[test]
    fn samples_are_finite_and_heading_continuous((times, points) in knots(2..=20), end in end_condition()) {
        let curve = fit(&times, &points, &end).unwrap();
        let period = curve.duration() / 1000.0;
        let samples = curve.sample(period, 2000).unwrap();
        let omega_peak = rumbo_curve::peaks::peak_turn_rate(&curve).bound;
        prop_assert!(samples.last().unwrap().t.to_bits() == curve.t_range().1.to_bits());
        for s in &samples {
            for f in [s.t, s.x, s.y, s.theta, s.v, s.omega, s.dx, s.dy, s.ddx, s.ddy, s.dv, s.domega] {
                prop_assert!(f.is_finite(), "{s:?}");
            }
        }
        for w in samples.windows(2) {
            let step = w[1].theta - w[0].theta;
            prop_assert!(step.abs() <= std::f64::consts::PI, "θ not unwrapped: {step}");
            // Continuity: θ turns no faster than the certified peak turn rate.
            let dt = w[1].t - w[0].t;
            let bound = omega_peak * dt * (1.0 + 1e-9) + 1e-9;
            prop_assert!(step.abs() <= bound, "θ jumps by {step} in {dt} s (peak ω {omega_peak})");
        }
    }

    #[test]
    fn rest_ends_have_limit_heading((times, points) in knots(2..=12)) {
        let curve = fit(&times, &points, &EndCondition::at_rest()).unwrap();
        let (t0, t1) = curve.t_range();
        let delta = 1e-6 * (t1 - t0);
        for (at, near) in [(t0, t0 + delta), (t1, t1 - delta)] {
            let s = curve.eval(at);
            prop_assert!(s.v.abs() <= 1e-12);
            prop_assert!(s.theta.is_finite() && s.omega.is_finite() && s.dv.is_finite() && s.domega.is_finite());
            let n = curve.eval(near);
            prop_assert!(wrap_angle(s.theta - n.theta).abs() <= 1e-3, "θ at rest {} vs nearby {}", s.theta, n.theta);
            prop_assert!(relative_eq!(s.omega, n.omega, epsilon = 1e-3, max_relative = 1e-3),
                "ω at rest {} vs nearby {}", s.omega, n.omega);
        }
    }
}
