//! The configuration space of section 2.7: grown obstacles, shrunk bounds and the cached
//! visibility graph, with shortest-path queries and a clearance function.
//!
//! [`ConfigSpace::build`] does the expensive part once per (map, footprint): decompose
//! non-convex obstacles ([`crate::decompose`]), grow every part to `Pᵢ ⊕ (−ℛ)`
//! ([`crate::minkowski`], Algorithm 3), erode the bounds, index the parts
//! ([`crate::index`]) and build the pruned visibility graph ([`crate::visibility`]).
//! [`ConfigSpace::plan`] then only connects start and goal to the cached graph — lazily,
//! inside the search ([`crate::search`]) — and runs Dijkstra (Algorithm 1) or A*
//! (Algorithm 2). A `ConfigSpace` is immutable, `Send + Sync`, and can be shared by
//! concurrent queries.

use crate::cancel::Cancel;
use crate::decompose::convex_parts;
use crate::minkowski::{Footprint, FootprintError, erode, grow};
use crate::polygon::Polygon;
use crate::predicates::orient_sign;
use crate::search::{Algorithm, SearchSpace, Successor, search_until};
use crate::visibility::{Node, Obstacles, Part, Scratch, cones_cover_plane, dist};
use rumbo_math::{Point2, Real};
use std::cell::RefCell;
use std::collections::HashMap;

/// A workspace in the map frame: convex bounds and named obstacles (simple polygons,
/// convex or not; they may overlap or touch).
#[derive(Debug, Clone, PartialEq)]
pub struct WorkspaceMap {
    /// The convex region the robot must stay in (m, map frame).
    pub bounds: Polygon,
    /// The obstacles with their ids (m, map frame).
    pub obstacles: Vec<(String, Polygon)>,
}

/// Why a configuration space cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// The bounds must be convex (so straight segments between free points stay inside).
    #[error("bounds are not convex at vertex {vertex}")]
    BoundsNotConvex {
        /// The index of the first vertex where the boundary turns clockwise.
        vertex: usize,
    },
    /// The footprint is unusable.
    #[error("footprint: {0}")]
    Footprint(#[from] FootprintError),
    /// No position keeps the whole footprint inside the bounds.
    #[error("the bounds shrunk by the footprint are empty")]
    EmptyShrunkBounds,
    /// The build's [`Cancel`] token was set before it finished.
    #[error("the configuration-space build was cancelled")]
    Cancelled,
}

/// Which end of a query.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Endpoint {
    /// The query's start.
    Start,
    /// The query's goal.
    Goal,
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Endpoint::Start => "start",
            Endpoint::Goal => "goal",
        })
    }
}

/// Why a query's start or goal is not acceptable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QueryError {
    /// The endpoint has a NaN or infinite coordinate.
    #[error("{endpoint} ({x}, {y}) is not finite")]
    NotFinite {
        /// Which end.
        endpoint: Endpoint,
        /// Its x (m, map frame).
        x: Real,
        /// Its y (m, map frame).
        y: Real,
    },
    /// The footprint does not fit in the bounds at the endpoint.
    #[error("{endpoint} ({x}, {y}) is outside the bounds shrunk by the footprint")]
    OutsideBounds {
        /// Which end.
        endpoint: Endpoint,
        /// Its x (m, map frame).
        x: Real,
        /// Its y (m, map frame).
        y: Real,
    },
    /// The query's [`Cancel`] token was set before the search ended
    /// ([`ConfigSpace::plan_until`]).
    #[error("the search was cancelled")]
    Cancelled,
    /// The endpoint lies inside a grown obstacle.
    #[error("{endpoint} ({x}, {y}) is inside grown obstacle {obstacle:?}")]
    InsideObstacle {
        /// Which end.
        endpoint: Endpoint,
        /// Its x (m, map frame).
        x: Real,
        /// Its y (m, map frame).
        y: Real,
        /// The id of the obstacle.
        obstacle: String,
    },
}

/// The answer to a query.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanOutcome {
    /// A shortest path: `waypoints[0]` is the start, the last is the goal; a straight
    /// visible segment gives two waypoints.
    Found {
        /// The path's corners, start to goal (m, map frame).
        waypoints: Vec<Point2>,
        /// Its length (m).
        length: Real,
        /// Nodes closed by the search (0 when the straight segment is free).
        expanded: usize,
    },
    /// Start and goal are in different connected components of the free space.
    NoPath {
        /// Why, for the caller's message.
        reason: String,
    },
}

/// One original obstacle after growing: its id and convex parts (map frame).
#[derive(Debug, Clone, PartialEq)]
pub struct GrownObstacle {
    /// The original obstacle's id.
    pub id: String,
    /// The convex parts it grew into (m, map frame).
    pub parts: Vec<Polygon>,
}

