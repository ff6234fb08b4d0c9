//! Oracle test: start→goal lengths on the benchmark maps equal the lengths published by
//! pyvisgraph, extremitypathfinder and an exact shapely reference (to 1e-9 relative).
//! Every map runs on every `cargo test`, random_1000 (5460 vertices) included.

mod common;

use approx::assert_relative_eq;
use rumbo_geometry::{Algorithm, ConfigSpace, Footprint, PlanOutcome};
use rumbo_math::Point2;

fn check(name: &str) {
    let expected = common::PUBLISHED
        .iter()
        .find(|(n, _)| *n == name)
        .unwrap()
        .1;
    let (map, start, goal) = common::load(name);
    let cs = ConfigSpace::build(&map, &Footprint::point()).unwrap();
    for alg in [Algorithm::AStar, Algorithm::Dijkstra] {
        match cs.plan(start, goal, alg).unwrap() {
            PlanOutcome::Found {
                waypoints, length, ..
            } => {
                assert_relative_eq!(length, expected, max_relative = 1e-9);
                let poly: f64 = waypoints.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
                assert_relative_eq!(poly, length, max_relative = 1e-12);
                assert_eq!(waypoints[0], start);
                assert_eq!(*waypoints.last().unwrap(), goal);
                for w in waypoints.windows(2) {
                    assert!(
                        cs.segment_is_free(w[0], w[1]),
                        "{name}: segment {w:?} not free"
                    );
                }
            }
            other => panic!("{name}: {other:?}"),
        }
    }
}

#[test]
fn thesis_map_path_and_length() {
    check("thesis");
    let (map, start, goal) = common::load("thesis");
    let cs = ConfigSpace::build(&map, &Footprint::point()).unwrap();
    let PlanOutcome::Found { waypoints, .. } = cs.plan(start, goal, Algorithm::Dijkstra).unwrap()
    else {
        panic!()
    };
    let expected = [
        (1.2, 0.0),
        (0.35, -0.3),
        (-0.15, -0.25),
        (-0.55, -0.2),
        (-1.0, 0.0),
    ];
    assert_eq!(waypoints.len(), expected.len(), "{waypoints:?}");
    for (w, &(x, y)) in waypoints.iter().zip(&expected) {
        assert_eq!(*w, Point2::new(x, y));
    }
}

#[test]
fn random_10() {
    check("random_10");
}

#[test]
fn random_50() {
    check("random_50");
}

#[test]
fn random_200() {
    check("random_200");
}

#[test]
fn maze_50() {
    check("maze_50");
}

#[test]
fn maze_200() {
    check("maze_200");
}

/// Every run: the geometry crate is optimised in dev builds too (`[profile.dev.package.
/// rumbo-geometry]` in the workspace Cargo.toml), so this takes about 2 s, not 30.
#[test]
fn random_1000() {
    check("random_1000");
}
