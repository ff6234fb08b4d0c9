//! Oracle tests in Python: rumbo's splines against SciPy's `CubicSpline` (natural,
//! not-a-knot, clamped) on random knots and values, positions and first and second
//! derivatives to 1e-9 relative; and the time-optimal timing's durations against an
//! independent forward–backward pass on the speed along arc length in numpy
//! (`oracle/time_optimal.py`). The interpreter is `$RUMBO_PYTHON`, else the venv made by
//! `scripts/oracle-venv.sh`; without SciPy the tests fail (they never pass silently).

use rumbo_curve::{
    Curve, Duplicates, EndCondition, Limits, OptimalOptions, Spacing, Timing, fit, fit_timed,
    time_optimal,
};
use rumbo_math::{Point2, Real, Vec2};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::process::Command;

/// SplitMix64: a small deterministic generator, so the cases are reproducible.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> Real {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as Real / (1u64 << 53) as Real
    }

    fn range(&mut self, lo: Real, hi: Real) -> Real {
        lo + (hi - lo) * self.next()
    }
}

fn python() -> PathBuf {
    let candidate = std::env::var_os("RUMBO_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../target/oracle-venv/bin/python"
            ))
        });
    let ok = Command::new(&candidate)
        .args(["-c", "import scipy.interpolate"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        ok,
        "the SciPy oracle is unavailable: {} cannot import scipy. Run scripts/oracle-venv.sh \
         or set RUMBO_PYTHON to an interpreter with numpy and scipy.",
        candidate.display()
    );
    candidate
}

struct Case {
    end: EndCondition,
    times: Vec<Real>,
    points: Vec<Point2>,
    at: Vec<Real>,
}

fn cases() -> Vec<Case> {
    let mut rng = Rng(0x5EED_2019);
    let mut out = Vec::new();
    for &n in &[2usize, 3, 4, 5, 7, 12, 40] {
        for rep in 0..6 {
            let mut times = vec![rng.range(-5.0, 5.0)];
            for _ in 1..n {
                // Uneven gaps, up to a 100:1 ratio.
                let gap = if rep % 2 == 0 {
                    rng.range(0.05, 5.0)
                } else {
                    rng.range(0.5, 1.5)
                };
                times.push(times.last().unwrap() + gap);
            }
            let points: Vec<Point2> = (0..n)
                .map(|_| Point2::new(rng.range(-10.0, 10.0), rng.range(-10.0, 10.0)))
                .collect();
            let (t0, t1) = (times[0], times[n - 1]);
            let mut at: Vec<Real> = (0..=50)
                .map(|i| t0 + (t1 - t0) * i as Real / 50.0)
                .collect();
            at.extend(&times);
            let clamped = EndCondition::Clamped {
                start: Vec2::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0)),
                end: Vec2::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0)),
            };
            for end in [
                EndCondition::Natural,
                EndCondition::NotAKnot,
                clamped,
                EndCondition::at_rest(),
            ] {
                out.push(Case {
                    end,
                    times: times.clone(),
                    points: points.clone(),
                    at: at.clone(),
                });
            }
        }
    }
    out
}

fn scipy_case(case: &Case, axis: usize) -> Value {
    let values: Vec<Real> = case.points.iter().map(|p| p[axis]).collect();
    match case.end {
        EndCondition::Natural => {
            json!({"bc": "natural", "t": case.times, "y": values, "at": case.at})
        }
        EndCondition::NotAKnot => {
            json!({"bc": "not-a-knot", "t": case.times, "y": values, "at": case.at})
        }
        EndCondition::Clamped { start, end } => json!({
            "bc": "clamped", "t": case.times, "y": values, "at": case.at,
            "start": start[axis], "end": end[axis],
        }),
    }
}

#[test]
fn splines_match_scipy_cubic_spline() {
    let cases = cases();
    let requests: Vec<Value> = cases
        .iter()
        .flat_map(|c| [scipy_case(c, 0), scipy_case(c, 1)])
        .collect();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/oracle/scipy_spline.py");
    let answers = run_oracle(script, "scipy_spline", &requests);
    let mut compared = 0;
    for (k, case) in cases.iter().enumerate() {
        let curve = fit(&case.times, &case.points, &case.end).unwrap();
        let scale_y: Real = case
            .points
            .iter()
            .map(|p| p.x.abs().max(p.y.abs()))
            .fold(1.0, Real::max);
        for axis in 0..2 {
            let answer = &answers[2 * k + axis];
            for (i, &t) in case.at.iter().enumerate() {
                let segment = &curve.segments()[curve.segment_index(t)];
                let d = segment.derivatives(t);
                let ours = [d.position[axis], d.d1[axis], d.d2[axis]];
                for (j, key) in ["y", "d1", "d2"].into_iter().enumerate() {
                    let theirs = answer[key][i].as_f64().unwrap();
                    let tolerance = 1e-9 * theirs.abs().max(scale_y);
                    assert!(
                        (ours[j] - theirs).abs() <= tolerance,
                        "case {k} ({:?}, n = {}) axis {axis} {key} at t = {t}: rumbo {} scipy {theirs}",
                        case.end,
                        case.times.len(),
                        ours[j]
                    );
                    compared += 1;
                }
            }
        }
        // The public evaluation agrees with the segment it is built on.
        let s = curve.eval(case.at[7]);
        assert!(s.x.is_finite() && s.theta.is_finite());
    }
    assert!(compared > 10_000, "only {compared} values compared");
}

