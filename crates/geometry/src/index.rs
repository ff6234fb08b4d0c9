//! A uniform grid over the grown obstacles' bounding boxes: the spatial index shared by
//! the visibility test ([`crate::visibility`]) and the clearance query
//! ([`crate::ConfigSpace::signed_distance`]).
//!
//! Each part is listed in every cell its axis-aligned bounding box overlaps (compressed
//! row storage). A segment query walks the cells the segment crosses column by column,
//! from its first endpoint towards its second (so a blocked segment usually stops early);
//! the cell ranges are computed in floating point and padded, so the walk is conservative
//! (it may visit a neighbouring cell, never miss one). The cell side is chosen so that a
//! cell holds O(1) parts on average: `max(√(area / parts), mean part box side)`.
//!
//! Cost of a segment query: O(cells crossed + parts listed there); build O(parts · cells
//! per part).

use rumbo_math::{Point2, Real};

/// A uniform grid of cells, each listing the parts whose bounding box overlaps it.
#[derive(Debug, Clone)]
pub struct Grid {
    origin: Point2,
    cell: Real,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    /// Builds the grid for boxes `(lo, hi)`, covering at least `extent_lo..extent_hi`.
    pub fn build(boxes: &[(Point2, Point2)], extent_lo: Point2, extent_hi: Point2) -> Grid {
        let mut lo = extent_lo;
        let mut hi = extent_hi;
        let mut side_sum = 0.0;
        for (a, b) in boxes {
            lo.x = lo.x.min(a.x);
            lo.y = lo.y.min(a.y);
            hi.x = hi.x.max(b.x);
            hi.y = hi.y.max(b.y);
            side_sum += (b.x - a.x).max(b.y - a.y);
        }
        let w = (hi.x - lo.x).max(Real::MIN_POSITIVE);
        let h = (hi.y - lo.y).max(Real::MIN_POSITIVE);
        let n = boxes.len().max(1) as Real;
        let mut cell = (w * h / n).sqrt().max(side_sum / n);
        if !(cell.is_finite() && cell > 0.0) {
            cell = w.max(h).max(1.0);
        }
        // At most ~4 cells per part plus a few, and at most 2048 per axis.
        let nx = ((w / cell).ceil() as usize).clamp(1, 2048);
        let ny = ((h / cell).ceil() as usize).clamp(1, 2048);
        let cell = (w / nx as Real).max(h / ny as Real) * (1.0 + 1e-12);
        let mut g = Grid {
            origin: lo,
            cell,
            nx,
            ny,
            start: vec![0; nx * ny + 1],
            items: Vec::new(),
        };
        let mut counts = vec![0u32; nx * ny];
        for (a, b) in boxes {
            let (x0, x1, y0, y1) = g.cell_range(*a, *b);
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    counts[cy * nx + cx] += 1;
                }
            }
        }
        for (i, &c) in counts.iter().enumerate() {
            g.start[i + 1] = g.start[i] + c;
        }
        let mut fill = g.start.clone();
        g.items = vec![0; g.start[nx * ny] as usize];
        for (k, (a, b)) in boxes.iter().enumerate() {
            let (x0, x1, y0, y1) = g.cell_range(*a, *b);
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    let c = cy * nx + cx;
                    g.items[fill[c] as usize] = k as u32;
                    fill[c] += 1;
                }
            }
        }
        g
    }

    /// The lower-left corner of cell (0, 0).
    pub fn origin(&self) -> Point2 {
        self.origin
    }

    /// The cell side length (m).
    pub fn cell_size(&self) -> Real {
        self.cell
    }

    /// Heap memory of the cell lists (bytes).
    pub fn heap_bytes(&self) -> usize {
        4 * (self.start.capacity() + self.items.capacity())
    }

    /// The number of cells along x and y.
    pub fn dims(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    fn col(&self, x: Real) -> isize {
        floor_index((x - self.origin.x) / self.cell)
    }

    fn row(&self, y: Real) -> isize {
        floor_index((y - self.origin.y) / self.cell)
    }

    fn clamp_x(&self, c: isize) -> usize {
        c.clamp(0, self.nx as isize - 1) as usize
    }

    fn clamp_y(&self, c: isize) -> usize {
        c.clamp(0, self.ny as isize - 1) as usize
    }

    /// Inclusive cell ranges `(x0, x1, y0, y1)` overlapping the box, padded by a small
    /// relative amount (conservative).
    fn cell_range(&self, a: Point2, b: Point2) -> (usize, usize, usize, usize) {
        let pad = self.cell * 1e-9;
        (
            self.clamp_x(self.col(a.x - pad)),
            self.clamp_x(self.col(b.x + pad)),
            self.clamp_y(self.row(a.y - pad)),
            self.clamp_y(self.row(b.y + pad)),
        )
    }

    /// The parts listed in cell `(cx, cy)`.
    #[inline]
    pub fn cell_items(&self, cx: usize, cy: usize) -> &[u32] {
        let c = cy * self.nx + cx;
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Calls `f` for the parts of every cell the box overlaps (a part may come twice).
    pub fn for_box(&self, a: Point2, b: Point2, mut f: impl FnMut(u32)) {
        let (x0, x1, y0, y1) = self.cell_range(a, b);
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                for &k in self.cell_items(cx, cy) {
                    f(k);
                }
            }
        }
    }

    /// Walks the cells crossed by segment `[p, q]`, from `p` towards `q`, calling `f` for
    /// each part listed there until `f` returns `false`. Returns `false` iff stopped.
    pub fn walk_segment(&self, p: Point2, q: Point2, mut f: impl FnMut(u32) -> bool) -> bool {
        let pad = self.cell * 1e-9
            + 4.0 * Real::EPSILON * (p.x.abs().max(p.y.abs()).max(q.x.abs().max(q.y.abs())));
        let c0 = self.clamp_x(self.col(p.x.min(q.x) - pad));
        let c1 = self.clamp_x(self.col(p.x.max(q.x) + pad));
        let dx = q.x - p.x;
        let cols: Box<dyn Iterator<Item = usize>> = if q.x >= p.x {
            Box::new(c0..=c1)
        } else {
            Box::new((c0..=c1).rev())
        };
        for cx in cols {
            // y-range of the segment within this column.
            let xa = self.origin.x + cx as Real * self.cell;
            let xb = xa + self.cell;
            let (ya, yb) = if dx.abs() > 0.0 {
                let ta = ((xa - p.x) / dx).clamp(0.0, 1.0);
                let tb = ((xb - p.x) / dx).clamp(0.0, 1.0);
                let y_a = p.y + (q.y - p.y) * ta;
                let y_b = p.y + (q.y - p.y) * tb;
                (y_a.min(y_b), y_a.max(y_b))
            } else {
                (p.y.min(q.y), p.y.max(q.y))
            };
            let r0 = self.clamp_y(self.row(ya - pad));
            let r1 = self.clamp_y(self.row(yb + pad));
            if q.y >= p.y {
                for cy in r0..=r1 {
                    for &k in self.cell_items(cx, cy) {
                        if !f(k) {
                            return false;
                        }
                    }
                }
            } else {
                for cy in (r0..=r1).rev() {
                    for &k in self.cell_items(cx, cy) {
                        if !f(k) {
                            return false;
                        }
                    }
                }
            }
        }
        true
    }

    /// The cell containing `p` (possibly outside the grid, as signed indices).
    pub fn cell_of(&self, p: Point2) -> (isize, isize) {
        (self.col(p.x), self.row(p.y))
    }

    /// Calls `f` for every part listed in the cells at Chebyshev distance exactly `r` from
    /// cell `(cx, cy)`, clipped to the grid.
    pub fn for_ring(&self, cx: isize, cy: isize, r: isize, mut f: impl FnMut(u32)) {
        let (nx, ny) = (self.nx as isize, self.ny as isize);
        let (x0, x1, y0, y1) = (cx - r, cx + r, cy - r, cy + r);
        let mut visit = |x: isize, y: isize| {
            if (0..nx).contains(&x) && (0..ny).contains(&y) {
                for &k in self.cell_items(x as usize, y as usize) {
                    f(k);
                }
            }
        };
        if r == 0 {
            visit(cx, cy);
            return;
        }
        for x in x0.max(0)..=x1.min(nx - 1) {
            visit(x, y0);
            visit(x, y1);
        }
        for y in (y0 + 1).max(0)..=(y1 - 1).min(ny - 1) {
            visit(x0, y);
            visit(x1, y);
        }
    }

    /// Whether the ring of radius `r` around `(cx, cy)` and all larger ones miss the grid.
    pub fn ring_beyond_grid(&self, cx: isize, cy: isize, r: isize) -> bool {
        let (nx, ny) = (self.nx as isize, self.ny as isize);
        cx - r <= 0 && cy - r <= 0 && cx + r >= nx - 1 && cy + r >= ny - 1
    }
}

