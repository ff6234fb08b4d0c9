//! The two real Nav2 maps (scenarios/maps/ros): imported with the defaults and with other
//! options, every obstacle simple and accepted by the planner's validation, no occupied
//! cell outside the obstacles (exact per-cell test), the same grid from PGM P5, PGM P2 and
//! PNG, and every kind of bad YAML refused with the key and the value.

use std::path::{Path, PathBuf};

use image::{GrayImage, Luma};
use rumbo_edge::{RawMap, validate_map};
use rumbo_gridmap::verify::{is_simple, uncovered_cells};
use rumbo_gridmap::{
    Cell, GridMapError, ImportOptions, MapYaml, OccupancyGrid, Unknown, import, load,
};

fn maps() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/maps/ros")
}

fn check(name: &str, options: &ImportOptions) -> (OccupancyGrid, rumbo_gridmap::Imported) {
    let (grid, imported) = load(&maps().join(format!("{name}.yaml")), options).unwrap();
    for (k, ring) in imported.rings.iter().enumerate() {
        assert!(is_simple(ring), "{name}: obstacle {k} is not simple");
    }
    let uncovered = uncovered_cells(
        &imported.required,
        grid.width(),
        grid.height(),
        &imported.rings,
    );
    assert!(
        uncovered.is_empty(),
        "{name}: cells outside the obstacles: {uncovered:?}"
    );
    let raw = RawMap {
        id: name.into(),
        bounds: imported.map.bounds.clone(),
        obstacles: imported.map.obstacles.clone(),
    };
    let map = validate_map(&raw, "map").unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(map.obstacles.len(), imported.map.obstacles.len());
    (grid, imported)
}

#[test]
fn depot_with_the_defaults() {
    let (grid, m) = check("depot", &ImportOptions::default());
    assert_eq!((grid.width(), grid.height()), (604, 307));
    assert_eq!(grid.resolution(), 0.05);
    assert_eq!(grid.count(Cell::Occupied), 5947);
    // Gray 205 is p = 0.196 < free_thresh 0.25 in the depot: no unknown cells.
    assert_eq!(grid.count(Cell::Unknown), 0);
    let s = m.stats;
    assert!(
        s.vertices * 2 < s.trace.vertices,
        "{} of {}",
        s.vertices,
        s.trace.vertices
    );
    assert!(s.max_offset <= 0.05 + 1e-12);
    // The bounds: the grid's rectangle from the origin (0, 0).
    let b = &m.map.bounds;
    assert_eq!((b[0].x, b[0].y), (0.0, 0.0));
    assert!(
        (b[2].x - 30.2).abs() < 1e-9 && (b[2].y - 15.35).abs() < 1e-9,
        "{b:?}"
    );
    // The hall's walls form a ring around the free floor: cut into pieces.
    assert!(s.trace.holes_cut >= 1);
}

#[test]
fn sandbox_unknown_as_occupied_and_as_free() {
    let (grid, occupied) = check("tb3_sandbox", &ImportOptions::default());
    assert_eq!(grid.origin().x, -10.0);
    assert!(grid.count(Cell::Unknown) > 100_000);
    let (_, free) = check(
        "tb3_sandbox",
        &ImportOptions {
            unknown: Unknown::Free,
            ..Default::default()
        },
    );
    // Unknown as obstacles: the space around the arena is one obstacle cut in two, plus
    // the pillars; as free, only the walls and pillars.
    let area = |m: &rumbo_gridmap::Imported| {
        m.rings
            .iter()
            .map(|r| rumbo_gridmap::trace::twice_area(r) as f64 / 2.0)
            .sum::<f64>()
    };
    assert!(area(&occupied) > 138_000.0);
    assert!(area(&free) < 2_000.0);
    assert!(free.required.iter().filter(|&&r| r).count() == 870);
}

