//! The gateway's domain types: robot states, commands and health, free of transport types.

use std::sync::Arc;

use rumbo_math::{Pose2, Real};
use rumbo_robot::Actuation;

/// Where a pose came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PoseSource {
    /// Not known (no observation yet).
    #[default]
    Unknown,
    /// Motion capture.
    Mocap,
    /// The robot's wheel odometry.
    Odometry,
    /// The simulator's ground truth.
    Truth,
}

/// A pair of per-wheel values (rad/s or N·m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wheels {
    /// Left wheel (rad/s or N·m).
    pub left: Real,
    /// Right wheel (rad/s or N·m).
    pub right: Real,
}

/// The state of a robot as the gateway publishes it: the pose from the configured pose
/// source, the twist, wheel speeds and torques from the robot's own measurements.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// Time on the robot's clock (s) of the pose.
    pub t: Real,
    /// Pose in the `map` frame (m, rad).
    pub pose: Pose2,
    /// Forward speed (m/s).
    pub v: Real,
    /// Turn rate (rad/s).
    pub omega: Real,
    /// Wheel speeds (rad/s), where known.
    pub wheel_speeds: Option<Wheels>,
    /// Applied wheel torques (N·m), where the robot reports them.
    pub wheel_torques: Option<Wheels>,
    /// Where the pose came from.
    pub source: PoseSource,
    /// The health of an external pose source (NatNet motion capture), where configured.
    pub pose_health: Option<PoseHealth>,
    /// How an odometry robot's map frame stands (ARCOS robots; `None` where the pose is
    /// already in the map frame).
    pub frame: Option<FrameStatus>,
}

/// How an odometry robot's map-frame pose stands ([`crate::backend::map_frame`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameStatus {
    /// The robot was placed in the map (the configured initial pose or `SetPose`); false:
    /// the pose is its first link's odometry, from (0, 0, 0).
    pub placed: bool,
    /// Links re-established since it was placed (or since the first): the pose is
    /// dead-reckoned across them, from where each link left the robot.
    pub reconnects: u32,
    /// Time (s) since it was placed (0 when it never was).
    pub since_placed: Real,
}

/// Why an external pose source is in fallback.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FallbackReason {
    /// No valid pose of the body since the link came up.
    NoValidPose,
    /// No frames arrived for the timeout.
    NoFrames,
    /// Frames arrive but the body's tracking-valid flag is clear.
    NotTracked,
    /// Frames arrive without the body.
    NotStreamed,
    /// The body's pose cannot be turned into a planar pose (degenerate quaternion, or the
    /// forward axis vertical).
    Degenerate,
}

/// How an external pose source (OptiTrack Motive over NatNet, [`crate::backend::natnet`])
/// is doing, beside each state of its robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseHealth {
    /// The pose is the backend's, continued from the last external pose, not the external
    /// source's.
    pub fallback: Option<FallbackReason>,
    /// Age (s) of the latest valid external pose at publication (negative before the first).
    pub age: Real,
    /// Motive's frame number of that pose (0 before the first).
    pub frame_number: i64,
    /// Motive's timestamp of that pose (s).
    pub frame_timestamp: Real,
}

/// How the robot's time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// Wall-clock time.
    Realtime,
    /// Time advances only by the holds of the commands.
    Lockstep,
}

/// What a robot can be commanded with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandMode {
    /// Wheel torques (N·m).
    WheelTorques,
    /// Wheel speeds (rad/s).
    WheelSpeeds,
    /// Forward speed and turn rate (m/s, rad/s).
    Twist,
}

impl CommandMode {
    /// The mode an actuation needs.
    pub fn of(actuation: &Actuation) -> Self {
        match actuation {
            Actuation::WheelTorques { .. } => CommandMode::WheelTorques,
            Actuation::WheelSpeeds { .. } => CommandMode::WheelSpeeds,
            Actuation::Twist { .. } => CommandMode::Twist,
        }
    }
}

/// One command: an actuation held for `hold` seconds (in (0, 10]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// What to apply.
    pub actuation: Actuation,
    /// How long to apply it (s).
    pub hold: Real,
}

impl Command {
    /// Zero wheel speed for `hold` seconds.
    pub fn stop(hold: Real) -> Self {
        Self {
            actuation: Actuation::STOP,
            hold,
        }
    }
}

/// Kinds of backends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackendKind {
    /// The rumbo simulator.
    Simulator,
    /// A robot speaking ARCOS (AmigoBot, Pioneer) over TCP.
    Arcos,
}

/// The state of the link to a robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// Opening the link.
    Connecting,
    /// The link is up.
    Connected,
    /// The link is down; retrying.
    Unavailable,
}

/// Conditions beside each state.
#[derive(Debug, Clone, PartialEq)]
pub struct Health {
    /// The state of the link.
    pub link: Link,
    /// Stopped by the watchdog (no command for the watchdog time) or because its pilot's
    /// Control stream ended; cleared by the next command.
    pub watchdog_stopped: bool,
    /// Whether the robot has collided.
    pub collided: bool,
    /// Empty when free.
    pub lease_holder: String,
    /// The last change, for people.
    pub message: String,
    /// The last command was beyond the robot's limits and was cut down to them.
    pub command_limited: bool,
}

/// One message of a state stream: the latest state (none before the first observation)
/// and the health beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct Update {
    /// The latest state (none before the first observation).
    pub state: Option<RobotState>,
    /// The latest reading of each range sensor (none for robots without any).
    pub ranges: Option<Arc<[RangeReading]>>,
    /// The conditions beside it.
    pub health: Health,
}

/// One range sensor's latest reading (an ARCOS robot's sonar).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeReading {
    /// The sensor's number on the robot (a sonar's in its ring, a lidar's beam).
    pub sensor: u32,
    /// Where it sits (m, robot frame: x forward, y left).
    pub position: (Real, Real),
    /// Where it points, from the robot's x axis (rad).
    pub angle: Real,
    /// The range to the echo (m).
    pub range: Real,
    /// The farthest range it reports (m).
    pub max_range: Real,
    /// Time (s, robot clock) of the reading.
    pub t: Real,
    /// The full width of the sensor's cone (rad; 0 for a single ray).
    pub beam_width: Real,
}
