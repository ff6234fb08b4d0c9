//! The visibility graph of the grown obstacles (thesis section 2.7, figure 2.6), exact.
//!
//! The forbidden set is the interior of the union of the grown convex parts: a path may touch
//! a vertex or run along an edge, never cross an interior or slip between two parts that share
//! an edge. Every decision is an exact orientation sign ([`orient_sign`]) or a comparison of
//! collinear coordinates; candidate parts come from the grid ([`crate::index::Grid`]). Edges are
//! kept by the tangent rule (bitangent edges only, except at pinch points). Build O(n²) pairs,
//! parallel over the cores. The segment test, the tangent rule and their proofs:
//! docs/geometry.md, "The visibility graph".

use crate::cancel::Cancel;
use crate::config_space::GeometryError;
use crate::index::Grid;
use crate::predicates::{cmp_along, orient_sign, same_point};
use rumbo_math::{Point2, Real};
use std::cmp::Ordering;

/// A closed convex part of a grown obstacle (strictly convex, counter-clockwise).
#[derive(Debug, Clone)]
pub(crate) struct Part {
    pub vertices: Vec<Point2>,
    pub lo: Point2,
    pub hi: Point2,
    pub obstacle: usize,
}

impl Part {
    pub(crate) fn new(vertices: Vec<Point2>, obstacle: usize) -> Part {
        let mut lo = vertices[0];
        let mut hi = lo;
        for p in &vertices {
            lo.x = lo.x.min(p.x);
            lo.y = lo.y.min(p.y);
            hi.x = hi.x.max(p.x);
            hi.y = hi.y.max(p.y);
        }
        Part {
            vertices,
            lo,
            hi,
            obstacle,
        }
    }
}

/// How an open segment meets one closed convex part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum PartHit {
    Clear,
    Blocked,
    /// Runs along an edge over `[lo, hi]` (ordered from p to q); `left`: the part lies to
    /// the left of the directed segment.
    Along {
        left: bool,
        lo: Point2,
        hi: Point2,
    },
}

/// Exact test of the open segment `(p, q)` against a closed convex part (module doc).
pub(crate) fn segment_vs_part(p: Point2, q: Point2, c: &[Point2], buf: &mut Vec<i8>) -> PartHit {
    let m = c.len();
    buf.clear();
    let (mut pos, mut neg) = (false, false);
    for &v in c {
        let s = orient_sign(p, q, v);
        pos |= s > 0;
        neg |= s < 0;
        buf.push(s);
    }
    if !(pos && neg) {
        // The part is in a closed half-plane of the line: only along contacts.
        for k in 0..m {
            let k1 = (k + 1) % m;
            if buf[k] == 0 && buf[k1] == 0 {
                let (a, b) = (c[k], c[k1]);
                let (elo, ehi) = if cmp_along(p, q, a, b) == Ordering::Less {
                    (a, b)
                } else {
                    (b, a)
                };
                let lo = if cmp_along(p, q, p, elo) == Ordering::Less {
                    elo
                } else {
                    p
                };
                let hi = if cmp_along(p, q, ehi, q) == Ordering::Less {
                    ehi
                } else {
                    q
                };
                if cmp_along(p, q, lo, hi) == Ordering::Less {
                    return PartHit::Along { left: pos, lo, hi };
                }
            }
        }
        return PartHit::Clear;
    }
    // The line crosses the interior. Edge orientations of p and q.
    buf.resize(3 * m, 0);
    for k in 0..m {
        let (a, b) = (c[k], c[(k + 1) % m]);
        buf[m + k] = orient_sign(a, b, p);
        buf[2 * m + k] = orient_sign(a, b, q);
    }
    let (oc, rest) = buf.split_at(m);
    let (op, oq) = rest.split_at(m);
    // (i) an endpoint in the closed part, leaving inwards.
    let enters = |oa: &[i8], ob: &[i8]| (0..m).all(|k| oa[k] > 0 || (oa[k] == 0 && ob[k] > 0));
    if enters(op, oq) || enters(oq, op) {
        return PartHit::Blocked;
    }
    for k in 0..m {
        let k1 = (k + 1) % m;
        // (ii) proper crossing of edge k.
        if op[k] * oq[k] < 0 && oc[k] * oc[k1] < 0 {
            return PartHit::Blocked;
        }
        // (iii) through vertex k, strictly between p and q, into its interior cone.
        if oc[k] == 0 && crate::predicates::strictly_between(p, q, c[k]) {
            let km = (k + m - 1) % m;
            if (oq[k] > 0 && oq[km] > 0) || (op[k] > 0 && op[km] > 0) {
                return PartHit::Blocked;
            }
        }
    }
    PartHit::Clear
}

