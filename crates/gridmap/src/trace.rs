//! Obstacle cells to simple rectilinear rings without holes (docs/rosmap.md, "Tracing").
//!
//! 1. Pinches: wherever two obstacle cells touch only at a corner, one of the two free cells
//!    of that 2 × 2 window becomes an obstacle (the region only grows), until none is left.
//!    Then 4- and 8-connectivity agree and every boundary is a simple closed curve.
//! 2. Specks (4-connected components of fewer than `min_speck` cells) are dropped; holes
//!    (enclosed free components of fewer than `min_hole` cells) are filled.
//! 3. Every remaining hole of a component is cut open: a vertical cell edge line through the
//!    hole is cut from where it leaves the component's outer face above the hole to where it
//!    meets it again below (only where both sides are the component's cells). The cut and an
//!    arc through the outer face form a Jordan curve, so the two sides of every cut end up in
//!    different pieces and no piece has a hole or a slit. Of up to nine lines through each
//!    hole the one with the fewest cut runs is used.
//! 4. The pieces (components across uncut edges) are traced along cell edges with the interior
//!    on the left (counter-clockwise), emitting only the corners; a ring's area must equal its
//!    piece's cell count, which proves it has no hole.
//!
//! Everything is linear in the cells except the cut search (O(holes · lines · component
//! height)). The grid is padded by one free cell on each side, so the grid's outside is one
//! free component, the exterior.

use crate::error::GridMapError;

/// A vertex of a ring: a cell corner in the grid frame (cell units, `x` right, `y` up).
pub type GridPoint = [i64; 2];

/// A simple polygon with corners on cell corners, counter-clockwise.
pub type Ring = Vec<GridPoint>;

/// What the tracing did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TraceStats {
    /// Free cells made obstacles to undo corner-only contacts.
    pub pinch_cells: usize,
    /// Obstacle components dropped as specks.
    pub specks: usize,
    /// Their cells.
    pub speck_cells: usize,
    /// Holes filled for being small.
    pub holes_filled: usize,
    /// Their cells.
    pub hole_cells: usize,
    /// Holes cut open.
    pub holes_cut: usize,
    /// Cell edges cut.
    pub cut_edges: usize,
    /// Pieces (rings) traced.
    pub pieces: usize,
    /// Corners of the traced rings (collinear runs merged).
    pub vertices: usize,
    /// The most cell steps (4-connected, through added cells) from an added cell (pinch
    /// or hole fill) to a required cell: every point of the pieces lies within this many
    /// cell sides of a required cell.
    pub fill_depth: usize,
}

/// The rings of an obstacle mask and the cells they must contain.
#[derive(Debug, Clone)]
pub struct Traced {
    /// One ring per piece, counter-clockwise, grid frame.
    pub rings: Vec<Ring>,
    /// For each ring, its piece's cell count (the ring's area).
    pub piece_cells: Vec<usize>,
    /// `width × height`: the obstacle cells that were not dropped as specks (the rings
    /// together contain every one of them).
    pub required: Vec<bool>,
    /// What was done.
    pub stats: TraceStats,
}

/// A padded grid of labels: `(x, y)` at `y * pw + x`, the real cell `(i, j)` at `(i + 1, j + 1)`.
struct Padded {
    pw: usize,
    ph: usize,
}

impl Padded {
    fn index(&self, x: usize, y: usize) -> usize {
        y * self.pw + x
    }
}

const NONE: u32 = 0;

