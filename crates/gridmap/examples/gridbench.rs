//! Import numbers (docs/rosmap.md, "Numbers"): the depot and the TurtleBot3 sandbox
//! (scenarios/maps/ros) and a generated 1006 × 1674 warehouse at 0.03 m, with the default
//! options. For each: the median import time of several runs (read and decode excluded,
//! then included), vertices traced and kept, the exact per-cell check that no obstacle cell
//! lies outside the obstacles, the simplification's largest outward offset and the bound
//! on the offset of every point (fills included), and the time the planner's
//! validation (`Polygon::new_validated`, O(n²) per obstacle) takes on the result.
//!
//! `cargo run --release -p rumbo-gridmap --example gridbench` (`-- --runs N`; `--write DIR`
//! also writes the generated warehouse and a 36 m × 25 m office floor at 0.05 m there as
//! map_server maps, for timing `rumbo plan --map DIR/warehouse.yaml` cold).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use rumbo_gridmap::synth::warehouse;
use rumbo_gridmap::verify::uncovered_cells;
use rumbo_gridmap::{ImportOptions, MapYaml, OccupancyGrid, import};

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn ms(d: Duration) -> String {
    format!("{:.1}", d.as_secs_f64() * 1e3)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|k| args.get(k + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(11usize);
    let maps = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/maps/ros");
    let options = ImportOptions::default();
    let mut cases: Vec<(String, OccupancyGrid, Option<PathBuf>)> = Vec::new();
    for name in ["depot", "tb3_sandbox"] {
        let path = maps.join(format!("{name}.yaml"));
        let yaml = MapYaml::load(&path).expect("the shipped maps read");
        let grid = OccupancyGrid::from_yaml(&yaml, options.max_cells).expect("and decode");
        cases.push((name.to_owned(), grid, Some(path)));
    }
    cases.push((
        "warehouse (generated)".to_owned(),
        warehouse(1006, 1674, 0.03, 23),
        None,
    ));
    if let Some(dir) = args
        .iter()
        .position(|a| a == "--write")
        .and_then(|k| args.get(k + 1))
    {
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).expect("the output folder");
        for (name, grid) in [
            ("warehouse", warehouse(1006, 1674, 0.03, 23)),
            ("office", warehouse(720, 500, 0.05, 7)),
        ] {
            let yaml = dir.join(format!("{name}.yaml"));
            rumbo_gridmap::write_map(&grid, &yaml).expect("writes");
            println!("wrote {}", yaml.display());
        }
    }

    println!(
        "rumbo-gridmap import, default options (unknown = occupied, simplify = 1 cell, no specks dropped, holes under 0.01 m² filled), median of {runs} runs\n"
    );
    println!(
        "| map | cells | occupied / unknown | import (ms) | with read (ms) | pieces | vertices traced | vertices kept | uncovered cells | simplification offset (m) | offset bound (m) | validation (ms) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (name, grid, path) in &cases {
        let mut times = Vec::new();
        let mut imported = None;
        for _ in 0..runs {
            let t = Instant::now();
            let m = import(grid, &options).expect("imports");
            times.push(t.elapsed());
            imported = Some(m);
        }
        let imported = imported.expect("one run");
        let with_read = path.as_ref().map(|p| {
            median(
                (0..runs)
                    .map(|_| {
                        let t = Instant::now();
                        let _ = rumbo_gridmap::load(p, &options).expect("loads");
                        t.elapsed()
                    })
                    .collect(),
            )
        });
        let uncovered = uncovered_cells(
            &imported.required,
            grid.width(),
            grid.height(),
            &imported.rings,
        );
        let t = Instant::now();
        let validated = imported.map.to_workspace_map();
        let validation = t.elapsed();
        assert!(validated.is_ok(), "{name}: {:?}", validated.err());
        let s = &imported.stats;
        println!(
            "| {name} | {} × {} | {} / {} | {} | {} | {} | {} | {} | {} | {:.4} | {:.4} | {} |",
            grid.width(),
            grid.height(),
            s.occupied,
            s.unknown,
            ms(median(times)),
            with_read.map(ms).unwrap_or_else(|| "–".into()),
            s.trace.pieces,
            s.trace.vertices,
            s.vertices,
            uncovered.len(),
            s.max_offset,
            s.offset_bound(),
            ms(validation),
        );
        eprintln!(
            "{name}: pinch cells {}, specks {}, holes cut {} ({} cut edges), trace {} ms, simplify {} ms",
            s.trace.pinch_cells,
            s.trace.specks,
            s.trace.holes_cut,
            s.trace.cut_edges,
            ms(s.trace_time),
            ms(s.simplify_time)
        );
        assert!(
            uncovered.is_empty(),
            "{name}: cells outside the obstacles: {:?}",
            &uncovered[..uncovered.len().min(10)]
        );
    }
}
