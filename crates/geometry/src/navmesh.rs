//! A navigation mesh of the free configuration space (section 2.7 without the visibility
//! graph): the constrained Delaunay triangulation (the `spade` crate) of the shrunk bounds
//! and the grown convex parts, each triangle marked free or blocked, searched by the exact
//! interval search of `polyanya.rs`. The construction, its rounding and its limits:
//! docs/mesh.md.

use crate::cancel::Cancel;
use crate::config_space::{
    ConfigSpace, Endpoint, FreeSpace, GeometryError, PlanOutcome, QueryError, WorkspaceMap,
};
use crate::index::Grid;
use crate::minkowski::Footprint;
use crate::predicates::{
    SegmentRelation, on_closed_segment_collinear, orient_sign, segment_relation,
};
use crate::visibility::Scratch;
use rumbo_math::{Point2, Real};
use spade::handles::FixedVertexHandle;
use spade::{ConstrainedDelaunayTriangulation, Triangulation};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// "No triangle" / "no vertex" in the mesh's index arrays.
pub(crate) const NONE: u32 = u32::MAX;

/// Why a navigation mesh cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// The configuration space itself cannot be built.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// The triangulation failed on a near-degenerate input (spade panicked; please report
    /// the map).
    #[error(
        "the free space could not be triangulated (a near-degenerate crossing of obstacle edges)"
    )]
    Triangulation,
    /// A coordinate the triangulation cannot take (spade accepts 0 and magnitudes between
    /// 2⁻¹⁴² and 2²⁰¹).
    #[error(
        "vertex ({x}, {y}) cannot be triangulated (coordinates must be 0 or of magnitude 2^-142 to 2^201)"
    )]
    Coordinate {
        /// Its x (m, map frame).
        x: Real,
        /// Its y (m, map frame).
        y: Real,
    },
}

/// Sizes of a built navigation mesh (no timings: callers time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NavMeshStats {
    /// Vertices of the triangulation (bounds, grown parts meeting the bounds, crossings of
    /// overlapping parts, and the 4 corners of an enclosing frame).
    pub vertices: usize,
    /// Of those, the crossings of part edges (rounded; never turning points).
    pub split_vertices: usize,
    /// Triangles of the triangulation, free or blocked.
    pub triangles: usize,
    /// Triangles of the free space.
    pub free_triangles: usize,
    /// Connected components of the free space (triangles joined by edges or vertices, and
    /// wall passages).
    pub components: usize,
    /// Wall passages: mesh edges along the bounds that only the free space's zero-width
    /// part contains (an obstacle's edge lying on the shrunk bounds).
    pub wall_passages: usize,
    /// An estimate of the heap memory of the mesh and of its free space (bytes).
    pub memory_bytes: usize,
}

/// The free configuration space of one (map, footprint) as a triangulation, for exact
/// any-angle shortest paths without a visibility graph ([`NavMesh::plan_until`]). Immutable,
/// `Send + Sync`; queries may run concurrently.
#[derive(Debug, Clone)]
pub struct NavMesh {
    space: FreeSpace,
    pub(crate) mesh: Mesh,
}

/// The triangulation in flat arrays. Triangle `t` has vertices `tri_v[t]` counter-clockwise
/// and `tri_n[t][k]`, the triangle across the edge opposite vertex `k` (`NONE` on the hull).
#[derive(Debug, Clone)]
pub(crate) struct Mesh {
    pub(crate) pos: Vec<Point2>,
    pub(crate) tri_v: Vec<[u32; 3]>,
    pub(crate) tri_n: Vec<[u32; 3]>,
    pub(crate) free: Vec<bool>,
    /// Per vertex: its free-space component, `NONE` when it touches no free triangle and
    /// no wall passage.
    pub(crate) component: Vec<u32>,
    /// The wall passages (docs/mesh.md): mesh edges on the bounds' boundary whose inner
    /// triangle is blocked but which the free space still contains (an obstacle's edge lying
    /// on the bounds), both directions, sorted.
    pub(crate) walls: Vec<(u32, u32)>,
    /// Per vertex: one triangle around it (for walks around the vertex).
    pub(crate) vertex_tri: Vec<u32>,
    /// Vertices `0..exact` are input vertices; the rest are rounded crossings.
    exact: usize,
    components: usize,
    locator: Grid,
    /// The free triangles, in the locator's item order.
    located: Vec<u32>,
}

impl NavMesh {
    /// Grows the obstacles of `map` by `footprint` (as [`ConfigSpace::build`] does, without
    /// the visibility graph) and triangulates the free space.
    pub fn build(map: &WorkspaceMap, footprint: &Footprint) -> Result<NavMesh, MeshError> {
        Self::build_cancellable(map, footprint, &Cancel::never())
    }

    /// [`NavMesh::build`] until `cancel` is set, then `GeometryError::Cancelled` (checked per
    /// obstacle while growing, and between the triangulation's stages).
    pub fn build_cancellable(
        map: &WorkspaceMap,
        footprint: &Footprint,
        cancel: &Cancel,
    ) -> Result<NavMesh, MeshError> {
        let space = FreeSpace::build_cancellable(map, footprint, cancel)?;
        Self::from_free_space(space, cancel)
    }

    /// Triangulates an already grown free space.
    pub fn from_free_space(space: FreeSpace, cancel: &Cancel) -> Result<NavMesh, MeshError> {
        let mesh = Mesh::build(space.space(), cancel)?;
        Ok(NavMesh { space, mesh })
    }

    /// Triangulates the free space of a built configuration space (its grown obstacles are
    /// copied; its visibility graph is not used).
    pub fn from_config_space(cs: &ConfigSpace) -> Result<NavMesh, MeshError> {
        Self::from_free_space(cs.free_space(), &Cancel::never())
    }

    /// The grown obstacles, shrunk bounds, clearance and segment tests of this mesh's space.
    pub fn free_space(&self) -> &FreeSpace {
        &self.space
    }

