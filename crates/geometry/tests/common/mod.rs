//! Shared helpers for the integration tests: loading the benchmark maps.
#![allow(dead_code)]

use rumbo_geometry::{Polygon, WorkspaceMap};
use rumbo_math::Point2;
use std::path::PathBuf;

#[derive(serde::Deserialize)]
pub(crate) struct MapFile {
    pub bounds: [f64; 4],
    pub obstacles: Vec<Vec<[f64; 2]>>,
    pub start: [f64; 2],
    pub goal: [f64; 2],
}

pub(crate) fn maps_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/maps")
}

/// Loads `scenarios/maps/<name>.json` as (map, start, goal).
pub(crate) fn load(name: &str) -> (WorkspaceMap, Point2, Point2) {
    let path = maps_dir().join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let f: MapFile = serde_json::from_str(&text).expect("map json");
    let [x0, y0, x1, y1] = f.bounds;
    let map = WorkspaceMap {
        bounds: Polygon::rectangle(x0, y0, x1, y1).expect("bounds"),
        obstacles: f
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let pts = o.iter().map(|&[x, y]| Point2::new(x, y)).collect();
                (
                    format!("obstacle-{i}"),
                    Polygon::new_validated(pts).expect("obstacle"),
                )
            })
            .collect(),
    };
    (
        map,
        Point2::new(f.start[0], f.start[1]),
        Point2::new(f.goal[0], f.goal[1]),
    )
}

/// The published start→goal lengths (pyvisgraph, extremitypathfinder and a shapely
/// reference agree to 4e-16).
pub(crate) const PUBLISHED: &[(&str, f64)] = &[
    ("thesis", 2.2994373774267745),
    ("random_10", 40.03386075656788),
    ("random_50", 89.78225471378695),
    ("random_200", 179.75924499860946),
    ("random_1000", 402.26851806287885),
    ("maze_50", 63.835495967739355),
    ("maze_200", 135.04139091112899),
];