/// `t.floor() as isize` (saturating; NaN is 0) without the call to libm's `floor` that the
/// baseline x86-64 target makes of it: a cast truncates towards zero, then one step down
/// for a negative non-integer.
#[inline]
fn floor_index(t: Real) -> isize {
    let i = t as isize;
    i.saturating_sub(isize::from(t < i as Real))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_walk_sees_every_box_it_crosses() {
        let boxes: Vec<(Point2, Point2)> = (0..10)
            .flat_map(|i| {
                (0..10).map(move |j| {
                    let (x, y) = (i as f64 * 3.0, j as f64 * 3.0);
                    (Point2::new(x, y), Point2::new(x + 1.0, y + 1.0))
                })
            })
            .collect();
        let g = Grid::build(&boxes, Point2::new(0.0, 0.0), Point2::new(30.0, 30.0));
        let (p, q) = (Point2::new(0.5, 0.5), Point2::new(27.5, 27.5));
        let mut seen = Vec::new();
        g.walk_segment(p, q, |k| {
            seen.push(k);
            true
        });
        for i in 0..10 {
            assert!(seen.contains(&(i * 10 + i)), "diagonal box {i} missed");
        }
        // Early stop and order: the first part seen is the one at p.
        let mut first = None;
        g.walk_segment(q, p, |k| {
            first = Some(k);
            false
        });
        assert_eq!(first, Some(99));
    }

    #[test]
    fn floor_index_is_floor_as_isize() {
        for t in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999,
            -2.999,
            1e300,
            -1e300,
            Real::INFINITY,
            Real::NEG_INFINITY,
            Real::NAN,
            4503599627370495.5,
            -4503599627370495.5,
        ] {
            assert_eq!(floor_index(t), t.floor() as isize, "{t}");
        }
    }
}
