//! The time-optimal limits timing checked by dense sampling: the whole motion respects every
//! limit (the share of the time where no limit is active is printed; the duration is
//! checked against an independent forward–backward pass in `python_oracle.rs`).

use rumbo_curve::{
    Curve, Duplicates, EndCondition, Limits, OptimalOptions, Pieces, Spacing, Timing, fit_timed,
    time_optimal,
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

/// Over dense samples: the largest ratio measured/limit (1 = at the limit), and the share of
/// the duration where the "activity" max(|p̈|/a, v/v_cap) is below 0.95, v_cap being the
/// fastest speed the limits allow at the sample's curvature (activity 1: a limit is active).
fn ratios(curve: &Pieces, limits: &Limits) -> (Real, Real) {
    let (t0, t1) = curve.t_range();
    let n = 40_000;
    let (mut worst, mut lazy): (Real, usize) = (0.0, 0);
    for i in 0..=n {
        let s = curve.eval(t0 + (t1 - t0) * i as Real / n as Real);
        let a = limits.a_max.unwrap();
        let acc = s.acceleration().norm() / a;
        worst = worst.max(acc);
        let kappa = if s.v > 1e-9 {
            (s.omega / s.v).abs()
        } else {
            0.0
        };
        let mut cap = if kappa > 0.0 {
            (a / kappa).sqrt()
        } else {
            Real::INFINITY
        };
        if let Some(v) = limits.v_max {
            worst = worst.max(s.v / v);
            cap = cap.min(v);
        }
        if let Some(w) = limits.omega_max {
            worst = worst.max(s.omega.abs() / w);
            if kappa > 0.0 {
                cap = cap.min(w / kappa);
            }
        }
        if let (Some(w), Some(r), Some(b)) = (
            limits.wheel_speed_max,
            limits.wheel_radius,
            limits.half_track,
        ) {
            let left = (s.v - b * s.omega) / r;
            let right = (s.v + b * s.omega) / r;
            worst = worst.max(left.abs().max(right.abs()) / w);
            cap = cap.min(w * r / (1.0 + b * kappa));
        }
        if i > 0 && i < n && acc.max(s.v / cap) < 0.95 {
            lazy += 1;
        }
    }
    (worst, lazy as Real / n as Real)
}

#[test]
fn limits_hold_on_the_whole_curve_and_are_tight() {
    let amigo_wheels = Limits {
        wheel_speed_max: Some(8.0),
        wheel_radius: Some(0.05),
        half_track: Some(0.14),
        a_max: Some(0.4),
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
            a_max: Some(0.5),
            ..Limits::default()
        },
        Limits {
            a_max: Some(0.2),
            ..Limits::default()
        },
        Limits {
            omega_max: Some(0.8),
            a_max: Some(1.0),
            ..Limits::default()
        },
        amigo_wheels,
        all,
    ];
    let mut checked = 0;
    let mut laziest: Real = 0.0;
    for path in paths() {
        for end in [
            EndCondition::NotAKnot,
            EndCondition::Natural,
            EndCondition::at_rest(),
        ] {
            for spacing in [Spacing::ChordLength, Spacing::Uniform] {
                for limits in single {
                    let timing = Timing::Limits { limits, spacing };
                    let geometry = fit_timed(&path, &timing, &end, Duplicates::Reject).unwrap();
                    let timed =
                        time_optimal(&geometry.curve, &limits, &OptimalOptions::default()).unwrap();
                    let (worst, lazy) = ratios(&timed.pieces, &limits);
                    assert!(
                        worst <= 1.0 + 1e-9,
                        "{limits:?} {end:?} {spacing:?}: ratio {worst}"
                    );
                    // Where the profile switches between accelerating, braking and riding
                    // the speed cap it does so inside one grid interval (≤ 0.1 m), where no
                    // limit is quite active: reported, not asserted; the duration itself is
                    // checked against an independent T* in python_oracle.rs.
                    laziest = laziest.max(lazy);
                    checked += 1;
                }
            }
        }
    }
    println!("{checked} timings; at most {laziest:.4} of a duration with no limit active");
    assert!(checked >= 100, "{checked}");
}
