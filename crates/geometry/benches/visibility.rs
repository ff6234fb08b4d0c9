//! Benchmark table for the published maps (point robot): graph size, build time, first
//! plan (build + first A* query), repeated plans on a built `ConfigSpace`, and the mean of
//! 100 random free-point queries. Prints a Markdown table.
//!
//! Run: `cargo bench -p rumbo-geometry --bench visibility` (release profile).
//! Options (after `--`): map names to restrict the run, e.g. `-- thesis random_200`.

#[path = "../tests/common/mod.rs"]
mod common;

use common::Rng;

use rumbo_geometry::{Algorithm, ConfigSpace, Footprint, PlanOutcome};
use rumbo_math::Point2;
use std::time::{Duration, Instant};

#[path = "support/timing.rs"]
mod timing;
use timing::{fmt, length, median};

fn main() {
    let only: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("threads: {threads}\n");
    println!(
        "| map | nodes | edges | build | first plan (build + A*) | repeated A* | repeated Dijkstra | A* expanded | Dijkstra expanded | mean random A* (100) | length | published | rel. diff |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for &(name, published) in common::PUBLISHED {
        if !only.is_empty() && !only.iter().any(|o| o == name) {
            continue;
        }
        let (map, start, goal) = common::load(name);
        let fp = Footprint::point();
        // First plan, cold: build + one query.
        let t0 = Instant::now();
        let cs = ConfigSpace::build(&map, &fp).unwrap();
        let t_build_first = t0.elapsed();
        let first = cs.plan(start, goal, Algorithm::AStar).unwrap();
        let t_first = t0.elapsed();
        let _ = t_build_first;
        // Build time: median of several builds (at least 3, up to ~3 s).
        let mut builds = Vec::new();
        let tb = Instant::now();
        while builds.len() < 3 || (tb.elapsed() < Duration::from_secs(3) && builds.len() < 50) {
            let t = Instant::now();
            let c = ConfigSpace::build(&map, &fp).unwrap();
            builds.push(t.elapsed());
            std::hint::black_box(c);
        }
        let t_build = median(builds);
        let rep = |alg: Algorithm| {
            let mut v = Vec::new();
            let mut expanded = 0;
            let tr = Instant::now();
            while v.len() < 5 || (tr.elapsed() < Duration::from_secs(1) && v.len() < 10_000) {
                let t = Instant::now();
                let o = cs.plan(start, goal, alg).unwrap();
                v.push(t.elapsed());
                if let PlanOutcome::Found { expanded: e, .. } = o {
                    expanded = e;
                }
            }
            (median(v), expanded)
        };
        let (t_astar, e_astar) = rep(Algorithm::AStar);
        let (t_dijkstra, e_dijkstra) = rep(Algorithm::Dijkstra);
        // 100 random free queries (deterministic points).
        let (lo, hi) = cs.shrunk_bounds().aabb();
        let mut rng = Rng(name.len() as u64 * 7919 + 17);
        let mut pick = || loop {
            let p = Point2::new(
                lo.x + (hi.x - lo.x) * rng.next(),
                lo.y + (hi.y - lo.y) * rng.next(),
            );
            if cs.signed_distance(p) > 0.05 {
                return p;
            }
        };
        let queries: Vec<(Point2, Point2)> = (0..100).map(|_| (pick(), pick())).collect();
        let t = Instant::now();
        for &(a, b) in &queries {
            std::hint::black_box(cs.plan(a, b, Algorithm::AStar).unwrap());
        }
        let t_random = t.elapsed() / 100;
        let len = length(&first);
        let s = cs.stats();
        println!(
            "| {name} | {} | {} | {} | {} | {} | {} | {e_astar} | {e_dijkstra} | {} | {len:.12} | {published:.12} | {:.1e} |",
            s.nodes,
            s.edges,
            fmt(t_build),
            fmt(t_first),
            fmt(t_astar),
            fmt(t_dijkstra),
            fmt(t_random),
            ((len - published) / published).abs(),
        );
    }
}
