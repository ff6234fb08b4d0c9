//! A map's configuration space for one footprint, as the planner caches it: the grown free
//! space with its navigation mesh (the default search, docs/mesh.md), and the visibility
//! graph (figure 2.6) built the first time a plan asks for it (Dijkstra or A*, or
//! `include_graph`). Why and at what cost: docs/planner.md, "Mesh and graph".

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use rumbo_geometry::{
    Algorithm, Cancel, ConfigSpace, FreeSpace, GeometryError, MeshError, NavMesh, NavMeshStats,
    PlanOutcome, QueryError, WorkspaceMap,
};
use rumbo_math::Point2;

use crate::error::PlannerError;
use crate::flight::{Build, Flights, Joined, Waiter};

/// What a shared build of a space's visibility graph gives its waiters: the graph and the
/// seconds its build took.
pub type GraphShared = Result<(Arc<ConfigSpace>, f64), Arc<PlannerError>>;

/// The build of a space's visibility graph that one caller runs for all.
pub type GraphBuild = Build<(), GraphShared>;

/// One caller's wait for a shared graph build.
pub type GraphWaiter = Waiter<(), GraphShared>;

/// How a plan searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The interval search on the navigation mesh (the default): no visibility graph.
    Mesh,
    /// The thesis's graph search on the visibility graph (algorithms 1 and 2).
    Graph(Algorithm),
}

/// Seconds a plan spent building (all 0 on a cache hit that needed nothing new).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BuildTimes {
    /// Growing the obstacles (Minkowski sums, eq. 2.33) and shrinking the bounds.
    pub grow: f64,
    /// Triangulating the free space into the navigation mesh.
    pub mesh: f64,
    /// Building the visibility graph.
    pub graph: f64,
}

impl BuildTimes {
    /// All of it (s).
    pub fn total(&self) -> f64 {
        self.grow + self.mesh + self.graph
    }
}

/// See the module documentation. `Send + Sync`: plans on one space run concurrently.
pub struct Space {
    core: Core,
    /// The visibility graph once a plan has asked for it.
    graph: OnceLock<Arc<ConfigSpace>>,
    /// Its build in flight, shared by the plans that wait for it and cancelled when the
    /// last of them has gone.
    graph_flight: Flights<(), GraphShared>,
    /// What building it took.
    pub built: BuildTimes,
    /// The mesh's sizes (taken once: they walk every part).
    mesh_stats: Option<NavMeshStats>,
    /// The mesh's and free space's estimated heap memory (bytes).
    mesh_bytes: usize,
    /// How long the last search on it took (ns): a plan whose last search ran long skips
    /// the try on the caller's thread (`planner::plan_prepared`).
    last_search_ns: AtomicU64,
}

impl std::fmt::Debug for Space {
    /// Its sizes and build times, not its contents.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Space")
            .field("free", &self.free().stats())
            .field("mesh", &self.mesh_stats())
            .field("graph", &self.graph_if_built().map(|g| g.stats()))
            .field("built", &self.built)
            .finish()
    }
}

#[allow(
    clippy::large_enum_variant,
    reason = "one per cached space, inside an Arc"
)]
enum Core {
    Mesh(NavMesh),
    /// The mesh could not be built (a coordinate spade cannot take, or its triangulation
    /// failed): every plan uses the visibility graph.
    Free(FreeSpace),
}

impl Space {
    /// Grows `map` by `footprint` and triangulates its free space, until `cancel` is set
    /// (then [`GeometryError::Cancelled`]). A free space that cannot be triangulated is kept
    /// without a mesh (logged): its plans use the visibility graph.
    pub fn build(
        map: &WorkspaceMap,
        footprint: &rumbo_geometry::Footprint,
        cancel: &Cancel,
    ) -> Result<Space, GeometryError> {
        let started = Instant::now();
        let free = FreeSpace::build_cancellable(map, footprint, cancel)?;
        let grow = started.elapsed().as_secs_f64();
        let meshed = Instant::now();
        let core = match NavMesh::from_free_space(free, cancel) {
            Ok(mesh) => Core::Mesh(mesh),
            Err(MeshError::Geometry(e)) => return Err(e),
            Err(e) => {
                tracing::warn!(error = %e, "no navigation mesh: this map's plans use the visibility graph");
                // The triangulation took the free space; grow it again (a rare path).
                Core::Free(FreeSpace::build_cancellable(map, footprint, cancel)?)
            }
        };
        let mesh = meshed.elapsed().as_secs_f64();
        let mesh_stats = match &core {
            Core::Mesh(m) => Some(m.stats()),
            Core::Free(_) => None,
        };
        let mesh_bytes = match &core {
            Core::Mesh(_) => mesh_stats.map_or(0, |m| m.memory_bytes),
            Core::Free(free) => free_bytes(free),
        };
        Ok(Space {
            mesh_stats,
            mesh_bytes,
            core,
            graph: OnceLock::new(),
            graph_flight: Flights::new(),
            last_search_ns: AtomicU64::new(0),
            built: BuildTimes {
                grow,
                mesh,
                graph: 0.0,
            },
        })
    }

