//! Conversions between the contract (`rumbo.planner.v1`, `rumbo.common.v1`) and the domain,
//! with the field-naming checks of the service edge.

use rumbo_geometry::{Algorithm, Cancel, FreeSpace, Polygon};
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;

use crate::error::PlannerError;
use crate::planner::{MapSource, PlanQuery, PlanReport, Planner, inline_digest};
use crate::space::Method;
use crate::store::MapRecord;
use crate::wire;

/// The search (unspecified: the mesh).
pub fn algorithm(value: i32) -> Result<Method, PlannerError> {
    match pb::Algorithm::try_from(value) {
        Ok(pb::Algorithm::Unspecified | pb::Algorithm::Mesh) => Ok(Method::Mesh),
        Ok(pb::Algorithm::AStar) => Ok(Method::Graph(Algorithm::AStar)),
        Ok(pb::Algorithm::Dijkstra) => Ok(Method::Graph(Algorithm::Dijkstra)),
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

/// How many vertices a map message has, bounds and obstacles.
pub fn map_vertices(map: &common::Map) -> usize {
    let count = |p: &Option<common::Polygon>| p.as_ref().map_or(0, |p| p.points.len());
    count(&map.bounds)
        + map
            .obstacles
            .iter()
            .map(|o| count(&o.polygon))
            .sum::<usize>()
}

/// A plan request as a query and what its response carries. An inline map is looked up in
/// the cache by the digest of its bytes first (a hit is neither decoded nor validated);
/// otherwise one of more vertices than `planner` accepts is refused before it is
/// validated, and its validation stops once `cancel` is set.
pub fn plan_query(
    req: &wire::PlanRequest,
    planner: &Planner,
    cancel: &Cancel,
) -> Result<(PlanQuery, Output), PlannerError> {
    let wire::PlanRequest {
        message: req,
        inline_map,
    } = req;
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
    let footprint = rumbo_edge::footprint(fp.as_ref(), "footprint")?;
    let map = match (inline_map, map_source) {
        (Some(raw), _) => inline_source(raw, &footprint, planner, cancel)?,
        (None, Some(pb::plan_request::MapSource::Map(m))) => {
            // Built in process rather than decoded: the same bytes as on the wire.
            let raw = bytes::Bytes::from(prost::Message::encode_to_vec(m));
            inline_source(&raw, &footprint, planner, cancel)?
        }
        (None, Some(pb::plan_request::MapSource::MapId(id))) => MapSource::Stored(id.clone()),
        (None, None) => {
            return Err(PlannerError::invalid(
                "map_source",
                "one of map_id or map is required",
            ));
        }
    };
    let query = PlanQuery {
        map,
        start: rumbo_edge::point(start.as_ref(), "start")?,
        goal: rumbo_edge::point(goal.as_ref(), "goal")?,
        footprint,
        method: algorithm(*alg)?,
        graph: *include_graph,
        escape: 0.0,

        goal_join: 0.0,
        goal_escape: 0.0,
        clearance: 0.0,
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

/// An inline map by its encoding: the cached space of the same bytes and footprint, else
/// the map decoded, bounded and validated (the same bytes validate the same way, so a
/// cached space needs no validation).
fn inline_source(
    raw: &bytes::Bytes,
    footprint: &rumbo_geometry::Footprint,
    planner: &Planner,
    cancel: &Cancel,
) -> Result<MapSource, PlannerError> {
    let digest = inline_digest(raw);
    if let Some(cached) = planner.cached_inline(&digest, footprint) {
        return Ok(cached);
    }
    let m = <common::Map as prost::Message>::decode(raw.clone())
        .map_err(|e| PlannerError::invalid("map", format!("is not a rumbo.common.v1.Map: {e}")))?;
    planner.check_map_size("map", map_vertices(&m))?;
    let map = rumbo_edge::map_until(&m, "map", cancel)
        .map_err(|e| PlannerError::unless_cancelled(e, cancel))?;
    Ok(MapSource::Inline(map, Some(digest)))
}

fn vec2(p: Point2) -> common::Vec2 {
    common::Vec2 { x: p.x, y: p.y }
}

/// The search as the contract names it.
fn algorithm_of(method: Method) -> pb::Algorithm {
    match method {
        Method::Mesh => pb::Algorithm::Mesh,
        Method::Graph(Algorithm::AStar) => pb::Algorithm::AStar,
        Method::Graph(Algorithm::Dijkstra) => pb::Algorithm::Dijkstra,
    }
}

/// The grown obstacles of a configuration space, as a response carries them.
pub fn inflated_obstacles(space: &FreeSpace) -> Vec<pb::InflatedObstacle> {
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

/// The response of a plan (with `output.graph`, the visibility graph the plan built for
/// it: [`PlanQuery::graph`]).
pub fn plan_response(report: &PlanReport, query: &PlanQuery, output: Output) -> pb::PlanResponse {
    let free = report.space.free();
    let graph = report.space.graph_if_built();
    let stats = graph.as_ref().map(|g| g.stats());
    let mesh = report.space.mesh_stats();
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
    let graph = graph.filter(|_| output.graph).map(|space| {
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
    let built = report.built;
    pb::PlanResponse {
        outcome: outcome as i32,
        reason,
        path,
        inflated_obstacles: if output.carries_inflated_obstacles(report.map_version) {
            inflated_obstacles(free)
        } else {
            Vec::new()
        },
        graph,
        stats: Some(pb::PlanStats {
            nodes: stats.map_or(0, |s| s.nodes as u32),
            edges: stats.map_or(0, |s| s.edges as u32),
            expanded: expanded as u32,
            build_time: built.total(),
            search_time: report.search_time,
            cache_hit: report.cache_hit,
            grow_time: built.grow,
            mesh_time: built.mesh,
            graph_time: built.graph,
            mesh_vertices: mesh.map_or(0, |m| m.vertices as u32),
            mesh_triangles: mesh.map_or(0, |m| m.triangles as u32),
            algorithm: algorithm_of(report.method) as i32,
            memory_bytes: report.space.memory_bytes() as u64,
        }),
        map_version: report.map_version,
        free_bounds: Some(polygon(free.shrunk_bounds())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::MapStore;

    fn square(x: f64, y: f64, side: f64) -> common::Polygon {
        common::Polygon {
            points: [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)]
                .iter()
                .map(|&(dx, dy)| common::Vec2 {
                    x: x + dx,
                    y: y + dy,
                })
                .collect(),
        }
    }

    /// An inline map beyond the planner's vertex bound is refused before it is validated.
    #[test]
    fn an_inline_map_beyond_the_bound_is_refused() {
        let map = common::Map {
            id: String::new(),
            bounds: Some(square(0.0, 0.0, 10.0)),
            obstacles: (0..3)
                .map(|i| common::Obstacle {
                    id: format!("o{i}"),
                    polygon: Some(square(1.0 + 2.0 * f64::from(i), 1.0, 1.0)),
                })
                .collect(),
        };
        assert_eq!(map_vertices(&map), 16);
        let request = wire::PlanRequest::from(pb::PlanRequest {
            map_source: Some(pb::plan_request::MapSource::Map(map)),
            start: Some(common::Vec2 { x: 0.5, y: 0.5 }),
            goal: Some(common::Vec2 { x: 9.5, y: 9.5 }),
            ..Default::default()
        });
        let planner = Planner::new(MapStore::in_memory(), 1).with_max_map_vertices(15);
        let err = plan_query(&request, &planner, &Cancel::never()).unwrap_err();
        assert!(
            matches!(err, PlannerError::MapTooLarge { ref field, vertices: 16, max: 15 } if field == "map"),
            "{err:?}"
        );
        let planner = planner.with_max_map_vertices(16);
        assert!(plan_query(&request, &planner, &Cancel::never()).is_ok());
        // A cancelled validation is the caller's leaving, not a bad map.
        let gone = Cancel::new();
        gone.cancel();
        assert!(matches!(
            plan_query(&request, &planner, &gone),
            Err(PlannerError::Cancelled)
        ));
    }

    /// Bytes in the map field that are not a map are refused naming the field.
    #[test]
    fn an_inline_map_that_does_not_decode_is_refused_naming_it() {
        let request = wire::PlanRequest {
            message: pb::PlanRequest {
                start: Some(common::Vec2 { x: 0.5, y: 0.5 }),
                goal: Some(common::Vec2 { x: 9.5, y: 9.5 }),
                ..Default::default()
            },
            inline_map: Some(bytes::Bytes::from_static(&[0x0a, 0x05, 0x01])),
        };
        let planner = Planner::new(MapStore::in_memory(), 1);
        let err = plan_query(&request, &planner, &Cancel::never()).unwrap_err();
        assert!(
            err.to_string().contains("map") && err.to_string().contains("rumbo.common.v1.Map"),
            "{err}"
        );
        assert_eq!(
            tonic::Status::from(err).code(),
            tonic::Code::InvalidArgument
        );
    }
}