/// Reusable per-thread buffers for segment queries.
pub(crate) struct Scratch {
    stamp: Vec<u32>,
    epoch: u32,
    buf: Vec<i8>,
    alongs: Vec<(bool, Point2, Point2)>,
}

impl Scratch {
    pub(crate) fn new(parts: usize) -> Scratch {
        Scratch {
            stamp: vec![0; parts],
            epoch: 0,
            buf: Vec::with_capacity(64),
            alongs: Vec::new(),
        }
    }

    fn next_epoch(&mut self) -> u32 {
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.epoch = 1;
        }
        self.epoch
    }
}

/// The interior cone of a part at a boundary point u: counter-clockwise from the ray
/// towards `a` to the ray towards `b` (angle ≤ π).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Cone {
    pub a: Point2,
    pub b: Point2,
    pub part: u32,
}

/// What the obstacles look like around one point.
#[derive(Debug, Clone, Default)]
pub(crate) struct Local {
    /// A part whose interior contains the point, if any.
    pub inside: Option<u32>,
    pub cones: Vec<Cone>,
}

/// The grown parts with their spatial index.
#[derive(Debug, Clone)]
pub(crate) struct Obstacles {
    pub parts: Vec<Part>,
    pub grid: Grid,
}

impl Obstacles {
    pub(crate) fn new(parts: Vec<Part>, extent_lo: Point2, extent_hi: Point2) -> Obstacles {
        let boxes: Vec<_> = parts.iter().map(|p| (p.lo, p.hi)).collect();
        let grid = Grid::build(&boxes, extent_lo, extent_hi);
        Obstacles { parts, grid }
    }