    /// Sizes and an estimate of the memory used.
    pub fn stats(&self) -> NavMeshStats {
        let m = &self.mesh;
        let parts = self.space.space().obstacles();
        let part_bytes: usize = parts
            .parts
            .iter()
            .map(|p| 3 * std::mem::size_of::<Point2>() * p.vertices.len() + 64)
            .sum();
        NavMeshStats {
            vertices: m.pos.len(),
            split_vertices: m.pos.len() - m.exact,
            triangles: m.tri_v.len(),
            free_triangles: m.located.len(),
            components: m.components,
            wall_passages: m.walls.len() / 2,
            memory_bytes: m.heap_bytes() + part_bytes + parts.grid.heap_bytes(),
        }
    }

    /// The free triangles as corner triples (map frame, counter-clockwise), for drawing and
    /// tests.
    pub fn free_triangles(&self) -> impl Iterator<Item = [Point2; 3]> + '_ {
        let m = &self.mesh;
        m.located
            .iter()
            .map(|&t| m.tri_v[t as usize].map(|v| m.pos[v as usize]))
    }

    /// [`NavMesh::plan_until`] with a token that is never cancelled.
    pub fn plan(&self, start: Point2, goal: Point2) -> Result<PlanOutcome, QueryError> {
        self.plan_until(start, goal, &Cancel::never())
    }

    /// A shortest collision-free path of the reference point from `start` to `goal` (map
    /// frame): the same answer as [`ConfigSpace::plan_until`] (same waypoints up to
    /// collinear ones and ties, the same length), found by the interval search of
    /// `polyanya.rs` on the mesh. The endpoints are checked as
    /// [`ConfigSpace::check_endpoint`] does; `cancel` is checked at every search node taken
    /// off the heap ([`QueryError::Cancelled`]); `expanded` counts those nodes.
    pub fn plan_until(
        &self,
        start: Point2,
        goal: Point2,
        cancel: &Cancel,
    ) -> Result<PlanOutcome, QueryError> {
        self.space.check_endpoint(Endpoint::Start, start)?;
        self.space.check_endpoint(Endpoint::Goal, goal)?;
        let m = &self.mesh;
        let (ts, tg) = (m.locate(start), m.locate(goal));
        let (ws, wg) = (m.walls_through(start), m.walls_through(goal));
        let component = |t: &[u32], w: &[(u32, u32)]| {
            t.first()
                .map(|&t| m.component[m.tri_v[t as usize][0] as usize])
                .or(w.first().map(|&(p, _)| m.component[p as usize]))
        };
        let (Some(cs), Some(cg)) = (component(&ts, &ws), component(&tg, &wg)) else {
            return Ok(PlanOutcome::NoPath {
                reason: "start or goal lies outside the mesh's free space (a rounded sliver \
                         at a crossing of obstacle edges)"
                    .into(),
            });
        };
        if cs != cg {
            return Ok(PlanOutcome::NoPath {
                reason: "start and goal are in different connected components of the free space"
                    .into(),
            });
        }
        crate::polyanya::search(m, start, goal, &ts, &ws, &tg, cancel)
    }
}

impl Mesh {
    /// Triangulates the free space of `cs` (module doc and docs/mesh.md).
    fn build(cs: &ConfigSpace, cancel: &Cancel) -> Result<Mesh, MeshError> {
        Self::build_with(cs, cancel, SPLIT_MIN)
    }

    /// [`Mesh::build`], in two halves when at least `split_min` part vertices allow it.
    fn build_with(cs: &ConfigSpace, cancel: &Cancel, split_min: usize) -> Result<Mesh, MeshError> {
        cancel.check()?;
        let bounds = cs.shrunk_bounds().vertices();
        let obstacles = cs.obstacles();
        let (blo, bhi) = cs.shrunk_bounds().aabb();
        let kept: Vec<&[Point2]> = obstacles
            .parts
            .iter()
            .map(|p| &p.vertices[..])
            .filter(|c| meets_interior(bounds, (blo, bhi), c))
            .collect();
        // Vertices: the frame, the bounds, the kept parts; exact duplicates merged.
        let (mut lo, mut hi) = (blo, bhi);
        for c in &kept {
            for p in c.iter() {
                lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
                hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
            }
        }
        let span = (hi.x - lo.x).max(hi.y - lo.y).max(1.0);
        let frame = [
            Point2::new(lo.x - span, lo.y - span),
            Point2::new(hi.x + span, lo.y - span),
            Point2::new(hi.x + span, hi.y + span),
            Point2::new(lo.x - span, hi.y + span),
        ];
        let raw = match split_column(bounds, &kept, split_min) {
            Some(m) => {
                // Two halves on the two cores, cut by the line x = m that no kept part meets,
                // stitched along it (docs/mesh.md, "Two halves").
                let (left, right): (Vec<&[Point2]>, Vec<&[Point2]>) =
                    kept.iter().partition(|c| c[0].x < m);
                let (lb, rb) = cut_bounds(bounds, m);
                let lf = [
                    frame[0],
                    Point2::new(m, frame[1].y),
                    Point2::new(m, frame[2].y),
                    frame[3],
                ];
                let rf = [
                    Point2::new(m, frame[0].y),
                    frame[1],
                    frame[2],
                    Point2::new(m, frame[3].y),
                ];
                let (l, r) = std::thread::scope(|sc| {
                    let r = sc.spawn(|| triangulate(rf, &rb, &right, cancel));
                    let l = triangulate(lf, &lb, &left, cancel);
                    (l, r.join().expect("the mesh's half worker panicked"))
                });
                match stitch(l?, r?, m) {
                    Some(raw) => raw,
                    None => triangulate(frame, bounds, &kept, cancel)?,
                }
            }
            None => triangulate(frame, bounds, &kept, cancel)?,
        };
        let Raw {
            pos,
            tri_v,
            tri_n,
            constraint,
            exact,
        } = raw;
        let nt = tri_v.len();
        cancel.check()?;
        let (free, outside) = classify(cs, &pos, &tri_v, &tri_n, &constraint);
        drop(constraint);
        // Two independent tails on the two cores: passages and components; the locator.
        let ((walls, (component, components)), (vertex_tri, located, locator)) =
            std::thread::scope(|sc| {
                let tail = sc.spawn(|| {
                    let walls = wall_passages(cs, &pos, exact, &tri_v, &tri_n, &free, &outside);
                    let comps = components(&tri_v, &free, &walls, pos.len());
                    (walls, comps)
                });
                let mut vertex_tri = vec![NONE; pos.len()];
                for (t, v) in tri_v.iter().enumerate() {
                    for &i in v {
                        vertex_tri[i as usize] = t as u32;
                    }
                }
                let located: Vec<u32> = (0..nt as u32).filter(|&t| free[t as usize]).collect();
                let boxes: Vec<(Point2, Point2)> = located
                    .iter()
                    .map(|&t| {
                        let [a, b, c] = tri_v[t as usize].map(|v| pos[v as usize]);
                        (
                            Point2::new(a.x.min(b.x).min(c.x), a.y.min(b.y).min(c.y)),
                            Point2::new(a.x.max(b.x).max(c.x), a.y.max(b.y).max(c.y)),
                        )
                    })
                    .collect();
                let locator = Grid::build(&boxes, blo, bhi);
                let tail = tail.join().expect("the mesh's tail worker panicked");
                (tail, (vertex_tri, located, locator))
            });
        Ok(Mesh {
            pos,
            tri_v,
            tri_n,
            free,
            component,
            walls,
            vertex_tri,
            exact,
            components,
            locator,
            located,
        })
    }

