//! The mission planner's domain service: stored maps, the configuration-space cache and
//! shortest-path queries (thesis section 2.7). No transport types.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, LazyLock};
use std::time::{Duration, Instant};

use rumbo_geometry::{
    Cancel, Endpoint, Footprint, FreeSpace, GeometryError, PlanOutcome, QueryError, WorkspaceMap,
};
use rumbo_kit::metrics::LabeledCounter;
use rumbo_math::Point2;

use crate::cache::{FootprintKey, SpaceCache, SpaceKey};
use crate::compute::{ComputeStage, JobPanicked};
use crate::error::PlannerError;
use crate::flight::{Build, Flights, Joined, Waiter};
use crate::maps;
use crate::space::{BuildTimes, GraphBuild, GraphShared, GraphWaiter, Method, Space};
use crate::store::{MapRecord, MapStore, check_id};
use rumbo_edge::RawMap;

/// `rumbo_planner_space_builds_total{result="built"|"cancelled"|"failed"}`.
static BUILDS: LazyLock<LabeledCounter> = LazyLock::new(|| {
    LabeledCounter::new(
        "rumbo_planner_space_builds",
        "Configuration-space builds (grown obstacles and navigation mesh), by how they ended",
        "result",
        &["built", "cancelled", "failed"],
    )
});

/// `rumbo_planner_graph_builds_total{result="built"|"cancelled"}`.
static GRAPH_BUILDS: LazyLock<LabeledCounter> = LazyLock::new(|| {
    LabeledCounter::new(
        "rumbo_planner_graph_builds",
        "Visibility-graph builds (for Dijkstra, A* or include_graph), by how they ended",
        "result",
        &["built", "cancelled"],
    )
});

/// Registers the planner's build metrics (so that they are listed before the first build).
pub fn init_metrics() {
    LazyLock::force(&BUILDS);
    LazyLock::force(&GRAPH_BUILDS);
}

/// How many configuration spaces of inline maps are kept (least recently used first out).
pub const INLINE_CACHE_CAPACITY: usize = 8;

/// The most memory the configuration spaces of inline maps keep together (bytes, by
/// [`Space::memory_bytes`]): 64 MiB, a dozen spaces of a 32,400-vertex floor for a point
/// robot, one for a disc; the newest is kept whatever its size.
pub const INLINE_CACHE_BYTES: usize = 64 << 20;

/// The default of `planner.max_map_vertices`: enough for a building floor.
pub const DEFAULT_MAX_MAP_VERTICES: usize = 100_000;

/// Which map a query plans on.
#[derive(Debug, Clone)]
pub enum MapSource {
    /// A stored map, by id.
    Stored(String),
    /// A map given with the request (validated, not stored); with its content's digest
    /// ([`inline_digest`]) its configuration space is cached under it, so that the same
    /// map sent again is neither validated nor built again ([`MapSource::Cached`]).
    Inline(WorkspaceMap, Option<MapDigest>),
    /// A map given with the request whose configuration space for the query's footprint
    /// was cached (found by [`Planner::cached_inline`] before validation).
    Cached(Arc<Space>, FootprintKey),
}

/// The SHA-256 of an inline map's encoded message: equal for the same bounds, obstacles
/// and ids, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MapDigest(pub [u8; 32]);

/// The digest of an inline map's bytes (its protobuf encoding).
pub fn inline_digest(encoded: &[u8]) -> MapDigest {
    use sha2::Digest;
    MapDigest(sha2::Sha256::digest(encoded).into())
}

impl MapDigest {
    /// Its cache key: not a map id (`#` is not allowed in one).
    fn key(&self, footprint: &Footprint) -> SpaceKey {
        let hex: String = self.0.iter().map(|b| format!("{b:02x}")).collect();
        SpaceKey {
            map_id: format!("#{hex}"),
            version: 0,
            footprint: footprint.into(),
        }
    }
}

/// A validated plan request.
#[derive(Debug, Clone)]
pub struct PlanQuery {
    /// The map to plan on.
    pub map: MapSource,
    /// Where the robot's reference point starts, in the map frame (m).
    pub start: Point2,
    /// Where it must end, in the map frame (m).
    pub goal: Point2,
    /// The robot's shape, by which the obstacles are grown.
    pub footprint: Footprint,
    /// The search: on the navigation mesh, or Dijkstra or A* on the visibility graph.
    pub method: Method,
    /// Whether the response is to carry the visibility graph: the plan builds it if no plan
    /// on the space has.
    pub graph: bool,
    /// How far (m) a start that is not free may be moved to the nearest free point, the
    /// path then beginning with that short move (0: a start that is not free is an error).
    pub escape: f64,
    /// How far (m) a goal that is not free may be moved to the nearest free point, where
    /// the path then ends (0: a goal that is not free is an error).
    pub goal_escape: f64,
    /// Room (m) the path should keep from the obstacles grown by the footprint: the plan is
    /// made with the footprint's margin this much larger, a start or goal inside that room
    /// joined by a short straight move; where no such path exists, without it
    /// ([`PlanQuery::passes`]).
    pub clearance: f64,
    /// How deep (m) inside the grown obstacles a goal may be and still be reached, by a
    /// straight last move from the nearest free point (set by [`PlanQuery::passes`] for the
    /// pass with the clearance: the room itself).
    pub goal_join: f64,
}

impl PlanQuery {
    /// The passes a plan makes, each tried while the one before finds no path: with the
    /// clearance (the footprint's margin grown by it; a start or goal inside that room
    /// joined straight; the query's goal_escape not applied), then without; only the
    /// latter when the clearance is 0.
    pub fn passes(&self) -> Vec<PlanQuery> {
        let bare = PlanQuery {
            clearance: 0.0,
            goal_join: 0.0,
            ..self.clone()
        };
        if self.clearance <= 0.0 {
            return vec![bare];
        }
        let room = self.clearance + ESCAPE_CLEARANCE + 1e-3;
        let wide = PlanQuery {
            footprint: self
                .footprint
                .clone()
                .with_margin(self.footprint.margin + self.clearance),
            escape: self.escape + room,
            goal_escape: 0.0,
            goal_join: self.clearance,
            ..self.clone()
        };
        vec![wide, bare]
    }
}

/// The clearance (m) an escaped start is given: enough for a search to leave it (the
/// visibility graph's segment tests see out of it).
pub const ESCAPE_CLEARANCE: f64 = 0.005;

/// The clearance (m) an escaped goal is given: the collision guard looks one control
/// period ahead at the commanded speed before braking (0.03 m at 0.3 m/s and 10 Hz), so a
/// goal on the boundary would be stopped short of.
pub const GOAL_ESCAPE_CLEARANCE: f64 = 0.03;

/// The answer to a plan request.
#[derive(Debug, Clone)]
pub struct PlanReport {
    /// The shortest path (corners in the map frame, m, and its length), or why there is none.
    pub outcome: PlanOutcome,
    /// The configuration space the plan was made in (grown obstacles, mesh, graph if built).
    pub space: Arc<Space>,
    /// The map's version (0 for an inline map).
    pub map_version: u64,
    /// Whether the configuration space came from the cache.
    pub cache_hit: bool,
    /// Seconds this plan spent growing obstacles, triangulating and building the graph (0
    /// on a cache hit that needed nothing new).
    pub built: BuildTimes,
    /// Seconds spent connecting start and goal and searching.
    pub search_time: f64,
    /// How it searched (the graph's A* where the space has no mesh).
    pub method: Method,
    /// The room (m) the path keeps from the obstacles grown by the footprint: the query's
    /// clearance, or 0 where no path keeps it.
    pub clearance: f64,
}

/// A stored map's configuration space as a build hands it to every caller that waited.
#[derive(Clone)]
pub struct Built {
    space: Arc<Space>,
    version: u64,
}