    /// Whether the open segment `(p, q)` avoids `int(⋃ parts)` (exact; module doc).
    pub(crate) fn segment_clear(&self, p: Point2, q: Point2, s: &mut Scratch) -> bool {
        if same_point(p, q) {
            return true;
        }
        let epoch = s.next_epoch();
        s.alongs.clear();
        let (lo, hi) = (
            Point2::new(p.x.min(q.x), p.y.min(q.y)),
            Point2::new(p.x.max(q.x), p.y.max(q.y)),
        );
        let Scratch {
            stamp, buf, alongs, ..
        } = s;
        let clear = self.grid.walk_segment(p, q, |k| {
            let ku = k as usize;
            if stamp[ku] == epoch {
                return true;
            }
            stamp[ku] = epoch;
            let part = &self.parts[ku];
            if part.hi.x < lo.x || part.lo.x > hi.x || part.hi.y < lo.y || part.lo.y > hi.y {
                return true;
            }
            match segment_vs_part(p, q, &part.vertices, buf) {
                PartHit::Clear => true,
                PartHit::Blocked => false,
                PartHit::Along { left, lo, hi } => {
                    alongs.push((left, lo, hi));
                    true
                }
            }
        });
        if !clear {
            return false;
        }
        // Sandwiched between parts on both sides along a common sub-segment.
        for (i, &(l1, lo1, hi1)) in alongs.iter().enumerate() {
            for &(l2, lo2, hi2) in &alongs[i + 1..] {
                if l1 != l2 {
                    let lo = if cmp_along(p, q, lo1, lo2) == Ordering::Less {
                        lo2
                    } else {
                        lo1
                    };
                    let hi = if cmp_along(p, q, hi1, hi2) == Ordering::Less {
                        hi1
                    } else {
                        hi2
                    };
                    if cmp_along(p, q, lo, hi) == Ordering::Less {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// The parts around `u`: one containing it in its interior, or the cones of those
    /// whose boundary it lies on. Exact.
    pub(crate) fn local(&self, u: Point2) -> Local {
        let mut out = Local::default();
        let mut seen: Vec<u32> = Vec::new();
        self.grid.for_box(u, u, |k| {
            if seen.contains(&k) {
                return;
            }
            seen.push(k);
            let part = &self.parts[k as usize];
            if u.x < part.lo.x || u.x > part.hi.x || u.y < part.lo.y || u.y > part.hi.y {
                return;
            }
            let c = &part.vertices;
            let m = c.len();
            let mut zeros = [usize::MAX; 2];
            let mut nz = 0;
            for i in 0..m {
                let s = orient_sign(c[i], c[(i + 1) % m], u);
                if s < 0 {
                    return;
                }
                if s == 0 {
                    if nz < 2 {
                        zeros[nz] = i;
                    }
                    nz += 1;
                }
            }
            match nz {
                0 => {
                    out.inside.get_or_insert(k);
                }
                1 => {
                    let i = zeros[0];
                    out.cones.push(Cone {
                        a: c[(i + 1) % m],
                        b: c[i],
                        part: k,
                    });
                }
                _ => {
                    // Two consecutive edge lines: u is the vertex between them.
                    let v = if zeros[0] == 0 && zeros[1] == m - 1 {
                        0
                    } else {
                        zeros[1]
                    };
                    out.cones.push(Cone {
                        a: c[(v + 1) % m],
                        b: c[(v + m - 1) % m],
                        part: k,
                    });
                }
            }
        });
        out
    }
}

/// Whether the ray from `u` towards `r` lies in the closed cone.
fn ray_in_closed_cone(u: Point2, cone: &Cone, r: Point2) -> bool {
    // For an angle < π the two tests exclude the opposite cone; for a half-plane
    // (b opposite to a) both say "in the closed left half-plane of u → a".
    orient_sign(u, cone.a, r) >= 0 && orient_sign(u, r, cone.b) >= 0
}

/// Whether the ray from u towards `r` points the same way as the ray towards `a`.
fn same_ray(u: Point2, a: Point2, r: Point2) -> bool {
    orient_sign(u, a, r) == 0 && cmp_along(u, a, u, r) == Ordering::Less
}

/// Whether directions just on side `sigma` (+1 counter-clockwise, −1 clockwise) of the
/// ray `u → r` lie in the cone.
fn covers_side(u: Point2, cone: &Cone, r: Point2, sigma: i8) -> bool {
    if orient_sign(u, cone.a, r) > 0 && orient_sign(u, r, cone.b) > 0 {
        return true;
    }
    (sigma > 0 && same_ray(u, cone.a, r)) || (sigma < 0 && same_ray(u, cone.b, r))
}

/// Whether the cones cover every direction around u, i.e. u ∈ int(⋃ parts). Exact, O(k²).
pub(crate) fn cones_cover_plane(u: Point2, cones: &[Cone]) -> bool {
    !cones.is_empty()
        && cones.iter().all(|c| {
            cones.iter().any(|d| covers_side(u, d, c.a, -1))
                && cones.iter().any(|d| covers_side(u, d, c.b, 1))
        })
}

/// Whether the cones form one angular group (pairwise overlaps connect them all).
fn cones_connected(u: Point2, cones: &[Cone]) -> bool {
    let k = cones.len();
    if k <= 1 {
        return true;
    }
    let meets = |x: &Cone, y: &Cone| {
        ray_in_closed_cone(u, y, x.a)
            || ray_in_closed_cone(u, y, x.b)
            || ray_in_closed_cone(u, x, y.a)
            || ray_in_closed_cone(u, x, y.b)
    };
    let mut group = vec![false; k];
    group[0] = true;
    let mut stack = vec![0];
    while let Some(i) = stack.pop() {
        for j in 0..k {
            if !group[j] && meets(&cones[i], &cones[j]) {
                group[j] = true;
                stack.push(j);
            }
        }
    }
    group.iter().all(|&g| g)
}

/// A node of the visibility graph with what the tangent rule needs.
#[derive(Debug, Clone)]
pub(crate) struct Node {
    pub pos: Point2,
    /// Cone rays at the node; empty when the rule is not applied here.
    pub witnesses: Vec<Point2>,
}

impl Node {
    /// Builds the node for `u` from the cones around it; `None` if u ∈ int(⋃ parts).
    pub(crate) fn classify(u: Point2, local: &Local) -> Option<Node> {
        if local.inside.is_some() || cones_cover_plane(u, &local.cones) {
            return None;
        }
        let witnesses = if cones_connected(u, &local.cones) {
            local.cones.iter().flat_map(|c| [c.a, c.b]).collect()
        } else {
            Vec::new()
        };
        Some(Node { pos: u, witnesses })
    }

    /// The tangent rule at this node for a segment towards `v`: no two cone rays strictly
    /// on opposite sides of the line. O(cones).
    #[inline]
    pub(crate) fn tangent_towards(&self, v: Point2) -> bool {
        let (mut pos, mut neg) = (false, false);
        for &w in &self.witnesses {
            let s = orient_sign(self.pos, v, w);
            pos |= s > 0;
            neg |= s < 0;
        }
        !(pos && neg)
    }
}

/// All kept edges `(u, v)`, `u < v`, of the visibility graph over `nodes`: tangent at both
/// ends and clear. Runs on `threads` threads; each checks `cancel` every
/// [`CANCEL_EVERY`] pairs and all stop with [`GeometryError::Cancelled`] once it is set.
pub(crate) fn build_edges(
    obstacles: &Obstacles,
    nodes: &[Node],
    threads: usize,
    cancel: &Cancel,
) -> Result<Vec<(u32, u32)>, GeometryError> {
    let n = nodes.len();
    // Threads only pay off beyond a few hundred nodes (spawn cost ≈ tens of µs).
    let threads = if n < 256 { 1 } else { threads.clamp(1, 64) };
    let work = |t: usize| -> Result<Vec<(u32, u32)>, GeometryError> {
        let mut s = Scratch::new(obstacles.parts.len());
        let mut out = Vec::new();
        let mut u = t;
        while u < n {
            let nu = &nodes[u];
            for (v, nv) in nodes.iter().enumerate().skip(u + 1) {
                if v % CANCEL_EVERY == 0 {
                    cancel.check()?;
                }
                if nu.tangent_towards(nv.pos)
                    && nv.tangent_towards(nu.pos)
                    && obstacles.segment_clear(nu.pos, nv.pos, &mut s)
                {
                    out.push((u as u32, v as u32));
                }
            }
            u += threads;
        }
        Ok(out)
    };
    let mut edges: Vec<(u32, u32)> = if threads == 1 {
        work(0)?
    } else {
        std::thread::scope(|sc| {
            let handles: Vec<_> = (0..threads).map(|t| sc.spawn(move || work(t))).collect();
            let mut edges = Vec::new();
            let mut cancelled = None;
            for h in handles {
                match h.join().expect("visibility worker panicked") {
                    Ok(part) => edges.extend(part),
                    Err(e) => cancelled = Some(e),
                }
            }
            cancelled.map_or(Ok(edges), Err)
        })?
    };
    cancel.check()?;
    edges.sort_unstable();
    Ok(edges)
}

/// How many node pairs a visibility worker tests between two looks at its cancellation
/// token: a pair costs well under a microsecond to tens of microseconds (a long segment
/// across a dense map), so a cancelled build stops within milliseconds.
pub(crate) const CANCEL_EVERY: usize = 64;

/// Euclidean length of a segment.
#[inline]
pub(crate) fn dist(a: Point2, b: Point2) -> Real {
    (b - a).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    fn square(x: f64, y: f64, s: f64) -> Vec<Point2> {
        vec![p(x, y), p(x + s, y), p(x + s, y + s), p(x, y + s)]
    }

    fn obstacles(parts: Vec<Vec<Point2>>) -> Obstacles {
        let parts = parts
            .into_iter()
            .enumerate()
            .map(|(i, v)| Part::new(v, i))
            .collect();
        Obstacles::new(parts, p(-10., -10.), p(10., 10.))
    }

    #[test]
    fn part_test_degenerate_cases() {
        let sq = square(0., 0., 1.);
        let mut b = Vec::new();
        // Along an edge, touching a vertex, through the interior, diagonal chord.
        assert!(matches!(
            segment_vs_part(p(-1., 0.), p(2., 0.), &sq, &mut b),
            PartHit::Along { left: true, .. }
        ));
        assert_eq!(
            segment_vs_part(p(-1., 1.), p(1., -1.), &sq, &mut b),
            PartHit::Clear
        );
        assert_eq!(
            segment_vs_part(p(-1., 0.5), p(2., 0.5), &sq, &mut b),
            PartHit::Blocked
        );
        assert_eq!(
            segment_vs_part(p(0., 0.), p(1., 1.), &sq, &mut b),
            PartHit::Blocked
        );
        // Through two opposite vertices from outside.
        assert_eq!(
            segment_vs_part(p(-1., -1.), p(2., 2.), &sq, &mut b),
            PartHit::Blocked
        );
        // Endpoint on an edge, pointing outward / inward.
        assert_eq!(
            segment_vs_part(p(0.5, 0.), p(0.5, -3.), &sq, &mut b),
            PartHit::Clear
        );
        assert_eq!(
            segment_vs_part(p(0.5, 0.), p(0.5, 0.2), &sq, &mut b),
            PartHit::Blocked
        );
        // From a vertex along the outside.
        assert_eq!(
            segment_vs_part(p(1., 1.), p(3., 0.), &sq, &mut b),
            PartHit::Clear
        );
        // Short segment ending before the part.
        assert_eq!(
            segment_vs_part(p(-2., 0.5), p(-1., 0.5), &sq, &mut b),
            PartHit::Clear
        );
        // Ending exactly on the boundary from outside.
        assert_eq!(
            segment_vs_part(p(-2., 0.5), p(0., 0.5), &sq, &mut b),
            PartHit::Clear
        );
    }

    #[test]
    fn a_shared_diagonal_blocks_and_a_corner_pinch_does_not() {
        // Two triangles sharing the diagonal (0,0)-(1,1) of the unit square.
        let o = obstacles(vec![
            vec![p(0., 0.), p(1., 0.), p(1., 1.)],
            vec![p(0., 0.), p(1., 1.), p(0., 1.)],
        ]);
        let mut s = Scratch::new(2);
        assert!(!o.segment_clear(p(-1., -1.), p(2., 2.), &mut s));
        assert!(!o.segment_clear(p(0., 0.), p(1., 1.), &mut s));
        assert!(o.segment_clear(p(0., 0.), p(1., 0.), &mut s));
        // Two squares touching at (1,1): the anti-diagonal through the pinch is free.
        let o = obstacles(vec![square(0., 0., 1.), square(1., 1., 1.)]);
        let mut s = Scratch::new(2);
        assert!(o.segment_clear(p(0., 2.), p(2., 0.), &mut s));
        assert!(!o.segment_clear(p(0., 0.), p(2., 2.), &mut s));
        // Squares sharing a side: the side is interior to the union.
        let o = obstacles(vec![square(0., 0., 1.), square(1., 0., 1.)]);
        let mut s = Scratch::new(2);
        assert!(!o.segment_clear(p(1., -1.), p(1., 2.), &mut s));
        assert!(o.segment_clear(p(-1., 0.), p(3., 0.), &mut s));
    }

    #[test]
    fn collinear_chain_of_vertices_is_visible() {
        // A row of squares with bottoms on y = 0 (the maze case).
        let o = obstacles((0..5).map(|i| square(2.0 * i as f64, 0., 1.)).collect());
        let mut s = Scratch::new(5);
        assert!(o.segment_clear(p(-1., 0.), p(10., 0.), &mut s));
        assert!(o.segment_clear(p(0., 1.), p(9., 1.), &mut s));
        assert!(!o.segment_clear(p(0., 0.5), p(9., 0.5), &mut s));
    }

    #[test]
    fn cones_classify_interior_reflex_and_pinch_points() {
        let o = obstacles(vec![
            vec![p(0., 0.), p(1., 0.), p(1., 1.)],
            vec![p(0., 0.), p(1., 1.), p(0., 1.)],
        ]);
        // A point on the shared diagonal is interior to the union.
        let mid = p(0.5, 0.5);
        assert!(Node::classify(mid, &o.local(mid)).is_none());
        // The corner (0,0) is a convex vertex of the union: tangent only outside.
        let n = Node::classify(p(0., 0.), &o.local(p(0., 0.))).unwrap();
        assert!(n.tangent_towards(p(-1., 1.)));
        assert!(n.tangent_towards(p(1., -1.)));
        assert!(!n.tangent_towards(p(-1., -0.5)));
        // Pinch: two squares meeting at a corner: no pruning there.
        let o = obstacles(vec![square(0., 0., 1.), square(1., 1., 1.)]);
        let n = Node::classify(p(1., 1.), &o.local(p(1., 1.))).unwrap();
        assert!(n.witnesses.is_empty());
        // An L made of two squares sharing a side: the reflex corner has no edges.
        let o = obstacles(vec![
            square(0., 0., 1.),
            square(1., 0., 1.),
            square(0., 1., 1.),
        ]);
        let n = Node::classify(p(1., 1.), &o.local(p(1., 1.))).unwrap();
        for t in 0..16 {
            let a = t as f64 * std::f64::consts::TAU / 16.0 + 0.1;
            assert!(
                !n.tangent_towards(p(1. + a.cos(), 1. + a.sin())),
                "direction {a}"
            );
        }
    }
}