    /// The free triangles whose closed interior contains `p` (several when `p` is on an edge
    /// or a vertex). Exact; O(triangles listed in p's grid cell). A free point outside all of
    /// them (on an obstacle's edge next to a rounded crossing of two parts' edges, which the
    /// mesh's edge misses by an ulp) gets the nearest free triangle within 10⁻⁹ of its scale.
    pub(crate) fn locate(&self, p: Point2) -> Vec<u32> {
        let mut out = Vec::new();
        let mut nearest = (Real::INFINITY, NONE);
        self.locator.for_box(p, p, |k| {
            let t = self.located[k as usize];
            if out.contains(&t) {
                return;
            }
            if self.contains(t, p) {
                out.push(t);
            } else {
                let d = self.distance(t, p);
                if d < nearest.0 {
                    nearest = (d, t);
                }
            }
        });
        if out.is_empty() && nearest.0 <= 1e-9 * (1.0 + p.x.abs().max(p.y.abs())) {
            out.push(nearest.1);
        }
        out
    }

    /// The distance from `p` to the closed triangle `t` (rounded).
    fn distance(&self, t: u32, p: Point2) -> Real {
        let c = self.tri_v[t as usize].map(|v| self.pos[v as usize]);
        (0..3)
            .map(|k| {
                let (a, b) = (c[k], c[(k + 1) % 3]);
                let e = b - a;
                let s = ((p - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
                (p - (a + e * s)).norm()
            })
            .fold(Real::INFINITY, Real::min)
    }

    /// Whether the closed triangle `t` contains `p`. Exact.
    pub(crate) fn contains(&self, t: u32, p: Point2) -> bool {
        let [a, b, c] = self.tri_v[t as usize].map(|v| self.pos[v as usize]);
        orient_sign(a, b, p) >= 0 && orient_sign(b, c, p) >= 0 && orient_sign(c, a, p) >= 0
    }

    /// The wall passages `(p, q)`, `p < q`, whose closed segment contains `x`. Exact.
    pub(crate) fn walls_through(&self, x: Point2) -> Vec<(u32, u32)> {
        self.walls
            .iter()
            .copied()
            .filter(|&(p, q)| {
                let (a, b) = (self.pos[p as usize], self.pos[q as usize]);
                p < q && orient_sign(a, b, x) == 0 && on_closed_segment_collinear(a, b, x)
            })
            .collect()
    }

    /// The wall passages out of vertex `x`, as `(x, q)`.
    pub(crate) fn walls_at(&self, x: u32) -> &[(u32, u32)] {
        let lo = self.walls.partition_point(|&(p, _)| p < x);
        let hi = self.walls.partition_point(|&(p, _)| p <= x);
        &self.walls[lo..hi]
    }

    fn heap_bytes(&self) -> usize {
        self.pos.capacity() * std::mem::size_of::<Point2>()
            + self.tri_v.capacity() * 12
            + self.tri_n.capacity() * 12
            + self.free.capacity()
            + self.component.capacity() * 4
            + self.walls.capacity() * 8
            + self.vertex_tri.capacity() * 4
            + self.located.capacity() * 4
            + self.locator.heap_bytes()
    }
}

/// The fewest kept part vertices for which the triangulation runs in two halves (below, a
/// thread costs more than half a triangulation saves).
const SPLIT_MIN: usize = 4_000;

/// Where to cut the triangulation in two: a vertical line x = m strictly inside the bounds
/// and through none of their vertices, that no kept part meets, with at least a quarter of
/// the part vertices on each side (the most balanced such gap). `None` when there is none.
fn split_column(bounds: &[Point2], kept: &[&[Point2]], split_min: usize) -> Option<Real> {
    let total: usize = kept.iter().map(|c| c.len()).sum();
    if total < split_min {
        return None;
    }
    let x0 = bounds.iter().map(|p| p.x).fold(Real::INFINITY, Real::min);
    let x1 = bounds
        .iter()
        .map(|p| p.x)
        .fold(Real::NEG_INFINITY, Real::max);
    let mut spans: Vec<(Real, Real, usize)> = kept
        .iter()
        .map(|c| {
            let lo = c.iter().map(|p| p.x).fold(Real::INFINITY, Real::min);
            let hi = c.iter().map(|p| p.x).fold(Real::NEG_INFINITY, Real::max);
            (lo, hi, c.len())
        })
        .collect();
    spans.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let (mut reach, mut left, mut best) = (Real::NEG_INFINITY, 0usize, None::<(usize, Real)>);
    for &(lo, hi, n) in &spans {
        if lo > reach && left >= total / 4 && total - left >= total / 4 {
            let m = reach + 0.5 * (lo - reach);
            let balance = left.abs_diff(total - left);
            if reach < m
                && m < lo
                && x0 < m
                && m < x1
                && bounds.iter().all(|p| p.x.total_cmp(&m).is_ne())
                && best.is_none_or(|(b, _)| balance < b)
            {
                best = Some((balance, m));
            }
        }
        reach = reach.max(hi);
        left += n;
    }
    best.map(|(_, m)| m)
}

/// The convex counter-clockwise `bounds` cut by x = m into the parts left and right of it
/// (Sutherland–Hodgman). The two crossing points are rounded outwards (on or outside the
/// bounds' edge, exact when the edge is horizontal), so the halves together cover the bounds
/// and no straight segment inside the bounds leaves them.
fn cut_bounds(bounds: &[Point2], m: Real) -> (Vec<Point2>, Vec<Point2>) {
    let (mut l, mut r) = (Vec::new(), Vec::new());
    let n = bounds.len();
    for i in 0..n {
        let (a, b) = (bounds[i], bounds[(i + 1) % n]);
        if a.x < m {
            l.push(a);
        } else {
            r.push(a);
        }
        if (a.x < m) != (b.x < m) {
            let mut y = a.y + (m - a.x) * (b.y - a.y) / (b.x - a.x);
            while orient_sign(a, b, Point2::new(m, y)) > 0 {
                y = if a.x < b.x {
                    y.next_down()
                } else {
                    y.next_up()
                };
            }
            l.push(Point2::new(m, y));
            r.push(Point2::new(m, y));
        }
    }
    (l, r)
}

/// Joins the triangulations of the two halves left and right of x = m: the right's vertices
/// on the line are the left's, its other input vertices follow the left's, then the
/// crossings of both; the hull edges on the line become shared edges. `None` when the two
/// hulls do not match edge for edge.
fn stitch(l: Raw, r: Raw, m: Real) -> Option<Raw> {
    let key = |p: Point2| ((p.x + 0.0).to_bits(), (p.y + 0.0).to_bits());
    let on_cut = |p: Point2| p.x.total_cmp(&m).is_eq();
    let mut shared: HashMap<(u64, u64), u32, BuildHasherDefault<FxHasher>> = HashMap::default();
    for (v, &p) in l.pos.iter().enumerate() {
        if on_cut(p) {
            shared.insert(key(p), v as u32);
        }
    }
    let (el, sl) = (l.exact, l.pos.len() - l.exact);
    let map_l = |v: u32, er: usize| {
        if (v as usize) < el {
            v
        } else {
            (el + er) as u32 + (v - el as u32)
        }
    };
    // The right's exact vertices not on the cut, in order.
    let mut map_r = vec![NONE; r.pos.len()];
    let mut er = 0;
    for (slot, &p) in map_r.iter_mut().zip(&r.pos[..r.exact]) {
        if !shared.contains_key(&key(p)) {
            *slot = (el + er) as u32;
            er += 1;
        }
    }
    for (slot, &p) in map_r.iter_mut().zip(&r.pos[..r.exact]) {
        if let Some(&lv) = shared.get(&key(p)) {
            *slot = map_l(lv, er);
        }
    }
    for (v, slot) in map_r.iter_mut().enumerate().skip(r.exact) {
        *slot = (el + er + sl + (v - r.exact)) as u32;
    }
    let n = el + er + sl + (r.pos.len() - r.exact);
    let mut pos = vec![Point2::origin(); n];
    for (v, &p) in l.pos.iter().enumerate() {
        pos[map_l(v as u32, er) as usize] = p;
    }
    for (v, &p) in r.pos.iter().enumerate() {
        pos[map_r[v] as usize] = p;
    }
    let offset = l.tri_v.len() as u32;
    let mut tri_v: Vec<[u32; 3]> = l.tri_v.iter().map(|t| t.map(|v| map_l(v, er))).collect();
    tri_v.extend(r.tri_v.iter().map(|t| t.map(|v| map_r[v as usize])));
    let mut tri_n = l.tri_n;
    tri_n.extend(
        r.tri_n
            .iter()
            .map(|t| t.map(|n| if n == NONE { NONE } else { n + offset })),
    );
    let mut constraint = l.constraint;
    constraint.extend(r.constraint);
    // Hull edges on the cut: (lower, upper) vertex → (triangle, edge index).
    let mut cut: HashMap<(u32, u32), (u32, usize), BuildHasherDefault<FxHasher>> =
        HashMap::default();
    let mut unmatched = 0usize;
    for t in 0..tri_v.len() {
        for k in 0..3 {
            if tri_n[t][k] != NONE {
                continue;
            }
            let (a, b) = (tri_v[t][(k + 1) % 3], tri_v[t][(k + 2) % 3]);
            if !(on_cut(pos[a as usize]) && on_cut(pos[b as usize])) {
                continue;
            }
            match cut.remove(&(a.min(b), a.max(b))) {
                Some((u, j)) => {
                    tri_n[t][k] = u;
                    tri_n[u as usize][j] = t as u32;
                    unmatched -= 1;
                }
                None => {
                    cut.insert((a.min(b), a.max(b)), (t as u32, k));
                    unmatched += 1;
                }
            }
        }
    }
    (unmatched == 0).then_some(Raw {
        pos,
        tri_v,
        tri_n,
        constraint,
        exact: el + er,
    })
}

/// A triangulation before classification: vertices (input vertices `0..exact`, then
/// crossings), triangles counter-clockwise with their neighbours and constraint flags.
struct Raw {
    pos: Vec<Point2>,
    tri_v: Vec<[u32; 3]>,
    tri_n: Vec<[u32; 3]>,
    constraint: Vec<[bool; 3]>,
    exact: usize,
}

/// The constrained Delaunay triangulation of the rectangle `frame` (counter-clockwise, from
/// its lower-left corner) with the convex ring `bounds` and the convex `parts` as
/// constraints: exact duplicates merged, crossings split first (exact in the coordinate of an
/// axis-parallel edge), then spade's bulk load.
fn triangulate(
    frame: [Point2; 4],
    bounds: &[Point2],
    parts: &[&[Point2]],
    cancel: &Cancel,
) -> Result<Raw, MeshError> {
    cancel.check()?;
    let total: usize = bounds.len() + parts.iter().map(|c| c.len()).sum::<usize>();
    let mut index: HashMap<(u64, u64), u32, BuildHasherDefault<FxHasher>> =
        HashMap::with_capacity_and_hasher(total + 4, Default::default());
    let mut points: Vec<spade::Point2<f64>> = Vec::with_capacity(total + 4);
    let mut id = |p: Point2, points: &mut Vec<spade::Point2<f64>>| -> Result<u32, MeshError> {
        let key = ((p.x + 0.0).to_bits(), (p.y + 0.0).to_bits());
        if let Some(&i) = index.get(&key) {
            return Ok(i);
        }
        let sp = spade::Point2::new(p.x + 0.0, p.y + 0.0);
        spade::validate_vertex(&sp).map_err(|_| MeshError::Coordinate { x: p.x, y: p.y })?;
        let i = points.len() as u32;
        points.push(sp);
        index.insert(key, i);
        Ok(i)
    };
    for &p in &frame {
        id(p, &mut points)?;
    }
    let mut rings: Vec<Vec<u32>> = Vec::with_capacity(parts.len() + 1);
    for ring in std::iter::once(bounds).chain(parts.iter().copied()) {
        rings.push(
            ring.iter()
                .map(|&p| id(p, &mut points))
                .collect::<Result<Vec<u32>, MeshError>>()?,
        );
    }
    let exact = points.len();
    cancel.check()?;
    // Crossings of the parts' edges (and of the bounds'), split here rather than by spade.
    let crossings = crossings(&rings, &points, bounds);
    let mut splits: HashMap<(u32, u32), Vec<u32>, BuildHasherDefault<FxHasher>> =
        HashMap::default();
    for (e, f, x) in crossings {
        let v = id(x, &mut points)?;
        splits.entry(e).or_default().push(v);
        splits.entry(f).or_default().push(v);
    }
    let mut edges: Vec<[usize; 2]> = Vec::with_capacity(points.len() + 4 * splits.len());
    for ring in &rings {
        for k in 0..ring.len() {
            let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
            let (a, b) = (a.min(b), a.max(b));
            match splits.get_mut(&(a, b)) {
                None => edges.push([a as usize, b as usize]),
                Some(on) => {
                    let (pa, pb) = (points[a as usize], points[b as usize]);
                    let t = |v: u32| {
                        let p = points[v as usize];
                        (p.x - pa.x) * (pb.x - pa.x) + (p.y - pa.y) * (pb.y - pa.y)
                    };
                    on.sort_unstable_by(|&u, &v| t(u).total_cmp(&t(v)));
                    on.dedup();
                    let chain = std::iter::once(a).chain(on.iter().copied()).chain([b]);
                    let chain: Vec<u32> = chain.collect();
                    for w in chain.windows(2) {
                        if w[0] != w[1] {
                            edges.push([w[0].min(w[1]) as usize, w[0].max(w[1]) as usize]);
                        }
                    }
                }
            }
        }
    }
    drop(rings);
    edges.sort_unstable();
    edges.dedup();
    cancel.check()?;
    let triangulated = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut conflicts = Vec::new();
        let mut cdt = ConstrainedDelaunayTriangulation::<spade::Point2<f64>>::try_bulk_load_cdt(
            points,
            edges,
            |e| conflicts.push(e),
        )
        .ok()?;
        // What rounding left crossing (three edges through one point): spade splits.
        for [a, b] in conflicts {
            cdt.add_constraint_and_split(
                FixedVertexHandle::from_index(a),
                FixedVertexHandle::from_index(b),
                |p| p,
            );
        }
        Some(cdt)
    }));
    let cdt = match triangulated {
        Ok(Some(cdt)) => cdt,
        Ok(None) => {
            return Err(MeshError::Coordinate {
                x: Real::NAN,
                y: Real::NAN,
            });
        }
        Err(_) => return Err(MeshError::Triangulation),
    };
    cancel.check()?;
    let pos: Vec<Point2> = cdt
        .vertices()
        .map(|v| {
            let p = v.position();
            Point2::new(p.x, p.y)
        })
        .collect();
    let nt = cdt.num_inner_faces();
    let mut tri_v = vec![[0u32; 3]; nt];
    let mut tri_n = vec![[NONE; 3]; nt];
    let mut constraint = vec![[false; 3]; nt];
    for face in cdt.inner_faces() {
        let t = face.fix().index() - 1;
        let e = face.adjacent_edges();
        for i in 0..3 {
            tri_v[t][i] = e[i].from().fix().index() as u32;
        }
        for k in 0..3 {
            let edge = e[(k + 1) % 3];
            tri_n[t][k] = edge
                .rev()
                .face()
                .as_inner()
                .map_or(NONE, |f| (f.fix().index() - 1) as u32);
            constraint[t][k] = edge.is_constraint_edge();
        }
    }
    drop(cdt);
    cancel.check()?;
    Ok(Raw {
        pos,
        tri_v,
        tri_n,
        constraint,
        exact,
    })
}

