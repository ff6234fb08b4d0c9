//! A `NavigateRequest` checked at the edge: every field validated or defaulted, the map
//! resolved, and the recording file created last (so a refused request leaves no file).

use rumbo_geometry::Footprint;
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::trajectory::v1 as traj;
use rumbo_record::{Recorder, Recordings};

use super::default_limits;
use crate::convert;
use crate::error::PlannerError;
use crate::planner::{MapSource, Planner};
use crate::space::Method;

/// The room (m) a mission's path keeps from the grown obstacles unless the request says
/// otherwise: twice the pilot's worst tracking error in the mission benchmark (2.6 cm), so
/// the collision guard never has to act on a plan that keeps it (docs/planner.md).
pub const DEFAULT_CLEARANCE: f64 = 0.05;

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
    /// The search of every plan.
    pub method: Method,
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
    /// The heading to arrive with (rad), and the arrival tolerance on it (rad).
    pub goal_heading: Option<(f64, f64)>,
    /// Room the path keeps from the grown obstacles where it can (m; default
    /// [`DEFAULT_CLEARANCE`]).
    pub clearance: f64,
    /// How far a goal that is not free may move to the nearest free point (m; 0: none).
    pub goal_escape: f64,
    /// The pilot's reactive layer, when asked for (its echoes in the way stop the robot and
    /// the mission plans around them, [`super::local`]).
    pub reactive: Option<ctl::ReactiveLayer>,
    /// The mission's recording in the planner's recording directory, created at validation
    /// (so an unusable name is refused before the robot moves).
    pub recorder: Option<Recorder>,
    /// Who sent the mission: every call it makes carries their credentials.
    pub caller: rumbo_kit::auth::Caller,
}

/// Checks a Navigate request at the edge; `default_replans` stands for an unset
/// `max_replans`, `recordings` is where a `recording_path` may go (`planner.recording_dir`).
/// Fields are checked in the request's order, so the first bad one is named.
pub fn check(
    req: pb::NavigateRequest,
    planner: &Planner,
    default_replans: u32,
    recordings: &Recordings,
    caller: rumbo_kit::auth::Caller,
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
        goal_heading,
        heading_tolerance,
        clearance,
        goal_escape,
        reactive,
    } = req;
    if robot_id.is_empty() {
        return Err(PlannerError::invalid("robot_id", "is required"));
    }
    let recording = recordings
        .check(&recording_path)
        .map_err(PlannerError::recording)?;
    let (map, map_pb) = map(map_source, planner)?;
    let footprint_pb = footprint.unwrap_or_else(square_pb);
    let goal = rumbo_edge::point(goal.as_ref(), "goal")?;
    inside_bounds(goal, &map_pb)?;
    let mut mission = Mission {
        robot_id,
        map,
        map_pb,
        goal,
        footprint: rumbo_edge::footprint(Some(&footprint_pb), "footprint")?,
        footprint_pb,
        method: convert::algorithm(algorithm)?,
        limits: limits.unwrap_or_else(default_limits),
        sample_period: positive_or(sample_period, 0.1, "sample_period", 10.0)?,
        controller,
        rate_hz: positive_or(rate_hz, 10.0, "rate_hz", 1000.0)?,
        goal_tolerance: positive_or(goal_tolerance, 0.05, "goal_tolerance", 10.0)?,
        max_replans: max_replans.unwrap_or(default_replans).min(100),
        max_position_error: deviation_bound(max_position_error)?,
        goal_heading: goal_pose(goal_heading, heading_tolerance)?,
        clearance: match clearance {
            Some(c) => rumbo_edge::check::non_negative_at_most("clearance", c, 1.0, "m")?,
            None => DEFAULT_CLEARANCE,
        },
        goal_escape: rumbo_edge::check::non_negative_at_most("goal_escape", goal_escape, 1.0, "m")?,
        reactive: reactive.map(reactive_layer).transpose()?,
        recorder: None,
        caller,
    };
    // Created last, so that a request refused for another field leaves no file.
    if let Some(target) = recording {
        mission.recorder = Some(target.create().map_err(PlannerError::recording)?);
    }
    Ok(mission)
}

/// The reactive layer for the pilot: every gain finite and not negative, named
/// `reactive.<field>` (the pilot checks the rest: which must be positive).
fn reactive_layer(r: ctl::ReactiveLayer) -> Result<ctl::ReactiveLayer, PlannerError> {
    for (field, value) in [
        ("reactive.gain", r.gain),
        ("reactive.influence", r.influence),
        ("reactive.damping_gain", r.damping_gain),
        ("reactive.horizon", r.horizon),
        ("reactive.lever", r.lever),
        ("reactive.stop_margin", r.stop_margin),
        ("reactive.map_tolerance", r.map_tolerance),
    ] {
        rumbo_edge::check::non_negative(field, value)?;
    }
    if ctl::Repulsion::try_from(r.repulsion).is_err() {
        return Err(PlannerError::invalid(
            "reactive.repulsion",
            format!("{} is not a Repulsion", r.repulsion),
        ));
    }
    if ctl::Damping::try_from(r.damping).is_err() {
        return Err(PlannerError::invalid(
            "reactive.damping",
            format!("{} is not a Damping", r.damping),
        ));
    }
    Ok(r)
}

