//! Exact any-angle shortest paths on the navigation mesh ([`crate::navmesh`]): Polyanya
//! (Cui, Harabor, Grastien, "Compromise-free Pathfinding on a Navigation Mesh", IJCAI 2017),
//! an A* over search nodes (root, cone of the root's view through a mesh edge, next
//! triangle). Every cone is bounded by lines through two exact points (mesh vertices or the
//! start), so whether a vertex or the goal is seen is an exact orientation sign; only the
//! h-values use rounded interval ends. Turning points are expanded into their *shadow*, the
//! directions the previous root cannot see. Nodes, successors, the shadow rule, pruning and
//! the proofs: docs/mesh.md.

use crate::cancel::Cancel;
use crate::config_space::{PlanOutcome, QueryError};
use crate::navmesh::{FxHasher, Mesh, NONE};
use crate::predicates::{
    cmp_along, on_closed_segment_collinear, orient_sign, same_point, strictly_between,
};
use rumbo_math::{Point2, Real};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};
use std::hash::BuildHasherDefault;

/// The start's id where a vertex id is expected (lines and roots).
const START: u32 = u32::MAX - 1;
/// [`Node::entry`] of a turning point to expand.
const ROOT: u8 = 3;
/// [`Node::entry`] of a complete path to the goal.
const GOAL: u8 = 4;
/// Root-level pruning keeps a root whose g is within this relative tolerance of the best
/// known (sums of lengths of the same path in another order differ by rounding only).
const TIE: Real = 1e-12;

/// The directed line `p → q` (vertex ids, or [`START`]); it passes through its node's root
/// and points away from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Line {
    p: u32,
    q: u32,
}

/// A turning point of a path: the start, or a mesh vertex reached at cost `g` from the
/// turning point `parent` (an index into the search's roots).
#[derive(Debug, Clone, Copy)]
struct Root {
    vertex: u32,
    parent: u32,
    g: Real,
}

/// A search node: the points of triangle `tri` seen from root `root` through the edge
/// opposite its vertex `entry` within the closed cone right of `left` and left of `right`
/// (an interval node); or a turning point to expand (`entry == ROOT`), or the goal reached
/// (`entry == GOAL`).
#[derive(Debug, Clone, Copy)]
struct Node {
    f: Real,
    g: Real,
    root: u32,
    tri: u32,
    entry: u8,
    left: Line,
    right: Line,
}

impl PartialEq for Node {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    /// Max-heap order: smallest f first, then largest g.
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.total_cmp(&self.f).then(self.g.total_cmp(&o.g))
    }
}

/// A direction from a turning point x, as a signed angle in [−π, π] from the forward
/// direction x − parent: the exact point that defines it rides along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Angle {
    /// −π: backwards, as the start of a sector.
    NegPi,
    /// (−π, 0): right of the forward direction, towards vertex `.0`.
    Neg(u32),
    /// 0: straight on.
    Zero,
    /// (0, π): left, towards vertex `.0`.
    Pos(u32),
    /// π: backwards, as the end of a sector.
    Pi,
}

impl Angle {
    fn rank(self) -> u8 {
        match self {
            Angle::NegPi => 0,
            Angle::Neg(_) => 1,
            Angle::Zero => 2,
            Angle::Pos(_) => 3,
            Angle::Pi => 4,
        }
    }
}

/// How many turning points of (nearly) equal cost a vertex keeps as parents.
const TIES: usize = 2;

/// A vertex's best root cost and the parents of the roots kept there (those within
/// [`TIE`] of it; a strictly better one is always kept).
#[derive(Debug, Clone, Copy)]
struct BestAt {
    g: Real,
    parents: [u32; TIES],
    n: u8,
}

type Best = HashMap<u32, BestAt, BuildHasherDefault<FxHasher>>;

