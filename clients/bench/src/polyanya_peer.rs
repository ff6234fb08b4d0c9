//! Polyanya (Cui, Harabor and Grastien, IJCAI 2017; the `polyanya` crate, f32) as an
//! in-process peer of the planner benchmark (issue #21), on the same polygons: the map's
//! bounds as the outer edge and its obstacles, a point robot (a disc is the crate's agent
//! radius, 16 segments). A benchmark-only dependency: the planner never links it.
//!
//! Timed: triangulation + mesh + bake + the first path (a fresh mesh each sample), and a
//! repeated path on the baked mesh. Its length is compared with rumbo's to f32 precision.

use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use glam::Vec2;
use polyanya::{Mesh, Triangulation};
use serde::Serialize;

use crate::maps::BenchMap;
use crate::stats::Summary;

/// Lengths of an f32 mesh agree with rumbo's f64 ones to about this (relative).
pub(crate) const F32_LENGTH_TOL: f64 = 1e-5;

/// Polyanya's numbers on one map.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct PolyanyaResult {
    /// Triangulation + mesh + bake + first path (s).
    pub first_plan_s: Summary,
    /// A path on the baked mesh (s).
    pub repeated_plan_s: Summary,
    /// The path's length (m).
    pub length: f64,
    /// Polygons of the mesh.
    pub polygons: usize,
}

fn v(p: [f64; 2]) -> Vec2 {
    Vec2::new(p[0] as f32, p[1] as f32)
}

fn mesh(map: &BenchMap, radius: f64) -> Mesh {
    let [x0, y0, x1, y1] = map.bounds;
    let mut triangulation =
        Triangulation::from_outer_edges(&[v([x0, y0]), v([x1, y0]), v([x1, y1]), v([x0, y1])]);
    triangulation.add_obstacles(
        map.obstacles
            .iter()
            .map(|o| o.iter().map(|&p| v(p)).collect::<Vec<_>>()),
    );
    if radius > 0.0 {
        triangulation.set_agent_radius(radius as f32);
        triangulation.set_agent_radius_segments(16);
    }
    let mut mesh = triangulation.as_navmesh();
    mesh.bake();
    mesh
}

/// Measures `map` with a disc of `radius` (0: a point): `first` samples of the first path
/// (at least one, more while they fit in `budget`), `repeats` repeated paths.
pub(crate) fn run(
    map: &BenchMap,
    radius: f64,
    first_max: usize,
    budget: Duration,
    repeats: usize,
) -> Result<PolyanyaResult> {
    let (start, goal) = (v(map.start), v(map.goal));
    let started = Instant::now();
    let mut first = Vec::new();
    let mut last = None;
    while first.is_empty() || (first.len() < first_max && started.elapsed() < budget) {
        let t0 = Instant::now();
        let m = mesh(map, radius);
        let path = m.path(start, goal);
        first.push(t0.elapsed().as_secs_f64());
        last = Some((m, path));
    }
    let (m, path) = last.expect("one sample at least");
    let Some(path) = path else {
        bail!("{}: polyanya found no path", map.name);
    };
    let mut repeated = Vec::with_capacity(repeats);
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        let again = m.path(start, goal);
        repeated.push(t0.elapsed().as_secs_f64());
        std::hint::black_box(again);
    }
    Ok(PolyanyaResult {
        first_plan_s: Summary::of(first),
        repeated_plan_s: Summary::of(repeated),
        length: f64::from(path.length),
        polygons: m.layers.iter().map(|l| l.polygons.len()).sum(),
    })
}
