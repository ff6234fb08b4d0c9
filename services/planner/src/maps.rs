//! Validation of maps at the edge (DESIGN.md section 3): every polygon has at least 3
//! distinct finite vertices and is simple; clockwise input is turned counter-clockwise and
//! repeated and collinear vertices are removed ([`Polygon::new_validated`]); the bounds are
//! convex; obstacle ids are unique. Errors name the request field, the obstacle id and what
//! is wrong.

use std::collections::HashSet;

use rumbo_geometry::{Polygon, WorkspaceMap};
use rumbo_math::Point2;

use crate::error::PlannerError;
use crate::store::{MapRecord, ObstacleRecord};

/// A map as it arrives, before validation (numbers only).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawMap {
    pub id: String,
    pub bounds: Vec<Point2>,
    pub obstacles: Vec<(String, Vec<Point2>)>,
}

/// Checks an obstacle id: up to 128 characters of `[A-Za-z0-9._-]`.
fn check_obstacle_id(id: &str) -> Result<(), String> {
    if id.len() > 128 || !id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'.' || b == b'_' || b == b'-') {
        return Err(format!("id {id:?} must be up to 128 characters of letters, digits, '.', '_' and '-'"));
    }
    Ok(())
}

/// Validates and normalises a map; `field` is its request field (`map`).
pub fn validate(raw: &RawMap, field: &str) -> Result<WorkspaceMap, PlannerError> {
    let bounds = Polygon::new_convex(raw.bounds.clone())
        .map_err(|e| PlannerError::invalid(format!("{field}.bounds"), e.to_string()))?;
    let mut seen = HashSet::new();
    let mut obstacles = Vec::with_capacity(raw.obstacles.len());
    for (i, (id, points)) in raw.obstacles.iter().enumerate() {
        let id = if id.is_empty() { format!("obstacle-{i}") } else { id.clone() };
        let at = format!("{field}.obstacles[{i}]");
        check_obstacle_id(&id).map_err(|m| PlannerError::invalid(format!("{at}.id"), m))?;
        if !seen.insert(id.clone()) {
            return Err(PlannerError::invalid(format!("{at}.id"), format!("id {id:?} is used by an earlier obstacle")));
        }
        let polygon = Polygon::new_validated(points.clone())
            .map_err(|e| PlannerError::invalid(format!("{at}.polygon"), format!("obstacle {id:?}: {e}")))?;
        obstacles.push((id, polygon));
    }
    Ok(WorkspaceMap { bounds, obstacles })
}

/// The stored form of a validated map.
pub fn to_record(id: &str, map: &WorkspaceMap) -> MapRecord {
    let pts = |p: &Polygon| p.vertices().iter().map(|v| [v.x, v.y]).collect::<Vec<_>>();
    MapRecord {
        id: id.to_owned(),
        version: 0,
        bounds: pts(&map.bounds),
        obstacles: map.obstacles.iter().map(|(id, p)| ObstacleRecord { id: id.clone(), points: pts(p) }).collect(),
    }
}

/// A stored map back as a workspace (re-validated: a file edited by hand is checked too).
pub fn from_record(record: &MapRecord) -> Result<WorkspaceMap, PlannerError> {
    let pts = |v: &[[f64; 2]]| v.iter().map(|&[x, y]| Point2::new(x, y)).collect::<Vec<_>>();
    let raw = RawMap {
        id: record.id.clone(),
        bounds: pts(&record.bounds),
        obstacles: record.obstacles.iter().map(|o| (o.id.clone(), pts(&o.points))).collect(),
    };
    validate(&raw, &format!("stored map {:?}", record.id))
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
            obstacles: vec![("a".into(), vec![p(1.0, 1.0), p(1.0, 2.0), p(1.0, 2.0), p(2.0, 2.0), p(2.0, 1.5), p(2.0, 1.0)])],
        };
        let map = validate(&raw, "map").unwrap();
        let v = map.obstacles[0].1.vertices();
        assert_eq!(v.len(), 4, "{v:?}");
        assert!(map.obstacles[0].1.area() > 0.0, "counter-clockwise");
    }

    #[test]
    fn errors_name_field_and_obstacle() {
        let bowtie = vec![p(1.0, 1.0), p(2.0, 2.0), p(2.0, 1.0), p(1.0, 2.0)];
        let cases: Vec<(RawMap, &str, &str)> = vec![
            (RawMap { bounds: vec![p(0.0, 0.0), p(1.0, 0.0)], ..Default::default() }, "map.bounds", "fewer than 3"),
            (
                RawMap { bounds: vec![p(0.0, 0.0), p(4.0, 0.0), p(1.0, 1.0), p(0.0, 4.0)], ..Default::default() },
                "map.bounds",
                "not convex",
            ),
            (RawMap { bounds: square(), obstacles: vec![("box".into(), bowtie)], ..Default::default() }, "map.obstacles[0].polygon", "\"box\""),
            (
                RawMap { bounds: square(), obstacles: vec![("n".into(), vec![p(1.0, 1.0), p(f64::NAN, 2.0), p(2.0, 1.0)])], ..Default::default() },
                "map.obstacles[0].polygon",
                "not finite",
            ),
            (
                RawMap {
                    bounds: square(),
                    obstacles: vec![
                        ("a".into(), vec![p(1.0, 1.0), p(2.0, 1.0), p(1.0, 2.0)]),
                        ("a".into(), vec![p(3.0, 3.0), p(3.5, 3.0), p(3.0, 3.5)]),
                    ],
                    ..Default::default()
                },
                "map.obstacles[1].id",
                "earlier obstacle",
            ),
            (RawMap { bounds: square(), obstacles: vec![("a b".into(), vec![p(1.0, 1.0), p(2.0, 1.0), p(1.0, 2.0)])], ..Default::default() }, "map.obstacles[0].id", "a b"),
        ];
        for (raw, field, needle) in cases {
            let err = validate(&raw, "map").unwrap_err();
            let PlannerError::InvalidArgument { field: f, message } = &err else { panic!("{err}") };
            assert_eq!(f, field, "{err}");
            assert!(message.contains(needle), "{err}");
        }
    }

    #[test]
    fn empty_obstacle_ids_are_assigned() {
        let raw = RawMap { bounds: square(), obstacles: vec![(String::new(), vec![p(1.0, 1.0), p(2.0, 1.0), p(1.0, 2.0)])], ..Default::default() };
        assert_eq!(validate(&raw, "map").unwrap().obstacles[0].0, "obstacle-0");
    }

    #[test]
    fn records_round_trip() {
        let raw = RawMap { bounds: square(), obstacles: vec![("t".into(), vec![p(1.0, 1.0), p(2.0, 1.0), p(1.0, 2.0)])], ..Default::default() };
        let map = validate(&raw, "map").unwrap();
        assert_eq!(from_record(&to_record("m", &map)).unwrap(), map);
    }
}