/// Sizes of a built configuration space (no timings: callers time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConfigSpaceStats {
    /// Obstacles in the map.
    pub obstacles: usize,
    /// Convex parts after decomposition and growth.
    pub grown_parts: usize,
    /// Vertices of all grown parts.
    pub grown_vertices: usize,
    /// Nodes of the visibility graph (the grown vertices).
    pub nodes: usize,
    /// Edges of the visibility graph.
    pub edges: usize,
    /// Columns and rows of the grid that indexes the grown parts.
    pub grid_cells: (usize, usize),
}

/// Grown obstacles, shrunk bounds and visibility graph for one (map, footprint).
#[derive(Debug, Clone)]
pub struct ConfigSpace {
    grown: Vec<GrownObstacle>,
    bounds: Polygon,
    obstacles: Obstacles,
    nodes: Vec<Node>,
    positions: Vec<Point2>,
    edges: Vec<(u32, u32)>,
    adj_start: Vec<u32>,
    adj: Vec<(u32, Real)>,
}

impl ConfigSpace {
    /// Builds the configuration space using all available cores.
    pub fn build(map: &WorkspaceMap, footprint: &Footprint) -> Result<ConfigSpace, GeometryError> {
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        Self::build_with_threads(map, footprint, threads)
    }

    /// Builds the configuration space with the visibility graph on `threads` threads.
    pub fn build_with_threads(
        map: &WorkspaceMap,
        footprint: &Footprint,
        threads: usize,
    ) -> Result<ConfigSpace, GeometryError> {
        Self::build_inner(map, footprint, threads, true, &Cancel::never())
    }

    /// Builds like [`ConfigSpace::build_with_threads`] until `cancel` is set, then stops
    /// within milliseconds with [`GeometryError::Cancelled`] (the token is checked per
    /// obstacle, per convex part and every few dozen vertex pairs of the visibility graph).
    /// A token that is never set gives exactly the space of the other builds.
    pub fn build_cancellable(
        map: &WorkspaceMap,
        footprint: &Footprint,
        threads: usize,
        cancel: &Cancel,
    ) -> Result<ConfigSpace, GeometryError> {
        Self::build_inner(map, footprint, threads, true, cancel)
    }

    /// Builds the grown obstacles, shrunk bounds and index, and the visibility graph only
    /// when `graph` (a space without it only answers [`FreeSpace`]'s queries).
    fn build_inner(
        map: &WorkspaceMap,
        footprint: &Footprint,
        threads: usize,
        graph: bool,
        cancel: &Cancel,
    ) -> Result<ConfigSpace, GeometryError> {
        cancel.check()?;
        let region = footprint.region()?;
        let b = &map.bounds;
        let n = b.len();
        if let Some(k) =
            (0..n).find(|&k| orient_sign(b.vertex(k + n - 1), b.vertex(k), b.vertex(k + 1)) <= 0)
        {
            return Err(GeometryError::BoundsNotConvex {
                vertex: b.source_index(k),
            });
        }
        let bounds = match &region {
            None => b.clone(),
            Some(r) => erode(b, r).ok_or(GeometryError::EmptyShrunkBounds)?,
        };
        let mut grown = Vec::with_capacity(map.obstacles.len());
        let mut parts = Vec::new();
        for (i, (id, poly)) in map.obstacles.iter().enumerate() {
            cancel.check()?;
            let pieces = convex_parts(poly, cancel)?
                .into_iter()
                .map(|q| {
                    cancel.check()?;
                    Ok(match &region {
                        None => q,
                        Some(r) => grow(&q, r),
                    })
                })
                .collect::<Result<Vec<Polygon>, GeometryError>>()?;
            for q in &pieces {
                parts.push(Part::new(q.vertices().to_vec(), i));
            }
            grown.push(GrownObstacle {
                id: id.clone(),
                parts: pieces,
            });
        }
        let (lo, hi) = bounds.aabb();
        let obstacles = Obstacles::new(parts, lo, hi);
        Self::with_graph(grown, bounds, obstacles, threads, graph, cancel)
    }

    /// The visibility graph of a free space already grown (its obstacles copied, O(n)
    /// besides the graph's O(n²) work), on `threads` threads until `cancel` is set: the
    /// same space as [`ConfigSpace::build_cancellable`] of the map it was grown from.
    pub fn from_free_space(
        free: &FreeSpace,
        threads: usize,
        cancel: &Cancel,
    ) -> Result<ConfigSpace, GeometryError> {
        let cs = &free.0;
        Self::with_graph(
            cs.grown.clone(),
            cs.bounds.clone(),
            cs.obstacles.clone(),
            threads,
            true,
            cancel,
        )
    }

