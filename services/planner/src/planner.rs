//! The mission planner's domain service: stored maps, the configuration-space cache and
//! shortest-path queries (thesis section 2.7). No transport types.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, RwLock};
use std::time::Instant;

use rumbo_geometry::{Algorithm, ConfigSpace, Footprint, PlanOutcome, WorkspaceMap};
use rumbo_math::Point2;

use crate::cache::{SpaceCache, SpaceKey};
use crate::error::PlannerError;
use crate::maps;
use crate::store::{MapRecord, MapStore, check_id};
use rumbo_edge::RawMap;

/// Which map a query plans on.
#[derive(Debug, Clone)]
pub enum MapSource {
    /// A stored map, by id.
    Stored(String),
    /// A map given with the request (validated, not stored, not cached).
    Inline(WorkspaceMap),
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
    /// The graph search: Dijkstra or A*.
    pub algorithm: Algorithm,
}

/// The answer to a plan request.
#[derive(Debug, Clone)]
pub struct PlanReport {
    /// The shortest path (corners in the map frame, m, and its length), or why there is none.
    pub outcome: PlanOutcome,
    /// The configuration space the plan was made in (grown obstacles, graph).
    pub space: Arc<ConfigSpace>,
    /// The map's version (0 for an inline map).
    pub map_version: u64,
    /// Whether the configuration space came from the cache.
    pub cache_hit: bool,
    /// Seconds spent growing obstacles and building the graph (0 on a cache hit).
    pub build_time: f64,
    /// Seconds spent connecting start and goal and searching.
    pub search_time: f64,
}

/// See the module documentation.
pub struct Planner {
    store: MapStore,
    cache: SpaceCache,
    /// The current version of every stored map, so that a plan on a cached configuration
    /// space does not copy the map's record out of the store just to learn its version.
    /// The store is private to the planner, so `put_map` and `delete_map` are its only
    /// writers; they run one at a time (`writes`) and update this index before returning.
    versions: RwLock<HashMap<String, u64>>,
    writes: Mutex<()>,
}

impl Planner {
    /// A planner over `store`'s maps, caching at most `cache_capacity` configuration spaces
    /// (at least one).
    pub fn new(store: MapStore, cache_capacity: usize) -> Self {
        let versions = store
            .list()
            .into_iter()
            .map(|r| (r.id, r.version))
            .collect();
        Self {
            store,
            cache: SpaceCache::new(cache_capacity),
            versions: RwLock::new(versions),
            writes: Mutex::new(()),
        }
    }

    /// The current version of a stored map.
    fn version(&self, id: &str) -> Result<u64, PlannerError> {
        let versions = self.versions.read().expect("versions lock");
        versions
            .get(id)
            .copied()
            .ok_or_else(|| PlannerError::MapNotFound(id.to_owned()))
    }

    /// Validates and stores a map under a new version.
    pub fn put_map(&self, raw: &RawMap) -> Result<MapRecord, PlannerError> {
        check_id(&raw.id)?;
        let map = rumbo_edge::validate_map(raw, "map")?;
        let record = maps::to_record(&raw.id, &map);
        let stored = {
            let _write = self.writes.lock().expect("writes lock");
            let stored = self.store.put(record)?;
            self.versions
                .write()
                .expect("versions lock")
                .insert(stored.id.clone(), stored.version);
            stored
        };
        tracing::info!(map = %stored.id, version = stored.version, obstacles = stored.obstacles.len(), "map stored");
        Ok(stored)
    }

    /// The stored map with this id, or a not-found error.
    pub fn get_map(&self, id: &str) -> Result<MapRecord, PlannerError> {
        Ok(self.store.get(id)?)
    }

    /// Every stored map, by id.
    pub fn list_maps(&self) -> Vec<MapRecord> {
        self.store.list()
    }

    /// Deletes a stored map and forgets its cached configuration spaces.
    pub fn delete_map(&self, id: &str) -> Result<(), PlannerError> {
        {
            let _write = self.writes.lock().expect("writes lock");
            self.store.delete(id)?;
            self.versions.write().expect("versions lock").remove(id);
        }
        self.cache.forget_map(id);
        tracing::info!(map = %id, "map deleted");
        Ok(())
    }