/// What a shared build gives its waiters.
type Shared = Result<Built, Arc<PlannerError>>;

/// The build of a stored map's configuration space that one caller runs for all.
pub type SpaceBuild = Build<SpaceKey, Shared>;

/// One caller's wait for a shared build.
pub type SpaceWaiter = Waiter<SpaceKey, Shared>;

/// A plan's configuration space and where it came from.
#[derive(Clone)]
pub struct SpaceInfo {
    /// The configuration space.
    pub space: Arc<Space>,
    /// The map's version (0 for an inline map).
    pub map_version: u64,
    /// Whether it came from the cache.
    pub cache_hit: bool,
    /// Seconds the build of its visibility graph took, when the plan waited for one.
    pub graph_time: f64,
}

/// Where a plan's configuration space is ([`Planner::resolve`]).
pub enum Resolved {
    /// Ready: cached, or (an inline map) built.
    Ready(SpaceInfo),
    /// Being built for another caller too: wait for it.
    Waiting(SpaceWaiter),
    /// Not built yet: run the build ([`Planner::run_build`]) and wait for it.
    Leader(SpaceBuild, SpaceWaiter),
}

/// How the configuration-space builds of one planner ended so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BuildStats {
    /// Builds started.
    pub started: usize,
    /// Builds that finished.
    pub built: usize,
    /// Builds stopped because every caller had gone.
    pub cancelled: usize,
    /// Builds refused by the geometry (bounds, footprint).
    pub failed: usize,
    /// Builds of a visibility graph started (for a graph search or `include_graph`).
    pub graphs_started: usize,
    /// Of those, stopped because every caller had gone.
    pub graphs_cancelled: usize,
    /// Plans answered on the caller's own thread ([`plan_prepared`]).
    pub quick: usize,
    /// Plans tried there that ran over the budget ([`Planner::with_quick_budget`]) and were
    /// searched again on the compute stage.
    pub quick_over_budget: usize,
}

#[derive(Default)]
struct BuildCounters {
    started: AtomicUsize,
    built: AtomicUsize,
    cancelled: AtomicUsize,
    failed: AtomicUsize,
    graphs_started: AtomicUsize,
    graphs_cancelled: AtomicUsize,
    quick: AtomicUsize,
    quick_over_budget: AtomicUsize,
}

/// See the module documentation.
pub struct Planner {
    store: MapStore,
    cache: SpaceCache,
    /// Configuration spaces of inline maps, by content digest and footprint (its own LRU,
    /// so that inline maps never evict a stored map's space).
    inline_cache: SpaceCache,
    /// Builds of stored maps in flight, shared by their concurrent callers.
    flights: Flights<SpaceKey, Shared>,
    /// The most vertices (bounds and obstacles) a map may have.
    max_map_vertices: usize,
    /// How long a plan may search on the caller's thread ([`plan_prepared`]).
    quick_budget: Duration,
    builds: BuildCounters,
}

impl Planner {
    /// A planner over `store`'s maps, caching at most `cache_capacity` configuration spaces
    /// (at least one).
    pub fn new(store: MapStore, cache_capacity: usize) -> Self {
        Self {
            store,
            cache: SpaceCache::new(cache_capacity),
            inline_cache: SpaceCache::new(INLINE_CACHE_CAPACITY).with_max_bytes(INLINE_CACHE_BYTES),
            flights: Flights::new(),
            max_map_vertices: DEFAULT_MAX_MAP_VERTICES,
            quick_budget: QUICK_BUDGET,
            builds: BuildCounters::default(),
        }
    }

    /// Lets a plan search on the caller's own thread for at most `budget` ([`plan_prepared`];
    /// zero: never), instead of [`QUICK_BUDGET`].
    pub fn with_quick_budget(mut self, budget: Duration) -> Self {
        self.quick_budget = budget;
        self
    }

    /// Refuses maps of more than `max` vertices (bounds and obstacles) from now on.
    pub fn with_max_map_vertices(mut self, max: usize) -> Self {
        self.max_map_vertices = max;
        self
    }

    /// The most vertices (bounds and obstacles) a map may have.
    pub fn max_map_vertices(&self) -> usize {
        self.max_map_vertices
    }

    /// RESOURCE_EXHAUSTED (naming `field`, the count and the bound) for a map of more than
    /// [`Planner::max_map_vertices`] vertices. Checked before a map is validated, since
    /// validation and growth cost grows with the vertices (and the graph with their square).
    pub fn check_map_size(&self, field: &str, vertices: usize) -> Result<(), PlannerError> {
        if vertices > self.max_map_vertices {
            return Err(PlannerError::MapTooLarge {
                field: field.to_owned(),
                vertices,
                max: self.max_map_vertices,
            });
        }
        Ok(())
    }

    /// How this planner's configuration-space builds have ended so far.
    pub fn build_stats(&self) -> BuildStats {
        let b = &self.builds;
        BuildStats {
            started: b.started.load(Ordering::Relaxed),
            built: b.built.load(Ordering::Relaxed),
            cancelled: b.cancelled.load(Ordering::Relaxed),
            failed: b.failed.load(Ordering::Relaxed),
            graphs_started: b.graphs_started.load(Ordering::Relaxed),
            graphs_cancelled: b.graphs_cancelled.load(Ordering::Relaxed),
            quick: b.quick.load(Ordering::Relaxed),
            quick_over_budget: b.quick_over_budget.load(Ordering::Relaxed),
        }
    }

    /// How many builds of stored maps are in flight.
    pub fn builds_in_flight(&self) -> usize {
        self.flights.len()
    }

    /// A receiver that wakes on every change of the stored maps (a put or delete through
    /// any replica, a resynchronisation; its value: the store's revision); a mission then
    /// reads its own map's version with [`Planner::get_map`].
    pub fn watch_maps(&self) -> tokio::sync::watch::Receiver<u64> {
        self.store.watch()
    }

    /// The cached configuration space of an inline map with this digest, grown by
    /// `footprint`, if a plan built it lately ([`MapSource::Inline`]); a hit skips the
    /// map's validation and build.
    pub fn cached_inline(&self, digest: &MapDigest, footprint: &Footprint) -> Option<MapSource> {
        let space = self.inline_cache.get(&digest.key(footprint))?;
        Some(MapSource::Cached(space, footprint.into()))
    }

    /// The map store (health, description).
    pub fn store(&self) -> &MapStore {
        &self.store
    }

    /// The current version of a stored map.
    fn version(&self, id: &str) -> Result<u64, PlannerError> {
        self.store
            .version(id)
            .ok_or_else(|| PlannerError::MapNotFound(id.to_owned()))
    }

    /// The cache key of stored map `id`'s current version grown by `footprint`.
    fn stored_key(&self, id: &str, footprint: &Footprint) -> Result<SpaceKey, PlannerError> {
        Ok(SpaceKey {
            map_id: id.to_owned(),
            version: self.version(id)?,
            footprint: footprint.into(),
        })
    }

    /// Validates and stores a map under a new version ([`Planner::check_map_until`], then
    /// [`Planner::store_map`]).
    pub async fn put_map(&self, raw: &RawMap) -> Result<Arc<MapRecord>, PlannerError> {
        let record = self.check_map_until(raw, &Cancel::never())?;
        self.store_map(record).await
    }

    /// Checks a map to be stored (its id, its size, its geometry) and returns it in its
    /// stored form, unless `cancel` is set while it is validated (then
    /// [`PlannerError::Cancelled`]). CPU-bound: run it on the compute stage.
    pub fn check_map_until(
        &self,
        raw: &RawMap,
        cancel: &Cancel,
    ) -> Result<MapRecord, PlannerError> {
        check_id(&raw.id)?;
        self.check_map_size("map", maps::raw_vertices(raw))?;
        let map = rumbo_edge::validate_map_until(raw, "map", cancel)
            .map_err(|e| PlannerError::unless_cancelled(e, cancel))?;
        Ok(maps::to_record(&raw.id, &map))
    }

