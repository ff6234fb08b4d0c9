//! Shapely oracle (tests/oracle/gridmap_oracle.py, run with `$RUMBO_PYTHON`, else
//! `target/oracle-venv/bin/python`; FAILS with a message when neither runs the script):
//!
//! * The depot and the sandbox (unknown as obstacles, and as free), and a generated
//!   warehouse: Shapely places the required cells from the grid's origin, yaw and
//!   resolution itself, and finds no cell area outside the union of the imported obstacles
//!   (≤ 1e-9 m²), no invalid obstacle, and a measured outward offset (sampled, see the
//!   script) within the import's bound (`ImportStats::offset_bound`: the simplification's
//!   largest deviation plus the reach of the added cells).
//! * Round trips: the thesis's and random_50's obstacles lie inside the obstacles of
//!   import(export(map)) at 0.05 m and 0.1 m (area outside ≤ 1e-9 m²).

use std::path::PathBuf;

use rumbo_gridmap::synth::warehouse;
use rumbo_gridmap::{
    ImportOptions, Imported, OccupancyGrid, PolygonMap, Unknown, import, load, rasterize,
};
use rumbo_math::Point2;
use serde_json::{Value, json};

fn python() -> PathBuf {
    if let Ok(p) = std::env::var("RUMBO_PYTHON") {
        return PathBuf::from(p);
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/oracle-venv/bin/python")
}

fn run_oracle(input: &Value) -> Vec<Value> {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("input.json");
    std::fs::write(&file, input.to_string()).unwrap();
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/oracle/gridmap_oracle.py");
    let py = python();
    let out = std::process::Command::new(&py)
        .arg("-B")
        .arg(&script)
        .arg(&file)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run the Python oracle {}: {e}. Set RUMBO_PYTHON or run scripts/oracle-venv.sh", py.display())
        });
    assert!(
        out.status.success(),
        "the Python oracle failed ({}): {}. Set RUMBO_PYTHON or run scripts/oracle-venv.sh",
        py.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("oracle output is JSON")
}

fn pts(points: &[Point2]) -> Value {
    json!(points.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>())
}

/// Runs of required cells, `[x0, x1, y]` in the grid frame.
fn runs(required: &[bool], width: usize) -> Vec<[usize; 3]> {
    let mut out = Vec::new();
    for (y, row) in required.chunks(width).enumerate() {
        let mut x = 0;
        while x < width {
            if row[x] {
                let start = x;
                while x < width && row[x] {
                    x += 1;
                }
                out.push([start, x, y]);
            } else {
                x += 1;
            }
        }
    }
    out
}

fn cover_case(name: &str, grid: &OccupancyGrid, m: &Imported) -> Value {
    let o = grid.origin();
    json!({
        "kind": "cover",
        "name": name,
        "resolution": grid.resolution(),
        "origin": [o.x, o.y, o.theta],
        "runs": runs(&m.required, grid.width()),
        "obstacles": m.map.obstacles.iter().map(|(_, p)| pts(p)).collect::<Vec<_>>(),
    })
}

#[test]
fn imported_maps_cover_every_cell() {
    let maps = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/maps/ros");
    let d = ImportOptions::default();
    let free = ImportOptions {
        unknown: Unknown::Free,
        ..d
    };
    let mut cases = Vec::new();
    let mut bounds = Vec::new();
    for (name, options) in [("depot", d), ("tb3_sandbox", d), ("tb3_sandbox", free)] {
        let (grid, m) = load(&maps.join(format!("{name}.yaml")), &options).unwrap();
        let label = format!("{name} (unknown {:?})", options.unknown);
        cases.push(cover_case(&label, &grid, &m));
        bounds.push((label, m.stats.offset_bound(), m.stats.max_offset));
    }
    // A warehouse, turned, off the origin.
    let w = warehouse(300, 420, 0.04, 5);
    let turned = OccupancyGrid::new(
        w.width(),
        w.height(),
        0.04,
        rumbo_math::Pose2::new(3.0, -1.0, 0.3),
        w.cells().to_vec(),
    )
    .unwrap();
    let m = import(&turned, &d).unwrap();
    cases.push(cover_case("warehouse (turned)", &turned, &m));
    bounds.push((
        "warehouse (turned)".into(),
        m.stats.offset_bound(),
        m.stats.max_offset,
    ));

    let answers = run_oracle(&json!(cases));
    assert_eq!(answers.len(), bounds.len());
    for (a, (name, bound, simplification)) in answers.iter().zip(&bounds) {
        let uncovered = a["uncovered_area"].as_f64().unwrap();
        let offset = a["offset"].as_f64().unwrap();
        eprintln!(
            "{name}: cells {:.4} m², outside the obstacles {uncovered:.2e} m², measured outward offset {offset:.4} m (bound: simplification {simplification:.4} m, with fills {bound:.4} m)",
            a["cells_area"].as_f64().unwrap()
        );
        assert!(
            uncovered <= 1e-9,
            "{name}: {uncovered} m² of cells outside the obstacles"
        );
        assert_eq!(a["invalid"], json!([]), "{name}: invalid obstacles");
        assert!(
            offset <= bound + 1e-9,
            "{name}: offset {offset} beyond the bound {bound}"
        );
    }
}

fn map_file(name: &str) -> PolygonMap {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/maps/{name}.json"));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let b: Vec<f64> = v["bounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let p = |x: &Value| Point2::new(x[0].as_f64().unwrap(), x[1].as_f64().unwrap());
    PolygonMap {
        bounds: vec![
            Point2::new(b[0], b[1]),
            Point2::new(b[2], b[1]),
            Point2::new(b[2], b[3]),
            Point2::new(b[0], b[3]),
        ],
        obstacles: v["obstacles"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
            .map(|(k, o)| {
                (
                    format!("o{k}"),
                    o.as_array().unwrap().iter().map(p).collect(),
                )
            })
            .collect(),
    }
}

#[test]
fn import_of_export_covers_the_obstacles() {
    let mut cases = Vec::new();
    for (name, resolution) in [
        ("thesis", 0.05),
        ("thesis", 0.1),
        ("random_50", 0.1),
        ("maze_50", 0.1),
    ] {
        let map = map_file(name);
        let grid = rasterize(&map, resolution, 1 << 24).unwrap();
        let back = import(&grid, &ImportOptions::default()).unwrap();
        cases.push(json!({
            "kind": "contains",
            "name": format!("{name} at {resolution} m"),
            "inner": map.obstacles.iter().map(|(_, p)| pts(p)).collect::<Vec<_>>(),
            "outer": back.map.obstacles.iter().map(|(_, p)| pts(p)).collect::<Vec<_>>(),
        }));
    }
    for a in run_oracle(&json!(cases)) {
        let outside = a["outside_area"].as_f64().unwrap();
        eprintln!(
            "{}: {:.3} m² of obstacles, {outside:.2e} m² outside import(export(map))",
            a["name"],
            a["inner_area"].as_f64().unwrap()
        );
        assert!(outside <= 1e-9, "{}: {outside} m² outside", a["name"]);
    }
}