/// Labels the 4-connected components of the cells where `member` holds, in scan order from
/// the top row down and left to right, so each label's seed (returned, with the sizes) is
/// its topmost-leftmost cell. `blocked(p)` says that the edge between cell `p - 1` and cell
/// `p` is cut. Runs of a row joined to the overlapping runs of the row above by union-find:
/// O(cells) for the runs, near O(runs) for the joins.
fn label(
    pad: &Padded,
    member: impl Fn(usize) -> bool,
    blocked: impl Fn(usize) -> bool,
) -> (Vec<u32>, Vec<usize>, Vec<usize>) {
    // Runs (first cell, one past the last cell) and their union-find parents.
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut parent: Vec<u32> = Vec::new();
    fn find(parent: &mut [u32], mut r: u32) -> u32 {
        while parent[r as usize] != r {
            let up = parent[parent[r as usize] as usize];
            parent[r as usize] = up;
            r = up;
        }
        r
    }
    let mut above = 0..0;
    for y in (0..pad.ph).rev() {
        let row = runs.len();
        let base = y * pad.pw;
        let mut k = above.start;
        let mut x = 0;
        while x < pad.pw {
            if !member(base + x) {
                x += 1;
                continue;
            }
            let start = x;
            x += 1;
            while x < pad.pw && member(base + x) && !blocked(base + x) {
                x += 1;
            }
            let id = runs.len() as u32;
            runs.push((base + start, base + x));
            parent.push(id);
            // Runs of the row above overlapping [start, x).
            while k < above.end && runs[k].1 - (base + pad.pw) <= start {
                k += 1;
            }
            let mut m = k;
            while m < above.end && runs[m].0 - (base + pad.pw) < x {
                let (a, b) = (find(&mut parent, id), find(&mut parent, m as u32));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
                m += 1;
            }
        }
        above = row..runs.len();
    }
    let mut labels = vec![NONE; pad.pw * pad.ph];
    let mut sizes = vec![0usize];
    let mut seeds = vec![0usize];
    let mut label_of_root = vec![NONE; runs.len()];
    for (r, &(a, b)) in runs.iter().enumerate() {
        let root = find(&mut parent, r as u32) as usize;
        if label_of_root[root] == NONE {
            label_of_root[root] = sizes.len() as u32;
            sizes.push(0);
            seeds.push(a);
        }
        let l = label_of_root[root];
        labels[a..b].fill(l);
        sizes[l as usize] += b - a;
    }
    (labels, sizes, seeds)
}

/// Makes obstacles of free cells until no 2 × 2 window has obstacles on one diagonal only.
/// Returns how many cells it added.
fn fill_pinches(pad: &Padded, bits: &mut [bool]) -> usize {
    // A window is named by its upper-right cell (x, y), x, y ≥ 1.
    let mut filled = 0;
    let mut stack: Vec<usize> = Vec::new();
    let check = |p: usize, bits: &mut [bool], stack: &mut Vec<usize>, filled: &mut usize| {
        let (ne, nw, se, sw) = (p, p - 1, p - pad.pw, p - pad.pw - 1);
        let fill = if bits[sw] && bits[ne] && !bits[se] && !bits[nw] {
            Some(se)
        } else if bits[se] && bits[nw] && !bits[sw] && !bits[ne] {
            Some(sw)
        } else {
            None
        };
        if let Some(c) = fill {
            bits[c] = true;
            *filled += 1;
            // The four windows that hold cell c.
            for w in [c, c + 1, c + pad.pw, c + pad.pw + 1] {
                stack.push(w);
            }
        }
    };
    for y in 1..pad.ph {
        for x in 1..pad.pw {
            check(pad.index(x, y), bits, &mut stack, &mut filled);
            while let Some(w) = stack.pop() {
                let (wx, wy) = (w % pad.pw, w / pad.pw);
                if wx >= 1 && wy >= 1 && wx < pad.pw && wy < pad.ph {
                    check(w, bits, &mut stack, &mut filled);
                }
            }
        }
    }
    filled
}