    /// The space of grown obstacles, shrunk bounds and index, with the visibility graph
    /// when `graph`.
    fn with_graph(
        grown: Vec<GrownObstacle>,
        bounds: Polygon,
        obstacles: Obstacles,
        threads: usize,
        graph: bool,
        cancel: &Cancel,
    ) -> Result<ConfigSpace, GeometryError> {
        // Nodes: distinct grown vertices inside the closed shrunk bounds, not interior.
        let mut index: HashMap<(u64, u64), ()> = HashMap::new();
        let mut nodes = Vec::new();
        for part in obstacles.parts.iter().filter(|_| graph) {
            cancel.check()?;
            for &v in &part.vertices {
                let key = ((v.x + 0.0).to_bits(), (v.y + 0.0).to_bits());
                if index.insert(key, ()).is_some() || !in_closed_convex(&bounds, v) {
                    continue;
                }
                if let Some(node) = Node::classify(v, &obstacles.local(v)) {
                    nodes.push(node);
                }
            }
        }
        let edges = crate::visibility::build_edges(&obstacles, &nodes, threads, cancel)?;
        let positions: Vec<Point2> = nodes.iter().map(|n| n.pos).collect();
        let mut degree = vec![0u32; nodes.len() + 1];
        for &(u, v) in &edges {
            degree[u as usize + 1] += 1;
            degree[v as usize + 1] += 1;
        }
        for i in 0..nodes.len() {
            degree[i + 1] += degree[i];
        }
        let adj_start = degree;
        let mut fill = adj_start.clone();
        let mut adj = vec![(0u32, 0.0); 2 * edges.len()];
        for &(u, v) in &edges {
            let w = dist(positions[u as usize], positions[v as usize]);
            adj[fill[u as usize] as usize] = (v, w);
            fill[u as usize] += 1;
            adj[fill[v as usize] as usize] = (u, w);
            fill[v as usize] += 1;
        }
        Ok(ConfigSpace {
            grown,
            bounds,
            obstacles,
            nodes,
            positions,
            edges,
            adj_start,
            adj,
        })
    }

    /// The grown obstacles, in map order, each with its convex parts.
    pub fn grown_obstacles(&self) -> &[GrownObstacle] {
        &self.grown
    }

    /// The bounds shrunk by the footprint (the reference point's allowed region).
    pub fn shrunk_bounds(&self) -> &Polygon {
        &self.bounds
    }

    /// The visibility-graph nodes (grown vertices), for drawing figure 2.6.
    pub fn nodes(&self) -> &[Point2] {
        &self.positions
    }

    /// The visibility-graph edges as node-index pairs `(u, v)`, `u < v`.
    pub fn edges(&self) -> &[(u32, u32)] {
        &self.edges
    }

