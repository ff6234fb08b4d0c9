//! The gateway's one error type and its one mapping to gRPC status codes.

use tonic::Status;

use crate::auth::AuthError;
use crate::lease::LeaseError;

/// Everything that can go wrong in the gateway.
#[derive(Debug, thiserror::Error)]
pub enum GatewayError {
    /// Malformed input: `field` names the request field, `message` the value's fault.
    #[error("{field}: {message}")]
    InvalidArgument {
        /// The request field.
        field: String,
        /// What is wrong with its value.
        message: String,
    },
    /// No robot has this id.
    #[error("robot {0:?} not found")]
    RobotNotFound(String),
    /// The lease rules refused the call.
    #[error("robot {robot:?}: {source}")]
    Lease {
        /// The robot's id.
        robot: String,
        /// Which rule refused it.
        source: LeaseError,
    },
    /// The robot cannot take this command now (e.g. a mode it does not accept).
    #[error("robot {robot:?}: {message}")]
    Precondition {
        /// The robot's id.
        robot: String,
        /// Why not now.
        message: String,
    },
    /// The link to the robot is down, or the robot did not answer in time.
    #[error("robot {robot:?} is unavailable: {message}")]
    Unavailable {
        /// The robot's id.
        robot: String,
        /// What happened to the link.
        message: String,
    },
    /// The caller is not authenticated or not allowed.
    #[error("{0}")]
    Auth(#[from] AuthError),
}

rumbo_edge::invalid_argument!(GatewayError);

impl GatewayError {
    /// An [`GatewayError::Unavailable`] for `robot`.
    pub fn unavailable(robot: &str, message: impl Into<String>) -> Self {
        Self::Unavailable {
            robot: robot.to_owned(),
            message: message.into(),
        }
    }
}

impl From<GatewayError> for Status {
    fn from(err: GatewayError) -> Status {
        match &err {
            GatewayError::InvalidArgument { .. } => Status::invalid_argument(err.to_string()),
            GatewayError::RobotNotFound(_) => Status::not_found(err.to_string()),
            GatewayError::Lease { .. } | GatewayError::Precondition { .. } => {
                Status::failed_precondition(err.to_string())
            }
            GatewayError::Unavailable { .. } => Status::unavailable(err.to_string()),
            GatewayError::Auth(e) => Status::from(e.clone()),
        }
    }
}