/// Traces `obstacle` (`width × height`, `j * width + i`, row 0 at the bottom) into rings
/// (module doc). Components of fewer than `min_speck` cells are dropped and holes of fewer
/// than `min_hole` cells filled.
pub fn trace(
    obstacle: &[bool],
    width: usize,
    height: usize,
    min_speck: usize,
    min_hole: usize,
) -> Result<Traced, GridMapError> {
    if obstacle.len() != width * height {
        return Err(GridMapError::Internal(format!(
            "a mask of {} cells for {width} × {height}",
            obstacle.len()
        )));
    }
    let pad = Padded {
        pw: width + 2,
        ph: height + 2,
    };
    let mut stats = TraceStats::default();
    let mut bits = vec![false; pad.pw * pad.ph];
    for j in 0..height {
        let row = &obstacle[j * width..(j + 1) * width];
        let start = pad.index(1, j + 1);
        bits[start..start + width].copy_from_slice(row);
    }

    // 1. pinches.
    stats.pinch_cells = fill_pinches(&pad, &mut bits);

    // 2. specks, then small holes.
    let mut dropped = vec![false; bits.len()];
    if min_speck > 1 {
        let (labels, sizes, _) = label(&pad, |p| bits[p], |_| false);
        for (p, &l) in labels.iter().enumerate() {
            if l != NONE && sizes[l as usize] < min_speck {
                bits[p] = false;
                dropped[p] = true;
            }
        }
        let small = sizes[1..].iter().filter(|&&s| s < min_speck);
        stats.specks = small.clone().count();
        stats.speck_cells = small.sum();
    }
    let (mut free, free_sizes, free_seeds) = label(&pad, |p| !bits[p], |_| false);
    let exterior = free[0];
    // Filling whole free components leaves the others as they were: their labels stand.
    let filled = |l: u32| min_hole > 1 && l != exterior && free_sizes[l as usize] < min_hole;
    if min_hole > 1 {
        for (p, l) in free.iter_mut().enumerate() {
            if *l != NONE && filled(*l) {
                bits[p] = true;
                *l = NONE;
            }
        }
        let small = free_sizes
            .iter()
            .enumerate()
            .skip(1)
            .filter(|&(l, &s)| l as u32 != exterior && s < min_hole);
        stats.holes_filled = small.clone().count();
        stats.hole_cells = small.map(|(_, &s)| s).sum();
    }
    let required: Vec<bool> = (0..width * height)
        .map(|k| obstacle[k] && !dropped[pad.index(k % width + 1, k / width + 1)])
        .collect();
    if stats.pinch_cells + stats.hole_cells > 0 {
        stats.fill_depth = fill_depth(&pad, &bits, &required, width);
    }

    // 3. components, their outer faces and their holes; the cuts.
    let (comp, _, comp_seeds) = label(&pad, |p| bits[p], |_| false);
    // The free cell above a component's topmost cell is in its outer face.
    let outer: Vec<u32> = comp_seeds
        .iter()
        .map(|&s| if s == 0 { NONE } else { free[s + pad.pw] })
        .collect();
    let mut cut = vec![false; bits.len()];
    let holes: Vec<u32> = (1..free_seeds.len() as u32)
        .filter(|&h| h != exterior && !filled(h))
        .collect();
    if !holes.is_empty() {
        cut_holes(
            &pad,
            &comp,
            &free,
            &outer,
            &free_seeds,
            &holes,
            &mut cut,
            &mut stats,
        );
    }

    // 4. pieces and their rings.
    let (piece, sizes, seeds) = label(&pad, |p| bits[p], |p| cut[p]);
    let mut rings = Vec::with_capacity(seeds.len() - 1);
    for l in 1..seeds.len() {
        let ring = trace_piece(&pad, &piece, l as u32, seeds[l], sizes[l])?;
        stats.vertices += ring.len();
        rings.push(ring);
    }
    stats.pieces = rings.len();
    Ok(Traced {
        rings,
        piece_cells: sizes[1..].to_vec(),
        required,
        stats,
    })
}

/// The most 4-connected steps through added cells (obstacles in `bits` that are not
/// `required`) from one of them to a required cell (breadth-first from the added cells
/// next to required ones).
fn fill_depth(pad: &Padded, bits: &[bool], required: &[bool], width: usize) -> usize {
    let is_required = |p: usize| {
        let (x, y) = (p % pad.pw, p / pad.pw);
        x >= 1 && y >= 1 && x <= width && required[(y - 1) * width + x - 1]
    };
    let mut depth = vec![0u32; bits.len()];
    let mut frontier: Vec<usize> = Vec::new();
    let height = pad.ph - 2;
    for y in 1..=height {
        let row = &required[(y - 1) * width..y * width];
        for x in 1..=width {
            let p = pad.index(x, y);
            if !bits[p] || row[x - 1] {
                continue;
            }
            let beside = (x > 1 && row[x - 2])
                || (x < width && row[x])
                || (y > 1 && required[(y - 2) * width + x - 1])
                || (y < height && required[y * width + x - 1]);
            if beside {
                depth[p] = 1;
                frontier.push(p);
            }
        }
    }
    let mut level = 1;
    while !frontier.is_empty() {
        let mut next = Vec::new();
        for &p in &frontier {
            for q in [p - 1, p + 1, p - pad.pw, p + pad.pw] {
                if bits[q] && depth[q] == 0 && !is_required(q) {
                    depth[q] = level + 1;
                    next.push(q);
                }
            }
        }
        if !next.is_empty() {
            level += 1;
        }
        frontier = next;
    }
    level as usize
}

/// How many lines through each hole are tried.
const CUT_LINES: usize = 9;

