//! Benchmark of the navigator's time-optimal timing: for planner paths on the thesis map, the
//! maze maps and rooms of random obstacles with a doorway (`rumbo_geometry::rooms`, seeded), with and without the
//! clearance repair, the trajectory's duration T beside T*, the time-optimal duration on the
//! trajectory's own curve under the same limits computed independently (a dense forward–
//! backward pass on the speed along arc length, from the trajectory's own samples), their
//! ratio, the repaired-to-unrepaired duration ratio and the generation time; then the time
//! of a 100-waypoint trajectory with the clearance check.
//!
//! Run: `cargo bench -p rumbo-trajectory --bench timing` (a table, then the worst figures;
//! `-- --seed N --rooms K` for other rooms).

use std::time::Instant;

mod support;
use support::load;

use rumbo_curve::{Curve, Duplicates, EndCondition, Limits, Spacing, Timing};
use rumbo_geometry::rooms::{Rng, RoomSpec, room};
use rumbo_geometry::{
    Algorithm, ConfigSpace, Footprint, FreeSpace, PlanOutcome, Polygon, WorkspaceMap,
};
use rumbo_math::{Point2, Real};
use rumbo_trajectory::navigator::{
    ClearanceCheck, ClearancePolicy, GenerateQuery, Generated, generate,
};

/// The AmigoBot's planning footprint: the square that bounds it at every heading, 5 cm margin.
fn footprint() -> Footprint {
    Footprint::polygon(Polygon::rectangle(-0.18, -0.18, 0.18, 0.18).unwrap()).with_margin(0.05)
}

fn limits() -> Limits {
    Limits {
        v_max: Some(0.3),
        a_max: Some(0.3),
        omega_max: Some(0.87),
        wheel_speed_max: Some(10.0),
        wheel_radius: Some(0.05),
        half_track: Some(0.09),
        alpha_max: None,
    }
}

/// T*: the shortest duration along the trajectory's own curve under `limits`, from rest to
/// rest, by forward and backward passes on v² over arc length. The grid is the arc length at
/// the trajectory's samples every 0.1 ms (dense where the curve is slow, which is where it
/// bends most), with the curvature κ = (ẋÿ − ẏẍ)/v³ of each sample: this shares nothing with
/// the navigator's own passes but the curve.
fn t_star(curve: &dyn Curve, limits: &Limits) -> Real {
    let samples = curve.sample(1e-4, 100_000_000).unwrap();
    let (mut s, mut arc, mut kappa) = (0.0, vec![0.0], vec![0.0]);
    for w in samples.windows(2) {
        s += 0.5 * (w[0].v + w[1].v) * (w[1].t - w[0].t);
        let m = &w[1];
        if m.v > 1e-12 && s > arc[arc.len() - 1] {
            arc.push(s);
            kappa.push(((m.dx * m.ddy - m.dy * m.ddx) / (m.v * m.v * m.v)).abs());
        }
    }
    let n = arc.len();
    kappa[0] = kappa[1];
    let a = limits.a_max.unwrap();
    let rim = limits.wheel_speed_max.unwrap() * limits.wheel_radius.unwrap();
    let b = limits.half_track.unwrap();
    let cap: Vec<Real> = kappa
        .iter()
        .map(|&k| {
            let mut v = limits.v_max.unwrap();
            if k > 0.0 {
                v = v.min(limits.omega_max.unwrap() / k).min((a / k).sqrt());
            }
            v.min(rim / (1.0 + b * k))
        })
        .collect();
    let tangential = |v2: Real, k: Real| (a * a - k * k * v2 * v2).max(0.0).sqrt();
    let mut v2 = vec![0.0; n];
    for i in 0..n - 1 {
        let h = arc[i + 1] - arc[i];
        v2[i + 1] = (v2[i] + 2.0 * h * tangential(v2[i], kappa[i])).min(cap[i + 1] * cap[i + 1]);
    }
    v2[n - 1] = 0.0;
    for i in (0..n - 1).rev() {
        let h = arc[i + 1] - arc[i];
        v2[i] = v2[i].min(v2[i + 1] + 2.0 * h * tangential(v2[i + 1], kappa[i + 1]));
    }
    (0..n - 1)
        .map(|i| 2.0 * (arc[i + 1] - arc[i]) / (v2[i].sqrt() + v2[i + 1].sqrt()))
        .sum()
}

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

fn query(waypoints: &[Point2], clearance: Option<ClearanceCheck>) -> GenerateQuery {
    GenerateQuery {
        waypoints: waypoints.to_vec(),
        timing: Timing::Limits {
            limits: limits(),
            spacing: Spacing::ChordLength,
        },
        end: EndCondition::at_rest(),
        duplicates: Duplicates::Merge,
        sample_period: 0.1,
        clearance,
        start_heading: None,
        end_heading: None,
    }
}

fn timed(q: &GenerateQuery) -> (Generated, Real) {
    let started = Instant::now();
    let g = generate(q, 10_000_000, 1e-4).unwrap();
    (g, started.elapsed().as_secs_f64())
}

struct Row {
    ratio: Real,
    repair_ratio: Option<Real>,
}