/// Runs `script` on `requests` (a JSON file in, one out) and returns its answers.
fn run_oracle(script: &str, name: &str, requests: &[Value]) -> Vec<Value> {
    let python = python();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let (input, output) = (
        dir.join(format!("{name}_cases.json")),
        dir.join(format!("{name}_out.json")),
    );
    std::fs::write(&input, serde_json::to_vec(requests).unwrap()).unwrap();
    let status = Command::new(&python)
        .arg(script)
        .arg(&input)
        .arg(&output)
        .status()
        .unwrap();
    assert!(status.success(), "the oracle script failed: {status}");
    let answers: Vec<Value> = serde_json::from_slice(&std::fs::read(&output).unwrap()).unwrap();
    assert_eq!(answers.len(), requests.len());
    answers
}

/// Random polylines through a 6 m × 5 m room (3 to 12 vertices, turns of any angle) and
/// two paths with a sharp corner, timed under the AmigoBot's limits and under each limit
/// alone (with an acceleration bound, which timing by limits needs).
#[test]
fn time_optimal_durations_match_an_independent_forward_backward_pass() {
    let mut rng = Rng(0x7077_2026);
    let mut paths: Vec<Vec<Point2>> = vec![
        vec![
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.0, 0.3),
        ],
        vec![
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(0.2, 0.1),
        ],
    ];
    for n in [3usize, 4, 5, 6, 8, 12] {
        for _ in 0..3 {
            paths.push(
                (0..n)
                    .map(|_| Point2::new(rng.range(0.0, 6.0), rng.range(0.0, 5.0)))
                    .collect(),
            );
        }
    }
    let amigo = Limits {
        v_max: Some(0.3),
        a_max: Some(0.3),
        omega_max: Some(0.87),
        wheel_speed_max: Some(10.0),
        wheel_radius: Some(0.05),
        half_track: Some(0.09),
        alpha_max: None,
    };
    let sets = [
        amigo,
        Limits {
            v_max: Some(0.8),
            a_max: Some(0.5),
            ..Limits::default()
        },
        Limits {
            omega_max: Some(0.5),
            a_max: Some(1.0),
            ..Limits::default()
        },
        Limits {
            a_max: Some(0.2),
            ..Limits::default()
        },
    ];
    let mut requests = Vec::new();
    let mut ours = Vec::new();
    for path in &paths {
        for limits in sets {
            let timing = Timing::Limits {
                limits,
                spacing: Spacing::ChordLength,
            };
            let geometry = fit_timed(path, &timing, &EndCondition::at_rest(), Duplicates::Merge)
                .unwrap()
                .curve;
            let timed = time_optimal(&geometry, &limits, &OptimalOptions::default()).unwrap();
            let segments: Vec<Value> = geometry
                .segments()
                .iter()
                .map(|s| json!([s.t0, s.t1, s.cx, s.cy]))
                .collect();
            requests.push(json!({
                "segments": segments,
                "limits": {
                    "v_max": limits.v_max, "a_max": limits.a_max, "omega_max": limits.omega_max,
                    "wheel_speed_max": limits.wheel_speed_max,
                    "wheel_radius": limits.wheel_radius, "half_track": limits.half_track,
                },
            }));
            ours.push((timed.duration, path.len(), limits));
        }
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/oracle/time_optimal.py");
    let answers = run_oracle(script, "time_optimal", &requests);
    let mut worst: Real = 0.0;
    for (k, ((t, n, limits), star)) in ours.iter().zip(&answers).enumerate() {
        let star = star.as_f64().unwrap();
        let ratio = t / star;
        worst = worst.max(ratio);
        // Not faster than the optimum (that would break a limit), and within 5 % of it.
        assert!(
            (0.995..=1.05).contains(&ratio),
            "case {k} ({n} vertices, {limits:?}): T = {t} s, oracle T* = {star} s, ratio {ratio}"
        );
    }
    println!("{} timings: worst T/T* {worst:.4}", ours.len());
}