    /// The edges as segments, for drawing.
    pub fn edge_segments(&self) -> impl Iterator<Item = (Point2, Point2)> + '_ {
        self.edges
            .iter()
            .map(|&(u, v)| (self.positions[u as usize], self.positions[v as usize]))
    }

    /// Sizes of the structure.
    pub fn stats(&self) -> ConfigSpaceStats {
        ConfigSpaceStats {
            obstacles: self.grown.len(),
            grown_parts: self.obstacles.parts.len(),
            grown_vertices: self.obstacles.parts.iter().map(|p| p.vertices.len()).sum(),
            nodes: self.positions.len(),
            edges: self.edges.len(),
            grid_cells: self.obstacles.grid.dims(),
        }
    }

    /// The nearest point to `p` within `max_distance` (m) where the reference point is free
    /// with at least `clearance` (m) to spare, found on rings every 5 mm around `p`, 72
    /// directions each (so within 5 mm + 4.4 % of the ring's radius of the true nearest);
    /// `p` itself when it is already that free; `None` when no such point is that close.
    /// O(max_distance / 5 mm × 72) signed-distance queries.
    pub fn nearest_free(&self, p: Point2, max_distance: Real, clearance: Real) -> Option<Point2> {
        let ok = |q: Point2| self.is_free(q) && self.signed_distance(q) >= clearance;
        if ok(p) {
            return Some(p);
        }
        const STEP: Real = 0.005;
        const DIRECTIONS: usize = 72;
        let rings = (max_distance / STEP).floor().min(1e5) as usize;
        (1..=rings).find_map(|k| {
            let r = k as Real * STEP;
            (0..DIRECTIONS)
                .map(|i| {
                    let a = std::f64::consts::TAU * i as Real / DIRECTIONS as Real;
                    Point2::new(p.x + r * a.cos(), p.y + r * a.sin())
                })
                .filter(|&q| ok(q))
                .max_by(|a, b| {
                    self.signed_distance(*a)
                        .total_cmp(&self.signed_distance(*b))
                })
        })
    }

    /// Whether the reference point may be at `p`: inside the closed shrunk bounds and not
    /// in the interior of the grown obstacles (touching is allowed). Exact.
    pub fn is_free(&self, p: Point2) -> bool {
        p.x.is_finite()
            && p.y.is_finite()
            && in_closed_convex(&self.bounds, p)
            && self.blocking_obstacle(p).is_none()
    }

    /// Whether the straight segment `[a, b]` between free points stays free (it may touch
    /// vertices and run along edges). Exact.
    pub fn segment_is_free(&self, a: Point2, b: Point2) -> bool {
        self.is_free(a)
            && self.is_free(b)
            && self
                .obstacles
                .segment_clear(a, b, &mut Scratch::new(self.obstacles.parts.len()))
    }

    /// The grown parts with their grid index (for the navigation mesh, [`crate::navmesh`]).
    pub(crate) fn obstacles(&self) -> &Obstacles {
        &self.obstacles
    }

    /// The free space of this configuration space without its visibility graph (a copy of
    /// the grown obstacles, shrunk bounds and index; O(vertices)).
    pub fn free_space(&self) -> FreeSpace {
        FreeSpace(ConfigSpace {
            grown: self.grown.clone(),
            bounds: self.bounds.clone(),
            obstacles: self.obstacles.clone(),
            nodes: Vec::new(),
            positions: Vec::new(),
            edges: Vec::new(),
            adj_start: vec![0],
            adj: Vec::new(),
        })
    }

    /// The index of the obstacle whose grown interior contains `p`, if any. Exact.
    pub(crate) fn blocking_obstacle(&self, p: Point2) -> Option<usize> {
        let local = self.obstacles.local(p);
        if let Some(k) = local.inside {
            return Some(self.obstacles.parts[k as usize].obstacle);
        }
        if cones_cover_plane(p, &local.cones) {
            return Some(self.obstacles.parts[local.cones[0].part as usize].obstacle);
        }
        None
    }

    /// Whether `p` is usable as a query's `endpoint`: finite, inside the shrunk bounds and
    /// not inside a grown obstacle (touching is allowed); the error names which. O(log n).
    pub fn check_endpoint(&self, endpoint: Endpoint, p: Point2) -> Result<(), QueryError> {
        self.check(endpoint, p)
    }

    fn check(&self, endpoint: Endpoint, p: Point2) -> Result<(), QueryError> {
        let (x, y) = (p.x, p.y);
        if !(x.is_finite() && y.is_finite()) {
            return Err(QueryError::NotFinite { endpoint, x, y });
        }
        if !in_closed_convex(&self.bounds, p) {
            return Err(QueryError::OutsideBounds { endpoint, x, y });
        }
        if let Some(i) = self.blocking_obstacle(p) {
            return Err(QueryError::InsideObstacle {
                endpoint,
                x,
                y,
                obstacle: self.grown[i].id.clone(),
            });
        }
        Ok(())
    }

    /// A shortest collision-free path of the reference point from `start` to `goal` (map
    /// frame), by `algorithm`. Start and goal are connected to the cached graph lazily
    /// (tangent rule first, visibility only for entries the search is about to close).
    pub fn plan(
        &self,
        start: Point2,
        goal: Point2,
        algorithm: Algorithm,
    ) -> Result<PlanOutcome, QueryError> {
        self.plan_until(start, goal, algorithm, &Cancel::never())
    }

    /// [`ConfigSpace::plan`] until `cancel` is set (checked at every node the search takes
    /// off its heap: Dijkstra on a graph of millions of edges takes seconds), then
    /// [`QueryError::Cancelled`].
    pub fn plan_until(
        &self,
        start: Point2,
        goal: Point2,
        algorithm: Algorithm,
        cancel: &Cancel,
    ) -> Result<PlanOutcome, QueryError> {
        self.check(Endpoint::Start, start)?;
        self.check(Endpoint::Goal, goal)?;
        let scratch = RefCell::new(Scratch::new(self.obstacles.parts.len()));
        if self
            .obstacles
            .segment_clear(start, goal, &mut scratch.borrow_mut())
        {
            return Ok(PlanOutcome::Found {
                waypoints: vec![start, goal],
                length: dist(start, goal),
                expanded: 0,
            });
        }
        let q = Query {
            cs: self,
            start,
            goal,
            scratch,
        };
        let n = self.positions.len();
        let found = search_until(&q, n, n + 1, algorithm, cancel)
            .map_err(|_cancelled| QueryError::Cancelled)?;
        match found {
            Some(r) => Ok(PlanOutcome::Found {
                waypoints: r.path.iter().map(|&u| q.pos(u)).collect(),
                length: r.cost,
                expanded: r.expanded,
            }),
            None => Ok(PlanOutcome::NoPath {
                reason: "start and goal are in different connected components of the free space"
                    .into(),
            }),
        }
    }

    /// Signed clearance at `p` (m): the distance to the nearest grown-obstacle boundary or
    /// shrunk-bounds boundary, negative inside a grown obstacle or outside the bounds.
    ///
    /// Computed as `min(d_B(p), minᵢ dᵢ(p))` with `d_B` the signed distance to the shrunk
    /// bounds (positive inside) and `dᵢ` the signed distance to part i (negative inside);
    /// a minimum of 1-Lipschitz functions, so 1-Lipschitz. Inside overlapping parts it
    /// reports the largest single-part depth (≤ the true depth of the union). Parts are
    /// visited ring by ring on the grid until the ring's distance exceeds the best value,
    /// so the cost is O(parts within the clearance radius).
    pub fn signed_distance(&self, p: Point2) -> Real {
        let mut best = signed_distance_convex(self.bounds.vertices(), p, true);
        let g = &self.obstacles.grid;
        let (cx, cy) = g.cell_of(p);
        let cell = g.cell_size();
        let origin = self.grid_origin();
        let mut r: isize = 0;
        loop {
            g.for_ring(cx, cy, r, |k| {
                let part = &self.obstacles.parts[k as usize];
                best = best.min(signed_distance_convex(&part.vertices, p, false));
            });
            let lb = [
                p.x - (origin.x + (cx - r) as Real * cell),
                (origin.x + (cx + r + 1) as Real * cell) - p.x,
                p.y - (origin.y + (cy - r) as Real * cell),
                (origin.y + (cy + r + 1) as Real * cell) - p.y,
            ]
            .into_iter()
            .fold(Real::INFINITY, Real::min);
            if best <= lb || g.ring_beyond_grid(cx, cy, r) {
                return best;
            }
            r += 1;
        }
    }

    fn grid_origin(&self) -> Point2 {
        self.obstacles.grid.origin()
    }
}