/// The proper crossings of the rings' edges (ring 0 the bounds `b`, the others the kept
/// parts): `(e, f, x)` with `e`, `f` the edges as ordered vertex pairs and `x` the crossing
/// point, rounded (exact in the coordinate of an axis-parallel edge). Candidate pairs of rings
/// by a grid over their boxes; pairs of edges by their boxes, then the exact test.
#[allow(clippy::type_complexity)]
fn crossings(
    rings: &[Vec<u32>],
    points: &[spade::Point2<f64>],
    b: &[Point2],
) -> Vec<((u32, u32), (u32, u32), Point2)> {
    let pt = |v: u32| Point2::new(points[v as usize].x, points[v as usize].y);
    let bbox = |r: &[u32]| {
        let (mut lo, mut hi) = (pt(r[0]), pt(r[0]));
        for &v in r {
            let p = pt(v);
            lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        (lo, hi)
    };
    let overlap = |a: &(Point2, Point2), c: &(Point2, Point2)| {
        a.0.x <= c.1.x && c.0.x <= a.1.x && a.0.y <= c.1.y && c.0.y <= a.1.y
    };
    let boxes: Vec<(Point2, Point2)> = rings.iter().map(|r| bbox(r)).collect();
    let inside_b = |p: Point2| (0..b.len()).all(|k| orient_sign(b[k], b[(k + 1) % b.len()], p) > 0);
    let mut pairs = Vec::new();
    if rings.len() > 1 {
        let grid = Grid::build(&boxes[1..], boxes[0].0, boxes[0].1);
        for r in 1..rings.len() {
            grid.for_box(boxes[r].0, boxes[r].1, |k| {
                let q = k as usize + 1;
                if q > r && overlap(&boxes[r], &boxes[q]) {
                    pairs.push((r, q));
                }
            });
            let (lo, hi) = boxes[r];
            let corners = [lo, Point2::new(hi.x, lo.y), hi, Point2::new(lo.x, hi.y)];
            if !corners.iter().all(|&p| inside_b(p)) {
                pairs.push((0, r));
            }
        }
    }
    pairs.sort_unstable();
    pairs.dedup();
    let mut out = Vec::new();
    for (r, q) in pairs {
        let (rr, qq) = (&rings[r], &rings[q]);
        for i in 0..rr.len() {
            let e = (rr[i], rr[(i + 1) % rr.len()]);
            let ebox = bbox(&[e.0, e.1]);
            if !overlap(&ebox, &boxes[q]) {
                continue;
            }
            for j in 0..qq.len() {
                let f = (qq[j], qq[(j + 1) % qq.len()]);
                if !overlap(&ebox, &bbox(&[f.0, f.1])) {
                    continue;
                }
                let (pa, pb, pc, pd) = (pt(e.0), pt(e.1), pt(f.0), pt(f.1));
                if segment_relation(pa, pb, pc, pd) == SegmentRelation::Cross {
                    let e = (e.0.min(e.1), e.0.max(e.1));
                    let f = (f.0.min(f.1), f.0.max(f.1));
                    let (e, f) = (e.min(f), e.max(f));
                    let x = crossing(pt(e.0), pt(e.1), pt(f.0), pt(f.1));
                    out.push((e, f, x));
                }
            }
        }
    }
    out
}

/// The crossing point of segments [a, b] and [c, d] known to cross properly: a + t(b − a)
/// with t from the adaptive orientation determinants, then the coordinate of an
/// axis-parallel segment copied exactly (so boxes cross at exact points).
#[allow(clippy::float_cmp)] // exact-predicate code: identity of input coordinates
fn crossing(a: Point2, b: Point2, c: Point2, d: Point2) -> Point2 {
    let o = |p: Point2, q: Point2, r: Point2| {
        robust::orient2d(
            robust::Coord { x: p.x, y: p.y },
            robust::Coord { x: q.x, y: q.y },
            robust::Coord { x: r.x, y: r.y },
        )
    };
    let (oa, ob) = (o(c, d, a), o(c, d, b));
    let t = (oa / (oa - ob)).clamp(0.0, 1.0);
    let mut x = a + (b - a) * t;
    if a.x == b.x {
        x.x = a.x;
    } else if c.x == d.x {
        x.x = c.x;
    }
    if a.y == b.y {
        x.y = a.y;
    } else if c.y == d.y {
        x.y = c.y;
    }
    x
}

/// Whether the convex part `c` meets the interior of the convex bounds `b` (`bb` their box):
/// no edge of either has the other in its closed outer half-plane. Exact.
fn meets_interior(b: &[Point2], bb: (Point2, Point2), c: &[Point2]) -> bool {
    let (mut lo, mut hi) = (c[0], c[0]);
    for p in c {
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    if hi.x <= bb.0.x || lo.x >= bb.1.x || hi.y <= bb.0.y || lo.y >= bb.1.y {
        return false;
    }
    let inside = |p: Point2| (0..b.len()).all(|k| orient_sign(b[k], b[(k + 1) % b.len()], p) > 0);
    if inside(c[0]) {
        return true;
    }
    let separates = |poly: &[Point2], other: &[Point2]| {
        (0..poly.len()).any(|k| {
            let (a, q) = (poly[k], poly[(k + 1) % poly.len()]);
            other.iter().all(|&p| orient_sign(a, q, p) <= 0)
        })
    };
    !separates(b, c) && !separates(c, b)
}

/// Marks each triangle free or blocked: the triangles joined through edges that are not
/// constraints form regions that lie wholly inside or outside every part and the bounds;
/// one point per region (the centroid of its largest triangle) decides, exactly.
fn classify(
    cs: &ConfigSpace,
    pos: &[Point2],
    tri_v: &[[u32; 3]],
    tri_n: &[[u32; 3]],
    constraint: &[[bool; 3]],
) -> (Vec<bool>, Vec<bool>) {
    let nt = tri_v.len();
    let mut region = vec![NONE; nt];
    let mut free = vec![false; nt];
    let mut outside = vec![false; nt];
    let mut stack = Vec::new();
    let mut members = Vec::new();
    let bounds = cs.shrunk_bounds().vertices();
    let area = |t: usize| {
        let [a, b, c] = tri_v[t].map(|v| pos[v as usize]);
        (b - a).perp(&(c - a))
    };
    for seed in 0..nt {
        if region[seed] != NONE {
            continue;
        }
        region[seed] = seed as u32;
        stack.push(seed);
        members.clear();
        while let Some(t) = stack.pop() {
            members.push(t);
            for k in 0..3 {
                let n = tri_n[t][k];
                if n != NONE && !constraint[t][k] && region[n as usize] == NONE {
                    region[n as usize] = seed as u32;
                    stack.push(n as usize);
                }
            }
        }
        let big = members
            .iter()
            .copied()
            .max_by(|&a, &b| area(a).total_cmp(&area(b)))
            .expect("a region has its seed");
        let [a, b, c] = tri_v[big].map(|v| pos[v as usize]);
        let p = Point2::new((a.x + b.x + c.x) / 3.0, (a.y + b.y + c.y) / 3.0);
        let in_bounds = (0..bounds.len())
            .all(|k| orient_sign(bounds[k], bounds[(k + 1) % bounds.len()], p) > 0);
        let is_free = in_bounds && !inside_a_part(cs, p) && cs.blocking_obstacle(p).is_none();
        for &t in &members {
            free[t] = is_free;
            outside[t] = !in_bounds;
        }
    }
    (free, outside)
}

/// Whether `p` is strictly inside some grown part (exact; the common case of a region
/// inside an obstacle, decided before the full test with its boundary cases).
fn inside_a_part(cs: &ConfigSpace, p: Point2) -> bool {
    let o = cs.obstacles();
    let mut inside = false;
    o.grid.for_box(p, p, |k| {
        if inside {
            return;
        }
        let c = &o.parts[k as usize].vertices;
        inside = (0..c.len()).all(|i| orient_sign(c[i], c[(i + 1) % c.len()], p) > 0);
    });
    inside
}

/// The wall passages: edges between a blocked triangle inside the bounds and one outside,
/// with exact input vertices at both ends, that the free space contains
/// ([`ConfigSpace::segment_is_free`]'s exact test: no part's interior, no part on the
/// other side). Both directions, sorted.
fn wall_passages(
    cs: &ConfigSpace,
    pos: &[Point2],
    exact: usize,
    tri_v: &[[u32; 3]],
    tri_n: &[[u32; 3]],
    free: &[bool],
    outside: &[bool],
) -> Vec<(u32, u32)> {
    let mut walls = Vec::new();
    let mut scratch = None;
    for t in 0..tri_v.len() {
        if free[t] || outside[t] {
            continue;
        }
        for k in 0..3 {
            let n = tri_n[t][k];
            if n == NONE || !outside[n as usize] {
                continue;
            }
            let (p, q) = (tri_v[t][(k + 1) % 3], tri_v[t][(k + 2) % 3]);
            if p as usize >= exact || q as usize >= exact {
                continue;
            }
            let s = scratch.get_or_insert_with(|| Scratch::new(cs.obstacles().parts.len()));
            if cs
                .obstacles()
                .segment_clear(pos[p as usize], pos[q as usize], s)
            {
                walls.push((p, q));
                walls.push((q, p));
            }
        }
    }
    walls.sort_unstable();
    walls.dedup();
    walls
}

/// Connected components of the free space over the vertices: the vertices of a free
/// triangle are joined (so triangles sharing an edge or only a vertex, a pinch point, are
/// joined), and so are the ends of a wall passage. Union–find, O(T α(V)).
fn components(
    tri_v: &[[u32; 3]],
    free: &[bool],
    walls: &[(u32, u32)],
    vertices: usize,
) -> (Vec<u32>, usize) {
    let mut parent: Vec<u32> = (0..vertices as u32).collect();
    let mut touched = vec![false; vertices];
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let p = parent[x as usize];
            parent[x as usize] = parent[p as usize];
            x = p;
        }
        x
    }
    let union = |parent: &mut [u32], a: u32, b: u32| {
        let (a, b) = (find(parent, a), find(parent, b));
        if a != b {
            parent[a.max(b) as usize] = a.min(b);
        }
    };
    for (t, v) in tri_v.iter().enumerate() {
        if free[t] {
            union(&mut parent, v[0], v[1]);
            union(&mut parent, v[0], v[2]);
            v.iter().for_each(|&i| touched[i as usize] = true);
        }
    }
    for &(p, q) in walls {
        union(&mut parent, p, q);
        touched[p as usize] = true;
        touched[q as usize] = true;
    }
    let mut component = vec![NONE; vertices];
    let mut label = vec![NONE; vertices];
    let mut count = 0;
    for v in 0..vertices {
        if touched[v] {
            let r = find(&mut parent, v as u32) as usize;
            if label[r] == NONE {
                label[r] = count;
                count += 1;
            }
            component[v] = label[r];
        }
    }
    (component, count as usize)
}

