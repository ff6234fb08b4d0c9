//! Oracle test: the dynamic model (2.13) with a ≠ 0, on a level floor and on a slope,
//! driven by a random piecewise-constant torque sequence, against SciPy's `solve_ivp`
//! (RK45, rtol 1e-10, atol 1e-12) running `tests/oracle/solve_ivp.py`, an independent
//! implementation of the same ODE in the thesis's matrix form.
//!
//! The interpreter is `$RUMBO_PYTHON`, else `target/oracle-venv/bin/python` of the
//! workspace (made by `scripts/oracle-venv.sh`). Without one that imports SciPy the test
//! fails: it never passes silently.

use rumbo_math::{Pose2, Real};
use rumbo_robot::{
    Actuation, GRAVITY, InputMode, Model, RobotParams, RobotSim, SimConfig, Slope, Tolerances,
};
use serde_json::{Value, json};
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("RUMBO_PYTHON") {
        return PathBuf::from(p);
    }
    let venv =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/oracle-venv/bin/python");
    if !venv.exists() {
        panic!(
            "no oracle interpreter: set RUMBO_PYTHON to a Python with numpy and scipy, or run \
             scripts/oracle-venv.sh to create {}",
            venv.display()
        );
    }
    venv
}

/// A small deterministic generator (SplitMix64), so the case needs no dependency.
struct SplitMix(u64);

impl SplitMix {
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

fn run_oracle(case: &Value) -> Value {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/oracle/solve_ivp.py");
    let py = python();
    let mut child = Command::new(&py)
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run oracle interpreter {}: {e}", py.display()));
    child
        .stdin
        .take()
        .unwrap()
        .write_all(case.to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "oracle {} failed (does it have numpy and scipy? see scripts/oracle-venv.sh):\n{}",
        py.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("oracle output is JSON")
}

fn check(seed: u64, slope: Slope, com_offset: Real) {
    let params = RobotParams {
        com_offset,
        ..RobotParams::amigobot()
    };
    let initial = Pose2::new(0.3, -0.2, 0.4);
    let mut rng = SplitMix(seed);
    // Torques below the 0.8 N·m limit, so saturation plays no part.
    let segments: Vec<(Real, Real, Real)> = (0..40)
        .map(|_| {
            (
                rng.range(-0.3, 0.3),
                rng.range(-0.3, 0.3),
                rng.range(0.02, 0.3),
            )
        })
        .collect();
    let case = json!({
        "params": {
            "mass": params.mass,
            "inertia": params.inertia,
            "com_offset": params.com_offset,
            "wheel_radius": params.wheel_radius,
            "half_track": params.half_track,
        },
        "gravity": GRAVITY,
        "slope": {"angle": slope.angle, "downhill_heading": slope.downhill_heading},
        "initial": [initial.x, initial.y, initial.theta, 0.0, 0.0],
        "segments": segments.iter().map(|&(l, r, h)| json!({"left": l, "right": r, "hold": h})).collect::<Vec<_>>(),
        "rtol": 1e-10,
        "atol": 1e-12,
    });
    let oracle = run_oracle(&case);
    let states = oracle["states"].as_array().expect("states");
    assert_eq!(states.len(), segments.len());

    let mut sim = RobotSim::new(SimConfig {
        params,
        model: Model::Dynamic,
        input_mode: InputMode::Torque,
        slope,
        tolerances: Tolerances::new(1e-10, 1e-12),
        initial_pose: initial,
    })
    .unwrap();
    let mut worst: Real = 0.0;
    for (k, (&(left, right, hold), want)) in segments.iter().zip(states).enumerate() {
        sim.advance(Actuation::WheelTorques { left, right }, hold)
            .unwrap();
        let w: Vec<Real> = want
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let psi = sim.heading_unwrapped();
        let tw = sim.twist();
        let p = sim.pose();
        let errs = [
            (sim.time() - w[0]).abs(),
            (p.x - w[1]).abs(),
            (p.y - w[2]).abs(),
            (psi - w[3]).abs(),
            (tw.v - w[4]).abs(),
            (tw.omega - w[5]).abs(),
        ];
        let e = errs.iter().cloned().fold(0.0, Real::max);
        worst = worst.max(e);
        assert!(
            e < 1e-6,
            "segment {k}: rust t={} x={} y={} psi={psi} v={} om={} vs scipy {w:?}",
            sim.time(),
            p.x,
            p.y,
            tw.v,
            tw.omega
        );
    }
    // The robot must have gone somewhere for the comparison to mean anything.
    let travelled = (sim.pose().x - initial.x).hypot(sim.pose().y - initial.y);
    assert!(travelled > 0.05, "robot stayed put ({travelled} m)");
    eprintln!(
        "seed {seed}: worst difference {worst:e} over {} segments (scipy {})",
        segments.len(),
        oracle["scipy"]
    );
}

#[test]
fn dynamic_model_matches_scipy_on_a_level_floor() {
    check(7, Slope::LEVEL, 0.04);
    check(11, Slope::LEVEL, -0.03);
}

#[test]
fn dynamic_model_matches_scipy_on_a_slope() {
    check(23, Slope::new(0.08, 2.0), 0.04);
}
