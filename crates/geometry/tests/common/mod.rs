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

/// Loads `scenarios/maps/<name>.json`, or `tests/maps/<name>.json` when the scenarios
/// have no such map, as (map, start, goal).
pub(crate) fn load(name: &str) -> (WorkspaceMap, Point2, Point2) {
    load_path(&map_path(name))
}

/// The file of map `name`: `scenarios/maps/<name>.json`, else `tests/maps/<name>.json`.
pub(crate) fn map_path(name: &str) -> PathBuf {
    let shipped = maps_dir().join(format!("{name}.json"));
    if shipped.exists() {
        shipped
    } else {
        test_maps_dir().join(format!("{name}.json"))
    }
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

/// `crates/geometry/tests/maps`: maps made for the tests (each with its generator).
pub(crate) fn test_maps_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/maps")
}

/// Loads a map file as (map, start, goal).
pub(crate) fn load_path(path: &std::path::Path) -> (WorkspaceMap, Point2, Point2) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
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

/// The Python interpreter of the oracles: `$RUMBO_PYTHON`, else
/// `target/oracle-venv/bin/python` (created by `scripts/oracle-venv.sh`).
pub(crate) fn python() -> PathBuf {
    if let Ok(p) = std::env::var("RUMBO_PYTHON") {
        return PathBuf::from(p);
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/oracle-venv/bin/python")
}

/// Runs `tests/oracle/<script>` on `input` (written to a temporary file) and returns its
/// JSON output. FAILS with a message when the interpreter or the script does not run —
/// an oracle test never passes silently.
pub(crate) fn run_oracle(script: &str, tag: &str, input: &serde_json::Value) -> serde_json::Value {
    let dir = std::env::temp_dir().join(format!("rumbo-geometry-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("input.json");
    std::fs::write(&file, input.to_string()).unwrap();
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/oracle")
        .join(script);
    let py = python();
    let out = std::process::Command::new(&py)
        .arg("-B")
        .arg(&script)
        .arg(&file)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run the Python oracle {}: {e}. Set RUMBO_PYTHON or run scripts/oracle-venv.sh",
                py.display()
            )
        });
    assert!(
        out.status.success(),
        "the Python oracle failed ({}): {}. Set RUMBO_PYTHON or run scripts/oracle-venv.sh",
        py.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
    serde_json::from_slice(&out.stdout).expect("oracle output is JSON")
}

/// A tiny deterministic generator (SplitMix64) of numbers in [0, 1), for random queries
/// and polygons that are the same on every run.
pub(crate) struct Rng(pub(crate) u64);

impl Rng {
    /// The next number, uniform in [0, 1).
    pub(crate) fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}
