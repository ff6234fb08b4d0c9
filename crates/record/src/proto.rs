//! The contract's messages (`rumbo.common.v1`, `rumbo.controller.v1`, `rumbo.planner.v1`)
//! on the recording's channels: what a mission recording (the planner) and the live view
//! (`rumbo navigate --foxglove`) both write, written once.

use crate::{Command, CommandMode, Outline, Point2, Pose2, Recorder, Wheels};
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::planner::v1 as pb;

fn points(p: Option<&common::Polygon>) -> Vec<Point2> {
    p.map(|p| p.points.iter().map(|v| Point2::new(v.x, v.y)).collect())
        .unwrap_or_default()
}

/// A map's bounds and obstacle outlines.
pub fn outlines(map: &common::Map) -> (Vec<Point2>, Vec<Outline>) {
    let obstacles = map
        .obstacles
        .iter()
        .map(|o| Outline {
            id: o.id.clone(),
            points: points(o.polygon.as_ref()),
        })
        .collect();
    (points(map.bounds.as_ref()), obstacles)
}

/// The map's bounds and obstacles on `/obstacles`.
pub fn map(recorder: &mut Recorder, t: f64, map: &common::Map) {
    let (bounds, obstacles) = outlines(map);
    recorder.record_obstacles(t, (!bounds.is_empty()).then_some(&bounds[..]), &obstacles);
}

/// The grown obstacles (each convex part its own entity) on `/grown_obstacles`.
pub fn grown(recorder: &mut Recorder, t: f64, inflated: &[pb::InflatedObstacle]) {
    let parts: Vec<Outline> = inflated
        .iter()
        .flat_map(|o| {
            o.parts.iter().enumerate().map(|(i, p)| Outline {
                id: format!("{}#{i}", o.obstacle_id),
                points: points(Some(p)),
            })
        })
        .collect();
    recorder.record_grown_obstacles(t, &parts);
}

/// The planned path on `/path`.
pub fn path(recorder: &mut Recorder, t: f64, waypoints: &[common::Vec2]) {
    let points: Vec<Point2> = waypoints.iter().map(|v| Point2::new(v.x, v.y)).collect();
    recorder.record_path(t, &points);
}

/// A Follow feedback's pose, reference and command at its robot time.
pub fn feedback(recorder: &mut Recorder, fb: &ctl::FollowFeedback) {
    let t = fb.t;
    if let Some(p) = &fb.pose {
        recorder.record_pose(t, &Pose2::new(p.x, p.y, p.theta));
    }
    if let Some(r) = &fb.reference {
        recorder.record_reference(t, &Pose2::new(r.x, r.y, r.theta));
    }
    let wheels = |w: &common::WheelPair| Wheels {
        left: w.left,
        right: w.right,
    };
    if let Some(c) = &fb.command {
        let mode = match &c.command {
            Some(common::motion_command::Command::WheelTorques(w)) => {
                Some(CommandMode::WheelTorques(wheels(w)))
            }
            Some(common::motion_command::Command::WheelSpeeds(w)) => {
                Some(CommandMode::WheelSpeeds(wheels(w)))
            }
            Some(common::motion_command::Command::Twist(tw)) => Some(CommandMode::Twist {
                v: tw.v,
                omega: tw.omega,
            }),
            None => None,
        };
        if let Some(mode) = mode {
            recorder.record_command(t, &Command { mode, hold: c.hold });
        }
    }
}
