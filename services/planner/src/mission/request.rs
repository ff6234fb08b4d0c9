//! A `NavigateRequest` checked at the edge: every field validated or defaulted, the map
//! resolved, and the recording file created last (so a refused request leaves no file).

use std::path::PathBuf;

use rumbo_geometry::{Algorithm, Footprint};
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::trajectory::v1 as traj;
use rumbo_record::Recorder;

use super::default_limits;
use crate::convert;
use crate::error::PlannerError;
use crate::planner::{MapSource, Planner};

/// A validated Navigate request.
pub struct Mission {
    /// The robot to drive, by its gateway id.
    pub robot_id: String,
    /// The map to plan on.
    pub map: MapSource,
    /// The map as the navigator receives it (inline), for its clearance check.
    pub map_pb: common::Map,
    /// Where the robot must end, in the map frame (m).
    pub goal: Point2,
    /// The robot's shape, by which the planner grows the obstacles (default the AmigoBot's
    /// bounding square).
    pub footprint: Footprint,
    /// The same footprint as the navigator receives it.
    pub footprint_pb: common::Footprint,
    /// The graph search of every plan.
    pub algorithm: Algorithm,
    /// The navigator's motion limits (m/s, m/s², rad/s; default [`default_limits`]).
    pub limits: traj::Limits,
    /// Time between the trajectory's samples (s; default 0.1).
    pub sample_period: f64,
    /// The pilot's law and gains; none: the controller service's default.
    pub controller: Option<ctl::ControllerSpec>,
    /// The pilot's loop rate (Hz; default 10).
    pub rate_hz: f64,
    /// How close to the goal the robot must end (m; default 0.05).
    pub goal_tolerance: f64,
    /// Re-plans allowed after the pilot aborts for deviation (at most 100).
    pub max_replans: u32,
    /// The pilot's deviation bound (m); 0 = the pilot's default.
    pub max_position_error: f64,
    /// The mission's recording, created at validation (so an unwritable path is refused).
    pub recorder: Option<Recorder>,
}

/// Checks a Navigate request at the edge; `default_replans` stands for an unset
/// `max_replans`. Fields are checked in the request's order, so the first bad one is named.
pub fn check(
    req: pb::NavigateRequest,
    planner: &Planner,
    default_replans: u32,
) -> Result<Mission, PlannerError> {
    let pb::NavigateRequest {
        robot_id,
        map_source,
        goal,
        footprint,
        algorithm,
        limits,
        sample_period,
        controller,
        rate_hz,
        goal_tolerance,
        max_replans,
        recording_path,
        max_position_error,
    } = req;
    if robot_id.is_empty() {
        return Err(PlannerError::invalid("robot_id", "is required"));
    }
    let recording = recording(&recording_path)?;
    let (map, map_pb) = map(map_source, planner)?;
    let footprint_pb = footprint.unwrap_or_else(square_pb);
    let mut mission = Mission {
        robot_id,
        map,
        map_pb,
        goal: rumbo_edge::point(goal.as_ref(), "goal")?,
        footprint: rumbo_edge::footprint(Some(&footprint_pb), "footprint")?,
        footprint_pb,
        algorithm: convert::algorithm(algorithm)?,
        limits: limits.unwrap_or_else(default_limits),
        sample_period: positive_or(sample_period, 0.1, "sample_period", 10.0)?,
        controller,
        rate_hz: positive_or(rate_hz, 10.0, "rate_hz", 1000.0)?,
        goal_tolerance: positive_or(goal_tolerance, 0.05, "goal_tolerance", 10.0)?,
        max_replans: max_replans.unwrap_or(default_replans).min(100),
        max_position_error: deviation_bound(max_position_error)?,
        recorder: None,
    };
    // Created last, so that a request refused for another field leaves no file.
    if let Some(path) = recording {
        mission.recorder = Some(
            Recorder::create(&path)
                .map_err(|e| PlannerError::invalid("recording_path", e.to_string()))?,
        );
    }
    Ok(mission)
}

/// `recording_path`: empty for none, else a path the recorder accepts (not created yet).
fn recording(path: &str) -> Result<Option<PathBuf>, PlannerError> {
    if path.is_empty() {
        return Ok(None);
    }
    rumbo_record::check_path(path)
        .map(Some)
        .map_err(|e| PlannerError::invalid("recording_path", e.to_string()))
}

/// `map_source`: a stored map (which must exist) or an inline one (validated), with the
/// map as the navigator receives it.
fn map(
    source: Option<pb::navigate_request::MapSource>,
    planner: &Planner,
) -> Result<(MapSource, common::Map), PlannerError> {
    match source {
        None => Err(PlannerError::invalid(
            "map_source",
            "one of map_id or map is required",
        )),
        Some(pb::navigate_request::MapSource::MapId(id)) => {
            let record = planner.get_map(&id)?;
            Ok((MapSource::Stored(id), convert::map(&record)))
        }
        Some(pb::navigate_request::MapSource::Map(m)) => {
            Ok((MapSource::Inline(rumbo_edge::map(&m, "map")?), m))
        }
    }
}

/// A positive number of at most `max`, with 0 standing for `default`.
fn positive_or(v: f64, default: f64, field: &str, max: f64) -> Result<f64, PlannerError> {
    if v == 0.0 {
        Ok(default)
    } else if v.is_finite() && v > 0.0 && v <= max {
        Ok(v)
    } else {
        Err(PlannerError::invalid(
            field,
            format!("{v} must be > 0 and at most {max} (0 = default {default})"),
        ))
    }
}

/// `max_position_error`: 0 (the pilot's default, passed on as 0) or a bound of at most 100 m.
fn deviation_bound(v: f64) -> Result<f64, PlannerError> {
    if v == 0.0 {
        Ok(0.0)
    } else {
        positive_or(v, 1.0, "max_position_error", 100.0)
    }
}

/// The default footprint on the wire ([`super::amigobot_footprint`]), for the navigator.
fn square_pb() -> common::Footprint {
    let v = |x, y| common::Vec2 { x, y };
    common::Footprint {
        shape: Some(common::footprint::Shape::Polygon(common::Polygon {
            points: vec![
                v(-0.18, -0.18),
                v(0.18, -0.18),
                v(0.18, 0.18),
                v(-0.18, 0.18),
            ],
        })),
        margin: 0.0,
    }
}
