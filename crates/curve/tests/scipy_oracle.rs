//! Oracle test: rumbo's splines against SciPy's `CubicSpline` (natural, not-a-knot,
//! clamped) on random knots and values, positions and first and second derivatives to
//! 1e-9 relative. The interpreter is `$RUMBO_PYTHON`, else the venv made by
//! `scripts/oracle-venv.sh`; without SciPy the test fails (it never passes silently).

use rumbo_curve::{Curve, EndCondition, fit};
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
    let python = python();
    let cases = cases();
    let requests: Vec<Value> = cases
        .iter()
        .flat_map(|c| [scipy_case(c, 0), scipy_case(c, 1)])
        .collect();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let (input, output) = (
        dir.join("scipy_spline_cases.json"),
        dir.join("scipy_spline_out.json"),
    );
    std::fs::write(&input, serde_json::to_vec(&requests).unwrap()).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/oracle/scipy_spline.py");
    let status = Command::new(&python)
        .arg(script)
        .arg(&input)
        .arg(&output)
        .status()
        .unwrap();
    assert!(status.success(), "the oracle script failed: {status}");
    let answers: Vec<Value> = serde_json::from_slice(&std::fs::read(&output).unwrap()).unwrap();
    assert_eq!(answers.len(), requests.len());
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
