//! Oracle test of the navigation-mesh search ([`NavMesh::plan`]) against the visibility-graph
//! search ([`ConfigSpace::plan`] with A*, itself checked against pyvisgraph,
//! extremitypathfinder and shapely in `published_maps.rs` and `shapely_oracle.rs`): on the
//! benchmark maps, rooms and grids, with a point, a disc and two polygon footprints, for
//! hundreds of random free start/goal pairs per map, the lengths agree to 1e-12 relative,
//! NoPath comes exactly when the graph says NoPath, and every segment of the mesh's path is
//! free ([`ConfigSpace::segment_is_free`]).

mod common;
mod strategies;

use rumbo_geometry::rooms::{self, RoomSpec};
use rumbo_geometry::{
    Algorithm, ConfigSpace, Footprint, NavMesh, PlanOutcome, Polygon, WorkspaceMap,
};
use rumbo_math::Point2;

/// What one comparison saw.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    queries: usize,
    found: usize,
    no_path: usize,
    worst: f64,
}

fn amigobot() -> Footprint {
    Footprint::polygon(Polygon::rectangle(-0.18, -0.18, 0.18, 0.18).unwrap())
}

fn pentagon() -> Footprint {
    let pts = [
        (0.25, 0.0),
        (0.05, 0.15),
        (-0.12, 0.12),
        (-0.15, -0.05),
        (0.02, -0.16),
    ];
    Footprint::polygon(
        Polygon::new_convex(pts.iter().map(|&(x, y)| Point2::new(x, y)).collect()).unwrap(),
    )
}

fn footprints() -> Vec<(&'static str, Footprint)> {
    vec![
        ("point", Footprint::point()),
        ("disc 0.18", Footprint::disc(0.18)),
        ("amigobot", amigobot()),
        ("pentagon", pentagon()),
    ]
}

/// A random free point of `cs` (uniform in the bounds' box, rejected until free).
fn free_point(cs: &ConfigSpace, rng: &mut common::Rng) -> Point2 {
    let (lo, hi) = cs.shrunk_bounds().aabb();
    loop {
        let p = Point2::new(
            lo.x + (hi.x - lo.x) * rng.next(),
            lo.y + (hi.y - lo.y) * rng.next(),
        );
        if cs.is_free(p) {
            return p;
        }
    }
}

/// Plans `queries` random pairs (and `extra` given ones) with both searches and asserts
/// they agree.
fn compare(
    name: &str,
    map: &WorkspaceMap,
    fp: &Footprint,
    queries: usize,
    extra: &[(Point2, Point2)],
    seed: u64,
) -> Tally {
    let cs = ConfigSpace::build(map, fp).unwrap();
    let mesh = NavMesh::from_config_space(&cs).unwrap();
    let mut rng = common::Rng(seed);
    let mut pairs: Vec<(Point2, Point2)> = extra
        .iter()
        .copied()
        .filter(|&(s, g)| cs.is_free(s) && cs.is_free(g))
        .collect();
    for _ in 0..queries {
        let s = free_point(&cs, &mut rng);
        let g = free_point(&cs, &mut rng);
        pairs.push((s, g));
    }
    let mut t = Tally::default();
    for (s, g) in pairs {
        t.queries += 1;
        let vg = cs.plan(s, g, Algorithm::AStar).unwrap();
        let nm = mesh.plan(s, g).unwrap();
        match (&vg, &nm) {
            (
                PlanOutcome::Found { length: a, .. },
                PlanOutcome::Found {
                    length: b,
                    waypoints,
                    ..
                },
            ) => {
                t.found += 1;
                let rel = (a - b).abs() / a.max(1e-300);
                t.worst = t.worst.max(rel);
                assert!(
                    rel <= 1e-12,
                    "{name}: lengths differ for {s:?} → {g:?}: graph {a}, mesh {b} ({rel:e})\n\
                     graph {vg:?}\nmesh {nm:?}"
                );
                assert_eq!(waypoints[0], s);
                assert_eq!(*waypoints.last().unwrap(), g);
                for w in waypoints.windows(2) {
                    assert!(
                        cs.segment_is_free(w[0], w[1]),
                        "{name}: segment {w:?} of the mesh path is not free ({s:?} → {g:?})"
                    );
                }
            }
            (PlanOutcome::NoPath { .. }, PlanOutcome::NoPath { .. }) => t.no_path += 1,
            _ => panic!("{name}: {s:?} → {g:?}: graph {vg:?}, mesh {nm:?}"),
        }
    }
    t
}

