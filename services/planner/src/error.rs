//! The planner's error types and their one mapping each to gRPC status codes: the
//! planner's ([`PlannerError`]: maps and plans) and the mission's ([`MissionError`]: a
//! `Navigate` refused at its start, or failed while it runs).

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
    /// No map is stored under this id.
    #[error("map {0:?} not found")]
    MapNotFound(String),
    /// The data directory failed; details are logged, not sent.
    #[error("storage failure: {0}")]
    Storage(StoreError),
}

rumbo_edge::invalid_argument!(PlannerError);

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
        match &err {
            PlannerError::InvalidArgument { .. } | PlannerError::Query(_) => {
                Status::invalid_argument(err.to_string())
            }
            PlannerError::MapNotFound(_) => Status::not_found(err.to_string()),
            PlannerError::Storage(inner) => {
                tracing::error!(error = %inner, "map storage failed");
                Status::internal("the planner's map storage failed; see its log")
            }
        }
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
        let panicked = Status::from(MissionError::PlanningTask(JobPanicked));
        assert_eq!(panicked.code(), Code::Internal);
        assert_eq!(panicked.message(), "planner task failed; see its log");
    }
}