    /// Stores a checked map under a new version; returns once this replica serves it.
    pub async fn store_map(&self, record: MapRecord) -> Result<Arc<MapRecord>, PlannerError> {
        let stored = self.store.put(record).await?;
        tracing::info!(map = %stored.id, version = stored.version, obstacles = stored.obstacles.len(), "map stored");
        Ok(stored)
    }

    /// The stored map with this id, or a not-found error.
    pub fn get_map(&self, id: &str) -> Result<Arc<MapRecord>, PlannerError> {
        Ok(self.store.get(id)?)
    }

    /// Every stored map, by id.
    pub fn list_maps(&self) -> Vec<Arc<MapRecord>> {
        self.store.list()
    }

    /// Deletes a stored map and forgets its cached configuration spaces (another
    /// replica's delete leaves them to age out of the cache: no plan can reach them).
    pub async fn delete_map(&self, id: &str) -> Result<(), PlannerError> {
        self.store.delete(id).await?;
        self.cache.forget_map(id);
        tracing::info!(map = %id, "map deleted");
        Ok(())
    }

    /// Grows `map` by `footprint` and triangulates its free space, until `cancel` is set
    /// (then [`PlannerError::Cancelled`]); counted and timed. The visibility graph waits for
    /// a plan that asks for it ([`Space::graph`]).
    fn build_space(
        &self,
        map: &WorkspaceMap,
        footprint: &Footprint,
        cancel: &Cancel,
    ) -> Result<Arc<Space>, PlannerError> {
        self.builds.started.fetch_add(1, Ordering::Relaxed);
        let started = Instant::now();
        let built = Space::build(map, footprint, cancel);
        let seconds = started.elapsed().as_secs_f64();
        match built {
            Ok(space) => {
                self.builds.built.fetch_add(1, Ordering::Relaxed);
                BUILDS.inc("built");
                Ok(Arc::new(space))
            }
            Err(GeometryError::Cancelled) => {
                self.builds.cancelled.fetch_add(1, Ordering::Relaxed);
                BUILDS.inc("cancelled");
                let stopped_ms = cancel
                    .cancelled_at()
                    .map_or(0.0, |at| at.elapsed().as_secs_f64() * 1e3);
                tracing::info!(
                    after_s = seconds,
                    stopped_ms,
                    "configuration-space build cancelled: every caller has gone"
                );
                Err(PlannerError::Cancelled)
            }
            Err(e) => {
                self.builds.failed.fetch_add(1, Ordering::Relaxed);
                BUILDS.inc("failed");
                Err(rumbo_edge::geometry_error(e, "map", "footprint").into())
            }
        }
    }

    /// Where the configuration space of a map source and footprint is: an inline map's is
    /// built here (stopping once `cancel` is set); a stored map's comes from the cache, or
    /// from the build of its (id, version, footprint) in flight, or else from a build the
    /// caller is to run ([`Resolved::Leader`]), which every caller of the same key that
    /// comes meanwhile waits for and which is cancelled when all of them have gone.
    pub fn resolve(
        &self,
        source: &MapSource,
        footprint: &Footprint,
        cancel: &Cancel,
    ) -> Result<Resolved, PlannerError> {
        match source {
            MapSource::Inline(map, digest) => {
                let space = self.build_space(map, footprint, cancel)?;
                if let Some(digest) = digest {
                    self.inline_cache
                        .insert(digest.key(footprint), space.clone());
                }
                Ok(Resolved::Ready(SpaceInfo {
                    space,
                    map_version: 0,
                    cache_hit: false,
                    graph_time: 0.0,
                }))
            }
            MapSource::Cached(space, key) => {
                if *key != FootprintKey::from(footprint) {
                    return Err(PlannerError::invalid(
                        "footprint",
                        "differs from the one the cached inline map was looked up for",
                    ));
                }
                Ok(Resolved::Ready(SpaceInfo {
                    space: space.clone(),
                    map_version: 0,
                    cache_hit: true,
                    graph_time: 0.0,
                }))
            }
            MapSource::Stored(id) => {
                let key = self.stored_key(id, footprint)?;
                let version = key.version;
                let lookup = || {
                    self.cache
                        .get(&key)
                        .map(|space| Ok(Built { space, version }))
                };
                Ok(match self.flights.join(&key, lookup) {
                    Joined::Ready(Ok(built)) => Resolved::Ready(SpaceInfo {
                        space: built.space,
                        map_version: built.version,
                        cache_hit: true,
                        graph_time: 0.0,
                    }),
                    Joined::Ready(Err(e)) => return Err(PlannerError::from_shared(e)),
                    Joined::Waiting(waiter) => Resolved::Waiting(waiter),
                    Joined::Leader(build, waiter) => Resolved::Leader(build, waiter),
                })
            }
        }
    }

    /// The space of `source` grown by `footprint` when a cache holds it already (a stored
    /// map's current version, or an inline map found by [`Planner::cached_inline`]); starts
    /// no build and joins no flight.
    fn built_space(&self, source: &MapSource, footprint: &Footprint) -> Option<SpaceInfo> {
        let (space, map_version) = match source {
            MapSource::Inline(..) => return None,
            MapSource::Cached(space, key) => {
                (*key == FootprintKey::from(footprint)).then(|| (space.clone(), 0))?
            }
            MapSource::Stored(id) => {
                let key = self.stored_key(id, footprint).ok()?;
                (self.cache.get(&key)?, key.version)
            }
        };
        Some(SpaceInfo {
            space,
            map_version,
            cache_hit: true,
            graph_time: 0.0,
        })
    }

    /// Runs a shared build of a stored map's configuration space (grown by `footprint`,
    /// whose key it is) and hands the space, cached first, or the error to its waiters.
    pub fn run_build(&self, build: SpaceBuild, footprint: &Footprint) {
        let result = self.build_stored(&build.key().map_id, footprint, build.cancel());
        build.finish(result.map_err(Arc::new));
    }

    fn build_stored(
        &self,
        id: &str,
        footprint: &Footprint,
        cancel: &Cancel,
    ) -> Result<Built, PlannerError> {
        if cancel.is_cancelled() {
            return Err(PlannerError::Cancelled); // every caller left while it was queued
        }
        // From the record itself, which may be newer than the version the callers saw if a
        // put raced them: then the space is cached under its own version.
        let record = self.store.get(id)?;
        self.check_map_size(
            &format!("stored map {id:?}"),
            maps::record_vertices(&record),
        )?;
        let map = maps::from_record_until(&record, cancel)?;
        let space = self.build_space(&map, footprint, cancel)?;
        let key = SpaceKey {
            map_id: id.to_owned(),
            version: record.version,
            footprint: footprint.into(),
        };
        self.cache.insert(key, space.clone());
        tracing::debug!(map = %id, version = record.version, build_s = space.built.total(), "configuration space built");
        Ok(Built {
            space,
            version: record.version,
        })
    }

    /// Runs a shared build of `space`'s visibility graph ([`Space::build_graph`]), counted.
    pub fn run_graph_build(&self, space: &Space, build: GraphBuild) -> GraphShared {
        self.builds.graphs_started.fetch_add(1, Ordering::Relaxed);
        let cancel = build.cancel().clone();
        let started = Instant::now();
        let result = space.build_graph(build);
        match &result {
            Ok((graph, seconds)) => {
                GRAPH_BUILDS.inc("built");
                tracing::info!(
                    nodes = graph.stats().nodes,
                    edges = graph.stats().edges,
                    build_s = seconds,
                    "visibility graph built"
                );
            }
            Err(_) => {
                self.builds.graphs_cancelled.fetch_add(1, Ordering::Relaxed);
                GRAPH_BUILDS.inc("cancelled");
                let stopped_ms = cancel
                    .cancelled_at()
                    .map_or(0.0, |at| at.elapsed().as_secs_f64() * 1e3);
                tracing::info!(
                    after_s = started.elapsed().as_secs_f64(),
                    stopped_ms,
                    "visibility-graph build cancelled: every caller has gone"
                );
            }
        }
        result
    }