/// Cuts every hole in `holes` open (module doc, step 3), marking in `cut` the cells whose
/// left edge is cut.
#[allow(clippy::too_many_arguments)]
fn cut_holes(
    pad: &Padded,
    comp: &[u32],
    free: &[u32],
    outer: &[u32],
    free_seeds: &[usize],
    holes: &[u32],
    cut: &mut [bool],
    stats: &mut TraceStats,
) {
    let nfree = free_seeds.len();
    // Column range of every free component, then up to CUT_LINES columns of each hole and
    // one row of the hole in each.
    let mut is_hole = vec![false; nfree];
    for &h in holes {
        is_hole[h as usize] = true;
    }
    let mut x_range = vec![(usize::MAX, 0usize); nfree];
    for row in free.chunks_exact(pad.pw) {
        for (x, &l) in row.iter().enumerate() {
            if is_hole[l as usize] {
                let r = &mut x_range[l as usize];
                r.0 = r.0.min(x);
                r.1 = r.1.max(x);
            }
        }
    }
    let mut lines = vec![(0usize, usize::MAX); nfree * CUT_LINES];
    for &h in holes {
        let (x0, x1) = x_range[h as usize];
        for m in 0..CUT_LINES {
            let x = x0 + (x1 - x0) * m / (CUT_LINES - 1);
            lines[h as usize * CUT_LINES + m] = (x, usize::MAX);
        }
        // The seed's column has its row already.
        let seed = free_seeds[h as usize];
        lines[h as usize * CUT_LINES] = (seed % pad.pw, seed / pad.pw);
    }
    for (y, row) in free.chunks_exact(pad.pw).enumerate() {
        for (x, &l) in row.iter().enumerate() {
            if !is_hole[l as usize] {
                continue;
            }
            for line in &mut lines[l as usize * CUT_LINES..(l as usize + 1) * CUT_LINES] {
                if line.0 == x && line.1 == usize::MAX {
                    line.1 = y;
                }
            }
        }
    }
    let mut rows = Vec::new();
    let mut best_rows = Vec::new();
    for &h in holes {
        // The hole's component: the one above its topmost cell.
        let c = comp[free_seeds[h as usize] + pad.pw];
        let face = outer[c as usize];
        let mut best: Option<(usize, usize, usize)> = None; // (runs, rows, x)
        for &(x, y0) in &lines[h as usize * CUT_LINES..(h as usize + 1) * CUT_LINES] {
            if y0 == usize::MAX || best.is_some_and(|b| b.2 == x) {
                continue;
            }
            rows.clear();
            cut_line(pad, comp, free, c, face, x, y0, &mut rows);
            let runs = 1 + rows.windows(2).filter(|w| w[0].abs_diff(w[1]) != 1).count();
            let cost = (runs, rows.len(), x);
            if best.is_none_or(|b| (cost.0, cost.1) < (b.0, b.1)) {
                best = Some(cost);
                std::mem::swap(&mut rows, &mut best_rows);
            }
        }
        if let Some((_, _, x)) = best {
            stats.holes_cut += 1;
            for &y in &best_rows {
                let p = pad.index(x, y);
                if !cut[p] {
                    cut[p] = true;
                    stats.cut_edges += 1;
                }
            }
        }
    }
}

/// The rows where line `x` (the left edge of column `x`) is cut for the hole holding cell
/// `(x, y0)` of component `c` with outer face `face`: up and down from `y0` until the line
/// touches the outer face, every row where both sides are `c`'s cells.
#[allow(clippy::too_many_arguments)]
fn cut_line(
    pad: &Padded,
    comp: &[u32],
    free: &[u32],
    c: u32,
    face: u32,
    x: usize,
    y0: usize,
    rows: &mut Vec<usize>,
) {
    for up in [true, false] {
        let mut y = y0;
        loop {
            if up {
                y += 1;
                if y >= pad.ph {
                    break;
                }
            } else {
                if y == 0 {
                    break;
                }
                y -= 1;
            }
            let (l, r) = (pad.index(x - 1, y), pad.index(x, y));
            if free[l] == face || free[r] == face {
                break;
            }
            if comp[l] == c && comp[r] == c {
                rows.push(y);
            }
        }
    }
    rows.sort_unstable();
}

/// Direction steps: east, north, west, south.
const STEP: [(i64, i64); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];

