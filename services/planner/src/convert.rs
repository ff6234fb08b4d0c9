//! Conversions between the contract (`rumbo.planner.v1`, `rumbo.common.v1`) and the domain,
//! with the field-naming checks of the service edge.

use rumbo_geometry::{Algorithm, Footprint, Polygon};
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;

use crate::error::PlannerError;
use crate::maps::RawMap;
use crate::planner::{MapSource, PlanQuery, PlanReport};
use crate::store::MapRecord;

fn points(polygon: Option<&common::Polygon>) -> Vec<Point2> {
    polygon.map(|p| p.points.iter().map(|v| Point2::new(v.x, v.y)).collect()).unwrap_or_default()
}

/// A contract map as raw domain input (checked by [`crate::maps::validate`]).
pub fn raw_map(map: &common::Map) -> RawMap {
    let common::Map { id, bounds, obstacles } = map;
    RawMap {
        id: id.clone(),
        bounds: points(bounds.as_ref()),
        obstacles: obstacles
            .iter()
            .map(|o| {
                let common::Obstacle { id, polygon } = o;
                (id.clone(), points(polygon.as_ref()))
            })
            .collect(),
    }
}

/// A required point; `field` names it.
pub fn point(v: Option<&common::Vec2>, field: &str) -> Result<Point2, PlannerError> {
    let v = v.ok_or_else(|| PlannerError::invalid(field, "is required"))?;
    if !(v.x.is_finite() && v.y.is_finite()) {
        return Err(PlannerError::invalid(field, format!("({}, {}) is not finite", v.x, v.y)));
    }
    Ok(Point2::new(v.x, v.y))
}

/// The robot footprint (unset: a point robot).
pub fn footprint(f: Option<&common::Footprint>) -> Result<Footprint, PlannerError> {
    let Some(common::Footprint { shape, margin }) = f else {
        return Ok(Footprint::point());
    };
    if !(margin.is_finite() && *margin >= 0.0) {
        return Err(PlannerError::invalid("footprint.margin", format!("{margin} must be finite and >= 0")));
    }
    let base = match shape {
        None => Footprint::point(),
        Some(common::footprint::Shape::Radius(r)) => {
            if !(r.is_finite() && *r >= 0.0) {
                return Err(PlannerError::invalid("footprint.radius", format!("{r} must be finite and >= 0")));
            }
            Footprint::disc(*r)
        }
        Some(common::footprint::Shape::Polygon(p)) => {
            let polygon = Polygon::new_convex(points(Some(p)))
                .map_err(|e| PlannerError::invalid("footprint.polygon", e.to_string()))?;
            Footprint::polygon(polygon)
        }
    };
    Ok(base.with_margin(*margin))
}

/// The search algorithm (unspecified: A*).
pub fn algorithm(value: i32) -> Result<Algorithm, PlannerError> {
    match pb::Algorithm::try_from(value) {
        Ok(pb::Algorithm::Unspecified | pb::Algorithm::AStar) => Ok(Algorithm::AStar),
        Ok(pb::Algorithm::Dijkstra) => Ok(Algorithm::Dijkstra),
        Err(_) => Err(PlannerError::invalid("algorithm", format!("{value} is not a known Algorithm"))),
    }
}

/// A plan request as a query, the map still to be validated for an inline map.
pub fn plan_query(req: &pb::PlanRequest) -> Result<(PlanQuery, bool), PlannerError> {
    let pb::PlanRequest { map_source, start, goal, footprint: fp, algorithm: alg, include_graph } = req;
    let map = match map_source {
        None => return Err(PlannerError::invalid("map_source", "one of map_id or map is required")),
        Some(pb::plan_request::MapSource::MapId(id)) => MapSource::Stored(id.clone()),
        Some(pb::plan_request::MapSource::Map(m)) => MapSource::Inline(crate::maps::validate(&raw_map(m), "map")?),
    };
    let query = PlanQuery {
        map,
        start: point(start.as_ref(), "start")?,
        goal: point(goal.as_ref(), "goal")?,
        footprint: footprint(fp.as_ref())?,
        algorithm: algorithm(*alg)?,
    };
    Ok((query, *include_graph))
}

