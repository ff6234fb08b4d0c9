//! What the navigator's benchmarks share: the benchmark maps (scenarios/maps).

use rumbo_geometry::{Polygon, WorkspaceMap};
use rumbo_math::Point2;

/// The benchmark map `name` with its start and goal.
pub(crate) fn load(name: &str) -> (WorkspaceMap, Point2, Point2) {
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
    (
        WorkspaceMap {
            bounds: Polygon::rectangle(b[0], b[1], b[2], b[3]).unwrap(),
            obstacles,
        },
        pt(&json["start"]),
        pt(&json["goal"]),
    )
}
