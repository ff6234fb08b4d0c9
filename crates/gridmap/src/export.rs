//! Polygon map → occupancy grid → map_server YAML + PGM (docs/rosmap.md, "Export").
//!
//! The grid is axis-aligned (yaw 0) over the bounds' bounding box, `⌈extent / resolution⌉`
//! cells a side, its origin at the box's lower-left corner. A cell is occupied iff its
//! open square meets an obstacle's interior — conservative: every point of every obstacle
//! lies in an occupied cell — or it is not entirely inside the bounds (the robot may not
//! be there either). Per obstacle: every cell whose open square an edge passes through
//! (clipped to each row strip, exact up to rounding), then every cell whose centre is
//! inside by a scanline (even-odd) at the row's centre; a cell no edge passes through is
//! entirely inside or entirely outside. Coordinates within [`SNAP`] cells of a grid line
//! count as on it, so an edge along a cell edge marks neither neighbour. O(cells + Σ edge
//! lengths in cells).

use std::path::Path;

use rumbo_math::{Point2, Pose2};

use crate::error::GridMapError;
use crate::grid::{Cell, OccupancyGrid};
use crate::import::PolygonMap;
use crate::yaml::{MapYaml, Mode};

/// Distances (cells) below which a coordinate counts as on a grid line.
pub const SNAP: f64 = 1e-9;

fn snap(v: f64) -> f64 {
    let r = v.round();
    if (v - r).abs() <= SNAP { r } else { v }
}

/// Rasterizes `map` at `resolution` (m), refusing grids of more than `max_cells` cells
/// (module doc).
pub fn rasterize(
    map: &PolygonMap,
    resolution: f64,
    max_cells: usize,
) -> Result<OccupancyGrid, GridMapError> {
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(GridMapError::value(
            "resolution",
            resolution,
            "must be a finite number > 0 (metres per cell)",
        ));
    }
    if map.bounds.len() < 3
        || map
            .bounds
            .iter()
            .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(GridMapError::value(
            "bounds",
            format!("{} vertices", map.bounds.len()),
            "need at least 3 finite vertices",
        ));
    }
    let (mut lo, mut hi) = (map.bounds[0], map.bounds[0]);
    for p in &map.bounds {
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    let cells_along = |extent: f64| snap(extent / resolution).ceil().max(1.0);
    let (wf, hf) = (cells_along(hi.x - lo.x), cells_along(hi.y - lo.y));
    if wf * hf > max_cells as f64 {
        return Err(GridMapError::value(
            "resolution",
            resolution,
            format!("makes a grid of {wf} × {hf} cells, over the limit of {max_cells} cells"),
        ));
    }
    let (w, h) = (wf as usize, hf as usize);
    let to_grid = |p: &Point2| {
        [
            snap((p.x - lo.x) / resolution),
            snap((p.y - lo.y) / resolution),
        ]
    };
    let mut occupied = vec![false; w * h];

    // Cells not entirely inside the (convex) bounds: some corner strictly outside.
    let b: Vec<[f64; 2]> = map.bounds.iter().map(to_grid).collect();
    let ccw = signed_area(&b) >= 0.0;
    let outside = |x: f64, y: f64| {
        (0..b.len()).any(|k| {
            let (p, q) = (b[k], b[(k + 1) % b.len()]);
            let cross = (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0]);
            let len = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
            let signed = if ccw { cross } else { -cross };
            signed < -SNAP * len
        })
    };
    let mut corner_out = vec![false; (w + 1) * (h + 1)];
    for y in 0..=h {
        for x in 0..=w {
            corner_out[y * (w + 1) + x] = outside(x as f64, y as f64);
        }
    }
    for y in 0..h {
        for x in 0..w {
            let c = |dx: usize, dy: usize| corner_out[(y + dy) * (w + 1) + x + dx];
            if c(0, 0) || c(1, 0) || c(0, 1) || c(1, 1) {
                occupied[y * w + x] = true;
            }
        }
    }

    for (id, points) in &map.obstacles {
        if points.len() < 3 || points.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(GridMapError::value(
                format!("obstacle {id:?}"),
                format!("{} vertices", points.len()),
                "needs at least 3 finite vertices",
            ));
        }
        let ring: Vec<[f64; 2]> = points.iter().map(to_grid).collect();
        mark_polygon(&ring, w, h, &mut occupied);
    }

    let cells = occupied
        .iter()
        .map(|&o| if o { Cell::Occupied } else { Cell::Free })
        .collect();
    OccupancyGrid::new(w, h, resolution, Pose2::new(lo.x, lo.y, 0.0), cells)
}

