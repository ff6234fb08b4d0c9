//! What the reactive layer adds to a control step (issue #24: < 100 µs with the AmigoBot's
//! eight sonars, < 1 ms with a 360-beam lidar): as `follow::Tracker::cycle` runs it, the
//! readings turned into the echoes the map does not explain (each arc point a signed-distance
//! query on the room's free space), Evade-Obstacle's forces on the commanded twist, and the
//! stop checks along 2 s of reference (41 positions) and the braking arc. The readings are
//! `rumbo_robot::ranging`'s, cast in generated 6 m × 5 m rooms (a wall with a doorway, six
//! obstacles) with one unmapped 0.3 m box, from random free poses.
//!
//! Run: `cargo bench -p rumbo-pilot --bench reactive` (prints the median over 7 runs of
//! 2,000 steps each).

use std::time::Instant;

use rumbo_geometry::rooms::{Rng, RoomSpec, room};
use rumbo_geometry::{Footprint, FreeSpace};
use rumbo_math::{Point2, Pose2, Real};
use rumbo_pilot::reactive::{self, Range, ReactiveParams};
use rumbo_robot::{Ranger, RangingConfig, Scene};

/// One step's inputs: the pose and its readings.
struct Step {
    pose: Pose2,
    ranges: Vec<Range>,
}

fn steps(config: &RangingConfig, seed: u64, n: usize) -> (FreeSpace, Vec<Step>) {
    let mut rng = Rng(seed);
    let map = room(&mut rng, &RoomSpec::default());
    let mapped = FreeSpace::build(&map, &Footprint::point()).expect("the room");
    let grown = FreeSpace::build(&map, &Footprint::disc(0.18)).expect("the room, grown");
    let mut scene = Scene::new();
    scene.add_bounds(map.bounds.vertices()).expect("bounds");
    for (id, o) in &map.obstacles {
        scene.add_polygon(id, o.vertices()).expect("an obstacle");
    }
    // The box: somewhere well clear of the room's own obstacles.
    let c = loop {
        let c = Point2::new(rng.uniform(1.0, 5.0), rng.uniform(1.0, 4.0));
        if mapped.signed_distance(c) > 0.6 {
            break c;
        }
    };
    let h = 0.15;
    let b = [
        Point2::new(c.x - h, c.y - h),
        Point2::new(c.x + h, c.y - h),
        Point2::new(c.x + h, c.y + h),
        Point2::new(c.x - h, c.y + h),
    ];
    scene.add_polygon("unmapped box", &b).expect("the box");
    let mut ranger = Ranger::new(config.clone()).expect("the sensors");
    let mut out = Vec::new();
    let mut t = 0.0;
    while out.len() < n {
        let p = Point2::new(rng.uniform(0.3, 5.7), rng.uniform(0.3, 4.7));
        if !grown.is_free(p) || (p - c).norm() < 0.45 {
            continue;
        }
        let pose = Pose2::new(p.x, p.y, rng.uniform(-3.1, 3.1));
        t += 0.1;
        let ranges = ranger
            .scan(&scene, pose, t)
            .iter()
            .map(Range::from)
            .collect();
        out.push(Step { pose, ranges });
    }
    (mapped, out)
}

/// Median µs per step of the layer's work over `steps`.
fn time(mapped: &FreeSpace, steps: &[Step]) -> (f64, f64) {
    let params = ReactiveParams::default();
    let distance = |q: Point2| mapped.signed_distance(q);
    let mut echoes = 0usize;
    let mut runs: Vec<f64> = (0..7)
        .map(|_| {
            let started = Instant::now();
            for s in steps {
                let points =
                    reactive::unmapped_points(|_| s.pose, &s.ranges, Some(&distance), 0.05);
                echoes += points.len();
                let e = reactive::evade(&params, &s.pose, 0.3, (0.3, 0.2), &points);
                let (c, sn) = s.pose.theta.sin_cos();
                let path = (0..=40).map(|k| {
                    let d = 0.6 * Real::from(k) / 40.0;
                    Point2::new(s.pose.x + c * d, s.pose.y + sn * d)
                });
                std::hint::black_box(reactive::on_path(&params, path, &points));
                std::hint::black_box(reactive::blocking(
                    &params,
                    &s.pose,
                    (e.v, e.omega),
                    0.1,
                    0.3,
                    &points,
                ));
            }
            started.elapsed().as_secs_f64() * 1e6 / steps.len() as f64
        })
        .collect();
    runs.sort_by(Real::total_cmp);
    (runs[3], echoes as f64 / (7 * steps.len()) as f64)
}

fn main() {
    println!(
        "| sensors | readings per step | unmapped echo points per step | µs per step (median of 7 × 2,000) |"
    );
    println!("|---|---:|---:|---:|");
    let sonar = RangingConfig::amigo_sonar();
    let lidar = RangingConfig::lidar(360, std::f64::consts::TAU, Point2::new(0.1, 0.0));
    for (name, config) in [
        ("AmigoBot sonar ring (8)", sonar),
        ("lidar, 360 beams", lidar),
    ] {
        let (mapped, steps) = steps(&config, 24, 2000);
        let readings = steps[0].ranges.len();
        let (us, echoes) = time(&mapped, &steps);
        println!("| {name} | {readings} | {echoes:.1} | {us:.2} |");
    }
}
