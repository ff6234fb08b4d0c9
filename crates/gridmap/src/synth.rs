//! A generated warehouse-like occupancy grid for benchmarks and tests, reproducible from a
//! seed: unknown space around the building, outer walls with a chamfered corner, an office
//! wing of rooms on a corridor with doors, banks of shelving (one bank at an angle),
//! pillars, and lidar-like noise (wall bumps, specks, unknown patches inside shelves).

use rumbo_geometry::rooms::Rng;
use rumbo_math::Pose2;

use crate::grid::{Cell, OccupancyGrid};

/// A `width × height` warehouse grid at `resolution` (m), from `seed` (module doc). The
/// benchmark's is 1006 × 1674 cells at 0.03 m (about 30 m × 50 m).
pub fn warehouse(width: usize, height: usize, resolution: f64, seed: u64) -> OccupancyGrid {
    let mut rng = Rng(seed);
    let mut cells = vec![Cell::Free; width * height];
    let (w, h) = (width as i64, height as i64);
    let mut set = |x: i64, y: i64, c: Cell| {
        if x >= 0 && y >= 0 && x < w && y < h {
            cells[(y * w + x) as usize] = c;
        }
    };
    let rect =
        |x0: i64, y0: i64, x1: i64, y1: i64, c: Cell, set: &mut dyn FnMut(i64, i64, Cell)| {
            for y in y0..y1 {
                for x in x0..x1 {
                    set(x, y, c);
                }
            }
        };
    // Unknown around the building, 2 % of each side.
    let (mx, my) = (w / 50 + 2, h / 50 + 2);
    for y in 0..h {
        for x in 0..w {
            if x < mx || y < my || x >= w - mx || y >= h - my {
                set(x, y, Cell::Unknown);
            }
        }
    }
    // Outer walls, 0.2 m thick, with a 45° chamfer at the lower-left corner.
    let t = ((0.2 / resolution).round() as i64).max(2);
    let (x0, y0, x1, y1) = (mx, my, w - mx, h - my);
    rect(x0, y0, x1, y0 + t, Cell::Occupied, &mut set);
    rect(x0, y1 - t, x1, y1, Cell::Occupied, &mut set);
    rect(x0, y0, x0 + t, y1, Cell::Occupied, &mut set);
    rect(x1 - t, y0, x1, y1, Cell::Occupied, &mut set);
    let chamfer = (x1 - x0) / 6;
    for y in y0..y0 + chamfer {
        for x in x0..x0 + chamfer {
            let s = (x - x0) + (y - y0);
            if s < chamfer {
                set(x, y, Cell::Unknown);
            } else if s < chamfer + t + t / 2 {
                set(x, y, Cell::Occupied);
            }
        }
    }
    // Office wing: the top fifth, rooms of about 5 m along a corridor, doors of 0.9 m.
    let wing = y1 - (y1 - y0) / 5;
    let corridor = wing + (1.6 / resolution) as i64;
    rect(x0, wing, x1, wing + t, Cell::Occupied, &mut set);
    rect(x0, corridor, x1, corridor + t, Cell::Occupied, &mut set);
    let room = (5.0 / resolution) as i64;
    let door = (0.9 / resolution) as i64;
    let mut x = x0 + room;
    while x < x1 - room / 2 {
        rect(x, corridor, x + t, y1, Cell::Occupied, &mut set);
        x += room;
    }
    let mut x = x0;
    while x + room <= x1 {
        let d = x + t + (rng.uniform(0.2, 0.6) * room as f64) as i64;
        rect(d, corridor, d + door, corridor + t, Cell::Free, &mut set);
        x += room;
    }
    // Two wide openings from the corridor to the floor.
    for k in [1, 3] {
        let d = x0 + (x1 - x0) * k / 4;
        rect(d, wing, d + 2 * door, wing + t, Cell::Free, &mut set);
    }
    // Shelving: banks of racks 0.6 m deep, 1.5 m aisles; the left bank at 20°.
    let depth = (0.6 / resolution) as i64;
    let aisle = (1.5 / resolution) as i64;
    let rack_len = (wing - y0) * 2 / 5;
    let mut x = x0 + (x1 - x0) / 2;
    while x + depth < x1 - aisle {
        for (ya, yb) in [
            (y0 + aisle * 2, y0 + aisle * 2 + rack_len),
            (wing - aisle - rack_len, wing - aisle),
        ] {
            rect(x, ya, x + depth, yb, Cell::Occupied, &mut set);
            // Unknown inside the racks (the scanner saw their fronts only), and gaps.
            rect(
                x + 2,
                ya + 2,
                x + depth - 2,
                yb - 2,
                Cell::Unknown,
                &mut set,
            );
            let mut y = ya + 40;
            while y + 6 < yb {
                if rng.uniform(0.0, 1.0) < 0.3 {
                    rect(x, y, x + 2, y + 4, Cell::Free, &mut set);
                }
                y += 40;
            }
        }
        x += depth + aisle;
    }
    let (sin, cos) = 20f64.to_radians().sin_cos();
    let mut k = 0;
    while k < 5 {
        let bx = (x0 + chamfer + aisle) as f64 + k as f64 * (depth + aisle) as f64;
        let by = (y0 + chamfer + aisle) as f64;
        for u in 0..rack_len / 2 {
            for v in 0..depth {
                let (u, v) = (u as f64, v as f64);
                let px = bx + v * cos - u * sin;
                let py = by + v * sin + u * cos;
                set(px.round() as i64, py.round() as i64, Cell::Occupied);
                set(px.round() as i64 + 1, py.round() as i64, Cell::Occupied);
            }
        }
        k += 1;
    }
    // Pillars, 0.3 m, every 6 m.
    let pillar = (0.3 / resolution) as i64;
    let step = (6.0 / resolution) as i64;
    let mut py = y0 + step;
    while py < wing - pillar {
        let mut px = x0 + step;
        while px < x1 - pillar {
            rect(px, py, px + pillar, py + pillar, Cell::Occupied, &mut set);
            px += step;
        }
        py += step;
    }
    // Noise: bumps on the walls, specks, small unknown blobs.
    for _ in 0..(w + h) / 2 {
        let x = rng.uniform(x0 as f64, x1 as f64) as i64;
        set(x, y0 + t, Cell::Occupied);
        set(x, y1 - t - 1, Cell::Occupied);
        let y = rng.uniform(y0 as f64, y1 as f64) as i64;
        set(x0 + t, y, Cell::Occupied);
        set(x1 - t - 1, y, Cell::Occupied);
    }
    for _ in 0..(w + h) / 4 {
        let (x, y) = (
            rng.uniform(x0 as f64, x1 as f64) as i64,
            rng.uniform(y0 as f64, y1 as f64) as i64,
        );
        set(
            x,
            y,
            if rng.uniform(0.0, 1.0) < 0.5 {
                Cell::Occupied
            } else {
                Cell::Unknown
            },
        );
    }
    OccupancyGrid::new(
        width,
        height,
        resolution,
        Pose2::new(-1.0, -2.0, 0.0),
        cells,
    )
    .expect("a valid generated grid")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproducible_and_mixed() {
        let a = warehouse(200, 300, 0.05, 7);
        let b = warehouse(200, 300, 0.05, 7);
        assert_eq!(a, b);
        for kind in [Cell::Free, Cell::Occupied, Cell::Unknown] {
            assert!(a.count(kind) > 100, "{kind:?}: {}", a.count(kind));
        }
    }
}