fn signed_area(ring: &[[f64; 2]]) -> f64 {
    let n = ring.len();
    (0..n)
        .map(|k| {
            let (a, b) = (ring[k], ring[(k + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

/// Cell range `[⌊lo⌋, ⌈hi⌉)` of the open interval `(lo, hi)` within `[0, n)`; a point
/// interval (lo == hi) meets cell ⌊lo⌋ unless it is on a grid line.
fn cell_range(lo: f64, hi: f64, n: usize) -> (usize, usize) {
    let (a, b) = if lo < hi {
        (lo.floor(), hi.ceil())
    } else if lo.fract() == 0.0 {
        return (0, 0);
    } else {
        (lo.floor(), lo.floor() + 1.0)
    };
    let clamp = |v: f64| v.clamp(0.0, n as f64) as usize;
    (clamp(a), clamp(b))
}

/// Marks the cells whose open square meets the interior of the simple polygon `ring` (grid
/// frame, snapped coordinates).
fn mark_polygon(ring: &[[f64; 2]], w: usize, h: usize, occupied: &mut [bool]) {
    let n = ring.len();
    let mut crossings: Vec<Vec<f64>> = Vec::new();
    let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in ring {
        ylo = ylo.min(p[1]);
        yhi = yhi.max(p[1]);
    }
    let (r0, r1) = cell_range(ylo, yhi, h);
    if r0 >= r1 {
        return;
    }
    crossings.resize(r1 - r0, Vec::new());
    for k in 0..n {
        let (a, b) = (ring[k], ring[(k + 1) % n]);
        if a[1] == b[1] {
            // Horizontal: it passes through open cells only off the grid lines.
            if a[1].fract() != 0.0 && a[1] >= 0.0 && a[1] < h as f64 {
                let (c0, c1) = cell_range(a[0].min(b[0]), a[0].max(b[0]), w);
                let row = a[1].floor() as usize;
                for c in c0..c1 {
                    occupied[row * w + c] = true;
                }
            }
            continue;
        }
        let (lo, hi) = if a[1] < b[1] { (a, b) } else { (b, a) };
        let x_at = |y: f64| lo[0] + (y - lo[1]) * (hi[0] - lo[0]) / (hi[1] - lo[1]);
        let (s0, s1) = cell_range(lo[1], hi[1], h);
        for row in s0..s1 {
            // The edge within the row strip [row, row + 1]: its x extent.
            let ya = (row as f64).max(lo[1]);
            let yb = ((row + 1) as f64).min(hi[1]);
            let (xa, xb) = (snap(x_at(ya)), snap(x_at(yb)));
            let (xa, xb) = if ya == lo[1] { (lo[0], xb) } else { (xa, xb) };
            let (xa, xb) = if yb == hi[1] { (xa, hi[0]) } else { (xa, xb) };
            let (c0, c1) = cell_range(xa.min(xb), xa.max(xb), w);
            for c in c0..c1 {
                occupied[row * w + c] = true;
            }
            // The centre line of the row.
            let yc = row as f64 + 0.5;
            if lo[1] <= yc && yc < hi[1] && row >= r0 && row < r1 {
                crossings[row - r0].push(x_at(yc));
            }
        }
    }
    for (k, xs) in crossings.iter_mut().enumerate() {
        let row = r0 + k;
        xs.sort_by(f64::total_cmp);
        for pair in xs.chunks_exact(2) {
            // Centres c + 0.5 in [x0, x1].
            let first = (pair[0] - 0.5).ceil().max(0.0);
            let last = (pair[1] - 0.5).floor().min(w as f64 - 1.0);
            let mut c = first;
            while c <= last {
                occupied[row * w + c as usize] = true;
                c += 1.0;
            }
        }
    }
}

/// Writes `grid` as a map_server map: the YAML at `yaml_path` and a P5 PGM beside it (the
/// same name with `.pgm`), trinary, thresholds 0.65 / 0.25. Returns the image's path.
pub fn write_map(
    grid: &OccupancyGrid,
    yaml_path: &Path,
) -> Result<std::path::PathBuf, GridMapError> {
    let image = yaml_path.with_extension("pgm");
    let name = image
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| GridMapError::value("out", yaml_path.display(), "needs a UTF-8 file name"))?
        .to_owned();
    let origin = grid.origin();
    let yaml = MapYaml {
        image: image.clone(),
        image_as_written: name,
        mode: Mode::Trinary,
        resolution: grid.resolution(),
        origin,
        negate: false,
        occupied_thresh: 0.65,
        free_thresh: 0.25,
    };
    let write = |path: &Path, bytes: &[u8]| {
        std::fs::write(path, bytes).map_err(|e| GridMapError::Write {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
    };
    write(&image, &grid.to_pgm())?;
    write(yaml_path, yaml.to_yaml().as_bytes())?;
    Ok(image)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[(f64, f64)]) -> Vec<Point2> {
        v.iter().map(|&(x, y)| Point2::new(x, y)).collect()
    }

    fn occupied(g: &OccupancyGrid) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for j in 0..g.height() {
            for i in 0..g.width() {
                if g.get(i, j) == Cell::Occupied {
                    out.push((i, j));
                }
            }
        }
        out
    }

    #[test]
    fn cell_aligned_boxes_mark_exactly_their_cells() {
        let map = PolygonMap {
            bounds: pts(&[(0.0, 0.0), (1.0, 0.0), (1.0, 0.5), (0.0, 0.5)]),
            obstacles: vec![(
                "a".into(),
                pts(&[(0.1, 0.1), (0.3, 0.1), (0.3, 0.2), (0.1, 0.2)]),
            )],
        };
        let g = rasterize(&map, 0.1, 1000).unwrap();
        assert_eq!((g.width(), g.height()), (10, 5));
        assert_eq!(occupied(&g), vec![(1, 1), (2, 1)]);
    }

    #[test]
    fn a_triangle_marks_every_cell_it_meets() {
        let map = PolygonMap {
            bounds: pts(&[(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)]),
            obstacles: vec![("t".into(), pts(&[(0.5, 0.5), (3.5, 0.5), (0.5, 3.5)]))],
        };
        let g = rasterize(&map, 1.0, 100).unwrap();
        // Cells meeting the open triangle x > 0.5, y > 0.5, x + y < 4: the infimum of x + y
        // over cell (i, j) is max(i, 0.5) + max(j, 0.5), below 4 iff i + j ≤ 3.
        let mut expected: Vec<(usize, usize)> = (0..4)
            .flat_map(|j| (0..4).map(move |i| (i, j)))
            .filter(|&(i, j)| i + j <= 3)
            .collect();
        expected.sort_by_key(|&(i, j)| (j, i));
        assert_eq!(occupied(&g), expected);
    }

    #[test]
    fn cells_outside_convex_bounds_are_occupied() {
        let map = PolygonMap {
            bounds: pts(&[(0.0, 0.0), (2.0, 0.0), (0.0, 2.0)]),
            obstacles: vec![],
        };
        let g = rasterize(&map, 1.0, 100).unwrap();
        assert_eq!(g.get(0, 0), Cell::Free);
        assert_eq!(g.get(1, 1), Cell::Occupied);
        assert_eq!(g.get(1, 0), Cell::Occupied);
    }

    #[test]
    fn limits_and_errors() {
        let map = PolygonMap {
            bounds: pts(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]),
            obstacles: vec![],
        };
        assert_eq!(
            rasterize(&map, 0.0, 10).unwrap_err().key(),
            Some("resolution")
        );
        assert_eq!(
            rasterize(&map, 0.01, 1000).unwrap_err().key(),
            Some("resolution")
        );
    }
}
