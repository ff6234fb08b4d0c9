//! Robot backends behind one trait.
//!
//! A [`Backend`] opens [`Link`]s; the gateway's robot supervisor ([`crate::robot`]) calls
//! [`Backend::connect`] again, with backoff, whenever a link ends. A link is a pair of
//! channels driven by a task of the backend: commands in (each answered through its own
//! reply channel), states out. When the link drops, the task sends [`LinkEvent::Down`]
//! and drops both channels, so every pending reply fails at once. Nothing here names
//! tonic or prost types. [`natnet`] wraps either backend with a motion-capture pose.

pub mod arcos;
pub mod map_frame;
pub mod natnet;
pub mod simulator;
pub mod simulator_fleet;

use futures::future::BoxFuture;
use rumbo_math::Pose2;
use tokio::sync::{mpsc, oneshot};

use std::sync::Arc;

use crate::state::{BackendKind, ClockMode, Command, CommandMode, RangeReading, RobotState};

/// Why a backend operation failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BackendError {
    /// No link, or it dropped: the message says why.
    #[error("{0}")]
    Unavailable(String),
    /// The robot refused the command (e.g. an argument it cannot represent).
    #[error("{0}")]
    Rejected(String),
}

/// The reply to one command: the state to answer the pilot with.
///
/// Lock-step: the state at the end of the command's hold. Real time: the latest state
/// after the command was handed to the robot.
pub type CommandReply = Result<RobotState, BackendError>;

/// One command for the link task.
#[derive(Debug)]
pub struct LinkRequest {
    /// The command to send.
    pub command: Command,
    /// `None`: fire and forget (stops from the watchdog).
    pub reply: Option<oneshot::Sender<CommandReply>>,
}

/// What a link reports.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// A new state (merged per the configured pose source) and whether the robot has
    /// collided.
    State {
        /// The merged state.
        state: RobotState,
        /// Whether the robot has collided.
        collided: bool,
        /// The latest reading of each range sensor, where the robot has any.
        ranges: Option<Arc<[RangeReading]>>,
    },
    /// The link has ended; the reason is for people.
    Down(String),
}

/// What a connected link offers.
#[derive(Debug)]
pub struct Link {
    /// How the robot's time advances on this link.
    pub clock: ClockMode,
    /// The command modes this robot accepts.
    pub capabilities: Vec<CommandMode>,
    /// Where to send commands.
    pub commands: mpsc::Sender<LinkRequest>,
    /// Where states and the link's end arrive.
    pub events: mpsc::Receiver<LinkEvent>,
    /// A line for the log (who is at the other end).
    pub peer: String,
}

/// A source of links to one robot.
pub trait Backend: Send + Sync + 'static {
    /// Which kind of backend this is.
    fn kind(&self) -> BackendKind;
    /// Opens one link. Must finish (or fail) within a bounded time.
    fn connect(&self) -> BoxFuture<'_, Result<Link, BackendError>>;

    /// Places the robot in the map: its current pose is `pose` from now on
    /// ([`map_frame::MapFrame::place`]). [`BackendError::Rejected`] by a backend whose
    /// pose is not the gateway's to place (the default).
    fn set_pose(&self, pose: Pose2) -> Result<(), BackendError> {
        let _ = pose;
        Err(BackendError::Rejected(format!(
            "a {:?} robot's pose is not the gateway's to place",
            self.kind()
        )))
    }
}