/// A small multiplicative hasher (FxHash's) for integer keys of the mesh's own maps.
#[derive(Default, Clone, Copy)]
pub(crate) struct FxHasher(u64);

impl Hasher for FxHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    #[inline]
    fn write_u64(&mut self, n: u64) {
        self.0 = (self.0.rotate_left(5) ^ n).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    #[inline]
    fn write_u32(&mut self, n: u32) {
        self.write_u64(n as u64);
    }
    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config_space::{Endpoint, QueryError};
    use crate::polygon::Polygon;
    use crate::search::Algorithm;

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    fn map(obstacles: Vec<Polygon>) -> WorkspaceMap {
        WorkspaceMap {
            bounds: Polygon::rectangle(0., 0., 10., 10.).unwrap(),
            obstacles: obstacles
                .into_iter()
                .enumerate()
                .map(|(i, o)| (format!("obs{i}"), o))
                .collect(),
        }
    }

    fn length(o: &PlanOutcome) -> f64 {
        match o {
            PlanOutcome::Found { length, .. } => *length,
            PlanOutcome::NoPath { .. } => f64::NAN,
        }
    }

    #[test]
    fn the_free_triangles_tile_the_free_space() {
        let boxes = vec![
            Polygon::rectangle(2., 2., 4., 4.).unwrap(),
            Polygon::rectangle(3., 3., 5., 6.).unwrap(), // overlaps the first
            Polygon::rectangle(5., 3., 6., 4.).unwrap(), // shares an edge with the second
        ];
        let mesh = NavMesh::build(&map(boxes), &Footprint::point()).unwrap();
        let area: f64 = mesh
            .free_triangles()
            .map(|[a, b, c]| 0.5 * (b - a).perp(&(c - a)))
            .sum();
        // 100 − (4 + 6 − 1) − 1
        assert!((area - 90.0).abs() < 1e-9, "{area}");
        let s = mesh.stats();
        assert_eq!((s.components, s.wall_passages), (1, 0));
        assert_eq!(s.split_vertices, 2, "{s:?}");
        assert!(s.memory_bytes > 0 && s.free_triangles < s.triangles);
    }

    #[test]
    fn plans_like_the_visibility_graph_and_checks_its_endpoints() {
        let m = map(vec![Polygon::rectangle(4., 1., 6., 9.).unwrap()]);
        let cs = ConfigSpace::build(&m, &Footprint::disc(0.2)).unwrap();
        let mesh = NavMesh::from_config_space(&cs).unwrap();
        let (s, g) = (p(1., 5.), p(9., 5.));
        let a = cs.plan(s, g, Algorithm::AStar).unwrap();
        let b = mesh.plan(s, g).unwrap();
        assert!((length(&a) - length(&b)).abs() <= 1e-12 * length(&a));
        let PlanOutcome::Found { waypoints, .. } = &b else {
            panic!("{b:?}")
        };
        assert_eq!((waypoints[0], waypoints[waypoints.len() - 1]), (s, g));
        assert!(waypoints.len() >= 4, "{waypoints:?}");
        // Straight, and to itself.
        let straight = mesh.plan(p(1., 1.), p(1., 9.)).unwrap();
        assert!((length(&straight) - 8.0).abs() < 1e-12);
        assert_eq!(length(&mesh.plan(s, s).unwrap()), 0.0);
        // Endpoints checked as ConfigSpace checks them.
        assert!(matches!(
            mesh.plan(p(5., 5.), g),
            Err(QueryError::InsideObstacle {
                endpoint: Endpoint::Start,
                ..
            })
        ));
        assert!(matches!(
            mesh.plan(s, p(9.9, 5.)),
            Err(QueryError::OutsideBounds {
                endpoint: Endpoint::Goal,
                ..
            })
        ));
        let cancel = Cancel::new();
        cancel.cancel();
        assert_eq!(mesh.plan_until(s, g, &cancel), Err(QueryError::Cancelled));
    }

    /// The triangulation in two halves stitched along a free column plans exactly as the
    /// whole (and as the visibility graph), on grids with every footprint kind.
    #[test]
    fn two_stitched_halves_plan_like_one_triangulation() {
        let spec = crate::rooms::RoomSpec {
            obstacles: 40,
            ..Default::default()
        };
        let maps = [
            crate::rooms::square_grid(12, 10),
            crate::rooms::room(&mut crate::rooms::Rng(1), &spec),
            crate::rooms::room(&mut crate::rooms::Rng(2), &spec),
        ];
        let fps = [
            Footprint::point(),
            Footprint::disc(0.18),
            Footprint::polygon(Polygon::rectangle(-0.18, -0.18, 0.18, 0.18).unwrap()),
        ];
        let mut cuts = 0;
        for (map, fp) in maps.iter().flat_map(|m| fps.iter().map(move |f| (m, f))) {
            let cs = ConfigSpace::build(map, fp).unwrap();
            let (lo, hi) = cs.shrunk_bounds().aabb();
            let whole = Mesh::build_with(&cs, &Cancel::never(), usize::MAX).unwrap();
            let halves = Mesh::build_with(&cs, &Cancel::never(), 0).unwrap();
            // A cut adds its two points on the bounds and two on the frame.
            if halves.pos.len() == whole.pos.len() + 4 {
                cuts += 1;
            }
            let area = |m: &Mesh| -> f64 {
                m.located
                    .iter()
                    .map(|&t| {
                        let [a, b, c] = m.tri_v[t as usize].map(|v| m.pos[v as usize]);
                        0.5 * (b - a).perp(&(c - a))
                    })
                    .sum()
            };
            assert!((area(&whole) - area(&halves)).abs() < 1e-9);
            let (whole, halves) = (
                NavMesh {
                    space: cs.free_space(),
                    mesh: whole,
                },
                NavMesh {
                    space: cs.free_space(),
                    mesh: halves,
                },
            );
            let mut rng = crate::rooms::Rng(3);
            let mut point = || loop {
                let q = p(rng.uniform(lo.x, hi.x), rng.uniform(lo.y, hi.y));
                if cs.is_free(q) {
                    return q;
                }
            };
            for _ in 0..200 {
                let (s, g) = (point(), point());
                let (a, b, c) = (
                    length(&cs.plan(s, g, Algorithm::AStar).unwrap()),
                    length(&whole.plan(s, g).unwrap()),
                    length(&halves.plan(s, g).unwrap()),
                );
                let same = |x: f64, y: f64| (x.is_nan() && y.is_nan()) || (x - y).abs() <= 1e-9 * x;
                assert!(same(a, b) && same(a, c), "{s:?} {g:?}: {a} {b} {c}");
            }
        }
        assert!(
            cuts >= 3,
            "the grid is cut with every footprint ({cuts} cuts)"
        );
    }

    #[test]
    fn a_sealed_room_is_two_components() {
        // A wall across the bounds (it sticks out of them).
        let m = map(vec![Polygon::rectangle(-1., 4., 11., 5.).unwrap()]);
        let mesh = NavMesh::build(&m, &Footprint::point()).unwrap();
        assert_eq!(mesh.stats().components, 2);
        assert!(matches!(
            mesh.plan(p(5., 1.), p(5., 9.)).unwrap(),
            PlanOutcome::NoPath { .. }
        ));
        let cancel = Cancel::new();
        cancel.cancel();
        assert_eq!(
            NavMesh::build_cancellable(&m, &Footprint::point(), &cancel).unwrap_err(),
            MeshError::Geometry(GeometryError::Cancelled)
        );
    }
}