    /// Notes how long a search on this space took.
    pub fn note_search(&self, took: Duration) {
        let ns = u64::try_from(took.as_nanos()).unwrap_or(u64::MAX);
        self.last_search_ns.store(ns, Ordering::Relaxed);
    }

    /// How long the last search on this space took (zero before the first).
    pub fn last_search(&self) -> Duration {
        Duration::from_nanos(self.last_search_ns.load(Ordering::Relaxed))
    }

    /// The grown obstacles, shrunk bounds and the exact point and segment tests.
    pub fn free(&self) -> &FreeSpace {
        match &self.core {
            Core::Mesh(mesh) => mesh.free_space(),
            Core::Free(free) => free,
        }
    }

    /// The navigation mesh's sizes, if it has one.
    pub fn mesh_stats(&self) -> Option<NavMeshStats> {
        self.mesh_stats
    }

    /// The visibility graph if a plan has built it.
    pub fn graph_if_built(&self) -> Option<Arc<ConfigSpace>> {
        self.graph.get().cloned()
    }

    /// Whether a plan by `method` (and, with `include_graph`, its response) needs the
    /// visibility graph that no plan has built yet.
    pub fn needs_graph(&self, method: Method, include_graph: bool) -> bool {
        let graph_search = matches!(method, Method::Graph(_)) || self.mesh_stats().is_none();
        (graph_search || include_graph) && self.graph.get().is_none()
    }

    /// Joins the build of the visibility graph in flight, or finds it built, or makes the
    /// caller the one to run it ([`Space::build_graph`]).
    pub fn join_graph(&self) -> Joined<(), GraphShared> {
        self.graph_flight
            .join(&(), || self.graph_if_built().map(|g| Ok((g, 0.0))))
    }

    /// Runs a shared build of the visibility graph (on every core, until every waiter has
    /// gone) and hands it, kept first, or the error to its waiters; the graph or the error.
    pub fn build_graph(&self, build: GraphBuild) -> GraphShared {
        let started = Instant::now();
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let result = match ConfigSpace::from_free_space(self.free(), threads, build.cancel()) {
            Ok(graph) => {
                let graph = self.graph.get_or_init(|| Arc::new(graph)).clone();
                Ok((graph, started.elapsed().as_secs_f64()))
            }
            Err(_cancelled) => Err(Arc::new(PlannerError::Cancelled)),
        };
        build.finish(result.clone());
        result
    }

    /// A shortest path from `from` to `to` by `method` (the mesh when asked and built, else
    /// the graph by A* when no algorithm was named), with the method used. A graph search
    /// needs the graph built first ([`Space::needs_graph`]; the planner does it).
    pub fn plan_until(
        &self,
        from: Point2,
        to: Point2,
        method: Method,
        cancel: &Cancel,
    ) -> Result<(PlanOutcome, Method), PlannerError> {
        let (outcome, used) = match (&self.core, method) {
            (Core::Mesh(mesh), Method::Mesh) => (mesh.plan_until(from, to, cancel), method),
            (_, method) => {
                let algorithm = match method {
                    Method::Graph(a) => a,
                    Method::Mesh => Algorithm::AStar,
                };
                let graph = self
                    .graph_if_built()
                    .expect("a graph search runs once the graph is built (Planner::search)");
                let outcome = graph.plan_until(from, to, algorithm, cancel);
                (outcome, Method::Graph(algorithm))
            }
        };
        match outcome {
            Ok(plan) => Ok((plan, used)),
            Err(QueryError::Cancelled) => Err(PlannerError::Cancelled),
            Err(e) => Err(PlannerError::Query(e)),
        }
    }

    /// An estimate of its heap memory (bytes): the mesh and free space, and the
    /// visibility graph when built (its edge list and adjacency, its nodes, and its own copy
    /// of the grown parts). O(1).
    pub fn memory_bytes(&self) -> usize {
        let graph = self.graph.get().map_or(0, |g| {
            let edge = size_of::<(u32, u32)>() + 2 * size_of::<(u32, f64)>();
            let node = size_of::<Point2>() + size_of::<u32>() + 64;
            g.edges().len() * edge + g.nodes().len() * node + self.mesh_bytes / 2
        });
        self.mesh_bytes + graph
    }
}

