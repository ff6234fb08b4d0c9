//! Where an odometry robot is in the map. An ARCOS robot's odometry starts at (0, 0, 0) on
//! every connection, wherever the robot stands; the map frame is the pose the gateway
//! publishes: `origin ⊕ odometry`, with the origin set so that the pose continues across
//! reconnects (the last map pose of a link is the origin of the next: the firmware's
//! watchdog has stopped the robot meanwhile) and moved by a placement (the configured
//! initial pose, or `SetPose`: "the robot is here now"). docs/gateway.md, "The map frame".

use std::time::Instant;

use rumbo_math::Pose2;

use crate::arcos::sip::compose;
use crate::state::FrameStatus;

/// One robot's map frame, kept across its links.
#[derive(Debug, Clone)]
pub struct MapFrame {
    /// The map pose of the current link's odometry origin.
    origin: Pose2,
    /// The current link's latest odometry, once it has reported.
    odometry: Option<Pose2>,
    /// The latest map pose (the next link's origin).
    pose: Pose2,
    /// When the robot was placed (configured initial pose or `SetPose`).
    placed_at: Option<Instant>,
    /// Links begun since it was placed (or since the first, if never placed).
    links: u32,
    /// A link is up.
    up: bool,
}

impl MapFrame {
    /// A frame whose first link starts at `initial` (placed), or at the map's origin (not
    /// placed: the pose is the first link's odometry).
    pub fn new(initial: Option<Pose2>) -> Self {
        Self {
            origin: initial.unwrap_or_default(),
            odometry: None,
            pose: initial.unwrap_or_default(),
            placed_at: initial.map(|_| Instant::now()),
            links: 0,
            up: false,
        }
    }

    /// A new link: its odometry restarts at zero where the last one left the robot.
    pub fn link_up(&mut self) {
        self.origin = self.pose;
        self.odometry = None;
        self.links += 1;
        self.up = true;
    }

    /// The link has ended (the robot is assumed to stay where it was).
    pub fn link_down(&mut self) {
        self.up = false;
    }

    /// The map pose for the current link's `odometry` reading.
    pub fn pose(&mut self, odometry: Pose2) -> Pose2 {
        self.odometry = Some(odometry);
        self.pose = compose(&self.origin, &odometry);
        self.pose
    }

    /// Places the robot: its current pose is `pose` from now on (the origin moves so that
    /// `origin ⊕ odometry = pose` for the latest odometry).
    pub fn place(&mut self, pose: Pose2) {
        let odometry = self.odometry.unwrap_or_default();
        let theta = pose.theta - odometry.theta;
        let (s, c) = theta.sin_cos();
        self.origin = Pose2::new(
            pose.x - (c * odometry.x - s * odometry.y),
            pose.y - (s * odometry.x + c * odometry.y),
            theta,
        );
        self.pose = compose(&self.origin, &odometry);
        self.placed_at = Some(Instant::now());
        // The link it was placed on is the first since; placed while no link is up, the
        // next one is.
        self.links = u32::from(self.up);
    }

    /// How the published pose stands.
    pub fn status(&self) -> FrameStatus {
        FrameStatus {
            placed: self.placed_at.is_some(),
            reconnects: self.links.saturating_sub(1),
            since_placed: self.placed_at.map_or(0.0, |t| t.elapsed().as_secs_f64()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn close(a: Pose2, b: Pose2) {
        assert_abs_diff_eq!(a.x, b.x, epsilon = 1e-12);
        assert_abs_diff_eq!(a.y, b.y, epsilon = 1e-12);
        assert_abs_diff_eq!(a.theta, b.theta, epsilon = 1e-12);
    }

    /// The robot's true motion as one link's odometry sees it: `world = start ⊕ odometry`.
    fn odometry_of(start: Pose2, world: Pose2) -> Pose2 {
        let (s, c) = start.theta.sin_cos();
        let (dx, dy) = (world.x - start.x, world.y - start.y);
        Pose2::new(
            c * dx + s * dy,
            -s * dx + c * dy,
            rumbo_math::wrap_angle(world.theta - start.theta),
        )
    }

    #[test]
    fn a_placed_robot_keeps_its_map_pose_across_links_whose_odometry_restarts() {
        let start = Pose2::new(2.0, 1.0, 0.5);
        let mut frame = MapFrame::new(Some(start));
        frame.link_up();
        // The robot drives; its odometry counts from where it stood.
        let a = Pose2::new(3.1, 1.7, 1.2);
        close(frame.pose(odometry_of(start, a)), a);
        // The link drops; the next one's odometry starts at zero where the robot stopped.
        frame.link_up();
        close(frame.pose(Pose2::default()), a);
        let b = Pose2::new(2.4, 3.0, -2.9);
        close(frame.pose(odometry_of(a, b)), b);
        let status = frame.status();
        assert!(status.placed);
        assert_eq!(status.reconnects, 1, "dead-reckoned across one reconnect");
    }

    #[test]
    fn placing_a_robot_moves_the_frame_not_the_robot() {
        let mut frame = MapFrame::new(None);
        frame.link_up();
        assert!(!frame.status().placed);
        let odometry = Pose2::new(0.7, -0.2, 0.3);
        close(frame.pose(odometry), odometry);
        let here = Pose2::new(-1.0, 4.0, 2.0);
        frame.place(here);
        close(frame.pose(odometry), here);
        // Driving on from there: the motion since, in the robot's frame, is kept.
        let on = Pose2::new(1.2, 0.1, 0.5);
        let expected = compose(&here, &odometry_of(odometry, on));
        close(frame.pose(on), expected);
        let status = frame.status();
        assert!(status.placed && status.reconnects == 0);
    }

    #[test]
    fn a_robot_placed_before_its_first_reading_or_while_its_link_is_down_is_not_dead_reckoned() {
        let mut frame = MapFrame::new(None);
        frame.link_up();
        let here = Pose2::new(1.0, 2.0, 3.0);
        frame.place(here); // before the first SIP
        close(frame.pose(Pose2::default()), here);
        assert_eq!(frame.status().reconnects, 0);
        frame.link_down();
        let there = Pose2::new(-2.0, 0.5, -1.0);
        frame.place(there); // while no link is up: the next link starts there
        frame.link_up();
        close(frame.pose(Pose2::default()), there);
        assert_eq!(frame.status().reconnects, 0);
        frame.link_down();
        frame.link_up();
        assert_eq!(frame.status().reconnects, 1);
    }
}
