//! The service edge that several rumbo services share: `rumbo.common.v1` messages to
//! validated domain types. The planner and the trajectory service (and the simulator's
//! collision map) accept the same `Map` and `Footprint` and must grow obstacles the same
//! way, so they convert them here, once.
//!
//! Every error is a [`FieldError`] naming the request field (as the proto spells it, with
//! indices, e.g. `map.obstacles[2].polygon`) and what is wrong with which value.

pub mod check;
pub mod robot;
mod service_error;
pub mod trajectory;

use std::collections::HashSet;

use rumbo_geometry::{Cancel, Footprint, Polygon, WorkspaceMap};
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;

/// A malformed request field.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct FieldError {
    /// The field's path in the request, e.g. `map.obstacles[2].polygon`.
    pub field: String,
    /// What is wrong, with the offending value.
    pub message: String,
}

impl FieldError {
    /// The error for request field `field` (its proto path) with what is wrong with it.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// The largest coordinate magnitude (m) of any point a request may give (map vertices,
/// start, goal, waypoints, footprint vertices). The geometry's exact predicates and the
/// spline's kinematics square and multiply coordinates; far beyond this (a vertex at
/// 1e304 m) they overflow, and a map that validated once failed to validate again.
pub const MAX_COORDINATE: f64 = 1e6;

/// The index of the first finite point beyond [`MAX_COORDINATE`] (non-finite points are
/// left to the polygon checks, which say "not finite").
fn first_too_far(points: &[Point2]) -> Option<usize> {
    points.iter().position(|p| {
        p.x.abs().max(p.y.abs()) > MAX_COORDINATE && p.x.is_finite() && p.y.is_finite()
    })
}

fn too_far(p: Point2) -> String {
    format!("({}, {}) is beyond ±{MAX_COORDINATE} m", p.x, p.y)
}

/// A map as numbers only, before validation (from a request or from storage).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawMap {
    /// The map's id as given (may be empty; the caller decides whether it must be set).
    pub id: String,
    /// Vertices of the outer boundary, in the map frame (m), in the given order.
    pub bounds: Vec<Point2>,
    /// Each obstacle's id as given (empty ids are named at validation) and its polygon's
    /// vertices in the map frame (m).
    pub obstacles: Vec<(String, Vec<Point2>)>,
}

fn points(polygon: Option<&common::Polygon>) -> Vec<Point2> {
    polygon
        .map(|p| p.points.iter().map(|v| Point2::new(v.x, v.y)).collect())
        .unwrap_or_default()
}

