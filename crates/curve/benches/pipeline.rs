//! Fit + limits timing + 100 Hz sampling for 10, 100 and 1000 waypoints.
//! Run: `cargo bench -p rumbo-curve --bench pipeline`.

// criterion_group! defines an undocumented `pub fn benches`.
#![allow(missing_docs)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rumbo_curve::{Curve, Duplicates, EndCondition, Limits, Spacing, Timing, fit_timed};
use rumbo_math::{Point2, Real};
use std::hint::black_box;

/// A deterministic zig-zag path with legs of about 1 m and varied turns.
fn path(n: usize) -> Vec<Point2> {
    (0..n)
        .map(|i| {
            let a = i as Real;
            Point2::new(
                a * 0.8 + 0.3 * (a * 0.7).sin(),
                0.6 * (a * 1.3).sin() + 0.2 * (i % 3) as Real,
            )
        })
        .collect()
}

fn limits() -> Timing {
    Timing::Limits {
        limits: Limits {
            v_max: Some(0.5),
            omega_max: Some(1.0),
            a_max: Some(0.3),
            wheel_speed_max: Some(8.0),
            wheel_radius: Some(0.05),
            half_track: Some(0.14),
            alpha_max: None,
        },
        spacing: Spacing::ChordLength,
    }
}

fn pipeline(c: &mut Criterion) {
    let mut group = c.benchmark_group("curve");
    group.sample_size(10);
    for n in [10usize, 100, 1000] {
        let points = path(n);
        let duration = Timing::Duration {
            duration: n as Real,
            spacing: Spacing::ChordLength,
        };
        group.bench_with_input(BenchmarkId::new("fit_duration", n), &points, |b, p| {
            b.iter(|| {
                fit_timed(
                    black_box(p),
                    &duration,
                    &EndCondition::NotAKnot,
                    Duplicates::Reject,
                )
                .unwrap()
            })
        });
        group.bench_with_input(BenchmarkId::new("fit_limits", n), &points, |b, p| {
            b.iter(|| {
                fit_timed(
                    black_box(p),
                    &limits(),
                    &EndCondition::at_rest(),
                    Duplicates::Reject,
                )
                .unwrap()
            })
        });
        let timed = fit_timed(
            &points,
            &limits(),
            &EndCondition::at_rest(),
            Duplicates::Reject,
        )
        .unwrap();
        let samples = timed.curve.sample(0.01, 10_000_000).unwrap().len();
        eprintln!(
            "n = {n}: duration {:.1} s, {samples} samples at 100 Hz",
            timed.curve.duration()
        );
        group.bench_with_input(
            BenchmarkId::new("sample_100hz", n),
            &timed.curve,
            |b, curve| b.iter(|| black_box(curve).sample(0.01, 10_000_000).unwrap()),
        );
        group.bench_with_input(BenchmarkId::new("all", n), &points, |b, p| {
            b.iter(|| {
                let t = fit_timed(
                    black_box(p),
                    &limits(),
                    &EndCondition::at_rest(),
                    Duplicates::Reject,
                )
                .unwrap();
                t.curve.sample(0.01, 10_000_000).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, pipeline);
criterion_main!(benches);
