//! Property tests of the import (proptest; regression files in
//! `tests/properties.proptest-regressions`), on masks that mix noise, rooms and staircases
//! (`strategies`):
//!
//! * every traced ring is simple and counter-clockwise, its area is its piece's cells, and
//!   the pieces partition the (pinch-filled, hole-filled) mask;
//! * every simplified ring is simple, contains its traced ring's cells (the exact per-cell
//!   test), reaches no farther than the tolerance, and the map passes the planner's
//!   validation (`rumbo_edge::validate_map`);
//! * no required cell is outside the obstacles, and export(import(grid)) has every required
//!   cell occupied.

mod strategies;

use proptest::prelude::*;
use rumbo_edge::{RawMap, validate_map};
use rumbo_gridmap::simplify::simplify_outward;
use rumbo_gridmap::trace::{trace, twice_area};
use rumbo_gridmap::verify::{for_each_contained_cell, is_simple, uncovered_cells};
use rumbo_gridmap::{Cell, ImportOptions, OccupancyGrid, import, rasterize};
use rumbo_math::Pose2;
use strategies::*;

fn grid((cells, w, h): &Mask, resolution: f64) -> OccupancyGrid {
    let cells = cells
        .iter()
        .map(|&o| if o { Cell::Occupied } else { Cell::Free })
        .collect();
    OccupancyGrid::new(*w, *h, resolution, Pose2::new(-0.3, 1.7, 0.4), cells).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn traced_rings_are_simple_hole_free_pieces(m in mask(), speck in 0usize..4, hole in 0usize..4) {
        let (cells, w, h) = &m;
        let t = trace(cells, *w, *h, speck, hole).unwrap();
        let mut covered = vec![0u8; w * h];
        for (ring, &n) in t.rings.iter().zip(&t.piece_cells) {
            prop_assert!(is_simple(ring), "{ring:?}");
            prop_assert_eq!(twice_area(ring), 2 * n as i64);
            let mut inside = 0;
            for_each_contained_cell(ring, |x, y| {
                covered[y as usize * w + x as usize] += 1;
                inside += 1;
            });
            prop_assert_eq!(inside, n, "a ring contains exactly its piece's cells");
        }
        // Pieces do not overlap; every required cell is in one.
        for (k, (&count, &required)) in covered.iter().zip(&t.required).enumerate() {
            prop_assert!(count <= 1);
            prop_assert!(!required || count == 1, "cell {k} uncovered");
        }
        // Added cells: pinches and holes only; dropped: specks only.
        let total: usize = t.piece_cells.iter().sum();
        let mask_cells = cells.iter().filter(|&&c| c).count();
        prop_assert_eq!(
            total + t.stats.speck_cells,
            mask_cells + t.stats.pinch_cells + t.stats.hole_cells
        );
    }

    #[test]
    fn simplification_only_grows_and_stays_simple(m in mask(), tol in tolerance()) {
        let (cells, w, h) = &m;
        let t = trace(cells, *w, *h, 0, 0).unwrap();
        for ring in &t.rings {
            let (s, dev) = simplify_outward(ring, tol);
            prop_assert!(is_simple(&s), "{s:?} from {ring:?}");
            prop_assert!(s.len() <= ring.len());
            prop_assert!(dev <= tol + 1e-12);
            prop_assert!(twice_area(&s) >= twice_area(ring));
            let mut inside = vec![false; w * h];
            for_each_contained_cell(&s, |x, y| inside[y as usize * w + x as usize] = true);
            for_each_contained_cell(ring, |x, y| {
                assert!(inside[y as usize * w + x as usize], "cell ({x}, {y}) lost by {s:?}");
            });
        }
    }

    #[test]
    fn imports_validate_and_round_trip(m in mask(), tol in tolerance(), res in prop_oneof![Just(0.05), Just(0.1), Just(0.37)]) {
        let g = grid(&m, res);
        let options = ImportOptions { simplify: Some(tol * res), min_hole_area: 0.0, ..Default::default() };
        let imported = import(&g, &options).unwrap();
        prop_assert!(imported.stats.max_offset <= tol * res + 1e-12);
        prop_assert!(uncovered_cells(&imported.required, g.width(), g.height(), &imported.rings).is_empty());
        let raw = RawMap {
            id: "m".into(),
            bounds: imported.map.bounds.clone(),
            obstacles: imported.map.obstacles.clone(),
        };
        let validated = validate_map(&raw, "map");
        prop_assert!(validated.is_ok(), "{:?}", validated.err());
        // Back to a grid at the same resolution (yaw 0 here, so the same cells).
        let g0 = OccupancyGrid::new(g.width(), g.height(), res, Pose2::new(-0.3, 1.7, 0.0), g.cells().to_vec()).unwrap();
        let imported = import(&g0, &options).unwrap();
        let back = rasterize(&imported.map, res, 1 << 20).unwrap();
        prop_assert_eq!((back.width(), back.height()), (g0.width(), g0.height()));
        for k in 0..g0.cells().len() {
            if imported.required[k] {
                prop_assert_eq!(back.cells()[k], Cell::Occupied, "cell {} lost", k);
            }
        }
    }
}