/// The ring of piece `l` (module doc, step 4), from its topmost-leftmost cell `seed`;
/// `cells` is its cell count, which the ring's area must equal.
fn trace_piece(
    pad: &Padded,
    piece: &[u32],
    l: u32,
    seed: usize,
    cells: usize,
) -> Result<Ring, GridMapError> {
    let pw = pad.pw as i64;
    let inside = |x: i64, y: i64| piece[(y * pw + x) as usize] == l;
    // Ahead-left and ahead-right cells (by lower-left corner) at vertex (x, y) going d.
    let ahead = |x: i64, y: i64, d: usize| match d {
        0 => ((x, y), (x, y - 1)),
        1 => ((x - 1, y), (x, y)),
        2 => ((x - 1, y - 1), (x - 1, y)),
        _ => ((x, y - 1), (x - 1, y - 1)),
    };
    // The seed's top edge, going west with the piece below (on the left).
    let (sx, sy) = ((seed % pad.pw) as i64 + 1, (seed / pad.pw) as i64 + 1);
    let (mut x, mut y, mut d) = (sx, sy, 2usize);
    let mut ring: Ring = Vec::new();
    let limit = 4 * cells + 4;
    for _ in 0..limit {
        x += STEP[d].0;
        y += STEP[d].1;
        let (al, ar) = ahead(x, y, d);
        let nd = if inside(ar.0, ar.1) {
            (d + 3) % 4
        } else if inside(al.0, al.1) {
            d
        } else {
            (d + 1) % 4
        };
        if nd != d {
            // Padded corner to grid corner.
            ring.push([x - 1, y - 1]);
        }
        d = nd;
        if (x, y) == (sx, sy) && d == 2 {
            let twice_area = twice_area(&ring);
            if twice_area != 2 * cells as i64 {
                return Err(GridMapError::Internal(format!(
                    "piece {l}: a ring of area {} around {cells} cells (a hole was not cut)",
                    twice_area as f64 / 2.0
                )));
            }
            return Ok(ring);
        }
    }
    Err(GridMapError::Internal(format!(
        "piece {l}: the boundary trace did not close"
    )))
}

/// Twice the signed area of a ring (positive counter-clockwise), exact.
pub fn twice_area(ring: &[GridPoint]) -> i64 {
    let n = ring.len();
    (0..n)
        .map(|k| {
            let (a, b) = (ring[k], ring[(k + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mask from rows of text, the first line the top row; `#` is an obstacle.
    pub(crate) fn mask(rows: &[&str]) -> (Vec<bool>, usize, usize) {
        let h = rows.len();
        let w = rows[0].len();
        let mut m = vec![false; w * h];
        for (r, row) in rows.iter().enumerate() {
            for (i, c) in row.chars().enumerate() {
                m[(h - 1 - r) * w + i] = c == '#';
            }
        }
        (m, w, h)
    }

    #[test]
    fn a_square_is_four_corners() {
        let (m, w, h) = mask(&["....", ".##.", ".##.", "...."]);
        let t = trace(&m, w, h, 0, 0).unwrap();
        assert_eq!(t.rings, vec![vec![[1, 3], [1, 1], [3, 1], [3, 3]]]);
        assert_eq!(twice_area(&t.rings[0]), 8);
    }

    #[test]
    fn a_ring_of_walls_is_cut_into_pieces_without_holes() {
        let (m, w, h) = mask(&[
            "#######", //
            "#.....#", //
            "#.....#", //
            "#######",
        ]);
        let t = trace(&m, w, h, 0, 0).unwrap();
        assert_eq!(t.stats.holes_cut, 1);
        assert!(t.rings.len() >= 2, "{:?}", t.rings);
        let cells: i64 = t.rings.iter().map(|r| twice_area(r) / 2).sum();
        assert_eq!(cells, 18);
        assert!(t.rings.iter().all(|r| twice_area(r) > 0));
    }

    #[test]
    fn pinches_are_filled_and_specks_dropped() {
        let (m, w, h) = mask(&[
            "#.....", //
            ".#..#.", //
            "......",
        ]);
        let t = trace(&m, w, h, 2, 0).unwrap();
        assert_eq!(t.stats.pinch_cells, 1);
        assert_eq!(t.stats.specks, 1);
        assert_eq!(t.rings.len(), 1);
        assert_eq!(twice_area(&t.rings[0]), 6);
        assert!(!t.required[4 + w]);
        assert!(t.required[1 + w]);
    }

    #[test]
    fn small_holes_are_filled_and_islands_stay() {
        let (m, w, h) = mask(&[
            "#######", //
            "#.....#", //
            "#.###.#", //
            "#.#.#.#", //
            "#.###.#", //
            "#.....#", //
            "#######",
        ]);
        let t = trace(&m, w, h, 0, 2).unwrap();
        assert_eq!(t.stats.holes_filled, 1);
        assert_eq!(t.stats.holes_cut, 1);
        // The island is one 3 × 3 square.
        assert!(t.rings.iter().any(|r| twice_area(r) == 18 && r.len() == 4));
    }
}