impl From<&common::Map> for RawMap {
    fn from(map: &common::Map) -> Self {
        let common::Map {
            id,
            bounds,
            obstacles,
        } = map;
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
}

/// Validates and normalises a map (docs/design.md, "Conventions"): every polygon has at least 3
/// distinct finite vertices and is simple; clockwise input is turned counter-clockwise and
/// repeated and collinear vertices are removed ([`Polygon::new_validated`]); the bounds
/// are convex; obstacle ids are unique (empty ids become `obstacle-<index>`). `field` is
/// the map's request field (`map`).
pub fn validate_map(raw: &RawMap, field: &str) -> Result<WorkspaceMap, FieldError> {
    validate_map_until(raw, field, &Cancel::never())
}

/// Validates like [`validate_map`] until `cancel` is set (each polygon's O(n²) simplicity
/// check looks at it once per edge); a cancelled validation is an error whose message says
/// so, which a caller that set the token tells apart by the token.
pub fn validate_map_until(
    raw: &RawMap,
    field: &str,
    cancel: &Cancel,
) -> Result<WorkspaceMap, FieldError> {
    if let Some(k) = first_too_far(&raw.bounds) {
        return Err(FieldError::new(
            format!("{field}.bounds"),
            format!("vertex {k} {}", too_far(raw.bounds[k])),
        ));
    }
    let bounds = Polygon::new_convex_until(raw.bounds.clone(), cancel)
        .map_err(|e| FieldError::new(format!("{field}.bounds"), e.to_string()))?;
    let mut seen = HashSet::new();
    let mut obstacles = Vec::with_capacity(raw.obstacles.len());
    for (i, (id, pts)) in raw.obstacles.iter().enumerate() {
        let id = if id.is_empty() {
            format!("obstacle-{i}")
        } else {
            id.clone()
        };
        let at = format!("{field}.obstacles[{i}]");
        check::id(&format!("{at}.id"), &id)?;
        if !seen.insert(id.clone()) {
            return Err(FieldError::new(
                format!("{at}.id"),
                format!("id {id:?} is used by an earlier obstacle"),
            ));
        }
        if let Some(k) = first_too_far(pts) {
            return Err(FieldError::new(
                format!("{at}.polygon"),
                format!("obstacle {id:?}: vertex {k} {}", too_far(pts[k])),
            ));
        }
        let polygon = Polygon::new_validated_until(pts.clone(), cancel).map_err(|e| {
            FieldError::new(format!("{at}.polygon"), format!("obstacle {id:?}: {e}"))
        })?;
        obstacles.push((id, polygon));
    }
    Ok(WorkspaceMap { bounds, obstacles })
}

/// A contract map, validated.
pub fn map(map: &common::Map, field: &str) -> Result<WorkspaceMap, FieldError> {
    validate_map(&RawMap::from(map), field)
}

/// A contract map, validated until `cancel` is set ([`validate_map_until`]).
pub fn map_until(
    map: &common::Map,
    field: &str,
    cancel: &Cancel,
) -> Result<WorkspaceMap, FieldError> {
    validate_map_until(&RawMap::from(map), field, cancel)
}

/// A required, finite point; `field` names it.
pub fn point(v: Option<&common::Vec2>, field: &str) -> Result<Point2, FieldError> {
    let v = v.ok_or_else(|| FieldError::new(field, "is required"))?;
    if !(v.x.is_finite() && v.y.is_finite()) {
        return Err(FieldError::new(
            field,
            format!("({}, {}) is not finite", v.x, v.y),
        ));
    }
    let p = Point2::new(v.x, v.y);
    if first_too_far(&[p]).is_some() {
        return Err(FieldError::new(field, too_far(p)));
    }
    Ok(p)
}

/// A required pose with finite coordinates and heading (`field.x`, `field.y`,
/// `field.theta` named on error; `field` when unset).
pub fn pose(p: Option<&common::Pose2>, field: &str) -> Result<rumbo_math::Pose2, FieldError> {
    let &common::Pose2 { x, y, theta } = p.ok_or_else(|| FieldError::new(field, "is required"))?;
    Ok(rumbo_math::Pose2::new(
        check::finite(&format!("{field}.x"), x)?,
        check::finite(&format!("{field}.y"), y)?,
        check::finite(&format!("{field}.theta"), theta)?,
    ))
}

/// Finite points of a repeated field (`waypoints[3]` named on error).
pub fn points_of(values: &[common::Vec2], field: &str) -> Result<Vec<Point2>, FieldError> {
    values
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let p = Point2::new(v.x, v.y);
            if first_too_far(&[p]).is_some() {
                Err(FieldError::new(format!("{field}[{i}]"), too_far(p)))
            } else if v.x.is_finite() && v.y.is_finite() {
                Ok(p)
            } else {
                Err(FieldError::new(
                    format!("{field}[{i}]"),
                    format!("({}, {}) is not finite", v.x, v.y),
                ))
            }
        })
        .collect()
}

/// The largest footprint radius and margin (m) a request may give. Discs are grown as
/// circumscribed polygons of about π·√(ρ / 2 mm) sides ([`Footprint::circle_sides`]), so an
/// unbounded radius is an unbounded number of vertices (ρ = 1e12 m: 7·10⁷; 1e300 m: an
/// overflow); 100 m keeps a disc under 1000 sides.
pub const MAX_FOOTPRINT_RADIUS: f64 = 100.0;

/// The robot footprint; unset is a point robot. `field` is its request field.
pub fn footprint(f: Option<&common::Footprint>, field: &str) -> Result<Footprint, FieldError> {
    let Some(common::Footprint { shape, margin }) = f else {
        return Ok(Footprint::point());
    };
    let margin = check::non_negative_at_most(
        &format!("{field}.margin"),
        *margin,
        MAX_FOOTPRINT_RADIUS,
        "m",
    )?;
    let base = match shape {
        None => Footprint::point(),
        Some(common::footprint::Shape::Radius(r)) => {
            let r = check::non_negative_at_most(
                &format!("{field}.radius"),
                *r,
                MAX_FOOTPRINT_RADIUS,
                "m",
            )?;
            Footprint::disc(r)
        }
        Some(common::footprint::Shape::Polygon(p)) => {
            let pts = points(Some(p));
            if let Some(k) = first_too_far(&pts) {
                return Err(FieldError::new(
                    format!("{field}.polygon"),
                    format!("vertex {k} {}", too_far(pts[k])),
                ));
            }
            let polygon = Polygon::new_convex(pts)
                .map_err(|e| FieldError::new(format!("{field}.polygon"), e.to_string()))?;
            Footprint::polygon(polygon)
        }
    };
    Ok(base.with_margin(margin))
}