    /// Where a plan by `query` on `space` stands with the visibility graph: `None` when it
    /// needs none or it is built; else the wait for its build, which the caller's `stage`
    /// runs when no other plan is running it.
    fn graph_wait(
        self: &Arc<Self>,
        space: &Arc<Space>,
        query: &PlanQuery,
        stage: &ComputeStage,
    ) -> Option<GraphWaiter> {
        if !space.needs_graph(query.method, query.graph) {
            return None;
        }
        match space.join_graph() {
            Joined::Ready(_) => None,
            Joined::Waiting(waiter) => Some(waiter),
            Joined::Leader(build, waiter) => {
                let (planner, space) = (self.clone(), space.clone());
                // The waiters get the result.
                stage.submit(move || drop(planner.run_graph_build(&space, build)));
                Some(waiter)
            }
        }
    }

    /// The seconds a build of `space`'s visibility graph took, run on this thread when no
    /// other plan runs it, else waited for (blocking: not on a compute thread the build may
    /// be queued behind); 0 when it was built before.
    fn graph_blocking(&self, space: &Space) -> Result<f64, PlannerError> {
        let shared = match space.join_graph() {
            Joined::Ready(value) => value,
            Joined::Leader(build, _waiter) => self.run_graph_build(space, build),
            Joined::Waiting(mut waiter) => futures::executor::block_on(waiter.wait())
                .expect("the shared visibility-graph build panicked"),
        };
        Ok(shared.map_err(PlannerError::from_shared)?.1)
    }

    /// How many configuration spaces it keeps at most.
    pub fn cache_capacity(&self) -> usize {
        self.cache.capacity()
    }

    /// Plans the shortest collision-free path (a NO_PATH outcome is an answer, not an
    /// error) on this thread: builds the space here when no other caller is building it,
    /// else blocks until that build ends (so not on a compute thread, which the build may be
    /// queued behind: jobs use [`plan_in`]).
    pub fn plan(&self, query: &PlanQuery) -> Result<PlanReport, PlannerError> {
        let passes = query.passes();
        let mut result = self.plan_pass(&passes[0]);
        for pass in &passes[1..] {
            if !next_pass(result.as_ref()) {
                break;
            }
            result = self.plan_pass(pass);
        }
        result
    }

    /// One of a plan's passes ([`PlanQuery::passes`]), on this thread.
    fn plan_pass(&self, query: &PlanQuery) -> Result<PlanReport, PlannerError> {
        let info = match self.resolve(&query.map, &query.footprint, &Cancel::never())? {
            Resolved::Ready(info) => info,
            Resolved::Leader(build, mut waiter) => {
                self.run_build(build, &query.footprint);
                waited(futures::executor::block_on(waiter.wait()))?
            }
            Resolved::Waiting(mut waiter) => waited(futures::executor::block_on(waiter.wait()))?,
        };
        self.search(query, info, &Cancel::never())
    }

    /// Connects start and goal to a ready configuration space and searches, until `cancel`
    /// is set (then [`PlannerError::Cancelled`]).
    pub fn search(
        &self,
        query: &PlanQuery,
        info: SpaceInfo,
        cancel: &Cancel,
    ) -> Result<PlanReport, PlannerError> {
        let SpaceInfo {
            space,
            map_version,
            cache_hit,
            mut graph_time,
        } = info;
        if space.needs_graph(query.method, query.graph) {
            graph_time += self.graph_blocking(&space)?;
        }
        let started = Instant::now();
        let goal = if query.goal_join > 0.0 {
            join(space.free(), query.goal, query.goal_join)?
        } else {
            Target::At(resolve(
                space.free(),
                query.goal,
                Endpoint::Goal,
                query.goal_escape,
                GOAL_ESCAPE_CLEARANCE,
            )?)
        };
        let searched = search_in(&space, query, goal, cancel);
        let took = started.elapsed();
        space.note_search(took);
        let (outcome, method) = searched?;
        let search_time = took.as_secs_f64();
        let mut built = if cache_hit {
            BuildTimes::default()
        } else {
            space.built
        };
        built.graph = graph_time;
        Ok(PlanReport {
            outcome,
            space,
            map_version,
            cache_hit,
            built,
            search_time,
            method,
            clearance: query.clearance,
        })
    }
}

/// Whether a pass's result leaves the next pass (without the clearance) to try: no path,
/// or a start or goal too deep in the room the pass kept clear.
pub fn next_pass(result: Result<&PlanReport, &PlannerError>) -> bool {
    let again = match result {
        Ok(report) => !matches!(report.outcome, PlanOutcome::Found { .. }),
        Err(e) => matches!(
            e.unshared(),
            PlannerError::Query(_) | PlannerError::NotFree { .. }
        ),
    };
    if again {
        tracing::info!("no path keeps the clearance: planning without it");
    }
    again
}

/// Where a search ends.
enum Target {
    /// At this point.
    At(Point2),
    /// At the first point, then straight on to the second (a goal inside the room a pass
    /// keeps clear).
    Joined(Point2, Point2),
}

/// The goal of a pass with a clearance: itself if free; within `depth` (m) of the free
/// space, the nearest free point joined straight to it; deeper, the error (and the next
/// pass plans without the clearance).
fn join(space: &FreeSpace, goal: Point2, depth: f64) -> Result<Target, PlannerError> {
    match space.check_endpoint(Endpoint::Goal, goal) {
        Ok(()) => Ok(Target::At(goal)),
        Err(e) if space.signed_distance(goal) < -depth => Err(e.into()),
        Err(e) => match space.nearest_free(goal, depth + ESCAPE_CLEARANCE + 1e-3, ESCAPE_CLEARANCE)
        {
            Some(free) => Ok(Target::Joined(free, goal)),
            None => Err(e.into()),
        },
    }
}

/// `p` if it is free in `space`, else the nearest point within `escape` (m; 0: none
/// sought, the search names what is wrong with `p`) free with `spare` (m) to spare.
fn resolve(
    space: &FreeSpace,
    p: Point2,
    endpoint: Endpoint,
    escape: f64,
    spare: f64,
) -> Result<Point2, PlannerError> {
    match space.check_endpoint(endpoint, p) {
        Ok(()) => Ok(p),
        Err(e @ QueryError::NotFinite { .. }) => Err(e.into()),
        Err(e) if escape <= 0.0 => Err(e.into()),
        Err(e) => space
            .nearest_free(p, escape, spare)
            .inspect(|free| tracing::info!(?endpoint, from = ?(p.x, p.y), to = ?(free.x, free.y), "not free: escaping"))
            .ok_or(PlannerError::NotFree {
                endpoint,
                reason: e.to_string(),
                escape,
            }),
    }
}