struct Search<'a> {
    m: &'a Mesh,
    start: Point2,
    goal: Point2,
    goal_tris: &'a [u32],
    /// The goal is in no free triangle exactly: [`crate::navmesh::Mesh::locate`] gave the
    /// nearest, and the cone tests allow it its rounding.
    goal_near: bool,
    roots: Vec<Root>,
    best: Best,
    heap: BinaryHeap<Node>,
    fan: Vec<(u32, u32, u32)>,
}

/// Runs the search from `start` (in the free triangles `ts`) to `goal` (in `tg`); both are
/// free points of one component. `cancel` is checked at every node popped.
pub(crate) fn search(
    m: &Mesh,
    start: Point2,
    goal: Point2,
    ts: &[u32],
    ws: &[(u32, u32)],
    tg: &[u32],
    cancel: &Cancel,
) -> Result<PlanOutcome, QueryError> {
    let mut s = Search {
        m,
        start,
        goal,
        goal_tris: tg,
        goal_near: !tg.iter().any(|&t| m.contains(t, goal)),
        roots: vec![Root {
            vertex: START,
            parent: NONE,
            g: 0.0,
        }],
        best: Best::default(),
        heap: BinaryHeap::new(),
        fan: Vec::new(),
    };
    s.expand_start(ts, ws);
    let mut expanded = 0;
    while let Some(node) = s.heap.pop() {
        if cancel.is_cancelled() {
            return Err(QueryError::Cancelled);
        }
        if s.stale(node.root) {
            continue;
        }
        expanded += 1;
        match node.entry {
            GOAL => return Ok(s.path(node.root, expanded)),
            ROOT => s.expand_root(node.root),
            _ => s.expand_interval(&node),
        }
    }
    Ok(PlanOutcome::NoPath {
        reason: "start and goal are in different connected components of the free space".into(),
    })
}

#[inline]
fn dist(a: Point2, b: Point2) -> Real {
    (b - a).norm()
}

