//! Outward simplification of a traced ring (docs/rosmap.md, "Simplification"): fewer
//! vertices, never a smaller obstacle.
//!
//! The ring's vertices are visited from its lowest-leftmost corner; from each kept vertex
//! `vᵢ` the next kept one is the farthest `vⱼ` (at most [`MAX_SPAN`] vertices on) such that
//!
//! * every skipped vertex lies on or to the left of the chord `vᵢ → vⱼ` (the ring is
//!   counter-clockwise, so the region between the skipped chain and the chord lies outside
//!   the obstacle: replacing the chain by the chord only adds area);
//! * every skipped vertex is within `tolerance` of the chord segment (then every point that
//!   the chord adds lies within `tolerance` of the old boundary: each such point has a
//!   point of the chain on its perpendicular to the chord, no farther than the chain's
//!   farthest vertex);
//! * the chord meets no other edge of the ring as it stands (a grid of buckets of the live
//!   edges), so the ring stays simple.
//!
//! Vertices are kept from the input, so the result has integer corners and every decision
//! is exact integer arithmetic. O(n · MAX_SPAN) chain checks plus one bucket query per
//! tried chord.

use crate::trace::{GridPoint, Ring};

/// The most vertices one chord may skip (plus one).
pub const MAX_SPAN: usize = 96;

/// How many consecutive failed chains the search looks past before it stops.
const LOOKAHEAD: usize = 4;

/// Side of a bucket of the edge index (cells).
const BUCKET: i64 = 8;

fn orient(a: GridPoint, b: GridPoint, c: GridPoint) -> i128 {
    let (abx, aby) = (i128::from(b[0] - a[0]), i128::from(b[1] - a[1]));
    let (acx, acy) = (i128::from(c[0] - a[0]), i128::from(c[1] - a[1]));
    abx * acy - aby * acx
}

fn dot(a: GridPoint, b: GridPoint, c: GridPoint) -> i128 {
    i128::from(b[0] - a[0]) * i128::from(c[0] - a[0])
        + i128::from(b[1] - a[1]) * i128::from(c[1] - a[1])
}

/// Squared distance from `p` to the segment `a b` (cells²).
fn distance_squared(a: GridPoint, b: GridPoint, p: GridPoint) -> f64 {
    let len2 = dot(a, b, b);
    let t = dot(a, b, p);
    if t <= 0 {
        dot(a, p, p) as f64
    } else if t >= len2 {
        dot(b, p, p) as f64
    } else {
        let c = orient(a, b, p) as f64;
        c * c / len2 as f64
    }
}