/// A free space's estimated heap memory (bytes): its grown parts' vertices (about three
/// copies: parts, obstacles, index).
fn free_bytes(free: &FreeSpace) -> usize {
    let stats = free.stats();
    3 * size_of::<Point2>() * stats.grown_vertices + 64 * stats.grown_parts
}

#[cfg(test)]
mod tests {
    use super::*;
    use rumbo_geometry::Footprint;
    use rumbo_geometry::rooms::{Rng, RoomSpec, room};

    fn length(o: &PlanOutcome) -> f64 {
        match o {
            PlanOutcome::Found { length, .. } => *length,
            other => panic!("{other:?}"),
        }
    }

    /// Builds the graph as the one caller of its flight.
    fn build_graph(space: &Space) -> GraphShared {
        match space.join_graph() {
            Joined::Leader(build, _waiter) => space.build_graph(build),
            Joined::Ready(value) => value,
            Joined::Waiting(_) => panic!("no other caller builds it"),
        }
    }

    /// Both methods on one space: the same lengths; the graph only once asked for.
    #[test]
    fn the_mesh_and_the_graph_on_demand_give_the_same_lengths() {
        let map = room(&mut Rng(11), &RoomSpec::default());
        let space = Space::build(&map, &Footprint::disc(0.18), &Cancel::never()).unwrap();
        assert!(space.mesh_stats().is_some());
        assert!(space.graph_if_built().is_none());
        assert!(!space.needs_graph(Method::Mesh, false));
        assert!(space.needs_graph(Method::Graph(Algorithm::Dijkstra), false));
        let free = space.free();
        let mut rng = Rng(5);
        let mut points = Vec::new();
        let (lo, hi) = free.shrunk_bounds().aabb();
        while points.len() < 40 {
            let p = Point2::new(rng.uniform(lo.x, hi.x), rng.uniform(lo.y, hi.y));
            if free.is_free(p) {
                points.push(p);
            }
        }
        let mesh_plans: Vec<PlanOutcome> = points
            .windows(2)
            .map(|w| {
                let (plan, used) = space
                    .plan_until(w[0], w[1], Method::Mesh, &Cancel::never())
                    .unwrap();
                assert_eq!(used, Method::Mesh);
                plan
            })
            .collect();
        assert!(space.graph_if_built().is_none(), "the mesh needs no graph");
        let (_, seconds) = build_graph(&space).unwrap();
        assert!(seconds > 0.0);
        assert!(!space.needs_graph(Method::Graph(Algorithm::Dijkstra), true));
        assert_eq!(build_graph(&space).unwrap().1, 0.0, "kept: not built again");
        let mut found = 0;
        for (w, mesh) in points.windows(2).zip(&mesh_plans) {
            let (graph, used) = space
                .plan_until(
                    w[0],
                    w[1],
                    Method::Graph(Algorithm::Dijkstra),
                    &Cancel::never(),
                )
                .unwrap();
            assert_eq!(used, Method::Graph(Algorithm::Dijkstra));
            match (mesh, &graph) {
                (PlanOutcome::NoPath { .. }, PlanOutcome::NoPath { .. }) => {}
                _ => {
                    let (a, b) = (length(mesh), length(&graph));
                    assert!((a - b).abs() <= 1e-9 * b.max(1.0), "mesh {a} graph {b}");
                    found += 1;
                }
            }
        }
        assert!(found > 30, "{found} of 39 found");
    }

    #[test]
    fn a_graph_build_whose_callers_have_gone_stops_and_is_not_kept() {
        let map = room(&mut Rng(3), &RoomSpec::default());
        let space = Space::build(&map, &Footprint::point(), &Cancel::never()).unwrap();
        let Joined::Leader(build, waiter) = space.join_graph() else {
            panic!("no graph yet: this caller builds it");
        };
        drop(waiter); // the only caller has gone
        assert!(matches!(
            space.build_graph(build).map_err(PlannerError::from_shared),
            Err(PlannerError::Cancelled)
        ));
        assert!(space.graph_if_built().is_none());
        assert!(space.needs_graph(Method::Mesh, true));
        let (graph, seconds) = build_graph(&space).unwrap();
        assert!(seconds > 0.0 && graph.stats().edges > 0);
    }
}
