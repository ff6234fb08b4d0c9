//! The simulator's one error type and its one mapping to gRPC status codes.

use rumbo_robot::{ParamError, SimError};
use tonic::Status;

/// Everything that can go wrong in the simulator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// Malformed input: `field` is the request field's path (e.g. `params.mass`),
    /// `message` says what is wrong with which value.
    #[error("{field}: {message}")]
    InvalidArgument {
        /// The request field's path.
        field: String,
        /// What is wrong with which value.
        message: String,
    },
    /// No robot has this id.
    #[error("robot {0:?} not found")]
    RobotNotFound(String),
    /// A robot with this id exists already.
    #[error("robot {0:?} already exists")]
    AlreadyExists(String),
    /// The simulator holds its limit of robots (the limit).
    #[error("the simulator already holds its limit of {0} robots")]
    TooManyRobots(usize),
    /// A request the robot's state does not allow (e.g. a lock-step robot on the fleet
    /// stream); the message names the robot and says why.
    #[error("{0}")]
    Precondition(String),
    /// A broken invariant (an integration failure); logged, not sent.
    #[error("internal error: {0}")]
    Internal(String),
}

rumbo_edge::invalid_argument!(Error);

impl Error {
    /// The same error with `prefix.` before its field (a message inside a list).
    pub fn within(self, prefix: &str) -> Self {
        match self {
            Self::InvalidArgument { field, message } => Self::InvalidArgument {
                field: format!("{prefix}.{field}"),
                message,
            },
            other => other,
        }
    }

    /// A refusal of `rumbo_robot::RobotSim::new`, named by the spawn request's fields.
    pub fn from_sim(err: SimError) -> Self {
        match err {
            SimError::Params(ParamError::Invalid {
                field,
                value,
                requirement,
            }) => {
                let field = match field {
                    "wheel_loop_bandwidth" => "velocity_loop_bandwidth".to_owned(),
                    f => format!("params.{f}"),
                };
                Self::invalid(field, format!("{value} must be {requirement}"))
            }
            SimError::Slope { field, value } => Self::invalid(
                format!(
                    "slope.{}",
                    if field == "downhill_heading" {
                        "downhill"
                    } else {
                        field
                    }
                ),
                format!("{value} is invalid (angle in [0, pi/2), finite direction)"),
            ),
            SimError::Pose { field, value } => Self::invalid(
                format!("initial_pose.{field}"),
                format!("{value} is not finite"),
            ),
            SimError::KinematicTorque => Self::invalid(
                "input_mode",
                "INPUT_MODE_TORQUE with MODEL_KINEMATIC: the kinematic model takes wheel speeds",
            ),
            other => Self::Internal(other.to_string()),
        }
    }
}

impl From<Error> for Status {
    fn from(err: Error) -> Status {
        match &err {
            Error::InvalidArgument { .. } => Status::invalid_argument(err.to_string()),
            Error::RobotNotFound(_) => Status::not_found(err.to_string()),
            Error::AlreadyExists(_) => Status::already_exists(err.to_string()),
            Error::TooManyRobots(_) => Status::resource_exhausted(err.to_string()),
            Error::Precondition(_) => Status::failed_precondition(err.to_string()),
            Error::Internal(detail) => {
                tracing::error!(error = %detail, "simulator invariant broken");
                Status::internal("the simulator failed; see its log")
            }
        }
    }
}
