//! `map_plan`: a `PlanRequest` through the planner exactly as its `Plan` handler runs it
//! (`convert::plan_query` → `Planner::plan` → `convert::plan_response`), and, for
//! structured inputs, the same map stored with `PutMap` and planned on by id.
//!
//! Checks, besides "never panics":
//! - a found path starts at `start`, ends at `goal`, its length is the sum of its segments
//!   and at least the straight distance, and every segment is free in the configuration
//!   space it was planned in;
//! - planning on the stored copy of a map gives the same outcome as planning on it inline,
//!   and the second plan on a stored map is a cache hit with the same outcome;
//! - the response's path and stats agree with the outcome.

use arbitrary::{Arbitrary, Unstructured};
use prost::Message;
use rumbo_edge::RawMap;
use rumbo_geometry::PlanOutcome;
use rumbo_planner::convert::{plan_query, plan_response};
use rumbo_planner::planner::{PlanReport, Planner};
use rumbo_planner::store::MapStore;
use rumbo_proto::planner::v1 as pb;

use crate::spec::{self, Budget, FootprintSpec, MapSpec, P};
use crate::{Input, input};

/// A structured plan request.
#[derive(Debug, Arbitrary)]
pub struct PlanSpec {
    pub map: MapSpec,
    pub start: Option<P>,
    pub goal: Option<P>,
    pub footprint: Option<FootprintSpec>,
    /// 0..=3 are the known algorithms; others must be refused.
    pub algorithm: u8,
    pub include_graph: bool,
    pub omit_inflated_obstacles: bool,
    /// Also store the map (`PutMap`) and plan on it by id.
    pub stored: bool,
    /// The grown obstacles' version the caller claims to hold.
    pub known_map_version: u64,
}

impl PlanSpec {
    fn request(&self) -> pb::PlanRequest {
        let mut budget = Budget(spec::MAX_VERTICES);
        let footprint = self.footprint.as_ref().map(|f| f.to_proto(&mut budget));
        let map = self.map.to_proto("fuzz", &mut budget);
        pb::PlanRequest {
            map_source: Some(pb::plan_request::MapSource::Map(map)),
            start: self.start.map(P::vec2),
            goal: self.goal.map(P::vec2),
            footprint,
            algorithm: if self.algorithm < 250 {
                i32::from(self.algorithm % 4)
            } else {
                i32::from(self.algorithm)
            },
            include_graph: self.include_graph,
            omit_inflated_obstacles: self.omit_inflated_obstacles,
            known_map_version: self.known_map_version,
        }
    }
}

pub fn run(data: &[u8]) {
    match input(data) {
        None => {}
        Some(Input::Raw(bytes)) => {
            let Ok(req) = pb::PlanRequest::decode(bytes) else {
                return;
            };
            let map = match &req.map_source {
                Some(pb::plan_request::MapSource::Map(m)) => Some(m),
                _ => None,
            };
            if spec::vertex_count(map, req.footprint.as_ref()) > spec::MAX_RAW_VERTICES
                || map.is_some_and(|m| m.obstacles.len() > spec::MAX_RAW_OBSTACLES)
            {
                return;
            }
            plan(&req, false);
        }
        Some(Input::Structured(bytes)) => {
            let Ok(s) = PlanSpec::arbitrary_take_rest(Unstructured::new(bytes)) else {
                return;
            };
            plan(&s.request(), s.stored);
        }
    }
}

/// Plans `req` as the `Plan` handler does; with `stored`, also through `PutMap` and a
/// plan by map id, which must agree.
pub fn plan(req: &pb::PlanRequest, stored: bool) {
    crate::debug(&req);
    let planner = Planner::new(MapStore::in_memory(), 4);
    let inline = handle(&planner, req);
    if !stored {
        return;
    }
    let Some(pb::plan_request::MapSource::Map(map)) = &req.map_source else {
        return;
    };
    // The in-memory store's put needs no runtime (no file to write, no etcd).
    let put = futures::executor::block_on(planner.put_map(&RawMap::from(map)));
    if put.is_ok() {
        assert!(
            rumbo_edge::map(map, "map").is_ok(),
            "PutMap stored a map that Plan refuses"
        );
        // The stored map is the validated one; it must validate again unchanged.
        let record = planner.get_map(&map.id).expect("just stored");
        let again = rumbo_planner::maps::from_record(&record).expect("stored map validates");
        assert_eq!(
            rumbo_planner::maps::to_record(&map.id, &again).obstacles,
            record.obstacles,
            "validation is not idempotent"
        );
    }
    let mut by_id = req.clone();
    by_id.map_source = Some(pb::plan_request::MapSource::MapId(map.id.clone()));
    let first = handle(&planner, &by_id);
    match (&inline, &first, &put) {
        (Some(a), Some(b), Ok(_)) => {
            assert_eq!(
                a.outcome, b.outcome,
                "stored and inline maps plan differently"
            );
            assert!(!b.cache_hit);
            let second = handle(&planner, &by_id).expect("planned once already");
            assert!(second.cache_hit, "a repeated plan must hit the cache");
            assert_eq!(second.outcome, b.outcome);
        }
        (_, Some(_), Err(e)) => panic!("planned on a map that PutMap refused: {e}"),
        _ => {}
    }
}

/// One `Plan` call: the report when the request is valid.
fn handle(planner: &Planner, req: &pb::PlanRequest) -> Option<PlanReport> {
    let wire = rumbo_planner::wire::PlanRequest::from(req.clone());
    let (query, output) = plan_query(&wire, planner, &rumbo_geometry::Cancel::never()).ok()?;
    let report = match planner.plan(&query) {
        Ok(r) => r,
        Err(e) => {
            // Errors are answers; they must render.
            let _ = e.to_string();
            return None;
        }
    };
    let response = plan_response(&report, &query, output);
    let space = report.space.free();
    match &report.outcome {
        PlanOutcome::Found {
            waypoints, length, ..
        } => {
            assert!(waypoints.len() >= 2, "{waypoints:?}");
            assert_eq!(waypoints[0], query.start);
            assert_eq!(*waypoints.last().unwrap(), query.goal);
            let sum: f64 = waypoints.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            // (Coordinates near f64::MAX give an infinite length; it must then be so.)
            assert!(
                (sum - length).abs() <= 1e-9 * sum.max(1.0) || sum == *length,
                "length {length} but segments sum to {sum}"
            );
            let straight = (query.goal - query.start).norm();
            assert!(
                *length >= straight * (1.0 - 1e-12),
                "path {length} shorter than the straight line {straight}"
            );
            for w in waypoints.windows(2) {
                assert!(
                    space.segment_is_free(w[0], w[1]),
                    "segment {:?} → {:?} of a found path is not free",
                    w[0],
                    w[1]
                );
            }
            let path = response.path.as_ref().expect("a found plan has a path");
            assert_eq!(path.waypoints.len(), waypoints.len());
            assert_eq!(path.length, *length);
        }
        PlanOutcome::NoPath { reason } => {
            assert!(!reason.is_empty());
            assert!(response.path.is_none());
            assert!(
                !space.segment_is_free(query.start, query.goal),
                "no path, but the straight segment is free"
            );
        }
    }
    if let Some(graph) = &response.graph {
        let n = graph.nodes.len() as u32;
        assert!(graph.edges.iter().all(|e| e.from_node < n && e.to_node < n));
    }
    Some(report)
}
