//! The planner's error types and their one mapping each to gRPC status codes: the
//! planner's ([`PlannerError`]: maps and plans) and the mission's ([`MissionError`]: a
//! `Navigate` refused at its start, or failed while it runs).

use std::sync::Arc;

use rumbo_geometry::QueryError;
use rumbo_proto::controller::v1 as ctl;
use tonic::Status;

use crate::compute::JobPanicked;
use crate::store::StoreError;

/// Everything that can go wrong in the planner.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// Malformed input: `field` is the request field's path (e.g.
    /// `map.obstacles[2].polygon`), `message` says what is wrong with which value.
    #[error("{field}: {message}")]
    InvalidArgument {
        /// The request field's path, e.g. `map.obstacles[2].polygon`.
        field: String,
        /// What is wrong, with the offending value.
        message: String,
    },
    /// Start or goal not usable (outside the bounds, inside a grown obstacle, non-finite).
    #[error("{0}")]
    Query(#[from] QueryError),
    /// The start or goal is not free and no free point lies within its escape distance.
    #[error("{reason}, and no free point lies within the escape distance {escape} m")]
    NotFree {
        /// Which end.
        endpoint: rumbo_geometry::Endpoint,
        /// Why the start is not free.
        reason: String,
        /// The escape distance searched (m).
        escape: f64,
    },
    /// The request needs something this planner is not set up for (a recording while it
    /// has no recording directory): `field` is the request field asking for it.
    #[error("{field}: {message}")]
    Precondition {
        /// The request field.
        field: String,
        /// What is missing, and how to configure it.
        message: String,
    },
    /// No map is stored under this id.
    #[error("map {0:?} not found")]
    MapNotFound(String),
    /// The data directory failed; details are logged, not sent.
    #[error("storage failure: {0}")]
    Storage(StoreError),
    /// The map has more vertices than the planner accepts (`planner.max_map_vertices`).
    #[error(
        "{field}: {vertices} vertices (bounds and obstacles) exceed this planner's bound of {max} (planner.max_map_vertices)"
    )]
    MapTooLarge {
        /// The map's request field (`map`), or the stored map.
        field: String,
        /// How many vertices it has.
        vertices: usize,
        /// The bound.
        max: usize,
    },
    /// The work stopped because every caller waiting for it had gone.
    #[error("cancelled: every caller waiting for this work has gone")]
    Cancelled,
    /// A shared build's error, as each of the callers that waited for it gets it.
    #[error(transparent)]
    Shared(Arc<PlannerError>),
}

rumbo_edge::invalid_argument!(PlannerError);

impl PlannerError {
    /// A refused `recording_path` ([`rumbo_record::Recordings`]): FAILED_PRECONDITION while
    /// the planner has no recording directory, else INVALID_ARGUMENT; both name the field.
    pub fn recording(err: rumbo_record::RecordError) -> Self {
        match err {
            rumbo_record::RecordError::Off { .. } => Self::Precondition {
                field: "recording_path".into(),
                message: err.to_string(),
            },
            other => Self::invalid("recording_path", other.to_string()),
        }
    }

    /// A validation's error, or [`PlannerError::Cancelled`] when `cancel` stopped it.
    pub fn unless_cancelled(err: rumbo_edge::FieldError, cancel: &rumbo_geometry::Cancel) -> Self {
        if cancel.is_cancelled() {
            Self::Cancelled
        } else {
            err.into()
        }
    }

    /// A shared build's error as one waiter's: itself when no other waiter holds it.
    pub fn from_shared(e: Arc<PlannerError>) -> Self {
        Arc::try_unwrap(e).unwrap_or_else(Self::Shared)
    }

    /// The error itself, also when several callers share it ([`PlannerError::Shared`]).
    pub fn unshared(&self) -> &PlannerError {
        match self {
            Self::Shared(inner) => inner.unshared(),
            other => other,
        }
    }
}

impl From<StoreError> for PlannerError {
    fn from(err: StoreError) -> Self {
        match err {
            StoreError::NotFound(id) => Self::MapNotFound(id),
            other => Self::Storage(other),
        }
    }
}

impl From<PlannerError> for Status {
    fn from(err: PlannerError) -> Status {
        status(&err)
    }
}

fn status(err: &PlannerError) -> Status {
    match err {
        PlannerError::InvalidArgument { .. }
        | PlannerError::Query(_)
        | PlannerError::NotFree { .. } => Status::invalid_argument(err.to_string()),
        PlannerError::MapNotFound(_) => Status::not_found(err.to_string()),
        PlannerError::Precondition { .. } => Status::failed_precondition(err.to_string()),
        // The shared store's outage is the caller's to know and retry (it names the store
        // and its setting, never a secret).
        PlannerError::Storage(inner @ StoreError::Unavailable { .. }) => {
            Status::unavailable(inner.to_string())
        }
        PlannerError::Storage(inner) => {
            tracing::error!(error = %inner, "map storage failed");
            Status::internal("the planner's map storage failed; see its log")
        }
        PlannerError::MapTooLarge { .. } => Status::resource_exhausted(err.to_string()),
        PlannerError::Cancelled => Status::cancelled(err.to_string()),
        PlannerError::Shared(inner) => status(inner),
    }
}