fn report(what: &str, t: Tally) {
    eprintln!(
        "{what}: {} queries, {} found, {} no path, largest relative length difference {:e}",
        t.queries, t.found, t.no_path, t.worst
    );
}

#[test]
fn thesis_and_small_maps_agree_with_the_visibility_graph() {
    for name in [
        "thesis",
        "random_10",
        "random_50",
        "maze_50",
        "nonconvex_25",
    ] {
        let (map, start, goal) = common::load(name);
        for (fname, fp) in footprints() {
            let t = compare(
                &format!("{name}/{fname}"),
                &map,
                &fp,
                200,
                &[(start, goal)],
                7,
            );
            report(&format!("{name}/{fname}"), t);
        }
    }
}

#[test]
fn published_maps_agree_with_the_visibility_graph() {
    for name in ["random_200", "maze_200", "random_1000"] {
        let (map, start, goal) = common::load(name);
        for (fname, fp) in footprints() {
            if name == "random_1000" && fname != "point" {
                continue; // a disc's graph of 37,460 nodes takes minutes
            }
            let what = format!("{name}/{fname}");
            report(&what, compare(&what, &map, &fp, 300, &[(start, goal)], 11));
        }
    }
}

#[test]
fn rooms_and_grids_agree_with_the_visibility_graph() {
    let spec = RoomSpec {
        obstacles: 40,
        ..RoomSpec::default()
    };
    for seed in 0..6 {
        let map = rooms::room(&mut rooms::Rng(seed), &spec);
        for (fname, fp) in footprints() {
            let what = format!("room {seed}/{fname}");
            report(&what, compare(&what, &map, &fp, 150, &[], seed));
        }
    }
    let grid = rooms::square_grid(12, 10);
    // Corner to corner and along the lattice's lines (paths through rows of vertices).
    let lines = [
        (Point2::new(0.05, 0.05), Point2::new(11.95, 9.95)),
        (Point2::new(0.0, 0.3), Point2::new(12.0, 0.3)),
        (Point2::new(0.3, 0.0), Point2::new(0.3, 10.0)),
        (Point2::new(0.0, 0.0), Point2::new(10.0, 10.0)),
        (Point2::new(0.7, 0.3), Point2::new(11.3, 9.7)),
    ];
    for (fname, fp) in footprints() {
        let what = format!("square grid 12 × 10/{fname}");
        report(&what, compare(&what, &grid, &fp, 300, &lines, 3));
    }
}

/// A row of boxes across the room: overlapping the bounds' sides it seals the room in two
/// (NoPath on both searches); ending exactly on them it leaves two zero-width passages
/// along the bounds (the free space is the bounds less the *interior* of the obstacles, so
/// the bounds' boundary under the end boxes is free) that both searches take; with a box
/// missing it has a doorway.
#[test]
fn walls_of_boxes_seal_leave_wall_passages_or_doorways() {
    let wall = |x0: f64, n: usize, open: Option<usize>| WorkspaceMap {
        bounds: Polygon::rectangle(0.0, 0.0, 10.0, 6.0).unwrap(),
        obstacles: (0..n)
            .filter(|&i| Some(i) != open)
            .map(|i| {
                let x = x0 + i as f64;
                (
                    format!("b{i}"),
                    Polygon::rectangle(x, 2.0, x + 1.0, 3.0).unwrap(),
                )
            })
            .collect(),
    };
    let (s, g) = (Point2::new(5.0, 0.5), Point2::new(5.0, 5.5));
    let sealed = wall(-0.5, 11, None);
    let t = compare("sealed", &sealed, &Footprint::point(), 50, &[(s, g)], 1);
    assert!(t.no_path > 0, "{t:?}");
    assert!(
        NavMesh::build(&sealed, &Footprint::point())
            .unwrap()
            .stats()
            .split_vertices
            > 0
    );
    let touching = wall(0.0, 10, None);
    let mesh = NavMesh::build(&touching, &Footprint::point()).unwrap();
    assert_eq!(mesh.stats().wall_passages, 2);
    let t = compare(
        "wall passages",
        &touching,
        &Footprint::point(),
        50,
        &[(s, g)],
        1,
    );
    assert_eq!(t.no_path, 0, "{t:?}");
    // Starts and goals on the passages themselves, and at their ends.
    let on = [
        (Point2::new(0.0, 2.5), Point2::new(10.0, 2.2)),
        (Point2::new(0.0, 2.5), s),
        (g, Point2::new(10.0, 3.0)),
        (Point2::new(0.0, 2.0), Point2::new(0.0, 3.0)),
        (Point2::new(0.0, 2.2), Point2::new(0.0, 2.7)),
    ];
    let t = compare(
        "on wall passages",
        &touching,
        &Footprint::point(),
        0,
        &on,
        1,
    );
    assert_eq!((t.queries, t.no_path), (on.len(), 0), "{t:?}");
    let t = compare(
        "doorway",
        &wall(-0.5, 11, Some(3)),
        &Footprint::point(),
        50,
        &[(s, g)],
        1,
    );
    assert_eq!(t.no_path, 0, "{t:?}");
}