fn on_segment(a: GridPoint, b: GridPoint, p: GridPoint) -> bool {
    orient(a, b, p) == 0
        && p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

/// Whether the closed segments `a b` and `c d` share a point, exactly.
pub(crate) fn segments_meet(a: GridPoint, b: GridPoint, c: GridPoint, d: GridPoint) -> bool {
    let (o1, o2) = (orient(a, b, c).signum(), orient(a, b, d).signum());
    let (o3, o4) = (orient(c, d, a).signum(), orient(c, d, b).signum());
    if o1 * o2 < 0 && o3 * o4 < 0 {
        return true;
    }
    on_segment(a, b, c) || on_segment(a, b, d) || on_segment(c, d, a) || on_segment(c, d, b)
}

/// A grid of buckets over a ring's bounding box, each listing the edges whose bounding box
/// meets it.
struct EdgeIndex {
    x0: i64,
    y0: i64,
    nx: i64,
    ny: i64,
    buckets: Vec<Vec<u32>>,
    edges: Vec<(GridPoint, GridPoint, bool)>,
    stamp: Vec<u32>,
    query: u32,
}

impl EdgeIndex {
    fn new(ring: &[GridPoint]) -> Self {
        let (mut lo, mut hi) = (ring[0], ring[0]);
        for p in ring {
            lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
        let nx = (hi[0] - lo[0]) / BUCKET + 1;
        let ny = (hi[1] - lo[1]) / BUCKET + 1;
        let mut index = EdgeIndex {
            x0: lo[0],
            y0: lo[1],
            nx,
            ny,
            buckets: vec![Vec::new(); (nx * ny) as usize],
            edges: Vec::with_capacity(ring.len() + ring.len() / 2),
            stamp: Vec::new(),
            query: 0,
        };
        let n = ring.len();
        for k in 0..n {
            index.insert(ring[k], ring[(k + 1) % n]);
        }
        index
    }

    fn range(&self, a: GridPoint, b: GridPoint) -> (i64, i64, i64, i64) {
        let bx = |x: i64| ((x - self.x0) / BUCKET).clamp(0, self.nx - 1);
        let by = |y: i64| ((y - self.y0) / BUCKET).clamp(0, self.ny - 1);
        (
            bx(a[0].min(b[0])),
            bx(a[0].max(b[0])),
            by(a[1].min(b[1])),
            by(a[1].max(b[1])),
        )
    }

    fn insert(&mut self, a: GridPoint, b: GridPoint) -> u32 {
        let id = self.edges.len() as u32;
        self.edges.push((a, b, true));
        self.stamp.push(0);
        let (x0, x1, y0, y1) = self.range(a, b);
        for y in y0..=y1 {
            for x in x0..=x1 {
                self.buckets[(y * self.nx + x) as usize].push(id);
            }
        }
        id
    }

    /// Whether the chord `a b` may replace its chain: no live edge other than those with
    /// ids in `skip` meets it, except that an edge sharing an endpoint with the chord may
    /// touch it there (without running along it).
    fn chord_is_free(&mut self, a: GridPoint, b: GridPoint, skip: impl Fn(u32) -> bool) -> bool {
        self.query += 1;
        let (x0, x1, y0, y1) = self.range(a, b);
        for y in y0..=y1 {
            for x in x0..=x1 {
                for &id in &self.buckets[(y * self.nx + x) as usize] {
                    if self.stamp[id as usize] == self.query {
                        continue;
                    }
                    self.stamp[id as usize] = self.query;
                    let (c, d, live) = self.edges[id as usize];
                    if !live || skip(id) {
                        continue;
                    }
                    let shared = [(a, b), (b, a)].into_iter().find_map(|(p, q)| {
                        if c == p {
                            Some((p, q, d))
                        } else if d == p {
                            Some((p, q, c))
                        } else {
                            None
                        }
                    });
                    let meets = match shared {
                        // Touching at the shared vertex is fine; running along is not, nor
                        // meeting the chord's other end.
                        Some((p, q, r)) => r == q || (orient(p, q, r) == 0 && dot(p, q, r) > 0),
                        None => segments_meet(a, b, c, d),
                    };
                    if meets {
                        return false;
                    }
                }
            }
        }
        true
    }
}

/// Simplifies `ring` outward within `tolerance` (cells; module doc). Returns the ring and
/// the largest distance of a skipped vertex from its chord (cells), an upper bound on how
/// far the result reaches beyond the input.
pub fn simplify_outward(ring: &[GridPoint], tolerance: f64) -> (Ring, f64) {
    let n = ring.len();
    if n <= 4 || tolerance <= 0.0 {
        return (ring.to_vec(), 0.0);
    }
    let tol2 = tolerance * tolerance;
    // Start at the lowest-leftmost vertex; position k is ring[(s + k) % n], k = n is s again.
    let s = (0..n)
        .min_by_key(|&k| (ring[k][1], ring[k][0]))
        .unwrap_or(0);
    let at = |k: usize| ring[(s + k) % n];
    // Original edge k (from position k to k + 1) has id (s + k) % n in the index.
    let edge_id = |k: usize| ((s + k) % n) as u32;
    let mut index = EdgeIndex::new(ring);
    let mut kept: Ring = vec![at(0)];
    let mut max_dev2: f64 = 0.0;
    let mut i = 0;
    let mut candidates: Vec<(usize, f64)> = Vec::new();
    while i < n {
        candidates.clear();
        let mut fails = 0;
        for j in i + 2..=(i + MAX_SPAN).min(n) {
            let (a, b) = (at(i), at(j));
            let mut ok = a != b;
            let mut dev2: f64 = 0.0;
            if ok {
                for m in i + 1..j {
                    let p = at(m);
                    if orient(a, b, p) < 0 {
                        ok = false;
                        break;
                    }
                    let d2 = distance_squared(a, b, p);
                    if d2 > tol2 {
                        ok = false;
                        break;
                    }
                    dev2 = dev2.max(d2);
                }
            }
            if ok {
                candidates.push((j, dev2));
                fails = 0;
            } else {
                fails += 1;
                if fails > LOOKAHEAD {
                    break;
                }
            }
        }
        // The farthest candidate whose chord is free.
        let mut next = (i + 1, 0.0);
        for &(j, dev2) in candidates.iter().rev() {
            let (lo, hi) = (edge_id(i), j - i);
            let skip = |id: u32| (id as usize + n - lo as usize) % n < hi && (id as usize) < n;
            if index.chord_is_free(at(i), at(j), skip) {
                next = (j, dev2);
                break;
            }
        }
        let (j, dev2) = next;
        if j > i + 1 {
            for k in i..j {
                index.edges[edge_id(k) as usize].2 = false;
            }
            index.insert(at(i), at(j));
            max_dev2 = max_dev2.max(dev2);
        }
        if j < n {
            kept.push(at(j));
        }
        i = j;
    }
    (kept, max_dev2.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::twice_area;

    #[test]
    fn a_staircase_becomes_its_outer_hull() {
        // A right triangle of cells (staircase hypotenuse), 4 steps.
        let ring: Ring = vec![
            [0, 0],
            [4, 0],
            [4, 1],
            [3, 1],
            [3, 2],
            [2, 2],
            [2, 3],
            [1, 3],
            [1, 4],
            [0, 4],
        ];
        assert!(twice_area(&ring) > 0);
        let (out, dev) = simplify_outward(&ring, 1.0);
        // The reflex steps go; the convex tips (4,1), (3,2), (2,3), (1,4) are collinear.
        assert_eq!(out, vec![[0, 0], [4, 0], [4, 1], [1, 4], [0, 4]]);
        assert!((dev - 0.5f64.sqrt()).abs() < 1e-12, "{dev}");
        assert!(twice_area(&out) >= twice_area(&ring));
        // No tolerance, no change.
        assert_eq!(simplify_outward(&ring, 0.0).0, ring);
    }

    #[test]
    fn convex_corners_are_never_cut() {
        let square: Ring = vec![[0, 0], [3, 0], [3, 3], [0, 3]];
        assert_eq!(simplify_outward(&square, 10.0).0, square);
        // A plus sign: its notches may be filled (they are within 1.5 cells), its tips stay.
        let plus: Ring = vec![
            [1, 0],
            [2, 0],
            [2, 1],
            [3, 1],
            [3, 2],
            [2, 2],
            [2, 3],
            [1, 3],
            [1, 2],
            [0, 2],
            [0, 1],
            [1, 1],
        ];
        let (out, _) = simplify_outward(&plus, 1.5);
        assert!(out.len() < plus.len());
        for tip in [
            [1, 0],
            [2, 0],
            [3, 1],
            [3, 2],
            [2, 3],
            [1, 3],
            [0, 2],
            [0, 1],
        ] {
            assert!(out.contains(&tip), "{tip:?} cut: {out:?}");
        }
    }

    #[test]
    fn chords_never_touch_the_rest_of_the_ring() {
        // A U: its two arms are one cell apart; the chord across the opening's bottom
        // corners would cross the other arm.
        let u: Ring = vec![
            [0, 0],
            [3, 0],
            [3, 3],
            [2, 3],
            [2, 1],
            [1, 1],
            [1, 3],
            [0, 3],
        ];
        let (out, _) = simplify_outward(&u, 3.0);
        assert!(crate::verify::is_simple(&out), "{out:?}");
        assert!(twice_area(&out) >= twice_area(&u));
    }

    #[test]
    fn segment_predicates() {
        assert!(segments_meet([0, 0], [2, 2], [0, 2], [2, 0]));
        assert!(segments_meet([0, 0], [2, 0], [1, 0], [1, 5]));
        assert!(segments_meet([0, 0], [2, 0], [2, 0], [3, 0]));
        assert!(!segments_meet([0, 0], [2, 0], [3, 0], [4, 0]));
        assert!(!segments_meet([0, 0], [2, 0], [0, 1], [2, 1]));
        assert!((distance_squared([0, 0], [4, 0], [2, 1]) - 1.0).abs() < 1e-15);
        assert!((distance_squared([0, 0], [4, 0], [6, 0]) - 4.0).abs() < 1e-15);
    }
}