#[test]
fn options_change_what_is_kept() {
    let d = ImportOptions::default();
    let (_, exact) = check(
        "depot",
        &ImportOptions {
            simplify: Some(0.0),
            ..d
        },
    );
    assert_eq!(exact.stats.vertices, exact.stats.trace.vertices);
    assert_eq!(exact.stats.max_offset, 0.0);
    let (_, coarse) = check(
        "depot",
        &ImportOptions {
            simplify: Some(0.15),
            ..d
        },
    );
    let (_, default) = check("depot", &d);
    assert!(coarse.stats.vertices < default.stats.vertices);
    assert!(coarse.stats.max_offset <= 0.15 + 1e-12);
    // Specks: every component under 0.01 m² (4 cells) goes, and its cells are no longer
    // required.
    let (_, specks) = check(
        "depot",
        &ImportOptions {
            min_obstacle_area: 0.01,
            ..d
        },
    );
    assert!(specks.stats.trace.specks > 50, "{:?}", specks.stats.trace);
    assert!(specks.map.obstacles.len() < default.map.obstacles.len());
    let required = |m: &rumbo_gridmap::Imported| m.required.iter().filter(|&&r| r).count();
    assert_eq!(
        required(&specks) + specks_only_occupied(&specks),
        required(&default)
    );
    // No hole filling: more cuts.
    let (_, holes) = check(
        "depot",
        &ImportOptions {
            min_hole_area: 0.0,
            ..d
        },
    );
    assert!(holes.stats.trace.holes_cut > default.stats.trace.holes_cut);
}

/// Speck cells that were obstacle cells of the grid (not pinch fills).
fn specks_only_occupied(m: &rumbo_gridmap::Imported) -> usize {
    let (grid, _) = load(&maps().join("depot.yaml"), &ImportOptions::default()).unwrap();
    grid.cells()
        .iter()
        .zip(&m.required)
        .filter(|&(&c, &r)| c == Cell::Occupied && !r)
        .count()
}

fn write_yaml(dir: &Path, name: &str, image: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(
        &path,
        format!("image: {image}\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n"),
    )
    .unwrap();
    path
}

#[test]
fn pgm_p2_and_png_read_like_p5() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = MapYaml::load(&maps().join("depot.yaml")).unwrap();
    let p5 = OccupancyGrid::from_yaml(&yaml, 1 << 20).unwrap();
    let decoded = image::open(&yaml.image).unwrap().to_luma8();
    // P2 (ASCII), written by hand.
    let mut p2 = format!(
        "P2\n# depot as text\n{} {}\n255\n",
        decoded.width(),
        decoded.height()
    );
    for row in decoded.rows() {
        let line: Vec<String> = row.map(|p| p.0[0].to_string()).collect();
        p2.push_str(&line.join(" "));
        p2.push('\n');
    }
    std::fs::write(dir.path().join("depot_p2.pgm"), p2).unwrap();
    decoded.save(dir.path().join("depot.png")).unwrap();
    for image in ["depot_p2.pgm", "depot.png"] {
        let path = write_yaml(dir.path(), &format!("{image}.yaml"), image);
        let y = MapYaml::load(&path).unwrap();
        let g = OccupancyGrid::from_yaml(&y, 1 << 20).unwrap();
        assert_eq!(g.cells(), p5.cells(), "{image}");
    }
    // An RGBA PNG in trinary mode: alpha averaged in, as map_server does.
    let mut rgba = image::RgbaImage::new(2, 1);
    rgba.put_pixel(0, 0, image::Rgba([255, 255, 255, 255]));
    rgba.put_pixel(1, 0, image::Rgba([255, 255, 255, 0]));
    rgba.save(dir.path().join("alpha.png")).unwrap();
    let y = MapYaml::load(&write_yaml(dir.path(), "alpha.yaml", "alpha.png")).unwrap();
    let g = OccupancyGrid::from_yaml(&y, 100).unwrap();
    assert_eq!(g.cells(), &[Cell::Free, Cell::Unknown]);
    let _ = import(&g, &ImportOptions::default()).unwrap();
}

