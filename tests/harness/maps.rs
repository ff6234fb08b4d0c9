//! The benchmark maps of `scenarios/maps/` (from the peer baseline: docs/benchmarks.md), as
//! contract messages.

use rumbo_proto::common::v1 as common;

/// A benchmark map with its start and goal.
pub struct BenchMap {
    /// The map (m, map frame).
    pub map: common::Map,
    /// Where the robot starts (m).
    pub start: common::Vec2,
    /// Where it must go (m).
    pub goal: common::Vec2,
}

fn vec2(v: &serde_json::Value) -> common::Vec2 {
    common::Vec2 {
        x: v[0].as_f64().unwrap(),
        y: v[1].as_f64().unwrap(),
    }
}

/// Loads `scenarios/maps/<name>.json` under the map id `name`.
pub fn bench_map(name: &str) -> BenchMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/maps")
        .join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let b: Vec<f64> = json["bounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let bounds = common::Polygon {
        points: vec![
            common::Vec2 { x: b[0], y: b[1] },
            common::Vec2 { x: b[2], y: b[1] },
            common::Vec2 { x: b[2], y: b[3] },
            common::Vec2 { x: b[0], y: b[3] },
        ],
    };
    let obstacles = json["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, o)| common::Obstacle {
            id: format!("o{i}"),
            polygon: Some(common::Polygon {
                points: o.as_array().unwrap().iter().map(vec2).collect(),
            }),
        })
        .collect();
    BenchMap {
        map: common::Map {
            id: name.into(),
            bounds: Some(bounds),
            obstacles,
        },
        start: vec2(&json["start"]),
        goal: vec2(&json["goal"]),
    }
}