/// A geometry error of building a configuration space, as the field it is about.
pub fn geometry_error(
    err: rumbo_geometry::GeometryError,
    map_field: &str,
    footprint_field: &str,
) -> FieldError {
    use rumbo_geometry::GeometryError;
    match err {
        GeometryError::Footprint(f) => FieldError::new(footprint_field, f.to_string()),
        GeometryError::BoundsNotConvex { vertex } => FieldError::new(
            format!("{map_field}.bounds"),
            format!("not convex at vertex {vertex}"),
        ),
        GeometryError::EmptyShrunkBounds => FieldError::new(
            footprint_field,
            "the robot does not fit inside the map's bounds (the bounds shrunk by the footprint are empty)",
        ),
        // Only a build given a cancellation token stops so; its caller has gone.
        GeometryError::Cancelled => FieldError::new(map_field, err.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    fn square() -> Vec<Point2> {
        vec![p(0.0, 0.0), p(4.0, 0.0), p(4.0, 4.0), p(0.0, 4.0)]
    }

    #[test]
    fn clockwise_repeated_and_collinear_vertices_are_normalised() {
        let raw = RawMap {
            id: "m".into(),
            bounds: square(),
            obstacles: vec![(
                "a".into(),
                vec![
                    p(1.0, 1.0),
                    p(1.0, 2.0),
                    p(1.0, 2.0),
                    p(2.0, 2.0),
                    p(2.0, 1.5),
                    p(2.0, 1.0),
                ],
            )],
        };
        let map = validate_map(&raw, "map").unwrap();
        assert_eq!(map.obstacles[0].1.vertices().len(), 4);
        assert!(map.obstacles[0].1.area() > 0.0, "counter-clockwise");
    }

    #[test]
    fn errors_name_field_and_obstacle() {
        let tri = |id: &str, o: f64| (id.to_string(), vec![p(o, o), p(o + 1.0, o), p(o, o + 1.0)]);
        let bowtie = vec![p(1.0, 1.0), p(2.0, 2.0), p(2.0, 1.0), p(1.0, 2.0)];
        let cases: Vec<(RawMap, &str, &str)> = vec![
            (
                RawMap {
                    bounds: vec![p(0.0, 0.0), p(1.0, 0.0)],
                    ..Default::default()
                },
                "map.bounds",
                "fewer than 3",
            ),
            (
                RawMap {
                    bounds: vec![p(0.0, 0.0), p(4.0, 0.0), p(1.0, 1.0), p(0.0, 4.0)],
                    ..Default::default()
                },
                "map.bounds",
                "not convex",
            ),
            (
                RawMap {
                    bounds: square(),
                    obstacles: vec![("box".into(), bowtie)],
                    ..Default::default()
                },
                "map.obstacles[0].polygon",
                "\"box\"",
            ),
            (
                RawMap {
                    bounds: square(),
                    obstacles: vec![("n".into(), vec![p(1.0, 1.0), p(f64::NAN, 2.0), p(2.0, 1.0)])],
                    ..Default::default()
                },
                "map.obstacles[0].polygon",
                "not finite",
            ),
            (
                RawMap {
                    bounds: square(),
                    obstacles: vec![tri("a", 0.5), tri("a", 2.0)],
                    ..Default::default()
                },
                "map.obstacles[1].id",
                "earlier obstacle",
            ),
            (
                RawMap {
                    bounds: square(),
                    obstacles: vec![tri("a b", 0.5)],
                    ..Default::default()
                },
                "map.obstacles[0].id",
                "a b",
            ),
        ];
        for (raw, field, needle) in cases {
            let err = validate_map(&raw, "map").unwrap_err();
            assert_eq!(err.field, field, "{err}");
            assert!(err.message.contains(needle), "{err}");
        }
    }

    #[test]
    fn empty_obstacle_ids_are_assigned() {
        let raw = RawMap {
            bounds: square(),
            obstacles: vec![(String::new(), vec![p(1.0, 1.0), p(2.0, 1.0), p(1.0, 2.0)])],
            ..Default::default()
        };
        assert_eq!(
            validate_map(&raw, "map").unwrap().obstacles[0].0,
            "obstacle-0"
        );
    }

    #[test]
    fn footprints_are_checked() {
        let f = |shape, margin| common::Footprint {
            shape: Some(shape),
            margin,
        };
        use common::footprint::Shape;
        assert_eq!(
            footprint(Some(&f(Shape::Radius(-1.0), 0.0)), "footprint")
                .unwrap_err()
                .field,
            "footprint.radius"
        );
        assert_eq!(
            footprint(Some(&f(Shape::Radius(0.1), f64::NAN)), "footprint")
                .unwrap_err()
                .field,
            "footprint.margin"
        );
        let concave = common::Polygon {
            points: [(0.0, 0.0), (1.0, 0.0), (0.2, 0.2), (0.0, 1.0)]
                .iter()
                .map(|&(x, y)| common::Vec2 { x, y })
                .collect(),
        };
        assert_eq!(
            footprint(Some(&f(Shape::Polygon(concave), 0.0)), "footprint")
                .unwrap_err()
                .field,
            "footprint.polygon"
        );
        assert_eq!(footprint(None, "footprint").unwrap(), Footprint::point());
    }

    /// Found by the `map_plan` fuzz target: a footprint radius of 1e300 m overflowed
    /// `Footprint::circle_sides` (a panic in a debug build), and 1e12 m asked for a disc of
    /// 7·10⁷ vertices. Both are refused at the edge, naming the field.
    #[test]
    fn huge_footprint_discs_are_refused() {
        use common::footprint::Shape;
        let f = |shape, margin| common::Footprint {
            shape: Some(shape),
            margin,
        };
        for r in [1e300, 1e12, MAX_FOOTPRINT_RADIUS * 1.0001] {
            let err = footprint(Some(&f(Shape::Radius(r), 0.0)), "footprint").unwrap_err();
            assert_eq!(err.field, "footprint.radius", "{err}");
            assert!(err.message.contains("at most 100 m"), "{err}");
            let err = footprint(Some(&f(Shape::Radius(0.1), r)), "footprint").unwrap_err();
            assert_eq!(err.field, "footprint.margin", "{err}");
        }
        let square = common::Polygon {
            points: [(-0.2, -0.2), (0.2, -0.2), (0.2, 0.2), (-0.2, 0.2)]
                .iter()
                .map(|&(x, y)| common::Vec2 { x, y })
                .collect(),
        };
        assert_eq!(
            footprint(Some(&f(Shape::Polygon(square), 1e300)), "footprint")
                .unwrap_err()
                .field,
            "footprint.margin"
        );
        // The largest accepted disc grows into a bounded polygon.
        let fp = footprint(
            Some(&f(
                Shape::Radius(MAX_FOOTPRINT_RADIUS),
                MAX_FOOTPRINT_RADIUS,
            )),
            "footprint",
        )
        .unwrap();
        let region = fp.region().unwrap().unwrap();
        assert!(region.len() < 1000, "{} sides", region.len());
    }

    /// Found by the `map_plan` fuzz target: an obstacle vertex at -3.7e304 m validated and
    /// was stored, but the stored (normalised) polygon then failed validation ("edges 1
    /// and 2 cross": the exact predicates overflow that far out). And by
    /// `trajectory_request`: a waypoint at 1e175 m gave NaN speeds. Such points are
    /// refused at the edge, naming the field.
    #[test]
    fn points_beyond_the_coordinate_range_are_refused() {
        let far = MAX_COORDINATE * 2.0;
        let raw = RawMap {
            bounds: square(),
            obstacles: vec![(
                "a".into(),
                vec![
                    p(0.0, -3.7262615243993594e304),
                    p(-126.5, -126.5),
                    p(-126.5, 0.0),
                    p(10.75, 1.25),
                ],
            )],
            ..Default::default()
        };
        let err = validate_map(&raw, "map").unwrap_err();
        assert_eq!(err.field, "map.obstacles[0].polygon", "{err}");
        assert!(
            err.message.contains("vertex 0") && err.message.contains("beyond"),
            "{err}"
        );
        let raw = RawMap {
            bounds: vec![p(0.0, 0.0), p(far, 0.0), p(0.0, 1.0)],
            ..Default::default()
        };
        assert_eq!(validate_map(&raw, "map").unwrap_err().field, "map.bounds");
        let v = |x, y| common::Vec2 { x, y };
        assert_eq!(
            point(Some(&v(0.0, -far)), "goal").unwrap_err().field,
            "goal"
        );
        let err = points_of(&[v(0.0, 0.0), v(79.3, 1.05e175)], "waypoints").unwrap_err();
        assert_eq!(err.field, "waypoints[1]");
        assert!(err.message.contains("beyond"), "{err}");
        let poly = common::Polygon {
            points: vec![v(-1.0, -1.0), v(far, -1.0), v(0.0, 1.0)],
        };
        let f = common::Footprint {
            shape: Some(common::footprint::Shape::Polygon(poly)),
            margin: 0.0,
        };
        assert_eq!(
            footprint(Some(&f), "footprint").unwrap_err().field,
            "footprint.polygon"
        );
        // The range itself is accepted, and non-finite values still say so.
        assert!(point(Some(&v(MAX_COORDINATE, -MAX_COORDINATE)), "start").is_ok());
        assert!(
            point(Some(&v(f64::INFINITY, 0.0)), "start")
                .unwrap_err()
                .message
                .contains("not finite")
        );
    }

    #[test]
    fn points_name_their_index() {
        let v = [
            common::Vec2 { x: 0.0, y: 0.0 },
            common::Vec2 {
                x: f64::NAN,
                y: 0.0,
            },
        ];
        assert_eq!(
            points_of(&v, "waypoints").unwrap_err().field,
            "waypoints[1]"
        );
        assert_eq!(point(None, "start").unwrap_err().message, "is required");
    }
}
