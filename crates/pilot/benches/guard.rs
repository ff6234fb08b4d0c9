//! What the collision guard adds to a control step (issue #18: < 50 µs): `Guard::contact`
//! at 0.3 m/s with the AmigoBot's braking (0.3 m/s², 0.1 s period: 0.18 m looked ahead,
//! 18 clearance queries) plus the clearance-based deviation bound (one query), on free
//! spaces built as the controller builds them: generated 6 m × 5 m rooms (a wall with a
//! doorway, six obstacles) and the 200- and 1000-obstacle benchmark maps, grown by the
//! AmigoBot's square. Poses are random in the free space, turn rates in ±0.87 rad/s.
//!
//! Run: `cargo bench -p rumbo-pilot --bench guard` (prints a table: the median over 7
//! runs of 20,000 steps each).

use std::sync::Arc;
use std::time::Instant;

use rumbo_geometry::rooms::{Rng, RoomSpec, room};
use rumbo_geometry::{Footprint, FreeSpace, Polygon, WorkspaceMap};
use rumbo_math::{Point2, Pose2};
use rumbo_pilot::follow::Guard;

fn load(name: &str) -> WorkspaceMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/maps")
        .join(format!("{name}.json"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    let b: Vec<f64> = json["bounds"].as_array().unwrap().iter().map(f).collect();
    let pt = |v: &serde_json::Value| Point2::new(f(&v[0]), f(&v[1]));
    let obstacles = json["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, o)| {
            (
                format!("o{i}"),
                Polygon::new_validated(o.as_array().unwrap().iter().map(pt).collect()).unwrap(),
            )
        })
        .collect();
    WorkspaceMap {
        bounds: Polygon::rectangle(b[0], b[1], b[2], b[3]).unwrap(),
        obstacles,
    }
}

/// Median µs per step of guard + deviation bound over `poses`.
fn time(space: &Arc<FreeSpace>, poses: &[(Pose2, f64)]) -> f64 {
    let s = space.clone();
    let guard = Guard {
        clearance: Arc::new(move |p| s.signed_distance(p) + 0.03),
        braking: 0.3,
        bounds_deviation: true,
    };
    let mut runs: Vec<f64> = (0..7)
        .map(|_| {
            let started = Instant::now();
            for (pose, omega) in poses {
                std::hint::black_box((guard.clearance)(Point2::new(pose.x, pose.y)));
                std::hint::black_box(guard.contact(pose, 0.3, *omega, 0.1));
            }
            started.elapsed().as_secs_f64() * 1e6 / poses.len() as f64
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    runs[runs.len() / 2]
}

fn main() {
    let footprint =
        Footprint::polygon(Polygon::rectangle(-0.18, -0.18, 0.18, 0.18).expect("a square"));
    let mut rng = Rng(18);
    let mut maps: Vec<(String, WorkspaceMap)> = (0..5)
        .map(|k| (format!("room {k}"), room(&mut rng, &RoomSpec::default())))
        .collect();
    maps.push(("random_200".into(), load("random_200")));
    maps.push(("random_1000".into(), load("random_1000")));
    println!("| map | obstacles | µs per control step (guard + deviation bound) |");
    println!("|---|---:|---:|");
    for (name, map) in &maps {
        let space = Arc::new(FreeSpace::build(map, &footprint).unwrap());
        let (lo, hi) = map.bounds.vertices().iter().fold(
            (
                Point2::new(f64::MAX, f64::MAX),
                Point2::new(f64::MIN, f64::MIN),
            ),
            |(lo, hi), v| {
                (
                    Point2::new(lo.x.min(v.x), lo.y.min(v.y)),
                    Point2::new(hi.x.max(v.x), hi.y.max(v.y)),
                )
            },
        );
        let mut poses = Vec::with_capacity(20_000);
        while poses.len() < 20_000 {
            let p = Point2::new(rng.uniform(lo.x, hi.x), rng.uniform(lo.y, hi.y));
            if space.signed_distance(p) > 0.0 {
                let theta = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
                poses.push((Pose2::new(p.x, p.y, theta), rng.uniform(-0.87, 0.87)));
            }
        }
        println!(
            "| {name} | {} | {:.2} |",
            map.obstacles.len(),
            time(&space, &poses)
        );
    }
}