/// The goal must lie inside the map's (convex) bounds.
fn inside_bounds(goal: Point2, map: &common::Map) -> Result<(), PlannerError> {
    let bounds = rumbo_edge::map(map, "map")?.bounds;
    let v = bounds.vertices();
    let cross = |i: usize| {
        let (a, b) = (v[i], v[(i + 1) % v.len()]);
        (b.x - a.x) * (goal.y - a.y) - (b.y - a.y) * (goal.x - a.x)
    };
    let inside = (0..v.len()).all(|i| cross(i) >= 0.0) || (0..v.len()).all(|i| cross(i) <= 0.0);
    if inside {
        Ok(())
    } else {
        Err(PlannerError::invalid(
            "goal",
            format!("({}, {}) is outside the map's bounds", goal.x, goal.y),
        ))
    }
}

/// `goal_heading` (finite) with `heading_tolerance` (in (0, π], default 0.05 rad); a
/// tolerance without a heading is refused.
fn goal_pose(
    heading: Option<f64>,
    tolerance: Option<f64>,
) -> Result<Option<(f64, f64)>, PlannerError> {
    use rumbo_edge::check;
    let Some(h) = heading else {
        return match tolerance {
            Some(_) => Err(PlannerError::invalid(
                "heading_tolerance",
                "needs goal_heading",
            )),
            None => Ok(None),
        };
    };
    let h = check::finite("goal_heading", h)?;
    let tol = match tolerance {
        Some(t) => check::positive_at_most("heading_tolerance", t, std::f64::consts::PI, "rad")?,
        None => 0.05,
    };
    Ok(Some((h, tol)))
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
            planner.check_map_size(
                &format!("stored map {id:?}"),
                crate::maps::record_vertices(&record),
            )?;
            Ok((MapSource::Stored(id), convert::map(&record)))
        }
        Some(pb::navigate_request::MapSource::Map(m)) => {
            planner.check_map_size("map", convert::map_vertices(&m))?;
            Ok((MapSource::Inline(rumbo_edge::map(&m, "map")?, None), m))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::MapStore;

    fn square() -> common::Map {
        let v = |x, y| common::Vec2 { x, y };
        common::Map {
            id: String::new(),
            bounds: Some(common::Polygon {
                points: vec![v(-2.0, -2.0), v(2.0, -2.0), v(2.0, 2.0), v(-2.0, 2.0)],
            }),
            obstacles: Vec::new(),
        }
    }

    fn navigate(recording_path: &str) -> pb::NavigateRequest {
        pb::NavigateRequest {
            robot_id: "r".into(),
            map_source: Some(pb::navigate_request::MapSource::Map(square())),
            goal: Some(common::Vec2 { x: 1.0, y: 0.0 }),
            recording_path: recording_path.into(),
            ..Default::default()
        }
    }

    #[test]
    fn a_recording_needs_a_directory_and_a_plain_name_in_it() {
        let planner = Planner::new(MapStore::in_memory(), 4);
        let off = Recordings::off(crate::settings::RECORDING_SETTING);
        assert!(
            check(
                navigate(""),
                &planner,
                1,
                &off,
                rumbo_kit::auth::Caller::anonymous()
            )
            .is_ok()
        );
        match check(
            navigate("run.mcap"),
            &planner,
            1,
            &off,
            rumbo_kit::auth::Caller::anonymous(),
        ) {
            Err(e @ PlannerError::Precondition { .. }) => {
                let text = e.to_string();
                assert!(text.starts_with("recording_path: "), "{text}");
                assert!(text.contains("RUMBO_PLANNER_RECORDING_DIR"), "{text}");
            }
            other => panic!("{:?}", other.err()),
        }

        let dir = tempfile::tempdir().unwrap();
        let on = Recordings::open(dir.path().to_str().unwrap(), "s").unwrap();
        for name in ["/tmp/x.mcap", "../x.mcap", "../../../etc/passwd"] {
            match check(
                navigate(name),
                &planner,
                1,
                &on,
                rumbo_kit::auth::Caller::anonymous(),
            ) {
                Err(PlannerError::InvalidArgument { field, message }) => {
                    assert_eq!(field, "recording_path");
                    assert!(message.contains(&format!("{name:?}")), "{message}");
                }
                other => panic!("{name}: {:?}", other.err()),
            }
        }
        // A request refused for a later field leaves no file.
        let bad_goal = pb::NavigateRequest {
            goal: Some(common::Vec2 { x: 9.0, y: 0.0 }),
            ..navigate("refused.mcap")
        };
        assert!(
            check(
                bad_goal,
                &planner,
                1,
                &on,
                rumbo_kit::auth::Caller::anonymous()
            )
            .is_err()
        );
        assert!(!dir.path().join("refused.mcap").exists());
        // A good one creates its file inside the directory.
        let mission = check(
            navigate("ok.mcap"),
            &planner,
            1,
            &on,
            rumbo_kit::auth::Caller::anonymous(),
        )
        .unwrap();
        let summary = mission.recorder.expect("a recorder").finish().unwrap();
        assert_eq!(summary.path, on.dir().unwrap().join("ok.mcap"));
    }
}