/// The shortest path from the query's start (moved to the nearest free point within its
/// escape distance if it is not free, joined straight) to `goal`, until `cancel` is set;
/// with the method used.
fn search_in(
    space: &Space,
    query: &PlanQuery,
    goal: Target,
    cancel: &Cancel,
) -> Result<(PlanOutcome, Method), PlannerError> {
    let start = query.start;
    let from = resolve(
        space.free(),
        start,
        Endpoint::Start,
        query.escape,
        ESCAPE_CLEARANCE,
    )?;
    let (to, then) = match goal {
        Target::At(p) => (p, None),
        Target::Joined(p, goal) => (p, Some(goal)),
    };
    let (outcome, method) = space.plan_until(from, to, query.method, cancel)?;
    let outcome = match outcome {
        PlanOutcome::Found {
            mut waypoints,
            mut length,
            expanded,
        } => {
            if from != start {
                waypoints.insert(0, start);
                length += (from - start).norm();
            }
            if let Some(goal) = then {
                waypoints.push(goal);
                length += (goal - to).norm();
            }
            PlanOutcome::Found {
                length,
                waypoints,
                expanded,
            }
        }
        other => other,
    };
    Ok((outcome, method))
}

/// What a wait for a shared build gives; `None` (the build panicked) stays a panic on a
/// thread that plans synchronously.
fn waited(value: Option<Shared>) -> Result<SpaceInfo, PlannerError> {
    match value.expect("the shared configuration-space build panicked") {
        Ok(built) => Ok(built.into()),
        Err(e) => Err(PlannerError::from_shared(e)),
    }
}

impl From<Built> for SpaceInfo {
    /// A space a waiter got from a build (not from the cache).
    fn from(built: Built) -> Self {
        SpaceInfo {
            space: built.space,
            map_version: built.version,
            cache_hit: false,
            graph_time: 0.0,
        }
    }
}

/// What one plan's first job stopped for before searching.
enum Wait {
    /// The space, being built.
    Space(SpaceWaiter),
    /// The space's visibility graph, being built.
    Graph(SpaceInfo, GraphWaiter),
}

/// One plan's first job stopped before searching.
struct Pending<X, R> {
    wait: Wait,
    query: PlanQuery,
    extra: X,
    respond: R,
}

/// How long a plan may search on the caller's own thread before [`plan_prepared`] hands it
/// to the compute stage, by default ([`Planner::with_quick_budget`]): the caller is an
/// async worker, which must not be held long.
pub const QUICK_BUDGET: Duration = Duration::from_micros(300);

/// Plans `query`, prepared already on the caller's thread (a cheap conversion: a stored
/// map's id), like [`plan_in`]. It is first tried right there when its space is cached, it
/// needs no visibility graph that is not built yet, and its search ends within
/// the planner's budget ([`QUICK_BUDGET`]): a repeated plan then costs no hop to a compute thread and back
/// (docs/planner.md, "Quick plans"). A search that runs over the budget is started again on
/// the compute stage, and the space's next plans go there at once while its last search
/// took longer than the budget; the answer is the same either way.
pub async fn plan_prepared<X, T>(
    planner: &Arc<Planner>,
    compute: &ComputeStage,
    query: PlanQuery,
    extra: X,
    respond: impl FnOnce(&PlanReport, &PlanQuery, X) -> T + Send + 'static,
) -> Result<Result<T, PlannerError>, JobPanicked>
where
    X: Send + 'static,
    T: Send + 'static,
{
    if let Some(info) = planner.built_space(&query.map, &query.footprint)
        && !info.space.needs_graph(query.method, query.graph)
        && info.space.last_search() < planner.quick_budget
    {
        let budget = Cancel::until(Instant::now() + planner.quick_budget);
        match planner.search(&query, info, &budget) {
            Err(PlannerError::Cancelled) => {
                planner
                    .builds
                    .quick_over_budget
                    .fetch_add(1, Ordering::Relaxed);
            }
            done => {
                planner.builds.quick.fetch_add(1, Ordering::Relaxed);
                return Ok(done.map(|report| respond(&report, &query, extra)));
            }
        }
    }
    plan_in(planner, compute, move |_, _| Ok((query, extra)), respond).await
}