fn case(name: &str, map: &WorkspaceMap, start: Point2, goal: Point2) -> Option<Row> {
    let cs = ConfigSpace::build(map, &footprint()).ok()?;
    let PlanOutcome::Found { waypoints, .. } = cs.plan(start, goal, Algorithm::AStar).ok()? else {
        return None;
    };
    let space = || FreeSpace::build(map, &footprint()).unwrap();
    let check = |policy| {
        Some(ClearanceCheck {
            space: space(),
            policy,
            margin: 0.0,
        })
    };
    let (plain, _) = timed(&query(&waypoints, check(ClearancePolicy::Report)));
    let (repaired, seconds) = timed(&query(&waypoints, check(ClearancePolicy::Repair)));
    let t = repaired.summary.duration;
    let star = t_star(repaired.exact.curve(), &limits());
    let repair_ratio = (repaired.repair_knots > 0).then(|| t / plain.summary.duration);
    println!(
        "| {name} | ({:.2}, {:.2}) → ({:.2}, {:.2}) | {} | {:.2} | {} | {:.2} | {:.2} | {:.3} | {} | {:.4} | {:.2} |",
        start.x,
        start.y,
        goal.x,
        goal.y,
        waypoints.len(),
        repaired.summary.length,
        repaired.repair_knots,
        t,
        star,
        t / star,
        repair_ratio.map_or("—".to_string(), |r| format!("{r:.3}")),
        repaired.summary.min_clearance.unwrap_or(Real::NAN),
        seconds * 1e3,
    );
    Some(Row {
        ratio: t / star,
        repair_ratio,
    })
}

fn arg(name: &str, default: u64) -> u64 {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let seed = arg("--seed", 17);
    let rooms = arg("--rooms", 8) as usize;
    println!(
        "Limits 0.3 m/s, 0.3 m/s², 0.87 rad/s, wheels 10 rad/s (r 0.05 m, b 0.09 m); AmigoBot square footprint + 5 cm; clamped, chord length, REPAIR"
    );
    println!(
        "| map | start → goal | vertices | length (m) | repair knots | T (s) | T* (s) | T/T* | T repaired / unrepaired | min clearance (m) | generate (ms) |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut rows = Vec::new();
    let (thesis, _, goal) = load("thesis");
    for start in [
        (1.2, 0.0),
        (0.9, 0.3),
        (-0.1, 0.45),
        (1.315, -0.148),
        (0.95, -0.35),
        (1.5, 1.5),
        (-1.5, -1.5),
    ] {
        rows.extend(case("thesis", &thesis, Point2::new(start.0, start.1), goal));
    }
    for name in ["maze_50", "maze_200", "random_50", "random_200"] {
        let (map, start, goal) = load(name);
        rows.extend(case(name, &map, start, goal));
    }
    let mut rng = Rng(seed);
    for r in 0..rooms {
        let (w, h) = (rng.uniform(5.0, 9.0), rng.uniform(4.0, 7.0));
        let spec = RoomSpec {
            width: w,
            depth: h,
            obstacles: 6 + r % 6,
            ..RoomSpec::default()
        };
        let map = room(&mut rng, &spec);
        let mut found = 0;
        let mut tries = 0;
        while found < 3 && tries < 50 {
            tries += 1;
            let s = Point2::new(rng.uniform(0.3, w - 0.3), rng.uniform(0.3, h - 0.3));
            let g = Point2::new(rng.uniform(0.3, w - 0.3), rng.uniform(0.3, h - 0.3));
            if let Some(row) = case(&format!("room {r} ({w:.1} × {h:.1} m)"), &map, s, g) {
                rows.push(row);
                found += 1;
            }
        }
    }
    let worst = rows.iter().map(|r| r.ratio).fold(0.0, Real::max);
    let worst_repair = rows
        .iter()
        .filter_map(|r| r.repair_ratio)
        .fold(0.0, Real::max);
    println!();
    println!(
        "{} trajectories: worst T/T* {worst:.3}; worst repaired/unrepaired duration {worst_repair:.3}",
        rows.len()
    );

    // Generation time of a 100-waypoint trajectory with the clearance check.
    let (map, start, goal) = load("random_200");
    let fp = Footprint::disc(0.18);
    let cs = ConfigSpace::build(&map, &fp).unwrap();
    let PlanOutcome::Found { waypoints, .. } = cs.plan(start, goal, Algorithm::AStar).unwrap()
    else {
        panic!("no path on random_200")
    };
    let points = densify(&waypoints, 100);
    let space = FreeSpace::build(&map, &fp).unwrap();
    let mut times = Vec::new();
    for _ in 0..21 {
        let q = query(
            &points,
            Some(ClearanceCheck {
                space: space.clone(),
                policy: ClearancePolicy::Repair,
                margin: 0.0,
            }),
        );
        let (g, s) = timed(&q);
        std::hint::black_box(g);
        times.push(s);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{}-waypoint trajectory on random_200 with the clearance check (grown map built once): median {:.2} ms over 21 runs",
        points.len(),
        times[10] * 1e3
    );
}