/// The free configuration space without the visibility graph: grown obstacles, shrunk
/// bounds and the spatial index, for clearance checks (the trajectory service checks a
/// smoothed curve against exactly the obstacles the planner avoided, grown the same way).
/// Building it skips the O(n²) graph.
#[derive(Debug, Clone)]
pub struct FreeSpace(ConfigSpace);

impl FreeSpace {
    /// Grows the obstacles of `map` by `footprint` (as [`ConfigSpace::build`] does).
    pub fn build(map: &WorkspaceMap, footprint: &Footprint) -> Result<FreeSpace, GeometryError> {
        ConfigSpace::build_inner(map, footprint, 1, false, &Cancel::never()).map(FreeSpace)
    }

    /// [`FreeSpace::build`] until `cancel` is set, then [`GeometryError::Cancelled`].
    pub fn build_cancellable(
        map: &WorkspaceMap,
        footprint: &Footprint,
        cancel: &Cancel,
    ) -> Result<FreeSpace, GeometryError> {
        ConfigSpace::build_inner(map, footprint, 1, false, cancel).map(FreeSpace)
    }

    /// See [`ConfigSpace::check_endpoint`].
    pub fn check_endpoint(&self, endpoint: Endpoint, p: Point2) -> Result<(), QueryError> {
        self.0.check(endpoint, p)
    }

    /// The configuration space inside (no visibility graph: its `plan` finds no path).
    pub(crate) fn space(&self) -> &ConfigSpace {
        &self.0
    }

    /// See [`ConfigSpace::signed_distance`].
    pub fn signed_distance(&self, p: Point2) -> Real {
        self.0.signed_distance(p)
    }

    /// See [`ConfigSpace::is_free`].
    pub fn is_free(&self, p: Point2) -> bool {
        self.0.is_free(p)
    }

    /// See [`ConfigSpace::nearest_free`].
    pub fn nearest_free(&self, p: Point2, max_distance: Real, clearance: Real) -> Option<Point2> {
        self.0.nearest_free(p, max_distance, clearance)
    }

    /// See [`ConfigSpace::stats`] (no graph: 0 nodes and edges).
    pub fn stats(&self) -> ConfigSpaceStats {
        self.0.stats()
    }

    /// See [`ConfigSpace::segment_is_free`].
    pub fn segment_is_free(&self, a: Point2, b: Point2) -> bool {
        self.0.segment_is_free(a, b)
    }

    /// See [`ConfigSpace::grown_obstacles`].
    pub fn grown_obstacles(&self) -> &[GrownObstacle] {
        self.0.grown_obstacles()
    }

    /// See [`ConfigSpace::shrunk_bounds`].
    pub fn shrunk_bounds(&self) -> &Polygon {
        self.0.shrunk_bounds()
    }
}

/// Whether `p` is in the closed convex counter-clockwise polygon (exact).
fn in_closed_convex(poly: &Polygon, p: Point2) -> bool {
    let n = poly.len();
    (0..n).all(|k| orient_sign(poly.vertex(k), poly.vertex(k + 1), p) >= 0)
}

/// Signed distance to a convex counter-clockwise polygon's boundary: negative inside when
/// `positive_inside` is false (obstacles), positive inside when true (bounds).
fn signed_distance_convex(c: &[Point2], p: Point2, positive_inside: bool) -> Real {
    let m = c.len();
    let mut inside = true;
    let mut line = Real::INFINITY; // min distance to edge lines (valid inside)
    let mut seg = Real::INFINITY; // min distance to edges
    for k in 0..m {
        let (a, b) = (c[k], c[(k + 1) % m]);
        let d = b - a;
        let ap = p - a;
        let len2 = d.norm_squared();
        if orient_sign(a, b, p) < 0 {
            inside = false;
        }
        line = line.min(d.perp(&ap).abs() / len2.sqrt());
        let t = (ap.dot(&d) / len2).clamp(0.0, 1.0);
        seg = seg.min((ap - d * t).norm());
    }
    let depth = if inside { line.min(seg) } else { seg };
    match (inside, positive_inside) {
        (true, true) => depth,
        (true, false) => -depth,
        (false, true) => -depth,
        (false, false) => depth,
    }
}

