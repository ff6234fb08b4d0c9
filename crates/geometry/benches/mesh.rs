//! Navigation mesh against visibility graph (docs/mesh.md, "Cost"): for random_200,
//! random_1000 and the 60 × 60 and 90 × 90 square grids (14,400 and 32,400 obstacle
//! vertices), point robot and a 0.18 m disc: growth, mesh build, first plan (growth + mesh +
//! search), repeated search (median of one query; mean of 100 random free pairs), the mesh's
//! size and memory; beside the visibility graph's build + first search where it has at most
//! 12,000 nodes. Prints a Markdown table; asserts nothing but that both searches agree.
//!
//! Run: `cargo bench -p rumbo-geometry --bench mesh` (release profile). Options (after `--`):
//! map names to restrict the run, e.g. `-- random_200 grid60`.

#[path = "../tests/common/mod.rs"]
mod common;

use common::Rng;
use rumbo_geometry::rooms::square_grid;
use rumbo_geometry::{
    Algorithm, Cancel, ConfigSpace, Footprint, FreeSpace, NavMesh, PlanOutcome, WorkspaceMap,
};
use rumbo_math::Point2;
use std::time::{Duration, Instant};

#[path = "support/timing.rs"]
mod timing;
use timing::{fmt, length, median};

/// Times `f` (at least 3 runs, up to ~1 s or `cap` runs) and returns the median.
fn time<T>(cap: usize, mut f: impl FnMut() -> T) -> Duration {
    let mut v = Vec::new();
    let t0 = Instant::now();
    while v.len() < 3 || (t0.elapsed() < Duration::from_secs(1) && v.len() < cap) {
        let t = Instant::now();
        std::hint::black_box(f());
        v.push(t.elapsed());
    }
    median(v)
}

fn main() {
    let only: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("threads: {threads}\n");
    println!(
        "| map | footprint | grown vertices | mesh vertices | triangles (free) | growth | mesh build | first plan (growth + mesh + search) | repeated search | mean of 100 random | expanded | mesh memory | graph build + first search | length | graph length |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut maps: Vec<(String, WorkspaceMap, Point2, Point2)> = Vec::new();
    for name in ["random_200", "random_1000"] {
        let (map, s, g) = common::load(name);
        maps.push((name.into(), map, s, g));
    }
    for n in [60usize, 90] {
        let far = n as f64 - 1.0;
        maps.push((
            format!("grid{n}"),
            square_grid(n, n),
            Point2::new(1.0, 1.0),
            Point2::new(far, far - 1.0),
        ));
    }
    for (name, map, start, goal) in &maps {
        if !only.is_empty() && !only.iter().any(|o| o == name) {
            continue;
        }
        for (fname, fp) in [
            ("point", Footprint::point()),
            ("disc 0.18", Footprint::disc(0.18)),
        ] {
            // First plan, cold.
            let t0 = Instant::now();
            let space = FreeSpace::build(map, &fp).unwrap();
            let t_grow_first = t0.elapsed();
            let mesh = NavMesh::from_free_space(space, &Cancel::never()).unwrap();
            let t_mesh_first = t0.elapsed() - t_grow_first;
            let first = mesh.plan(*start, *goal).unwrap();
            let t_first = t0.elapsed();
            let _ = (t_grow_first, t_mesh_first);
            let t_grow = time(20, || FreeSpace::build(map, &fp).unwrap());
            let t_mesh = time(20, || {
                NavMesh::from_free_space(mesh.free_space().clone(), &Cancel::never()).unwrap()
            });
            let t_search = time(10_000, || mesh.plan(*start, *goal).unwrap());
            let expanded = match &first {
                PlanOutcome::Found { expanded, .. } => *expanded,
                PlanOutcome::NoPath { .. } => 0,
            };
            // 100 random free pairs.
            let mut rng = Rng(11);
            let fs = mesh.free_space();
            let (lo, hi) = fs.shrunk_bounds().aabb();
            let mut point = || loop {
                let p = Point2::new(
                    lo.x + (hi.x - lo.x) * rng.next(),
                    lo.y + (hi.y - lo.y) * rng.next(),
                );
                if fs.is_free(p) {
                    return p;
                }
            };
            let pairs: Vec<(Point2, Point2)> = (0..100).map(|_| (point(), point())).collect();
            let t = Instant::now();
            for &(s, g) in &pairs {
                std::hint::black_box(mesh.plan(s, g).unwrap());
            }
            let t_random = t.elapsed() / pairs.len() as u32;
            let st = mesh.stats();
            let grown: usize = fs
                .grown_obstacles()
                .iter()
                .flat_map(|o| o.parts.iter())
                .map(|p| p.len())
                .sum();
            let (graph, graph_len) = if grown <= 12_000 {
                let t = Instant::now();
                let cs = ConfigSpace::build(map, &fp).unwrap();
                let o = cs.plan(*start, *goal, Algorithm::AStar).unwrap();
                let d = t.elapsed();
                for &(s, g) in pairs.iter().take(20) {
                    let (a, b) = (
                        length(&cs.plan(s, g, Algorithm::AStar).unwrap()),
                        length(&mesh.plan(s, g).unwrap()),
                    );
                    assert!(
                        (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-9 * a,
                        "{name}/{fname}: {s:?} → {g:?}: graph {a}, mesh {b}"
                    );
                }
                (fmt(d), format!("{:.6}", length(&o)))
            } else {
                ("—".into(), "—".into())
            };
            println!(
                "| {name} | {fname} | {grown} | {} | {} ({}) | {} | {} | {} | {} | {} | {expanded} | {:.1} MB | {graph} | {:.6} | {graph_len} |",
                st.vertices,
                st.triangles,
                st.free_triangles,
                fmt(t_grow),
                fmt(t_mesh),
                fmt(t_first),
                fmt(t_search),
                fmt(t_random),
                st.memory_bytes as f64 / 1e6,
                length(&first),
            );
        }
    }
}