fn vec2(p: Point2) -> common::Vec2 {
    common::Vec2 { x: p.x, y: p.y }
}

fn polygon(p: &Polygon) -> common::Polygon {
    common::Polygon { points: p.vertices().iter().map(|&v| vec2(v)).collect() }
}

fn record_polygon(points: &[[f64; 2]]) -> common::Polygon {
    common::Polygon { points: points.iter().map(|&[x, y]| common::Vec2 { x, y }).collect() }
}

/// Facts of a stored map.
pub fn map_info(record: &MapRecord) -> pb::MapInfo {
    pb::MapInfo {
        id: record.id.clone(),
        version: record.version,
        obstacle_count: record.obstacles.len() as u32,
        vertex_count: record.vertex_count() as u32,
    }
}

/// A stored map as a contract map.
pub fn map(record: &MapRecord) -> common::Map {
    common::Map {
        id: record.id.clone(),
        bounds: Some(record_polygon(&record.bounds)),
        obstacles: record
            .obstacles
            .iter()
            .map(|o| common::Obstacle { id: o.id.clone(), polygon: Some(record_polygon(&o.points)) })
            .collect(),
    }
}

/// The response of a plan.
pub fn plan_response(report: &PlanReport, query: &PlanQuery, include_graph: bool) -> pb::PlanResponse {
    let space = &report.space;
    let stats = space.stats();
    let (outcome, reason, path, expanded) = match &report.outcome {
        rumbo_geometry::PlanOutcome::Found { waypoints, length, expanded } => (
            pb::PlanOutcome::Found,
            String::new(),
            Some(pb::Path { waypoints: waypoints.iter().map(|&p| vec2(p)).collect(), length: *length }),
            *expanded,
        ),
        rumbo_geometry::PlanOutcome::NoPath { reason } => (pb::PlanOutcome::NoPath, reason.clone(), None, 0),
    };
    let graph = include_graph.then(|| {
        let mut nodes: Vec<common::Vec2> = space.nodes().iter().map(|&p| vec2(p)).collect();
        let mut edges: Vec<pb::GraphEdge> = space
            .edges()
            .iter()
            .map(|&(a, b)| pb::GraphEdge {
                from_node: a,
                to_node: b,
                length: (space.nodes()[a as usize] - space.nodes()[b as usize]).norm(),
            })
            .collect();
        // Start and goal, with the segments they see (drawn in figure 2.6).
        for end in [query.start, query.goal] {
            let index = nodes.len() as u32;
            nodes.push(vec2(end));
            for (k, &n) in space.nodes().iter().enumerate() {
                if space.segment_is_free(end, n) {
                    edges.push(pb::GraphEdge { from_node: index, to_node: k as u32, length: (end - n).norm() });
                }
            }
        }
        if space.segment_is_free(query.start, query.goal) {
            let s = nodes.len() as u32 - 2;
            edges.push(pb::GraphEdge { from_node: s, to_node: s + 1, length: (query.start - query.goal).norm() });
        }
        pb::Graph { nodes, edges }
    });
    pb::PlanResponse {
        outcome: outcome as i32,
        reason,
        path,
        inflated_obstacles: space
            .grown_obstacles()
            .iter()
            .map(|g| pb::InflatedObstacle { obstacle_id: g.id.clone(), parts: g.parts.iter().map(polygon).collect() })
            .collect(),
        graph,
        stats: Some(pb::PlanStats {
            nodes: stats.nodes as u32,
            edges: stats.edges as u32,
            expanded: expanded as u32,
            build_time: report.build_time,
            search_time: report.search_time,
            cache_hit: report.cache_hit,
        }),
        map_version: report.map_version,
        free_bounds: Some(polygon(space.shrunk_bounds())),
    }
}