/// Everything that can end a mission without arrival. Refused requests are returned as the
/// `Navigate` call's status; a mission that has started reports its failure as a
/// `MissionFailed` event whose `reason` is this error's text (and whose `result` is
/// [`MissionError::result`]).
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// The request was refused before the mission started.
    #[error(transparent)]
    Refused(#[from] PlannerError),
    /// The robot's pose could not be read from the gateway.
    #[error("cannot read the pose of robot {robot:?}: {cause}")]
    Pose {
        /// The robot's id.
        robot: String,
        /// Why its pose could not be read.
        cause: PoseError,
    },
    /// The planner refused the query from where the robot is.
    #[error("planning failed: {0}")]
    Planning(PlannerError),
    /// The plan's job panicked in the compute stage.
    #[error("planning task failed: {0}")]
    PlanningTask(JobPanicked),
    /// No collision-free path reaches the goal from where the robot is.
    #[error("no path to the goal: {0}")]
    NoPath(String),
    /// The navigator's `Generate` failed.
    #[error("the navigator could not make a trajectory: {}", .0.message())]
    Navigator(Status),
    /// The navigator answered without the trajectory it must carry.
    #[error("the navigator answered without a trajectory")]
    NoTrajectory,
    /// The pilot refused the `Follow`.
    #[error("the pilot refused: {} ({:?})", .0.message(), .0.code())]
    PilotRefused(Status),
    /// The pilot's `Follow` stream broke.
    #[error("the pilot's stream failed: {} ({:?})", .0.message(), .0.code())]
    PilotStream(Status),
    /// The pilot's `Follow` stream ended before its result.
    #[error("the pilot's stream ended without a result")]
    NoResult,
    /// The pilot ended the follow without arrival, and no re-plan is allowed.
    #[error("the pilot ended with {:?}: {}", .0.status(), .0.reason)]
    PilotEnded(ctl::FollowResult),
}

/// Why the robot's pose could not be read.
#[derive(Debug, thiserror::Error)]
pub enum PoseError {
    /// A gateway call failed.
    #[error("{}", .0.message())]
    Gateway(#[from] Status),
    /// The gateway's state stream ended before a pose came.
    #[error("the gateway's state stream ended")]
    StreamEnded,
    /// No pose came within the wait.
    #[error("no pose of robot {robot:?} from the gateway within {seconds} s")]
    Timeout {
        /// The robot's id.
        robot: String,
        /// How long the mission waited, s.
        seconds: u64,
    },
}

impl MissionError {
    /// The last follow's result, for the `MissionFailed` event (the robot moved).
    pub fn result(&self) -> Option<&ctl::FollowResult> {
        match self {
            Self::PilotEnded(result) => Some(result),
            _ => None,
        }
    }
}

impl From<MissionError> for Status {
    fn from(err: MissionError) -> Status {
        match err {
            MissionError::Refused(inner) | MissionError::Planning(inner) => Status::from(inner),
            MissionError::PlanningTask(inner) => {
                tracing::error!(error = %inner, "mission planning task failed");
                Status::internal("planner task failed; see its log")
            }
            other @ (MissionError::NoPath(_) | MissionError::PilotEnded(_)) => {
                Status::failed_precondition(other.to_string())
            }
            other @ (MissionError::Pose { .. }
            | MissionError::Navigator(_)
            | MissionError::NoTrajectory
            | MissionError::PilotRefused(_)
            | MissionError::PilotStream(_)
            | MissionError::NoResult) => Status::unavailable(other.to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use tonic::Code;

    use super::*;

    #[test]
    fn a_refusal_keeps_the_planner_s_code_and_message() {
        let refused = MissionError::from(PlannerError::invalid("robot_id", "is required"));
        let status = Status::from(refused);
        assert_eq!(status.code(), Code::InvalidArgument);
        assert_eq!(status.message(), "robot_id: is required");
        let unknown = Status::from(MissionError::from(PlannerError::MapNotFound("nope".into())));
        assert_eq!(unknown.code(), Code::NotFound);
        assert_eq!(unknown.message(), "map \"nope\" not found");
    }

    #[test]
    fn a_failure_s_reason_says_which_step_failed_and_why() {
        let timeout = MissionError::Pose {
            robot: "amigo-1".into(),
            cause: PoseError::Timeout {
                robot: "amigo-1".into(),
                seconds: 5,
            },
        };
        assert_eq!(
            timeout.to_string(),
            "cannot read the pose of robot \"amigo-1\": \
             no pose of robot \"amigo-1\" from the gateway within 5 s"
        );
        assert_eq!(Status::from(timeout).code(), Code::Unavailable);
        let refused = MissionError::PilotRefused(Status::failed_precondition("leased"));
        assert_eq!(
            refused.to_string(),
            "the pilot refused: leased (FailedPrecondition)"
        );
        let ended = MissionError::PilotEnded(ctl::FollowResult {
            status: ctl::FollowStatus::Aborted as i32,
            reason: "tracking error 1.2 m".into(),
            ..Default::default()
        });
        assert_eq!(
            ended.to_string(),
            "the pilot ended with Aborted: tracking error 1.2 m"
        );
        assert!(ended.result().is_some());
        assert_eq!(Status::from(ended).code(), Code::FailedPrecondition);
        let too_large = Status::from(MissionError::Planning(PlannerError::Shared(Arc::new(
            PlannerError::MapTooLarge {
                field: "stored map \"floor\"".into(),
                vertices: 120_004,
                max: 100_000,
            },
        ))));
        assert_eq!(too_large.code(), Code::ResourceExhausted);
        assert_eq!(
            too_large.message(),
            "stored map \"floor\": 120004 vertices (bounds and obstacles) exceed this \
             planner's bound of 100000 (planner.max_map_vertices)"
        );
        let panicked = Status::from(MissionError::PlanningTask(JobPanicked));
        assert_eq!(panicked.code(), Code::Internal);
        assert_eq!(panicked.message(), "planner task failed; see its log");
    }
}
