//! The limits timing checked by dense sampling: the whole curve respects every limit, and a
//! slightly faster run of the same curve violates one.

use rumbo_curve::{
    Curve, Duplicates, EndCondition, Limits, PiecewiseCubic, Spacing, Timing, fit_timed,
};
use rumbo_math::{Point2, Real};

fn paths() -> Vec<Vec<Point2>> {
    let p = |x, y| Point2::new(x, y);
    vec![
        vec![p(0.0, 0.0), p(3.0, 0.0)],
        vec![p(0.0, 0.0), p(2.0, 0.0), p(2.0, 2.0)],
        vec![
            p(0.0, 0.0),
            p(1.0, 0.2),
            p(1.5, 1.8),
            p(3.5, 2.0),
            p(3.6, 0.1),
            p(5.0, -0.5),
        ],
        (0..25)
            .map(|i| {
                let a = i as Real * 0.4;
                p(a, (a * 1.3).sin() + 0.1 * (i % 3) as Real)
            })
            .collect(),
    ]
}

/// The largest ratio measured/limit over dense samples and the knots (1 = at the limit).
fn worst_ratio(curve: &PiecewiseCubic, limits: &Limits) -> Real {
    let (t0, t1) = curve.t_range();
    let n = 40_000;
    let times = (0..=n)
        .map(|i| t0 + (t1 - t0) * i as Real / n as Real)
        .chain(curve.knot_times());
    let mut worst: Real = 0.0;
    for t in times {
        let s = curve.eval(t);
        if let Some(v) = limits.v_max {
            worst = worst.max(s.v / v);
        }
        if let Some(w) = limits.omega_max {
            worst = worst.max(s.omega.abs() / w);
        }
        if let Some(a) = limits.a_max {
            worst = worst.max(s.acceleration().norm() / a);
        }
        if let (Some(w), Some(r), Some(b)) = (
            limits.wheel_speed_max,
            limits.wheel_radius,
            limits.half_track,
        ) {
            let left = (s.v - b * s.omega) / r;
            let right = (s.v + b * s.omega) / r;
            worst = worst.max(left.abs().max(right.abs()) / w);
        }
    }
    worst
}

#[test]
fn limits_hold_on_the_whole_curve_and_are_tight() {
    let amigo_wheels = Limits {
        wheel_speed_max: Some(8.0),
        wheel_radius: Some(0.05),
        half_track: Some(0.14),
        ..Limits::default()
    };
    let all = Limits {
        v_max: Some(0.5),
        omega_max: Some(1.0),
        a_max: Some(0.3),
        ..amigo_wheels
    };
    let single = [
        Limits {
            v_max: Some(0.4),
            ..Limits::default()
        },
        Limits {
            a_max: Some(0.2),
            ..Limits::default()
        },
        Limits {
            omega_max: Some(0.8),
            ..Limits::default()
        },
        amigo_wheels,
        all,
    ];
    let mut checked = 0;
    for path in paths() {
        for end in [
            EndCondition::NotAKnot,
            EndCondition::Natural,
            EndCondition::at_rest(),
        ] {
            for spacing in [Spacing::ChordLength, Spacing::Uniform] {
                for limits in single {
                    let timing = Timing::Limits { limits, spacing };
                    let timed = match fit_timed(&path, &timing, &end, Duplicates::Reject) {
                        Ok(t) => t,
                        // Only a turn-rate limit on the straight path bounds nothing.
                        Err(rumbo_curve::CurveError::Infeasible { .. }) if path.len() == 2 => {
                            continue;
                        }
                        Err(e) => panic!("{e}"),
                    };
                    let ratio = worst_ratio(&timed.curve, &limits);
                    assert!(
                        ratio <= 1.0 + 1e-9,
                        "{limits:?} {end:?} {spacing:?}: ratio {ratio}"
                    );
                    // 1 % faster breaks a limit somewhere (v, ω, wheels by 1 %, a by 2 %).
                    let faster = timed.curve.time_scaled(0.99).unwrap();
                    let faster_ratio = worst_ratio(&faster, &limits);
                    assert!(
                        faster_ratio > 1.0 + 5e-3,
                        "{limits:?} {end:?}: faster run still fits ({faster_ratio})"
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked >= 100, "{checked}");
}
