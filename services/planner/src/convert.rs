//! Conversions between the contract (`rumbo.planner.v1`, `rumbo.common.v1`) and the domain,
//! with the field-naming checks of the service edge.

use rumbo_geometry::{Algorithm, ConfigSpace, Polygon};
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;

use crate::error::PlannerError;
use crate::planner::{MapSource, PlanQuery, PlanReport};
use crate::store::MapRecord;

/// The search algorithm (unspecified: A*).
pub fn algorithm(value: i32) -> Result<Algorithm, PlannerError> {
    match pb::Algorithm::try_from(value) {
        Ok(pb::Algorithm::Unspecified | pb::Algorithm::AStar) => Ok(Algorithm::AStar),
        Ok(pb::Algorithm::Dijkstra) => Ok(Algorithm::Dijkstra),
        Err(_) => Err(PlannerError::invalid(
            "algorithm",
            format!("{value} is not a known Algorithm"),
        )),
    }
}

/// What a plan's response carries besides the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Output {
    /// The visibility graph (figure 2.6).
    pub graph: bool,
    /// The grown obstacles.
    pub inflated_obstacles: bool,
    /// The stored map's version whose grown obstacles the caller already holds (0: none):
    /// while the map is at it, they are left out.
    pub known_map_version: u64,
}

impl Output {
    /// Whether a response on a map at `map_version` carries the grown obstacles.
    pub fn carries_inflated_obstacles(&self, map_version: u64) -> bool {
        self.inflated_obstacles
            && (self.known_map_version == 0 || self.known_map_version != map_version)
    }
}

/// A plan request as a query and what its response carries.
pub fn plan_query(req: &pb::PlanRequest) -> Result<(PlanQuery, Output), PlannerError> {
    let pb::PlanRequest {
        map_source,
        start,
        goal,
        footprint: fp,
        algorithm: alg,
        include_graph,
        omit_inflated_obstacles,
        known_map_version,
    } = req;
    let map = match map_source {
        None => {
            return Err(PlannerError::invalid(
                "map_source",
                "one of map_id or map is required",
            ));
        }
        Some(pb::plan_request::MapSource::MapId(id)) => MapSource::Stored(id.clone()),
        Some(pb::plan_request::MapSource::Map(m)) => MapSource::Inline(rumbo_edge::map(m, "map")?),
    };
    let query = PlanQuery {
        map,
        start: rumbo_edge::point(start.as_ref(), "start")?,
        goal: rumbo_edge::point(goal.as_ref(), "goal")?,
        footprint: rumbo_edge::footprint(fp.as_ref(), "footprint")?,
        algorithm: algorithm(*alg)?,
    };
    Ok((
        query,
        Output {
            graph: *include_graph,
            inflated_obstacles: !*omit_inflated_obstacles,
            known_map_version: *known_map_version,
        },
    ))
}

fn vec2(p: Point2) -> common::Vec2 {
    common::Vec2 { x: p.x, y: p.y }
}

/// The grown obstacles of a configuration space, as a response carries them.
pub fn inflated_obstacles(space: &ConfigSpace) -> Vec<pb::InflatedObstacle> {
    space
        .grown_obstacles()
        .iter()
        .map(|g| pb::InflatedObstacle {
            obstacle_id: g.id.clone(),
            parts: g.parts.iter().map(polygon).collect(),
        })
        .collect()
}

fn polygon(p: &Polygon) -> common::Polygon {
    common::Polygon {
        points: p.vertices().iter().map(|&v| vec2(v)).collect(),
    }
}

fn record_polygon(points: &[[f64; 2]]) -> common::Polygon {
    common::Polygon {
        points: points.iter().map(|&[x, y]| common::Vec2 { x, y }).collect(),
    }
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
            .map(|o| common::Obstacle {
                id: o.id.clone(),
                polygon: Some(record_polygon(&o.points)),
            })
            .collect(),
    }
}

/// The response of a plan.
pub fn plan_response(report: &PlanReport, query: &PlanQuery, output: Output) -> pb::PlanResponse {
    let space = &report.space;
    let stats = space.stats();
    let (outcome, reason, path, expanded) = match &report.outcome {
        rumbo_geometry::PlanOutcome::Found {
            waypoints,
            length,
            expanded,
        } => (
            pb::PlanOutcome::Found,
            String::new(),
            Some(pb::Path {
                waypoints: waypoints.iter().map(|&p| vec2(p)).collect(),
                length: *length,
            }),
            *expanded,
        ),
        rumbo_geometry::PlanOutcome::NoPath { reason } => {
            (pb::PlanOutcome::NoPath, reason.clone(), None, 0)
        }
    };
    let graph = output.graph.then(|| {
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
                    edges.push(pb::GraphEdge {
                        from_node: index,
                        to_node: k as u32,
                        length: (end - n).norm(),
                    });
                }
            }
        }
        if space.segment_is_free(query.start, query.goal) {
            let s = nodes.len() as u32 - 2;
            edges.push(pb::GraphEdge {
                from_node: s,
                to_node: s + 1,
                length: (query.start - query.goal).norm(),
            });
        }
        pb::Graph { nodes, edges }
    });
    pb::PlanResponse {
        outcome: outcome as i32,
        reason,
        path,
        inflated_obstacles: if output.carries_inflated_obstacles(report.map_version) {
            inflated_obstacles(space)
        } else {
            Vec::new()
        },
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