/// proptest on degenerate maps (tests/strategies: lattice boxes and Ls that overlap, touch
/// and line up, rows of boxes, lattice polygons; starts and goals on the lattice), mesh
/// against graph. Regressions: tests/mesh_oracle.proptest-regressions; more cases with
/// `MESH_CASES=2000`.
#[test]
fn the_mesh_search_agrees_with_the_graph_on_degenerate_maps() {
    use proptest::prelude::*;
    use proptest::test_runner::{FileFailurePersistence, TestCaseError, TestRunner};
    use std::cell::Cell;
    let cases = std::env::var("MESH_CASES").map_or(160, |c| c.parse().expect("MESH_CASES"));
    let regressions = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/mesh_oracle.proptest-regressions"
    );
    let mut runner = TestRunner::new(ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(regressions))),
        ..ProptestConfig::default()
    });
    let (checked, found) = (Cell::new(0usize), Cell::new(0usize));
    let strategy = (
        strategies::degenerate_map(),
        strategies::mesh_footprint(),
        prop::collection::vec((strategies::mesh_point(), strategies::mesh_point()), 8..24),
    );
    runner
        .run(&strategy, |(map, fp, queries)| {
            let cs = ConfigSpace::build(&map, &fp)
                .map_err(|e| TestCaseError::fail(format!("the map does not build: {e}")))?;
            let mesh = NavMesh::from_config_space(&cs)
                .map_err(|e| TestCaseError::fail(format!("the mesh does not build: {e}")))?;
            for (s, g) in queries {
                if !cs.is_free(s) || !cs.is_free(g) {
                    continue;
                }
                checked.set(checked.get() + 1);
                let vg = cs.plan(s, g, Algorithm::AStar).unwrap();
                let nm = mesh.plan(s, g).unwrap();
                match (&vg, &nm) {
                    (
                        PlanOutcome::Found { length: a, .. },
                        PlanOutcome::Found {
                            length: b,
                            waypoints,
                            ..
                        },
                    ) => {
                        found.set(found.get() + 1);
                        prop_assert!(
                            (a - b).abs() <= 1e-12 * a.max(1e-300),
                            "{s:?} → {g:?}: graph {vg:?}, mesh {nm:?}"
                        );
                        for w in waypoints.windows(2) {
                            prop_assert!(cs.segment_is_free(w[0], w[1]), "segment {w:?} not free");
                        }
                    }
                    (PlanOutcome::NoPath { .. }, PlanOutcome::NoPath { .. }) => {}
                    _ => prop_assert!(false, "{s:?} → {g:?}: graph {vg:?}, mesh {nm:?}"),
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "degenerate maps: {cases} cases, {} queries with free ends, {} found",
        checked.get(),
        found.get()
    );
    assert!(
        checked.get() >= 4 * cases as usize,
        "too few queries had free ends"
    );
}

/// Regression (found by the proptest above): a goal on a grown obstacle's edge next to a
/// rounded crossing of two parts' edges lies an ulp outside the mesh's triangle there; it is
/// located in the nearest free triangle and seen within its rounding.
#[test]
fn a_goal_on_an_edge_beside_a_rounded_crossing_is_reached() {
    let poly = |v: &[(f64, f64)]| {
        Polygon::new_validated(v.iter().map(|&(x, y)| Point2::new(x, y)).collect()).unwrap()
    };
    let map = WorkspaceMap {
        bounds: Polygon::rectangle(0.0, 0.0, 20.0, 20.0).unwrap(),
        obstacles: vec![
            (
                "l".into(),
                poly(&[
                    (2., 14.),
                    (5., 14.),
                    (5., 15.),
                    (3., 15.),
                    (3., 16.),
                    (2., 16.),
                ]),
            ),
            (
                "box".into(),
                poly(&[(4., 15.), (5., 15.), (5., 18.), (4., 18.)]),
            ),
        ],
    };
    let goal = Point2::new(3.75, 17.25);
    let pairs = [
        (Point2::new(0.5, 0.5), goal),
        (Point2::new(6.5, 0.5), goal),
        (goal, Point2::new(6.5, 0.5)),
    ];
    let t = compare("rounded crossing", &map, &pentagon(), 0, &pairs, 1);
    assert_eq!((t.queries, t.found), (3, 3), "{t:?}");
}

/// A checkerboard of unit boxes touching at their corners: every way across passes through
/// pinch points (free: the boxes only meet at a point), often several in a straight line;
/// starts and goals at corners, on edges and inside the free squares.
#[test]
fn a_checkerboard_is_crossed_through_its_pinch_points() {
    let n = 8;
    let map = WorkspaceMap {
        bounds: Polygon::rectangle(0.0, 0.0, n as f64, n as f64).unwrap(),
        obstacles: (0..n)
            .flat_map(|j| (0..n).map(move |i| (i, j)))
            .filter(|(i, j)| (i + j) % 2 == 0)
            .map(|(i, j)| {
                let (x, y) = (i as f64, j as f64);
                (
                    format!("c{i}-{j}"),
                    Polygon::rectangle(x, y, x + 1.0, y + 1.0).unwrap(),
                )
            })
            .collect(),
    };
    let p = |x: f64, y: f64| Point2::new(x, y);
    let pairs = [
        (p(1.5, 0.5), p(6.5, 7.5)),
        (p(1.0, 0.0), p(8.0, 7.0)),
        (p(1.0, 1.0), p(7.0, 7.0)),
        (p(1.2, 0.5), p(7.5, 6.2)),
        (p(0.5, 1.5), p(7.5, 0.5)),
        (p(3.0, 2.0), p(3.0, 6.0)),
        (p(1.5, 0.0), p(1.5, 8.0)),
        (p(0.0, 1.0), p(8.0, 1.0)),
    ];
    let t = compare("checkerboard", &map, &Footprint::point(), 300, &pairs, 5);
    report("checkerboard/point", t);
    assert!(t.found > pairs.len(), "{t:?}");
}

/// Regression (found by the proptest above): overlapping coarse discs' grown parts made
/// spade's own splitting of crossing constraints fail an internal assertion; the mesh now
/// splits crossings itself before the triangulation.
#[test]
fn overlapping_grown_parts_with_near_coincident_crossings_triangulate() {
    let poly = |v: &[(f64, f64)]| {
        Polygon::new_validated(v.iter().map(|&(x, y)| Point2::new(x, y)).collect()).unwrap()
    };
    let map = WorkspaceMap {
        bounds: Polygon::rectangle(0.0, 0.0, 20.0, 20.0).unwrap(),
        obstacles: vec![
            (
                "o0".into(),
                poly(&[(7.0, 12.5), (8.5, 11.0), (8.5, 11.5), (8.0, 12.5)]),
            ),
            ("o1".into(), poly(&[(4.0, 4.0), (5.5, 4.5), (4.0, 5.0)])),
            ("o2".into(), poly(&[(11.5, 4.5), (12.0, 4.5), (11.5, 5.0)])),
            (
                "o3".into(),
                poly(&[(6.5, 11.0), (7.0, 9.5), (8.5, 11.0), (7.5, 12.0)]),
            ),
            ("o4".into(), poly(&[(7.5, 11.0), (10.0, 9.5), (10.5, 11.5)])),
        ],
    };
    let mut disc = Footprint::disc(0.3);
    disc.max_circle_error = 1.0;
    let t = compare("near-coincident crossings", &map, &disc, 200, &[], 2);
    report("near-coincident crossings", t);
    assert!(NavMesh::build(&map, &disc).unwrap().stats().split_vertices > 0);
}