#[test]
fn bad_input_names_the_key_and_the_value() {
    let dir = tempfile::tempdir().unwrap();
    let d = ImportOptions::default();
    let err = |path: &Path, options: &ImportOptions| -> GridMapError {
        load(path, options).map(|_| ()).unwrap_err()
    };
    // Missing image.
    let e = err(&write_yaml(dir.path(), "a.yaml", "nowhere.pgm"), &d);
    assert_eq!(e.key(), Some("image"));
    assert!(
        e.to_string().contains("nowhere.pgm") && e.to_string().contains("cannot be read"),
        "{e}"
    );
    // Unreadable image: not an image.
    std::fs::write(dir.path().join("text.pgm"), "hello").unwrap();
    let e = err(&write_yaml(dir.path(), "b.yaml", "text.pgm"), &d);
    assert_eq!(e.key(), Some("image"));
    assert!(e.to_string().contains("text.pgm"), "{e}");
    // Truncated image.
    std::fs::write(dir.path().join("short.pgm"), b"P5\n10 10\n255\n\x00\x00").unwrap();
    let e = err(&write_yaml(dir.path(), "c.yaml", "short.pgm"), &d);
    assert_eq!(e.key(), Some("image"));
    // Over the size limit, refused from the header.
    let mut big = GrayImage::new(100, 50);
    big.put_pixel(0, 0, Luma([0]));
    big.save(dir.path().join("big.png")).unwrap();
    let e = err(
        &write_yaml(dir.path(), "d.yaml", "big.png"),
        &ImportOptions {
            max_cells: 4999,
            ..d
        },
    );
    assert!(
        e.to_string()
            .contains("100 × 50 = 5000 cells is over the limit of 4999"),
        "{e}"
    );
    // Keys.
    for (text, key, needle) in [
        (
            "image: big.png\nresolution: 0\norigin: [0, 0, 0]\n",
            "resolution",
            "resolution: 0:",
        ),
        (
            "image: big.png\nresolution: -1\norigin: [0, 0, 0]\n",
            "resolution",
            "must be > 0",
        ),
        (
            "image: big.png\nresolution: 1\norigin: [0, 0, 0]\noccupied_thresh: 2\n",
            "occupied_thresh",
            "occupied_thresh: 2:",
        ),
        (
            "image: big.png\nresolution: 1\norigin: [0, 0, 0]\nfree_thresh: 0.9\noccupied_thresh: 0.5\n",
            "free_thresh",
            "free_thresh: 0.9: must be below occupied_thresh (0.5)",
        ),
        (
            "image: big.png\nresolution: 1\norigin: [0, 0, 0]\nmode: fancy\n",
            "mode",
            "mode: fancy: unknown mode",
        ),
        (
            "image: big.png\norigin: [0, 0, 0]\n",
            "resolution",
            "resolution: missing",
        ),
    ] {
        let path = dir.path().join("k.yaml");
        std::fs::write(&path, text).unwrap();
        let e = err(&path, &d);
        assert_eq!(e.key(), Some(key), "{e}");
        assert!(e.to_string().contains(needle), "{e} (expected {needle})");
    }
}

/// The image given as bytes (as a server would receive it) reads as the same grid as the
/// file; bytes that are no image are refused naming `image`.
#[test]
fn an_image_given_as_bytes_is_the_file_s_grid() {
    for name in ["depot", "tb3_sandbox"] {
        let yaml = MapYaml::load(&maps().join(format!("{name}.yaml"))).unwrap();
        let from_file = OccupancyGrid::from_yaml(&yaml, 1 << 24).unwrap();
        let bytes = std::fs::read(&yaml.image).unwrap();
        let from_bytes = OccupancyGrid::from_yaml_and_image(&yaml, &bytes, 1 << 24).unwrap();
        assert_eq!(from_file, from_bytes, "{name}");
        let too_small = OccupancyGrid::from_yaml_and_image(&yaml, &bytes, 1000).unwrap_err();
        assert_eq!(too_small.key(), Some("image"), "{too_small}");
    }
    let yaml = MapYaml::load(&maps().join("depot.yaml")).unwrap();
    let junk = OccupancyGrid::from_yaml_and_image(&yaml, b"not an image", 1 << 24).unwrap_err();
    assert_eq!(junk.key(), Some("image"), "{junk}");
}
