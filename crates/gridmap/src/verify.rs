//! Exact checks of an import in the grid frame: which cells a ring contains, which required
//! cells no ring contains, and whether a ring is simple. All integer arithmetic.
//!
//! A closed cell `C` lies in the closed polygon `Q` iff no edge of `Q` meets the *open* cell
//! (else points of `C` on both sides of that edge, one side outside `Q`) and the cell's
//! centre is inside `Q` (the open cell then meets no boundary, so it is all inside or all
//! outside). An edge meets an open cell iff its bounding box overlaps the open cell's and
//! the cell's corners lie strictly on both sides of its line (separating axes of a segment
//! and an open square). The centre test is a scanline at the row's centre: the crossings
//! of the ring's edges, as exact rationals, split the row into inside and outside runs.

use crate::simplify::segments_meet;
use crate::trace::{GridPoint, Ring};

fn orient(a: [i128; 2], b: [i128; 2], c: [i128; 2]) -> i128 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn wide(p: GridPoint) -> [i128; 2] {
    [i128::from(p[0]), i128::from(p[1])]
}

/// Whether the open cell with lower-left corner `(x, y)` meets the closed segment `a b`.
fn meets_open_cell(a: GridPoint, b: GridPoint, x: i64, y: i64) -> bool {
    let overlaps = |p: i64, q: i64, lo: i64| p.min(q) < lo + 1 && p.max(q) > lo;
    if !(overlaps(a[0], b[0], x) && overlaps(a[1], b[1], y)) {
        return false;
    }
    let (a, b) = (wide(a), wide(b));
    let (mut neg, mut pos) = (false, false);
    for (cx, cy) in [(x, y), (x + 1, y), (x, y + 1), (x + 1, y + 1)] {
        let o = orient(a, b, [i128::from(cx), i128::from(cy)]);
        neg |= o < 0;
        pos |= o > 0;
    }
    neg && pos
}

/// Floor of `n / d` for `d > 0`.
fn floor_div(n: i128, d: i128) -> i128 {
    n.div_euclid(d)
}

/// Calls `f(x, y)` for every cell that lies in the closed polygon `ring` (any orientation).
/// O(cells of the ring's bounding box + edges · cells each edge's box holds).
pub fn for_each_contained_cell(ring: &[GridPoint], mut f: impl FnMut(i64, i64)) {
    let n = ring.len();
    if n < 3 {
        return;
    }
    let (mut lo, mut hi) = (ring[0], ring[0]);
    for p in ring {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    let (w, h) = ((hi[0] - lo[0]) as usize, (hi[1] - lo[1]) as usize);
    if w == 0 || h == 0 {
        return;
    }
    // Cells some edge meets.
    let mut crossed = vec![false; w * h];
    for k in 0..n {
        let (a, b) = (ring[k], ring[(k + 1) % n]);
        for y in a[1].min(b[1])..a[1].max(b[1]) {
            for x in a[0].min(b[0])..a[0].max(b[0]) {
                if meets_open_cell(a, b, x, y) {
                    crossed[(y - lo[1]) as usize * w + (x - lo[0]) as usize] = true;
                }
            }
        }
    }
    // Rows: edges by their lowest row, then a scanline at each row's centre.
    let mut by_row: Vec<Vec<usize>> = vec![Vec::new(); h];
    for k in 0..n {
        let (a, b) = (ring[k], ring[(k + 1) % n]);
        if a[1] != b[1] {
            by_row[(a[1].min(b[1]) - lo[1]) as usize].push(k);
        }
    }
    let mut active: Vec<usize> = Vec::new();
    let mut starts: Vec<i64> = Vec::new();
    for row in 0..h {
        let y = lo[1] + row as i64;
        active.retain(|&k| {
            let (a, b) = (ring[k], ring[(k + 1) % n]);
            a[1].max(b[1]) > y
        });
        active.extend(by_row[row].iter().copied());
        // Each crossing as the first cell (column) whose centre lies right of it: the
        // crossing at 2y + 1 is X = 2 a.x + (2y + 1 − 2 a.y)(b.x − a.x) / (b.y − a.y) in
        // doubled units; centre 2x + 1 > X  ⟺  x > (X − 1) / 2  ⟺  x ≥ ⌊(X − 1) / 2⌋ + 1.
        starts.clear();
        for &k in &active {
            let (a, b) = (wide(ring[k]), wide(ring[(k + 1) % n]));
            let dy = b[1] - a[1];
            let (num, den) = if dy > 0 {
                (
                    (2 * a[0] - 1) * dy + (2 * i128::from(y) + 1 - 2 * a[1]) * (b[0] - a[0]),
                    2 * dy,
                )
            } else {
                (
                    -((2 * a[0] - 1) * dy + (2 * i128::from(y) + 1 - 2 * a[1]) * (b[0] - a[0])),
                    -2 * dy,
                )
            };
            starts.push((floor_div(num, den) + 1) as i64);
        }
        starts.sort_unstable();
        for pair in starts.chunks_exact(2) {
            for x in pair[0].max(lo[0])..pair[1].min(hi[0]) {
                if !crossed[row * w + (x - lo[0]) as usize] {
                    f(x, y);
                }
            }
        }
    }
}

/// The cells of `required` (`width × height`, `j * width + i`) that no ring of `rings`
/// contains, as `(i, j)`. A cell counts as covered when one ring contains all of it.
pub fn uncovered_cells(
    required: &[bool],
    width: usize,
    height: usize,
    rings: &[Ring],
) -> Vec<(usize, usize)> {
    let mut covered = vec![false; width * height];
    for ring in rings {
        for_each_contained_cell(ring, |x, y| {
            if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
                covered[y as usize * width + x as usize] = true;
            }
        });
    }
    (0..width * height)
        .filter(|&k| required[k] && !covered[k])
        .map(|k| (k % width, k / width))
        .collect()
}