/// Plans through the compute stage, sharing builds with concurrent callers and stopping
/// work for callers who have gone (docs/planner.md, "Callers who leave"). A first job runs
/// `prepare` (the request's conversion: it gives the query and what `respond` needs
/// besides the report; its token is set when this future is dropped) and resolves the
/// space: on a cache hit it also searches and responds, so a repeated plan is one job.
/// Otherwise an inline map is built in that job, which stops when this future is dropped;
/// a stored map's build is its own job, shared by every concurrent caller of its (id,
/// version, footprint) and cancelled when the last of them has gone; so is the build of a
/// space's visibility graph when the plan needs it (a graph search, `include_graph`); the
/// search and `respond` are then a last job.
pub async fn plan_in<X, T>(
    planner: &Arc<Planner>,
    compute: &ComputeStage,
    prepare: impl FnOnce(&Planner, &Cancel) -> Result<(PlanQuery, X), PlannerError> + Send + 'static,
    respond: impl FnOnce(&PlanReport, &PlanQuery, X) -> T + Send + 'static,
) -> Result<Result<T, PlannerError>, JobPanicked>
where
    X: Send + 'static,
    T: Send + 'static,
{
    let (first_planner, stage) = (planner.clone(), compute.clone());
    let first = compute
        .run_cancellable(move |cancel| {
            let planner = first_planner;
            let (query, extra) = prepare(&planner, cancel)?;
            let wait = match planner.resolve(&query.map, &query.footprint, cancel)? {
                Resolved::Ready(info) => match planner.graph_wait(&info.space, &query, &stage) {
                    None => {
                        let report = planner.search(&query, info, cancel)?;
                        return Ok(Ok(respond(&report, &query, extra)));
                    }
                    Some(waiter) => Wait::Graph(info, waiter),
                },
                Resolved::Waiting(waiter) => Wait::Space(waiter),
                Resolved::Leader(build, waiter) => {
                    let (builder, footprint) = (planner.clone(), query.footprint.clone());
                    stage.submit(move || builder.run_build(build, &footprint));
                    Wait::Space(waiter)
                }
            };
            Ok(Err(Pending {
                wait,
                query,
                extra,
                respond,
            }))
        })
        .await?;
    let Pending {
        wait,
        query,
        extra,
        respond,
    } = match first {
        Err(e) => return Ok(Err(e)),
        Ok(Ok(answer)) => return Ok(Ok(answer)),
        Ok(Err(pending)) => pending,
    };
    let graph_wait = match wait {
        Wait::Space(mut waiter) => {
            let info = match waiter.wait().await.ok_or(JobPanicked)? {
                Ok(built) => SpaceInfo::from(built),
                Err(e) => return Ok(Err(PlannerError::from_shared(e))),
            };
            drop(waiter);
            let graph = planner.graph_wait(&info.space, &query, compute);
            (info, graph)
        }
        Wait::Graph(info, waiter) => (info, Some(waiter)),
    };
    let info = match graph_wait {
        (info, None) => info,
        (mut info, Some(mut waiter)) => {
            match waiter.wait().await.ok_or(JobPanicked)? {
                Ok((_, seconds)) => info.graph_time = seconds,
                Err(e) => return Ok(Err(PlannerError::from_shared(e))),
            }
            info
        }
    };
    let planner = planner.clone();
    compute
        .run_cancellable(move |cancel| {
            let report = planner.search(&query, info, cancel)?;
            Ok(respond(&report, &query, extra))
        })
        .await
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    fn thesis_map() -> RawMap {
        RawMap {
            id: "thesis".into(),
            bounds: vec![p(-2.0, -2.0), p(2.0, -2.0), p(2.0, 2.0), p(-2.0, 2.0)],
            obstacles: vec![
                (
                    "a".into(),
                    vec![p(0.35, -0.30), p(0.70, 0.05), p(0.30, 0.25)],
                ),
                (
                    "b".into(),
                    vec![p(-0.55, -0.20), p(-0.15, -0.25), p(-0.35, 0.30)],
                ),
            ],
        }
    }

    fn query(map: MapSource) -> PlanQuery {
        PlanQuery {
            map,
            start: p(1.2, 0.0),
            goal: p(-1.0, 0.0),
            footprint: Footprint::point(),
            method: Method::Mesh,
            graph: false,
            escape: 0.0,

            goal_escape: 0.0,

            clearance: 0.0,

            goal_join: 0.0,
        }
    }

    /// Issue #18: a start inside a grown obstacle (a robot pushed into it) or outside the
    /// shrunk bounds (parked against a wall) plans a first short move to the nearest free
    /// point within the escape distance; beyond it the error names the distance.
    #[tokio::test]
    async fn a_start_that_is_not_free_escapes_within_one_footprint() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        planner.put_map(&thesis_map()).await.unwrap();
        let footprint = Footprint::disc(0.18);
        for start in [p(0.2, 0.0), p(1.9, 0.0), p(-1.9, -1.9)] {
            let mut q = query(MapSource::Stored("thesis".into()));
            q.start = start;
            q.footprint = footprint.clone();
            let Err(PlannerError::Query(_)) = planner.plan(&q) else {
                panic!("{start:?} should not be free")
            };
            q.escape = footprint.reach();
            let report = planner.plan(&q).unwrap();
            let PlanOutcome::Found {
                waypoints, length, ..
            } = &report.outcome
            else {
                panic!("{:?}", report.outcome)
            };
            assert_eq!(waypoints[0], start);
            let first = waypoints[1];
            assert!(report.space.free().is_free(first), "{first:?}");
            let moved = (first - start).norm();
            assert!(moved <= q.escape, "{moved}");
            let total: f64 = waypoints.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            assert!((total - length).abs() < 1e-9);
            // Nearest: no free point closer on a finer ring search, beyond the search's
            // resolution (its 5 mm clearance and ring step, 4.4 % of the radius between its
            // 72 directions).
            let slack = ESCAPE_CLEARANCE + 0.005 + 0.045 * moved;
            let closer = (1..=200).any(|k| {
                let r = moved * f64::from(k) / 200.0 - slack;
                (0..720).any(|i| {
                    let a = std::f64::consts::TAU * f64::from(i) / 720.0;
                    r > 0.0
                        && report
                            .space
                            .free()
                            .is_free(p(start.x + r * a.cos(), start.y + r * a.sin()))
                })
            });
            assert!(
                !closer,
                "{start:?}: a free point nearer than {moved} - {slack}"
            );
        }
        // Too deep: the error says so, naming the distance.
        let mut q = query(MapSource::Stored("thesis".into()));
        q.start = p(0.45, -0.05);
        q.footprint = Footprint::disc(0.18);
        q.escape = 0.02;
        let err = planner.plan(&q).unwrap_err();
        assert!(err.to_string().contains("escape distance 0.02 m"), "{err}");
    }

    #[tokio::test]
    async fn a_repeated_plan_hits_the_cache_until_the_map_changes() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        planner.put_map(&thesis_map()).await.unwrap();
        let first = planner
            .plan(&query(MapSource::Stored("thesis".into())))
            .unwrap();
        assert!(!first.cache_hit);
        let second = planner
            .plan(&query(MapSource::Stored("thesis".into())))
            .unwrap();
        assert!(second.cache_hit);
        assert_eq!(second.built, BuildTimes::default());
        let PlanOutcome::Found { length, .. } = second.outcome else {
            panic!()
        };
        assert!((length - 2.2994373774267745).abs() < 1e-12);
        planner.put_map(&thesis_map()).await.unwrap();
        let third = planner
            .plan(&query(MapSource::Stored("thesis".into())))
            .unwrap();
        assert!(
            !third.cache_hit,
            "a new version is a new configuration space"
        );
        assert!(third.map_version > second.map_version);
    }

    #[tokio::test]
    async fn maps_already_in_the_store_are_planned_on_and_deleted_maps_are_not() {
        let store = MapStore::in_memory();
        let map = rumbo_edge::validate_map(&thesis_map(), "map").unwrap();
        let stored = store.put(maps::to_record("thesis", &map)).await.unwrap();
        let planner = Planner::new(store, 4);
        let stored_query = query(MapSource::Stored("thesis".into()));
        let report = planner.plan(&stored_query).unwrap();
        assert_eq!(report.map_version, stored.version);
        assert!(planner.plan(&stored_query).unwrap().cache_hit);
        planner.delete_map("thesis").await.unwrap();
        assert!(matches!(
            planner.plan(&stored_query),
            Err(PlannerError::MapNotFound(_))
        ));
        let again = planner.put_map(&thesis_map()).await.unwrap();
        let report = planner.plan(&stored_query).unwrap();
        assert_eq!(report.map_version, again.version);
        assert!(!report.cache_hit);
    }

    #[tokio::test]
    async fn unknown_maps_are_not_found() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        assert!(matches!(
            planner.plan(&query(MapSource::Stored("nope".into()))),
            Err(PlannerError::MapNotFound(_))
        ));
        assert!(matches!(
            planner.delete_map("nope").await,
            Err(PlannerError::MapNotFound(_))
        ));
    }

    #[test]
    fn a_goal_inside_an_obstacle_names_it() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        let map = rumbo_edge::validate_map(&thesis_map(), "map").unwrap();
        let mut q = query(MapSource::Inline(map, None));
        q.goal = p(0.45, 0.0);
        let err = planner.plan(&q).unwrap_err();
        assert!(
            err.to_string().contains("goal") && err.to_string().contains("\"a\""),
            "{err}"
        );
    }

    /// A stored form of a workspace.
    fn raw(id: &str, map: &WorkspaceMap) -> RawMap {
        RawMap {
            id: id.into(),
            bounds: map.bounds.vertices().to_vec(),
            obstacles: map
                .obstacles
                .iter()
                .map(|(i, p)| (i.clone(), p.vertices().to_vec()))
                .collect(),
        }
    }

    /// A plan on the stored square grid "grid" from its lower-left to its upper-right corner.
    fn grid_query(columns: usize, rows: usize) -> PlanQuery {
        PlanQuery {
            map: MapSource::Stored("grid".into()),
            start: p(0.1, 0.1),
            goal: p(columns as f64 - 0.1, rows as f64 - 0.1),
            footprint: Footprint::disc(0.05),
            method: Method::Mesh,
            graph: false,
            escape: 0.0,

            goal_escape: 0.0,

            clearance: 0.0,

            goal_join: 0.0,
        }
    }

    /// A plan through the compute stage answering (cache hit, path length).
    fn plan_future(
        planner: &Arc<Planner>,
        stage: &ComputeStage,
        query: &PlanQuery,
    ) -> impl Future<Output = Result<Result<(bool, f64), PlannerError>, JobPanicked>> + use<> {
        let (planner, stage, query) = (planner.clone(), stage.clone(), query.clone());
        async move {
            plan_in(
                &planner,
                &stage,
                move |_, _| Ok((query, ())),
                |report, _, ()| match report.outcome {
                    PlanOutcome::Found { length, .. } => (report.cache_hit, length),
                    PlanOutcome::NoPath { .. } => (report.cache_hit, f64::NAN),
                },
            )
            .await
        }
    }

    /// A plan prepared on the caller's thread (`plan_prepared`): searched there once its
    /// space is cached and while its search is within the budget; over the budget (here
    /// zero), on the compute stage with the same answer; a first plan builds as `plan_in`.
    #[tokio::test]
    async fn prepared_plans_search_on_the_callers_thread_within_the_budget() {
        let answer = |report: &PlanReport, _: &PlanQuery, ()| match report.outcome {
            PlanOutcome::Found { length, .. } => (report.cache_hit, length),
            PlanOutcome::NoPath { .. } => (report.cache_hit, f64::NAN),
        };
        let stage = ComputeStage::new(1);
        let mut lengths = Vec::new();
        for budget in [QUICK_BUDGET * 1000, Duration::from_nanos(1)] {
            let planner =
                Arc::new(Planner::new(MapStore::in_memory(), 4).with_quick_budget(budget));
            planner
                .put_map(&raw("grid", &rumbo_geometry::rooms::square_grid(12, 10)))
                .await
                .unwrap();
            let query = grid_query(12, 10);
            let plan = async || {
                plan_prepared(&planner, &stage, query.clone(), (), answer)
                    .await
                    .unwrap()
                    .unwrap()
            };
            let (first_hit, first) = plan().await;
            assert!(!first_hit && first.is_finite());
            let stats = planner.build_stats();
            assert_eq!(
                (stats.built, stats.quick, stats.quick_over_budget),
                (1, 0, 0)
            );
            // As if the first search had been short: the next plan tries.
            let space = planner
                .built_space(&query.map, &query.footprint)
                .unwrap()
                .space;
            space.note_search(Duration::ZERO);
            let tiny = budget < QUICK_BUDGET;
            for k in 1..=3 {
                assert_eq!(plan().await, (true, first));
                let stats = planner.build_stats();
                let (quick, over) = if tiny { (0, 1) } else { (k, 0) };
                // Over the budget once; the space's last search then says it is long.
                assert_eq!(
                    (stats.quick, stats.quick_over_budget),
                    (quick, over),
                    "plan {k}"
                );
            }
            assert_eq!(planner.build_stats().built, 1);
            lengths.push(first);
        }
        assert_eq!(lengths[0], lengths[1]);
    }

    /// Issue #19: concurrent plans of one (map, version, footprint) wait for one build.
    #[tokio::test]
    async fn concurrent_plans_of_one_map_share_one_build() {
        let planner = Arc::new(Planner::new(MapStore::in_memory(), 4));
        planner
            .put_map(&raw("grid", &rumbo_geometry::rooms::square_grid(12, 10)))
            .await
            .unwrap();
        let query = grid_query(12, 10);
        // One compute thread, held: every plan's first job is queued before the build.
        let stage = ComputeStage::new(1);
        let (release, held) = std::sync::mpsc::channel::<()>();
        let mut holder = Box::pin(stage.run(move || held.recv().unwrap()));
        assert!(futures::poll!(&mut holder).is_pending());
        let mut plans: Vec<_> = (0..4)
            .map(|_| Box::pin(plan_future(&planner, &stage, &query)))
            .collect();
        for plan in &mut plans {
            assert!(futures::poll!(plan).is_pending());
        }
        release.send(()).unwrap();
        holder.await.unwrap();
        let answers: Vec<(bool, f64)> = futures::future::join_all(plans)
            .await
            .into_iter()
            .map(|a| a.unwrap().unwrap())
            .collect();
        assert_eq!(
            planner.build_stats(),
            BuildStats {
                started: 1,
                built: 1,
                ..Default::default()
            }
        );
        assert!(answers.iter().all(|&(hit, _)| !hit), "{answers:?}");
        assert!(answers[0].1.is_finite());
        assert!(
            answers.iter().all(|&(_, l)| l == answers[0].1),
            "{answers:?}"
        );
        assert_eq!(planner.builds_in_flight(), 0);
        // The build filled the cache for the next plan.
        let (hit, length) = plan_future(&planner, &stage, &query)
            .await
            .unwrap()
            .unwrap();
        assert!(hit);
        assert_eq!(length, answers[0].1);
        assert_eq!(planner.build_stats().started, 1);
    }

    /// Issue #19: a shared build goes on while one caller waits, and stops within
    /// milliseconds once the last has gone (asserted under 1 s; the figure is printed): the
    /// visibility graph a graph search needs (most of a minute on 14,400 vertices; the
    /// space's own build, the mesh, is over in well under a second).
    #[tokio::test]
    async fn a_build_stops_when_every_caller_has_gone() {
        let planner = Arc::new(Planner::new(MapStore::in_memory(), 4));
        planner
            .put_map(&raw("grid", &rumbo_geometry::rooms::square_grid(60, 60)))
            .await
            .unwrap();
        let mut query = grid_query(60, 60);
        query.method = Method::Graph(rumbo_geometry::Algorithm::AStar);
        let stage = ComputeStage::new(2);
        let mut first = Box::pin(plan_future(&planner, &stage, &query));
        let mut second = Box::pin(plan_future(&planner, &stage, &query));
        let waited = Instant::now();
        while planner.build_stats().graphs_started == 0 {
            assert!(futures::poll!(&mut first).is_pending());
            assert!(futures::poll!(&mut second).is_pending());
            assert!(
                waited.elapsed().as_secs() < 20,
                "the graph build never started"
            );
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        // Both callers keep being polled, so that the second one, which waited for the
        // space's build, joins the graph's flight too before the first one leaves.
        for _ in 0..200 {
            assert!(futures::poll!(&mut first).is_pending());
            assert!(futures::poll!(&mut second).is_pending());
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        drop(first);
        for _ in 0..200 {
            assert!(futures::poll!(&mut second).is_pending());
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        assert_eq!(
            planner.build_stats().graphs_cancelled,
            0,
            "one caller still waits"
        );
        drop(second);
        let left = Instant::now();
        while planner.build_stats().graphs_cancelled == 0 {
            assert!(left.elapsed().as_secs() < 20, "the build did not stop");
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        let stopped = left.elapsed();
        eprintln!("the shared graph build stopped {stopped:?} after its last caller left");
        assert!(stopped < std::time::Duration::from_secs(1), "{stopped:?}");
        assert_eq!(
            planner.build_stats(),
            BuildStats {
                started: 1,
                built: 1,
                graphs_started: 1,
                graphs_cancelled: 1,
                ..Default::default()
            }
        );
        assert_eq!(planner.builds_in_flight(), 0);
        // Both compute threads are free again.
        let (a, b) = tokio::join!(stage.run(|| 1), stage.run(|| 2));
        assert_eq!((a.unwrap(), b.unwrap()), (1, 2));
    }

    /// An inline map's build runs in its caller's job, its graph in a job of its own, which
    /// stops when that caller goes.
    #[tokio::test]
    async fn an_inline_build_stops_when_its_caller_has_gone() {
        let planner = Arc::new(Planner::new(MapStore::in_memory(), 4));
        let mut query = grid_query(60, 60);
        query.map = MapSource::Inline(rumbo_geometry::rooms::square_grid(60, 60), None);
        // The graph (most of a minute) for the response, on a mesh search.
        query.graph = true;
        let stage = ComputeStage::new(1);
        let mut plan = Box::pin(plan_future(&planner, &stage, &query));
        let waited = Instant::now();
        while planner.build_stats().graphs_started == 0 {
            assert!(futures::poll!(&mut plan).is_pending());
            assert!(
                waited.elapsed().as_secs() < 20,
                "the graph build never started"
            );
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        drop(plan);
        let left = Instant::now();
        // The thread is free once the build has stopped.
        assert_eq!(stage.run(|| 3).await.unwrap(), 3);
        let stopped = left.elapsed();
        eprintln!("the inline map's graph build stopped {stopped:?} after its caller left");
        assert!(stopped < std::time::Duration::from_secs(1), "{stopped:?}");
        assert_eq!(planner.build_stats().graphs_cancelled, 1);
        assert_eq!(
            planner.build_stats().cancelled,
            0,
            "the space itself was built"
        );
    }

    /// A put whose caller has gone while its map is validated checks nothing more (and so
    /// stores nothing: the handler stores only a checked map).
    #[test]
    fn a_cancelled_put_stores_nothing() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        let gone = Cancel::new();
        gone.cancel();
        let grid = raw("grid", &rumbo_geometry::rooms::square_grid(5, 5));
        assert!(matches!(
            planner.check_map_until(&grid, &gone),
            Err(PlannerError::Cancelled)
        ));
        assert!(planner.list_maps().is_empty());
        assert!(planner.check_map_until(&grid, &Cancel::new()).is_ok());
    }

    /// Issue #19: maps of more vertices than the bound are refused wherever they enter the
    /// planner, naming the bound and the count (RESOURCE_EXHAUSTED: `error.rs`); a map at
    /// the bound is accepted.
    #[tokio::test]
    async fn maps_beyond_the_vertex_bound_are_refused() {
        // 25 squares and the bounds: 104 vertices.
        let grid = raw("grid", &rumbo_geometry::rooms::square_grid(5, 5));
        let expect = |err: PlannerError, field: &str| {
            assert!(
                matches!(
                    err.unshared(),
                    PlannerError::MapTooLarge {
                        vertices: 104,
                        max: 103,
                        ..
                    }
                ),
                "{err:?}"
            );
            assert_eq!(
                err.to_string(),
                format!(
                    "{field}: 104 vertices (bounds and obstacles) exceed this planner's bound \
                     of 103 (planner.max_map_vertices)"
                )
            );
        };
        let planner = Planner::new(MapStore::in_memory(), 4).with_max_map_vertices(103);
        expect(planner.put_map(&grid).await.unwrap_err(), "map");
        assert!(planner.list_maps().is_empty());
        // A map stored before the bound was lowered is refused when it is planned on.
        let store = MapStore::in_memory();
        let valid = rumbo_edge::validate_map(&grid, "map").unwrap();
        store.put(maps::to_record("grid", &valid)).await.unwrap();
        let planner = Planner::new(store, 4).with_max_map_vertices(103);
        expect(
            planner.plan(&grid_query(5, 5)).unwrap_err(),
            "stored map \"grid\"",
        );
        assert_eq!(planner.build_stats().started, 0, "refused before building");
        // At the bound: accepted.
        let planner = planner.with_max_map_vertices(104);
        assert!(planner.plan(&grid_query(5, 5)).is_ok());
        planner.put_map(&grid).await.unwrap();
    }

    fn waypoints(report: &PlanReport) -> &[Point2] {
        match &report.outcome {
            PlanOutcome::Found { waypoints, .. } => waypoints,
            other => panic!("{other:?}"),
        }
    }

    /// Every centimetre of the path keeps at least `room` (m) from the obstacles of `space`
    /// (signed distance), except within `skip` of its ends.
    fn min_room(space: &FreeSpace, path: &[Point2], skip: f64) -> f64 {
        let (a, b) = (path[0], path[path.len() - 1]);
        path.windows(2)
            .flat_map(|w| {
                let n = ((w[1] - w[0]).norm() / 0.01).ceil().max(1.0) as usize;
                (0..=n).map(move |k| w[0] + (w[1] - w[0]) * (k as f64 / n as f64))
            })
            .filter(|q| (q - a).norm() > skip && (q - b).norm() > skip)
            .map(|q| space.signed_distance(q))
            .fold(f64::INFINITY, f64::min)
    }

    /// Issue #18: a mission's plan keeps its clearance from the obstacles grown by the
    /// footprint where a path can; through a gap too narrow for it, it plans without; a
    /// goal inside the room (free for the footprint) is joined by a short straight move.
    #[tokio::test]
    async fn a_plan_keeps_its_clearance_where_it_can() {
        let planner = Planner::new(MapStore::in_memory(), 8);
        planner.put_map(&thesis_map()).await.unwrap();
        let footprint = Footprint::disc(0.18);
        let bare = FreeSpace::build(
            &rumbo_edge::validate_map(&thesis_map(), "map").unwrap(),
            &footprint,
        )
        .unwrap();
        let mut q = query(MapSource::Stored("thesis".into()));
        q.footprint = footprint.clone();
        let tight = planner.plan(&q).unwrap();
        q.clearance = 0.05;
        let roomy = planner.plan(&q).unwrap();
        assert_eq!(roomy.clearance, 0.05);
        assert!(
            min_room(&bare, waypoints(&tight), 0.0) < 1e-6,
            "the thesis's path touches"
        );
        // Within the discs' polygon approximations (at most 1 % of the radius each).
        let room = min_room(&bare, waypoints(&roomy), 0.0);
        assert!(room >= 0.05 - 0.003, "{room}");
        // A goal 2 cm from the wall (free for the disc, inside the room): joined straight.
        q.goal = p(-1.80, 0.5);
        let near = planner.plan(&q).unwrap();
        assert_eq!(near.clearance, 0.05);
        let w = waypoints(&near);
        assert_eq!(*w.last().unwrap(), q.goal);
        assert!((w[w.len() - 2] - q.goal).norm() <= 0.05 + ESCAPE_CLEARANCE + 2e-3);
        assert!(min_room(&bare, w, 0.06) >= 0.05 - 0.003);

        // A gap of 0.40 m: the disc (0.36 m) passes, not with 2 x 0.05 m more.
        let gap = RawMap {
            id: "gap".into(),
            bounds: vec![p(-2.0, -1.0), p(2.0, -1.0), p(2.0, 1.0), p(-2.0, 1.0)],
            obstacles: vec![
                (
                    "low".into(),
                    vec![p(-0.1, -1.0), p(0.1, -1.0), p(0.1, -0.2), p(-0.1, -0.2)],
                ),
                (
                    "high".into(),
                    vec![p(-0.1, 0.2), p(0.1, 0.2), p(0.1, 1.0), p(-0.1, 1.0)],
                ),
            ],
        };
        planner.put_map(&gap).await.unwrap();
        let mut q = query(MapSource::Stored("gap".into()));
        q.footprint = footprint;
        q.start = p(-1.0, 0.0);
        q.goal = p(1.0, 0.0);
        q.clearance = 0.05;
        let through = planner.plan(&q).unwrap();
        assert_eq!(through.clearance, 0.0);
        assert!(matches!(through.outcome, PlanOutcome::Found { .. }));
    }

    /// Issue #18: a goal a little inside a grown obstacle or outside the shrunk bounds
    /// moves to the nearest free point within goal_escape, where the path ends; beyond it,
    /// the error names the goal and the distance.
    #[tokio::test]
    async fn a_goal_that_is_not_free_escapes_within_goal_escape() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        planner.put_map(&thesis_map()).await.unwrap();
        let mut q = query(MapSource::Stored("thesis".into()));
        q.footprint = Footprint::disc(0.18);
        q.goal = p(-1.9, 0.0); // 8 cm beyond the bounds shrunk by the disc
        let Err(PlannerError::Query(e)) = planner.plan(&q) else {
            panic!("the goal is not free")
        };
        assert!(e.to_string().starts_with("goal"), "{e}");
        q.goal_escape = 0.02;
        let err = planner.plan(&q).unwrap_err();
        assert!(
            matches!(
                err,
                PlannerError::NotFree {
                    endpoint: Endpoint::Goal,
                    ..
                }
            ) && err.to_string().contains("escape distance 0.02 m"),
            "{err}"
        );
        q.goal_escape = 0.2;
        for clearance in [0.0, 0.05] {
            q.clearance = clearance;
            let report = planner.plan(&q).unwrap();
            let end = *waypoints(&report).last().unwrap();
            // Free with GOAL_ESCAPE_CLEARANCE to spare, within the ring search's 5 mm.
            assert!(end.x >= -1.79 - 1e-9 && end.x <= -1.785, "{end:?}");
            assert!((end.y - 0.0).abs() < 0.01, "{end:?}");
            // A goal moved by goal_escape is planned without the clearance (the pass that
            // keeps it joins only goals free for the footprint itself).
            assert_eq!(report.clearance, 0.0);
        }
    }
}
