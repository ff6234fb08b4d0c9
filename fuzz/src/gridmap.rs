//! `gridmap_load`: a ROS map_server map given as bytes (its YAML and its image file)
//! through rumbo-gridmap: the YAML's checks, the image's decoding under a cell bound, and
//! the import into polygons.
//!
//! Input: a little-endian u16 n, then n bytes of YAML (read as UTF-8, lossily), then the
//! image file's bytes (PGM or PNG; at most 128 × 128 cells are decoded).
//!
//! Checks, besides "never panics" (errors must render):
//! - an imported map's obstacles are simple rings covering every occupied cell they must
//!   (`verify::uncovered_cells`), as docs/rosmap.md guarantees;
//! - the map validates as the planner validates a map (`rumbo_edge::validate_map`).

use std::path::Path;

use rumbo_edge::{RawMap, validate_map};
use rumbo_gridmap::verify::{is_simple, uncovered_cells};
use rumbo_gridmap::{ImportOptions, MapYaml, OccupancyGrid, import};

/// The most cells an input's image may have.
const MAX_CELLS: usize = 128 * 128;

/// One input (module documentation).
pub fn run(data: &[u8]) {
    let Some((head, rest)) = data.split_at_checked(2) else {
        return;
    };
    let n = usize::from(u16::from_le_bytes([head[0], head[1]]));
    let (yaml, image) = rest.split_at(n.min(rest.len()));
    let text = String::from_utf8_lossy(yaml);
    let yaml = match MapYaml::parse(&text, Path::new("/fuzz")) {
        Ok(y) => y,
        Err(e) => return drop(e.to_string()),
    };
    let grid = match OccupancyGrid::from_yaml_and_image(&yaml, image, MAX_CELLS) {
        Ok(g) => g,
        Err(e) => return drop(e.to_string()),
    };
    let imported = match import(&grid, &ImportOptions::default()) {
        Ok(m) => m,
        Err(e) => return drop(e.to_string()),
    };
    for (k, ring) in imported.rings.iter().enumerate() {
        assert!(is_simple(ring), "obstacle {k} is not simple");
    }
    let uncovered = uncovered_cells(
        &imported.required,
        grid.width(),
        grid.height(),
        &imported.rings,
    );
    assert!(
        uncovered.is_empty(),
        "cells outside the obstacles: {uncovered:?}"
    );
    let raw = RawMap {
        id: "fuzz".into(),
        bounds: imported.map.bounds.clone(),
        obstacles: imported.map.obstacles.clone(),
    };
    if let Err(e) = validate_map(&raw, "map") {
        panic!("an imported map does not validate: {e}");
    }
}