    /// The configuration space of a map source and footprint: from the cache for a stored
    /// map when possible, else built (and cached for a stored map).
    fn space(
        &self,
        source: &MapSource,
        footprint: &Footprint,
    ) -> Result<(Arc<ConfigSpace>, u64, bool, f64), PlannerError> {
        let build = |map: &WorkspaceMap| -> Result<(Arc<ConfigSpace>, f64), PlannerError> {
            let started = Instant::now();
            let space = ConfigSpace::build(map, footprint)
                .map_err(|e| rumbo_edge::geometry_error(e, "map", "footprint"))?;
            Ok((Arc::new(space), started.elapsed().as_secs_f64()))
        };
        match source {
            MapSource::Inline(map) => {
                let (space, t) = build(map)?;
                Ok((space, 0, false, t))
            }
            MapSource::Stored(id) => {
                let version = self.version(id)?;
                let key = SpaceKey {
                    map_id: id.clone(),
                    version,
                    footprint: footprint.into(),
                };
                if let Some(space) = self.cache.get(&key) {
                    return Ok((space, version, true, 0.0));
                }
                // A miss builds from the record itself (which may be newer than `version`
                // if a put raced this plan: then the space is cached under its own version).
                let record = self.store.get(id)?;
                let key = SpaceKey {
                    version: record.version,
                    ..key
                };
                let map = maps::from_record(&record)?;
                let (space, t) = build(&map)?;
                self.cache.insert(key, space.clone());
                tracing::debug!(map = %id, version = record.version, build_s = t, "configuration space built");
                Ok((space, record.version, false, t))
            }
        }
    }

    /// How many configuration spaces it keeps at most.
    pub fn cache_capacity(&self) -> usize {
        self.cache.capacity()
    }

    /// Plans the shortest collision-free path (a NO_PATH outcome is an answer, not an
    /// error).
    pub fn plan(&self, query: &PlanQuery) -> Result<PlanReport, PlannerError> {
        let (space, map_version, cache_hit, build_time) =
            self.space(&query.map, &query.footprint)?;
        let started = Instant::now();
        let outcome = space.plan(query.start, query.goal, query.algorithm)?;
        let search_time = started.elapsed().as_secs_f64();
        Ok(PlanReport {
            outcome,
            space,
            map_version,
            cache_hit,
            build_time,
            search_time,
        })
    }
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
            algorithm: Algorithm::AStar,
        }
    }

    #[test]
    fn a_repeated_plan_hits_the_cache_until_the_map_changes() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        planner.put_map(&thesis_map()).unwrap();
        let first = planner
            .plan(&query(MapSource::Stored("thesis".into())))
            .unwrap();
        assert!(!first.cache_hit);
        let second = planner
            .plan(&query(MapSource::Stored("thesis".into())))
            .unwrap();
        assert!(second.cache_hit);
        assert_eq!(second.build_time, 0.0);
        let PlanOutcome::Found { length, .. } = second.outcome else {
            panic!()
        };
        assert!((length - 2.2994373774267745).abs() < 1e-12);
        planner.put_map(&thesis_map()).unwrap();
        let third = planner
            .plan(&query(MapSource::Stored("thesis".into())))
            .unwrap();
        assert!(
            !third.cache_hit,
            "a new version is a new configuration space"
        );
        assert!(third.map_version > second.map_version);
    }

    #[test]
    fn maps_already_in_the_store_are_planned_on_and_deleted_maps_are_not() {
        let store = MapStore::in_memory();
        let map = rumbo_edge::validate_map(&thesis_map(), "map").unwrap();
        let stored = store.put(maps::to_record("thesis", &map)).unwrap();
        let planner = Planner::new(store, 4);
        let stored_query = query(MapSource::Stored("thesis".into()));
        let report = planner.plan(&stored_query).unwrap();
        assert_eq!(report.map_version, stored.version);
        assert!(planner.plan(&stored_query).unwrap().cache_hit);
        planner.delete_map("thesis").unwrap();
        assert!(matches!(
            planner.plan(&stored_query),
            Err(PlannerError::MapNotFound(_))
        ));
        let again = planner.put_map(&thesis_map()).unwrap();
        let report = planner.plan(&stored_query).unwrap();
        assert_eq!(report.map_version, again.version);
        assert!(!report.cache_hit);
    }

    #[test]
    fn unknown_maps_are_not_found() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        assert!(matches!(
            planner.plan(&query(MapSource::Stored("nope".into()))),
            Err(PlannerError::MapNotFound(_))
        ));
        assert!(matches!(
            planner.delete_map("nope"),
            Err(PlannerError::MapNotFound(_))
        ));
    }

    #[test]
    fn a_goal_inside_an_obstacle_names_it() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        let map = rumbo_edge::validate_map(&thesis_map(), "map").unwrap();
        let mut q = query(MapSource::Inline(map));
        q.goal = p(0.45, 0.0);
        let err = planner.plan(&q).unwrap_err();
        assert!(
            err.to_string().contains("goal") && err.to_string().contains("\"a\""),
            "{err}"
        );
    }
}