/// A query's search space: graph nodes `0..n`, start `n`, goal `n + 1`.
struct Query<'a> {
    cs: &'a ConfigSpace,
    start: Point2,
    goal: Point2,
    scratch: RefCell<Scratch>,
}

impl Query<'_> {
    fn pos(&self, u: usize) -> Point2 {
        let n = self.cs.positions.len();
        if u == n {
            self.start
        } else if u == n + 1 {
            self.goal
        } else {
            self.cs.positions[u]
        }
    }
}

impl SearchSpace for Query<'_> {
    fn node_count(&self) -> usize {
        self.cs.positions.len() + 2
    }

    fn successors(&self, u: usize, out: &mut Vec<Successor>) {
        let n = self.cs.positions.len();
        if u == n {
            for (x, node) in self.cs.nodes.iter().enumerate() {
                if node.tangent_towards(self.start) {
                    out.push(Successor {
                        node: x,
                        cost: dist(self.start, node.pos),
                        lazy: true,
                    });
                }
            }
        } else if u < n {
            let (a, b) = (
                self.cs.adj_start[u] as usize,
                self.cs.adj_start[u + 1] as usize,
            );
            out.extend(self.cs.adj[a..b].iter().map(|&(v, w)| Successor {
                node: v as usize,
                cost: w,
                lazy: false,
            }));
            let node = &self.cs.nodes[u];
            if node.tangent_towards(self.goal) {
                out.push(Successor {
                    node: n + 1,
                    cost: dist(node.pos, self.goal),
                    lazy: true,
                });
            }
        }
    }

    fn edge_exists(&self, u: usize, v: usize) -> bool {
        self.cs
            .obstacles
            .segment_clear(self.pos(u), self.pos(v), &mut self.scratch.borrow_mut())
    }

    fn heuristic(&self, u: usize) -> Real {
        dist(self.pos(u), self.goal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn poly(v: &[(f64, f64)]) -> Polygon {
        Polygon::new_validated(v.iter().map(|&(x, y)| Point2::new(x, y)).collect()).unwrap()
    }

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    fn found(o: PlanOutcome) -> (Vec<Point2>, Real) {
        match o {
            PlanOutcome::Found {
                waypoints, length, ..
            } => (waypoints, length),
            other => panic!("{other:?}"),
        }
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

    #[test]
    fn straight_visible_segment_is_two_points() {
        let cs = ConfigSpace::build(
            &map(vec![poly(&[(4., 4.), (6., 4.), (6., 6.), (4., 6.)])]),
            &Footprint::point(),
        )
        .unwrap();
        let (w, l) = found(cs.plan(p(1., 1.), p(9., 1.), Algorithm::AStar).unwrap());
        assert_eq!(w.len(), 2);
        assert_relative_eq!(l, 8.0);
        // Along an edge and through two vertices is allowed.
        let (w, _) = found(cs.plan(p(1., 4.), p(9., 4.), Algorithm::AStar).unwrap());
        assert_eq!(w.len(), 2);
    }

    #[test]
    fn non_convex_obstacle_point_robot_cannot_use_the_diagonals() {
        // A U shape opening upwards; start inside the cup, goal below it.
        let u = poly(&[
            (2., 2.),
            (8., 2.),
            (8., 8.),
            (7., 8.),
            (7., 3.),
            (3., 3.),
            (3., 8.),
            (2., 8.),
        ]);
        let cs = ConfigSpace::build(&map(vec![u]), &Footprint::point()).unwrap();
        assert!(cs.grown_obstacles()[0].parts.len() >= 3);
        let (w, l) = found(cs.plan(p(5., 4.), p(5., 1.), Algorithm::Dijkstra).unwrap());
        let (_, la) = found(cs.plan(p(5., 4.), p(5., 1.), Algorithm::AStar).unwrap());
        assert_relative_eq!(l, la, max_relative = 1e-12);
        // Out over a rim of the cup: (5,4) → (3,8) or (7,8) → (2,8)/(8,8) → down the side.
        assert!(w.len() >= 4, "{w:?}");
        let expected = (p(3., 8.) - p(5., 4.)).norm()
            + 1.0
            + (p(2., 2.) - p(2., 8.)).norm()
            + (p(5., 1.) - p(2., 2.)).norm();
        assert_relative_eq!(l, expected, max_relative = 1e-12);
        // A point on an internal diagonal is inside the obstacle.
        assert!(matches!(
            cs.plan(p(2.5, 5.0), p(5., 1.), Algorithm::AStar),
            Err(QueryError::InsideObstacle { endpoint: Endpoint::Start, ref obstacle, .. }) if obstacle == "obs0"
        ));
    }

    #[test]
    fn touching_obstacles_seal_the_gap_between_them() {
        // Two boxes sharing the side x = 5 between y = 4 and 6 form a wall across the
        // bounds (they stick out of it): no path through the shared side.
        let a = poly(&[(4., -1.), (5., -1.), (5., 6.), (4., 6.)]);
        let b = poly(&[(5., 4.), (6., 4.), (6., 11.), (5., 11.)]);
        let cs = ConfigSpace::build(&map(vec![a, b]), &Footprint::point()).unwrap();
        assert!(matches!(
            cs.plan(p(1., 5.), p(9., 5.), Algorithm::AStar).unwrap(),
            PlanOutcome::NoPath { .. }
        ));
        assert!(matches!(
            cs.plan(p(1., 5.), p(9., 5.), Algorithm::Dijkstra).unwrap(),
            PlanOutcome::NoPath { .. }
        ));
    }

    #[test]
    fn disc_robot_grows_obstacles_and_shrinks_bounds() {
        let sq = poly(&[(4., 4.), (6., 4.), (6., 6.), (4., 6.)]);
        let fp = Footprint::disc(0.5).with_margin(0.1);
        let cs = ConfigSpace::build(&map(vec![sq]), &fp).unwrap();
        let (lo, hi) = cs.shrunk_bounds().aabb();
        let rho = 0.6 / (std::f64::consts::PI / Footprint::circle_sides(0.6, 1e-3) as f64).cos();
        assert!(lo.x >= 0.6 - 1e-12 && lo.x <= rho + 1e-12, "{lo:?}");
        assert!(hi.y <= 10.0 - 0.6 + 1e-12);
        let g = &cs.grown_obstacles()[0].parts[0];
        let (glo, ghi) = g.aabb();
        assert!(glo.x <= 3.4 && glo.x >= 4.0 - rho - 1e-9);
        assert!(ghi.y >= 6.6);
        // Clearance: 1-Lipschitz-consistent values at known points.
        assert_relative_eq!(
            cs.signed_distance(p(5., 8.)),
            (8.0 - ghi.y).min(10.0 - 0.6 - 8.0).min(hi.y - 8.0),
            epsilon = 1e-9
        );
        assert!(cs.signed_distance(p(5., 5.)) < -1.0);
        assert!(cs.signed_distance(p(0.1, 5.)) < 0.0);
        // Queries: start in the grown obstacle, outside the bounds, not finite.
        assert!(matches!(
            cs.plan(p(5., 3.7), p(1., 1.), Algorithm::AStar),
            Err(QueryError::InsideObstacle { .. })
        ));
        assert!(matches!(
            cs.plan(p(1., 1.), p(0.2, 1.), Algorithm::AStar),
            Err(QueryError::OutsideBounds {
                endpoint: Endpoint::Goal,
                ..
            })
        ));
        assert!(matches!(
            cs.plan(p(f64::NAN, 1.), p(1., 1.), Algorithm::AStar),
            Err(QueryError::NotFinite { .. })
        ));
        let (w, _) = found(cs.plan(p(5., 1.), p(5., 9.), Algorithm::AStar).unwrap());
        for s in w.windows(2) {
            assert!(cs.segment_is_free(s[0], s[1]));
        }
        assert_eq!(
            QueryError::InsideObstacle {
                endpoint: Endpoint::Start,
                x: 1.0,
                y: 2.0,
                obstacle: "obs0".into()
            }
            .to_string(),
            "start (1, 2) is inside grown obstacle \"obs0\""
        );
    }

    #[test]
    fn overlapping_grown_obstacles_hide_vertices_inside_each_other() {
        let a = poly(&[(3., 3.), (6., 3.), (6., 6.), (3., 6.)]);
        let b = poly(&[(5., 5.), (8., 5.), (8., 8.), (5., 8.)]);
        let cs = ConfigSpace::build(&map(vec![a, b]), &Footprint::point()).unwrap();
        // (6,6) is inside b and (5,5) inside a: 8 vertices, 6 nodes.
        assert_eq!(cs.stats().nodes, 6);
        let (w, l) = found(cs.plan(p(2., 2.), p(9., 9.), Algorithm::AStar).unwrap());
        let (_, ld) = found(cs.plan(p(2., 2.), p(9., 9.), Algorithm::Dijkstra).unwrap());
        assert_relative_eq!(l, ld, max_relative = 1e-12);
        assert_eq!(w.len(), 4, "{w:?}");
    }

    #[test]
    fn free_space_answers_like_the_config_space() {
        let m = map(vec![
            poly(&[(0.35, -0.3), (0.7, 0.05), (0.3, 0.25)]),
            poly(&[(-0.55, -0.2), (-0.15, -0.25), (-0.35, 0.3)]),
        ]);
        let fp = Footprint::disc(0.1);
        let cs = ConfigSpace::build(&m, &fp).unwrap();
        let fs = FreeSpace::build(&m, &fp).unwrap();
        for i in 0..50 {
            for j in 0..50 {
                let q = p(-2.0 + 0.08 * i as f64, -2.0 + 0.08 * j as f64);
                assert_eq!(cs.signed_distance(q), fs.signed_distance(q));
                assert_eq!(cs.is_free(q), fs.is_free(q));
            }
        }
        assert_eq!(fs.grown_obstacles(), cs.grown_obstacles());
    }

    #[test]
    fn errors_for_bounds_and_footprints() {
        let l = poly(&[(0., 0.), (4., 0.), (4., 2.), (2., 2.), (2., 4.), (0., 4.)]);
        let m = WorkspaceMap {
            bounds: l,
            obstacles: vec![],
        };
        assert_eq!(
            ConfigSpace::build(&m, &Footprint::point()).unwrap_err(),
            GeometryError::BoundsNotConvex { vertex: 3 }
        );
        let m = map(vec![]);
        assert_eq!(
            ConfigSpace::build(&m, &Footprint::disc(6.0)).unwrap_err(),
            GeometryError::EmptyShrunkBounds
        );
        assert!(matches!(
            ConfigSpace::build(&m, &Footprint::disc(-1.0)),
            Err(GeometryError::Footprint(_))
        ));
    }

    /// Issue #19: a build whose token is set stops with `Cancelled`, within milliseconds of
    /// the cancel (asserted under 1 s: timing asserts are fragile; the figure is printed).
    #[test]
    fn a_cancelled_token_stops_the_build() {
        // 14,400 nodes: most of a minute of visibility graph.
        let m = crate::rooms::square_grid(60, 60);
        let fp = Footprint::disc(0.1);
        let before = Cancel::new();
        before.cancel();
        assert_eq!(
            ConfigSpace::build_cancellable(&m, &fp, 2, &before).unwrap_err(),
            GeometryError::Cancelled
        );
        let cancel = Cancel::new();
        let setter = {
            let cancel = cancel.clone();
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_millis(300));
                cancel.cancel();
            })
        };
        let result = ConfigSpace::build_cancellable(&m, &fp, 2, &cancel);
        let stopped = std::time::Instant::now();
        setter.join().unwrap();
        assert_eq!(result.unwrap_err(), GeometryError::Cancelled);
        let after = stopped - cancel.cancelled_at().expect("cancelled");
        eprintln!("the cancelled build stopped {after:?} after its token was set");
        assert!(after < std::time::Duration::from_secs(1), "{after:?}");
    }

    #[test]
    fn a_build_never_cancelled_is_the_same_space() {
        let rooms = (0..4).map(|seed| {
            crate::rooms::room(
                &mut crate::rooms::Rng(seed),
                &crate::rooms::RoomSpec {
                    obstacles: 40,
                    ..Default::default()
                },
            )
        });
        for m in rooms.chain([crate::rooms::square_grid(12, 10)]) {
            let fp = Footprint::disc(0.05);
            let plain = ConfigSpace::build_with_threads(&m, &fp, 2).unwrap();
            for cancel in [Cancel::new(), Cancel::never()] {
                let cs = ConfigSpace::build_cancellable(&m, &fp, 2, &cancel).unwrap();
                assert_eq!(cs.grown_obstacles(), plain.grown_obstacles());
                assert_eq!(cs.shrunk_bounds(), plain.shrunk_bounds());
                assert_eq!(cs.nodes(), plain.nodes());
                assert_eq!(cs.edges(), plain.edges());
                assert_eq!(cs.stats(), plain.stats());
                let (a, b) = (p(0.1, 0.1), p(5.9, 4.9));
                if cs.is_free(a) && cs.is_free(b) {
                    assert_eq!(
                        cs.plan(a, b, Algorithm::AStar).unwrap(),
                        plain.plan(a, b, Algorithm::AStar).unwrap()
                    );
                }
            }
        }
    }

    #[test]
    fn a_cancelled_search_stops() {
        let cs =
            ConfigSpace::build(&crate::rooms::square_grid(6, 6), &Footprint::disc(0.05)).unwrap();
        let (a, b) = (p(0.1, 0.5), p(5.9, 4.5));
        let cancel = Cancel::new();
        let plain = cs.plan(a, b, Algorithm::Dijkstra).unwrap();
        assert!(matches!(plain, PlanOutcome::Found { expanded, .. } if expanded > 2));
        assert_eq!(
            cs.plan_until(a, b, Algorithm::Dijkstra, &cancel).unwrap(),
            plain
        );
        cancel.cancel();
        assert_eq!(
            cs.plan_until(a, b, Algorithm::Dijkstra, &cancel),
            Err(QueryError::Cancelled)
        );
    }

    #[test]
    fn a_graph_over_a_grown_free_space_is_the_graph_of_a_build() {
        let mut rng = crate::rooms::Rng(7);
        let spec = crate::rooms::RoomSpec::default();
        let room = crate::rooms::room(&mut rng, &spec);
        for footprint in [Footprint::point(), Footprint::disc(0.18)] {
            let built = ConfigSpace::build(&room, &footprint).unwrap();
            let free = FreeSpace::build(&room, &footprint).unwrap();
            let later = ConfigSpace::from_free_space(&free, 2, &Cancel::never()).unwrap();
            assert_eq!(built.nodes(), later.nodes());
            assert_eq!(built.edges(), later.edges());
            assert_eq!(built.grown_obstacles(), later.grown_obstacles());
            assert_eq!(free.stats().edges, 0);
            assert_eq!(built.stats(), later.stats());
        }
    }
}
