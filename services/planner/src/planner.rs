//! The mission planner's domain service: stored maps, the configuration-space cache and
//! shortest-path queries (thesis section 2.7). No transport types.

use std::sync::Arc;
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
    pub map: MapSource,
    pub start: Point2,
    pub goal: Point2,
    pub footprint: Footprint,
    pub algorithm: Algorithm,
}

/// The answer to a plan request.
#[derive(Debug, Clone)]
pub struct PlanReport {
    pub outcome: PlanOutcome,
    /// The configuration space the plan was made in (grown obstacles, graph).
    pub space: Arc<ConfigSpace>,
    /// The map's version (0 for an inline map).
    pub map_version: u64,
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
}

impl Planner {
    pub fn new(store: MapStore, cache_capacity: usize) -> Self {
        Self {
            store,
            cache: SpaceCache::new(cache_capacity),
        }
    }

    /// Validates and stores a map under a new version.
    pub fn put_map(&self, raw: &RawMap) -> Result<MapRecord, PlannerError> {
        check_id(&raw.id).map_err(|m| PlannerError::invalid("map.id", m))?;
        let map = rumbo_edge::validate_map(raw, "map")?;
        let stored = self.store.put(maps::to_record(&raw.id, &map))?;
        tracing::info!(map = %stored.id, version = stored.version, obstacles = stored.obstacles.len(), "map stored");
        Ok(stored)
    }

    pub fn get_map(&self, id: &str) -> Result<MapRecord, PlannerError> {
        Ok(self.store.get(id)?)
    }

    pub fn list_maps(&self) -> Vec<MapRecord> {
        self.store.list()
    }

    pub fn delete_map(&self, id: &str) -> Result<(), PlannerError> {
        self.store.delete(id)?;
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
                let record = self.store.get(id)?;
                let key = SpaceKey {
                    map_id: id.clone(),
                    version: record.version,
                    footprint: footprint.into(),
                };
                if let Some(space) = self.cache.get(&key) {
                    return Ok((space, record.version, true, 0.0));
                }
                let map = maps::from_record(&record)?;
                let (space, t) = build(&map)?;
                self.cache.insert(key, space.clone());
                tracing::debug!(map = %id, version = record.version, build_s = t, "configuration space built");
                Ok((space, record.version, false, t))
            }
        }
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