/// Whether `ring` is a simple polygon: at least 3 distinct vertices, no two non-adjacent
/// edges meet and no two adjacent ones overlap. O(n²), exact.
pub fn is_simple(ring: &[GridPoint]) -> bool {
    let n = ring.len();
    if n < 3 {
        return false;
    }
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        if a == b {
            return false;
        }
        for j in i + 1..n {
            let (c, d) = (ring[j], ring[(j + 1) % n]);
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                // Shared vertex: b == c (or d == a); overlap iff collinear and folding back.
                let (p, q, r) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                let (p, q, r) = (wide(p), wide(q), wide(r));
                let dot = (q[0] - p[0]) * (r[0] - p[0]) + (q[1] - p[1]) * (r[1] - p[1]);
                if orient(p, q, r) == 0 && dot > 0 {
                    return false;
                }
            } else if segments_meet(a, b, c, d) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(ring: &[GridPoint]) -> Vec<(i64, i64)> {
        let mut out = Vec::new();
        for_each_contained_cell(ring, |x, y| out.push((x, y)));
        out.sort_unstable();
        out
    }

    #[test]
    fn rectangles_and_triangles() {
        assert_eq!(
            cells(&[[0, 0], [2, 0], [2, 1], [0, 1]]),
            vec![(0, 0), (1, 0)]
        );
        // The triangle (0,0), (4,0), (0,4) holds the cells below its hypotenuse x + y = 4:
        // (x, y) with x + y + 2 ≤ 4.
        let tri = cells(&[[0, 0], [4, 0], [0, 4]]);
        let expected: Vec<(i64, i64)> = (0..4)
            .flat_map(|y| (0..4).map(move |x| (x, y)))
            .filter(|&(x, y)| x + y + 2 <= 4)
            .collect();
        let mut expected = expected;
        expected.sort_unstable();
        assert_eq!(tri, expected);
        // Clockwise input, same answer.
        assert_eq!(cells(&[[0, 0], [0, 4], [4, 0]]), tri);
    }

    #[test]
    fn brute_force_agrees_on_a_concave_polygon() {
        // A comb with slanted teeth; brute force: a cell is inside iff its 4 corners are in
        // the closed polygon and its centre too, and no edge crosses its interior — here
        // checked by sampling a fine lattice inside the cell against the even-odd rule.
        let ring: Ring = vec![
            [0, 0],
            [9, 0],
            [9, 5],
            [7, 2],
            [6, 6],
            [4, 1],
            [2, 7],
            [1, 1],
            [0, 3],
        ];
        assert!(is_simple(&ring));
        let inside = |px: f64, py: f64| {
            let n = ring.len();
            let mut c = false;
            for k in 0..n {
                let (a, b) = (ring[k], ring[(k + 1) % n]);
                let (ax, ay, bx, by) = (a[0] as f64, a[1] as f64, b[0] as f64, b[1] as f64);
                if (ay > py) != (by > py) && px < ax + (py - ay) * (bx - ax) / (by - ay) {
                    c = !c;
                }
            }
            c
        };
        let got = cells(&ring);
        for y in 0..8 {
            for x in 0..10 {
                let all = (0..=20).all(|u| {
                    (0..=20).all(|v| {
                        let (px, py) = (
                            x as f64 + 0.025 + u as f64 * 0.0475,
                            y as f64 + 0.025 + v as f64 * 0.0475,
                        );
                        inside(px, py)
                    })
                });
                assert_eq!(got.contains(&(x, y)), all, "cell ({x}, {y})");
            }
        }
    }

    #[test]
    fn simplicity() {
        assert!(is_simple(&[[0, 0], [2, 0], [2, 2], [0, 2]]));
        assert!(!is_simple(&[[0, 0], [2, 2], [2, 0], [0, 2]]));
        // Touching itself at a vertex.
        assert!(!is_simple(&[
            [0, 0],
            [2, 0],
            [1, 1],
            [2, 2],
            [0, 2],
            [1, 1]
        ]));
        // Folding back.
        assert!(!is_simple(&[[0, 0], [2, 0], [1, 0], [1, 2]]));
    }

    #[test]
    fn uncovered_cells_are_listed() {
        let rings = vec![vec![[0, 0], [2, 0], [2, 1], [0, 1]]];
        let required = vec![true, true, false, true];
        assert_eq!(uncovered_cells(&required, 2, 2, &rings), vec![(1, 1)]);
    }
}