impl Search<'_> {
    #[inline]
    fn pt(&self, id: u32) -> Point2 {
        if id == START {
            self.start
        } else {
            self.m.pos[id as usize]
        }
    }

    /// The exact side of `t` relative to the directed line `l`.
    #[inline]
    fn side(&self, l: Line, t: Point2) -> i8 {
        orient_sign(self.pt(l.p), self.pt(l.q), t)
    }

    #[inline]
    fn is_free(&self, t: u32) -> bool {
        t != NONE && self.m.free[t as usize]
    }

    /// The index `k` with `tri_n[t][k] == from`.
    #[inline]
    fn entry_of(&self, t: u32, from: u32) -> u8 {
        let n = &self.m.tri_n[t as usize];
        if n[0] == from {
            0
        } else if n[1] == from {
            1
        } else {
            debug_assert_eq!(n[2], from);
            2
        }
    }

    /// Whether root record `r` has been superseded by a cheaper one at its vertex.
    fn stale(&self, r: u32) -> bool {
        let root = self.roots[r as usize];
        if root.vertex == START {
            return false;
        }
        let best = self.best[&root.vertex].g;
        root.g > best + TIE * best
    }

    /// Vertex `c`, seen from root record `from`, as a turning point (root-level pruning).
    fn candidate(&mut self, from: u32, c: u32) {
        let r = self.roots[from as usize];
        if r.vertex == c {
            return;
        }
        let (o, pc) = (self.pt(r.vertex), self.m.pos[c as usize]);
        if same_point(o, pc) {
            return; // the start at a vertex: its fan is the start's own
        }
        let g = r.g + dist(o, pc);
        let e = self.best.entry(c).or_insert(BestAt {
            g: Real::INFINITY,
            parents: [NONE; TIES],
            n: 0,
        });
        let tol = TIE * e.g;
        let known = e.parents[..e.n as usize].contains(&r.vertex);
        if g < e.g - tol {
            *e = BestAt {
                g,
                parents: {
                    let mut p = [NONE; TIES];
                    p[0] = r.vertex;
                    p
                },
                n: 1,
            };
        } else if g < e.g {
            // Better, if only just: always kept (its parent takes the last slot when full).
            e.g = g;
            if !known {
                let slot = (e.n as usize).min(TIES - 1);
                e.parents[slot] = r.vertex;
                e.n = (slot + 1) as u8;
            }
        } else if g <= e.g + tol && (e.n as usize) < TIES && !known {
            e.parents[e.n as usize] = r.vertex;
            e.n += 1;
        } else {
            return;
        }
        let root = self.roots.len() as u32;
        self.roots.push(Root {
            vertex: c,
            parent: from,
            g,
        });
        self.heap.push(Node {
            f: g + dist(pc, self.goal),
            g,
            root,
            tri: NONE,
            entry: ROOT,
            left: Line { p: c, q: c },
            right: Line { p: c, q: c },
        });
    }

    fn push_goal(&mut self, from: u32) {
        let r = self.roots[from as usize];
        let f = r.g + dist(self.pt(r.vertex), self.goal);
        self.heap.push(Node {
            f,
            g: f,
            root: from,
            tri: NONE,
            entry: GOAL,
            left: Line { p: 0, q: 0 },
            right: Line { p: 0, q: 0 },
        });
    }

    /// Pushes the interval node of root `from` entering `tri` through the edge opposite its
    /// vertex `entry`, within the cone (`left`, `right`); f = g + the Polyanya h-value.
    fn push_interval(&mut self, from: u32, tri: u32, entry: u8, left: Line, right: Line) {
        let r = self.roots[from as usize];
        let v = self.m.tri_v[tri as usize];
        let (a, b) = (v[(entry as usize + 1) % 3], v[(entry as usize + 2) % 3]);
        let il = self.hit(left, a, b);
        let ir = self.hit(right, a, b);
        let h = interval_h(self.pt(r.vertex), il, ir, self.goal);
        self.heap.push(Node {
            f: r.g + h,
            g: r.g,
            root: from,
            tri,
            entry,
            left,
            right,
        });
    }

    /// Where line `l` meets edge (a, b) (rounded; exact when `l` ends at a or b).
    fn hit(&self, l: Line, a: u32, b: u32) -> Point2 {
        let (pa, pb) = (self.m.pos[a as usize], self.m.pos[b as usize]);
        if l.q == a {
            return pa;
        }
        if l.q == b {
            return pb;
        }
        let (p, q) = (self.pt(l.p), self.pt(l.q));
        let d = q - p;
        let da = d.perp(&(pa - p));
        let db = d.perp(&(pb - p));
        let den = da - db;
        let t = if den != 0.0 {
            (da / den).clamp(0.0, 1.0)
        } else {
            0.5
        };
        pa + (pb - pa) * t
    }

    /// The start's successors: the goal and the vertices of the triangles holding the start,
    /// and the cones through their edges that do not contain it.
    fn expand_start(&mut self, ts: &[u32], ws: &[(u32, u32)]) {
        for &(p, q) in ws {
            // The start on a wall passage: along it to both ends, or to the goal on it.
            self.candidate(0, p);
            self.candidate(0, q);
            if self.on_wall(p, q, self.goal) {
                self.push_goal(0);
            }
        }
        for &t in ts {
            if self.goal_tris.contains(&t) {
                self.push_goal(0);
            }
            let v = self.m.tri_v[t as usize];
            for k in 0..3 {
                self.candidate(0, v[k]);
                let (a, b) = (v[(k + 1) % 3], v[(k + 2) % 3]);
                let n = self.m.tri_n[t as usize][k];
                if self.is_free(n)
                    && orient_sign(self.m.pos[a as usize], self.m.pos[b as usize], self.start) > 0
                {
                    let entry = self.entry_of(n, t);
                    self.push_interval(
                        0,
                        n,
                        entry,
                        Line { p: START, q: b },
                        Line { p: START, q: a },
                    );
                }
            }
        }
    }

    /// Whether the closed cone (`left`, `right`) holds the goal (exact; within 10⁻⁹ of the
    /// goal's scale when the goal is only near its triangle).
    fn sees_goal(&self, left: Line, right: Line) -> bool {
        let ok = |s: &Self, l: Line, want: i8| {
            let side = s.side(l, s.goal);
            side == 0 || side == want || (s.goal_near && s.distance_to(l, s.goal) <= s.slack())
        };
        ok(self, left, -1) && ok(self, right, 1)
    }

    fn slack(&self) -> Real {
        1e-9 * (1.0 + self.goal.x.abs().max(self.goal.y.abs()))
    }

    /// The distance from `t` to the line `l` (rounded).
    fn distance_to(&self, l: Line, t: Point2) -> Real {
        let (p, q) = (self.pt(l.p), self.pt(l.q));
        ((q - p).perp(&(t - p)) / (q - p).norm()).abs()
    }

    /// Whether `x` is on the closed segment between vertices `p` and `q`. Exact.
    fn on_wall(&self, p: u32, q: u32, x: Point2) -> bool {
        let (a, b) = (self.m.pos[p as usize], self.m.pos[q as usize]);
        orient_sign(a, b, x) == 0 && on_closed_segment_collinear(a, b, x)
    }

    /// An interval node: project its cone through the triangle (Polyanya's observable
    /// successors), with the opposite vertex as a turning point when it is seen.
    fn expand_interval(&mut self, node: &Node) {
        let mut node = *node;
        // Polyanya's intermediate pruning: a node with one successor continues at once.
        while let Some(next) = self.project(&node) {
            node = next;
        }
    }

    /// Expands one interval node; returns its successor when it has exactly one (not
    /// pushed), after pushing any candidate and goal node.
    fn project(&mut self, node: &Node) -> Option<Node> {
        let (tri, k) = (node.tri, node.entry as usize);
        let v = self.m.tri_v[tri as usize];
        let c = v[k];
        let pc = self.m.pos[c as usize];
        let (left, right) = (node.left, node.right);
        let sl = self.side(left, pc);
        let sr = self.side(right, pc);
        if sl <= 0 && sr >= 0 {
            self.candidate(node.root, c);
        }
        if self.goal_tris.contains(&tri) && self.sees_goal(left, right) {
            self.push_goal(node.root);
        }
        let o = self.roots[node.root as usize].vertex;
        let mut next: [Option<(u32, Line, Line)>; 2] = [None, None];
        if sl < 0 {
            // Through edge (a, c), opposite b.
            let n = self.m.tri_n[tri as usize][(k + 2) % 3];
            if self.is_free(n) {
                let r = if sr > 0 { Line { p: o, q: c } } else { right };
                next[0] = Some((n, left, r));
            }
        }
        if sr > 0 {
            // Through edge (c, b), opposite a.
            let n = self.m.tri_n[tri as usize][(k + 1) % 3];
            if self.is_free(n) {
                let l = if sl < 0 { Line { p: o, q: c } } else { left };
                next[1] = Some((n, l, right));
            }
        }
        match next {
            [Some((n, l, r)), None] | [None, Some((n, l, r))] => Some(Node {
                f: node.f,
                g: node.g,
                root: node.root,
                tri: n,
                entry: self.entry_of(n, tri),
                left: l,
                right: r,
            }),
            _ => {
                for (n, l, r) in next.into_iter().flatten() {
                    let entry = self.entry_of(n, tri);
                    self.push_interval(node.root, n, entry, l, r);
                }
                None
            }
        }
    }

    /// The signed angle of the direction x → q from the forward direction parent → x.
    fn angle(&self, pr: Point2, px: Point2, q: u32) -> Angle {
        let pq = self.m.pos[q as usize];
        match orient_sign(pr, px, pq) {
            1 => Angle::Pos(q),
            -1 => Angle::Neg(q),
            _ if cmp_along(pr, px, px, pq) == Ordering::Less => Angle::Zero,
            _ => Angle::Pi,
        }
    }

    fn cmp_angle(&self, px: Point2, a: Angle, b: Angle) -> Ordering {
        match (a, b) {
            (Angle::Neg(p), Angle::Neg(q)) | (Angle::Pos(p), Angle::Pos(q)) => {
                match orient_sign(px, self.m.pos[p as usize], self.m.pos[q as usize]) {
                    1 => Ordering::Less,
                    -1 => Ordering::Greater,
                    _ => Ordering::Equal,
                }
            }
            _ => a.rank().cmp(&b.rank()),
        }
    }

    /// The line from x along `a` (`pv` is x's parent's id).
    fn line_of(x: u32, pv: u32, a: Angle) -> Line {
        match a {
            Angle::Neg(q) | Angle::Pos(q) => Line { p: x, q },
            Angle::Zero => Line { p: pv, q: x },
            Angle::NegPi | Angle::Pi => Line { p: x, q: pv },
        }
    }

    /// A turning point x reached from its parent: the free triangles around x within its
    /// shadow (the directions d such that a blocked sector at x meets the open wedge between
    /// d and the way back, so the parent cannot see x + εd), and straight on.
    fn expand_root(&mut self, rec: u32) {
        let root = self.roots[rec as usize];
        let x = root.vertex;
        let pv = self.roots[root.parent as usize].vertex;
        let (px, pr) = (self.m.pos[x as usize], self.pt(pv));
        // Along the wall passages out of x (no triangle holds them), whatever the shadow.
        for &(_, q) in self.m.walls_at(x) {
            self.candidate(rec, q);
            if self.on_wall(x, q, self.goal) {
                self.push_goal(rec);
            }
        }
        let mut fan = std::mem::take(&mut self.fan);
        fan.clear();
        let t0 = self.m.vertex_tri[x as usize];
        let mut t = t0;
        loop {
            let v = self.m.tri_v[t as usize];
            let i = if v[0] == x {
                0
            } else if v[1] == x {
                1
            } else {
                2
            };
            fan.push((t, v[(i + 1) % 3], v[(i + 2) % 3]));
            t = self.m.tri_n[t as usize][(i + 1) % 3];
            if t == t0 || t == NONE {
                debug_assert!(t != NONE, "vertex {x} on the hull");
                break;
            }
        }
        let start_angle = |s: &Self, q: u32| match s.angle(pr, px, q) {
            Angle::Pi => Angle::NegPi,
            a => a,
        };
        let back_inside = |s: &Self, ns: u32, ne: u32| {
            orient_sign(px, s.m.pos[ns as usize], pr) > 0
                && orient_sign(px, pr, s.m.pos[ne as usize]) > 0
        };
        // The shadow [th_r, th_l] from the blocked sectors.
        let (mut th_l, mut th_r) = (Angle::Zero, Angle::Zero);
        for &(t, ns, ne) in &fan {
            if self.m.free[t as usize] {
                continue;
            }
            if back_inside(self, ns, ne) {
                th_l = Angle::Pi;
                th_r = Angle::NegPi;
                continue;
            }
            let ae = self.angle(pr, px, ne);
            if matches!(ae, Angle::Zero | Angle::Pos(_) | Angle::Pi)
                && self.cmp_angle(px, ae, th_l) == Ordering::Greater
            {
                th_l = ae;
            }
            let as_ = start_angle(self, ns);
            if matches!(as_, Angle::Zero | Angle::Neg(_) | Angle::NegPi)
                && self.cmp_angle(px, as_, th_r) == Ordering::Less
            {
                th_r = as_;
            }
        }
        let within = |s: &Self, a: Angle| {
            s.cmp_angle(px, a, th_r) != Ordering::Less
                && s.cmp_angle(px, a, th_l) != Ordering::Greater
        };
        for &(t, ns, ne) in &fan {
            if !self.m.free[t as usize] {
                continue;
            }
            if back_inside(self, ns, ne) {
                // The way back runs through this sector: at most its sides are in the shadow.
                if within(self, self.angle(pr, px, ns)) {
                    self.candidate(rec, ns);
                }
                if within(self, self.angle(pr, px, ne)) {
                    self.candidate(rec, ne);
                }
                continue;
            }
            let (as_, ae) = (start_angle(self, ns), self.angle(pr, px, ne));
            if within(self, as_) {
                self.candidate(rec, ns);
            }
            if within(self, ae) {
                self.candidate(rec, ne);
            }
            let lo = if self.cmp_angle(px, as_, th_r) == Ordering::Less {
                th_r
            } else {
                as_
            };
            let hi = if self.cmp_angle(px, ae, th_l) == Ordering::Greater {
                th_l
            } else {
                ae
            };
            if self.cmp_angle(px, lo, hi) != Ordering::Less {
                continue;
            }
            let (left, right) = (Self::line_of(x, pv, hi), Self::line_of(x, pv, lo));
            if self.goal_tris.contains(&t) && self.sees_goal(left, right) {
                self.push_goal(rec);
            }
            let v = self.m.tri_v[t as usize];
            let i = v
                .iter()
                .position(|&w| w == x)
                .expect("x is a corner of its fan");
            let n = self.m.tri_n[t as usize][i];
            if self.is_free(n) {
                let entry = self.entry_of(n, t);
                self.push_interval(rec, n, entry, left, right);
            }
        }
        self.fan = fan;
    }

    /// The waypoints start, turning points…, goal of the path ending with root `rec`;
    /// turning points exactly between their neighbours (collinear) are dropped.
    fn path(&self, rec: u32, expanded: usize) -> PlanOutcome {
        let mut pts = vec![self.goal];
        let mut r = rec;
        while self.roots[r as usize].vertex != START {
            pts.push(self.m.pos[self.roots[r as usize].vertex as usize]);
            r = self.roots[r as usize].parent;
        }
        pts.push(self.start);
        pts.reverse();
        let mut waypoints: Vec<Point2> = vec![pts[0]];
        for i in 1..pts.len() - 1 {
            let (a, w, b) = (*waypoints.last().expect("the start"), pts[i], pts[i + 1]);
            let straight = same_point(a, w)
                || same_point(w, b)
                || (orient_sign(a, w, b) == 0 && strictly_between(a, b, w));
            if !straight {
                waypoints.push(w);
            }
        }
        waypoints.push(pts[pts.len() - 1]);
        let length = waypoints.windows(2).map(|w| dist(w[0], w[1])).sum();
        PlanOutcome::Found {
            waypoints,
            length,
            expanded,
        }
    }
}

/// Polyanya's h-value: the length of the shortest path from `o` through a point of the
/// interval [il, ir] to `t` (`t` mirrored in the interval's line when on `o`'s side).
fn interval_h(o: Point2, il: Point2, ir: Point2, t: Point2) -> Real {
    let e = ir - il;
    let len2 = e.norm_squared();
    if len2 == 0.0 {
        return dist(o, il) + dist(il, t);
    }
    let so = e.perp(&(o - il));
    let st = e.perp(&(t - il));
    let t2 = if so * st > 0.0 {
        let n = Point2::new(-e.y, e.x).coords;
        t - n * (2.0 * st / len2)
    } else {
        t
    };
    let d = t2 - o;
    let den = e.perp(&d);
    let p = if den != 0.0 {
        let s = ((o - il).perp(&d) / den).clamp(0.0, 1.0);
        il + e * s
    } else if dist(o, il) + dist(il, t) <= dist(o, ir) + dist(ir, t) {
        il
    } else {
        ir
    };
    dist(o, p) + dist(p, t)
}
