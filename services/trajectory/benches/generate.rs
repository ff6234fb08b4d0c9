//! Benchmark of `Generate` in-process: 10, 100 and 1000 waypoints, sampled at 100 Hz,
//! without and with the clearance check on the 200-obstacle benchmark map (the grown
//! obstacles are built per request, as the service does).
//!
//! Run: `cargo bench -p rumbo-trajectory --bench generate` (prints a table; the median of
//! repeated runs, each run timed whole).

use std::time::Instant;

mod support;
use support::load;

use rumbo_curve::{Duplicates, EndCondition, Limits, Spacing, Timing};
use rumbo_geometry::{Algorithm, ConfigSpace, Footprint, FreeSpace, PlanOutcome};
use rumbo_math::Point2;
use rumbo_trajectory::navigator::{ClearanceCheck, ClearancePolicy, GenerateQuery, generate};

/// `n` points along the polyline by arc length, keeping every vertex.
fn densify(path: &[Point2], n: usize) -> Vec<Point2> {
    let total: f64 = path.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let extra = n.saturating_sub(path.len());
    let mut out = vec![path[0]];
    for w in path.windows(2) {
        let len = (w[1] - w[0]).norm();
        let k = ((extra as f64) * len / total).round() as usize;
        for j in 1..=k {
            out.push(w[0] + (w[1] - w[0]) * (j as f64 / (k + 1) as f64));
        }
        out.push(w[1]);
    }
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let (map, start, goal) = load("random_200");
    let footprint = Footprint::disc(0.18);
    let cs = ConfigSpace::build(&map, &footprint).unwrap();
    let PlanOutcome::Found { waypoints, .. } = cs.plan(start, goal, Algorithm::AStar).unwrap()
    else {
        panic!("no path")
    };
    let limits = Limits {
        v_max: Some(0.5),
        a_max: Some(0.3),
        omega_max: Some(0.87),
        wheel_speed_max: Some(10.0),
        wheel_radius: Some(0.05),
        half_track: Some(0.09),
        alpha_max: None,
    };
    println!(
        "Generate on random_200's shortest path ({} vertices, disc footprint 0.18 m), limits timing, clamped, 100 Hz",
        waypoints.len()
    );
    println!(
        "| waypoints | duration (s) | samples | without clearance | with clearance (grow + check + repair) | min clearance (m) | repair knots |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    for n in [10, 100, 1000] {
        let points = if n <= waypoints.len() {
            waypoints.clone()
        } else {
            densify(&waypoints, n)
        };
        let query = |clearance: Option<ClearanceCheck>| GenerateQuery {
            waypoints: points.clone(),
            timing: Timing::Limits {
                limits,
                spacing: Spacing::ChordLength,
            },
            end: EndCondition::at_rest(),
            duplicates: Duplicates::Reject,
            sample_period: 0.01,
            clearance,
            start_heading: None,
            end_heading: None,
        };
        let runs = if n >= 1000 { 5 } else { 21 };
        let mut plain = Vec::new();
        let mut checked = Vec::new();
        let mut last = None;
        for _ in 0..runs {
            let t = Instant::now();
            let g = generate(&query(None), 10_000_000, 1e-4).unwrap();
            plain.push(t.elapsed().as_secs_f64());
            std::hint::black_box(&g);
            let t = Instant::now();
            let space = FreeSpace::build(&map, &footprint).unwrap();
            let g = generate(
                &query(Some(ClearanceCheck {
                    space,
                    policy: ClearancePolicy::Repair,
                    margin: 0.0,
                })),
                10_000_000,
                1e-4,
            )
            .unwrap();
            checked.push(t.elapsed().as_secs_f64());
            last = Some(g);
        }
        let g = last.unwrap();
        println!(
            "| {} | {:.1} | {} | {:.2} ms | {:.2} ms | {:.4} | {} |",
            points.len(),
            g.summary.duration,
            g.samples.len(),
            median(plain) * 1e3,
            median(checked) * 1e3,
            g.summary.min_clearance.unwrap(),
            g.repair_knots
        );
    }
}
