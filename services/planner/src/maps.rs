//! Stored maps ⇄ workspaces. Validation itself is the shared edge's
//! ([`rumbo_edge::validate_map`]), so that every service accepts the same maps.

use rumbo_edge::{RawMap, validate_map_until};
use rumbo_geometry::{Cancel, Polygon, WorkspaceMap};
use rumbo_math::Point2;

use crate::error::PlannerError;
use crate::store::{MapRecord, ObstacleRecord};

/// How many vertices a map has, bounds and obstacles (what `planner.max_map_vertices`
/// bounds).
pub fn raw_vertices(raw: &RawMap) -> usize {
    raw.bounds.len() + raw.obstacles.iter().map(|(_, p)| p.len()).sum::<usize>()
}

/// How many vertices a stored map has, bounds and obstacles.
pub fn record_vertices(record: &MapRecord) -> usize {
    record.bounds.len() + record.vertex_count()
}

/// The stored form of a validated map.
pub fn to_record(id: &str, map: &WorkspaceMap) -> MapRecord {
    let pts = |p: &Polygon| p.vertices().iter().map(|v| [v.x, v.y]).collect::<Vec<_>>();
    MapRecord {
        id: id.to_owned(),
        version: 0,
        bounds: pts(&map.bounds),
        obstacles: map
            .obstacles
            .iter()
            .map(|(id, p)| ObstacleRecord {
                id: id.clone(),
                points: pts(p),
            })
            .collect(),
    }
}

/// A stored map back as a workspace (re-validated: a file edited by hand is checked too).
pub fn from_record(record: &MapRecord) -> Result<WorkspaceMap, PlannerError> {
    from_record_until(record, &Cancel::never())
}

/// [`from_record`] until `cancel` is set (then [`PlannerError::Cancelled`]).
pub fn from_record_until(
    record: &MapRecord,
    cancel: &Cancel,
) -> Result<WorkspaceMap, PlannerError> {
    let pts = |v: &[[f64; 2]]| {
        v.iter()
            .map(|&[x, y]| Point2::new(x, y))
            .collect::<Vec<_>>()
    };
    let raw = RawMap {
        id: record.id.clone(),
        bounds: pts(&record.bounds),
        obstacles: record
            .obstacles
            .iter()
            .map(|o| (o.id.clone(), pts(&o.points)))
            .collect(),
    };
    validate_map_until(&raw, &format!("stored map {:?}", record.id), cancel)
        .map_err(|e| PlannerError::unless_cancelled(e, cancel))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rumbo_edge::validate_map;

    #[test]
    fn records_round_trip() {
        let p = Point2::new;
        let raw = RawMap {
            id: "m".into(),
            bounds: vec![p(0.0, 0.0), p(4.0, 0.0), p(4.0, 4.0), p(0.0, 4.0)],
            obstacles: vec![("t".into(), vec![p(1.0, 1.0), p(2.0, 1.0), p(1.0, 2.0)])],
        };
        let map = validate_map(&raw, "map").unwrap();
        assert_eq!(from_record(&to_record("m", &map)).unwrap(), map);
    }
}
