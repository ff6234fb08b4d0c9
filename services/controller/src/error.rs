//! The controller's one error type and its one mapping to gRPC status codes.

use tonic::Status;

use rumbo_pilot::vocabulary::LawError;

/// Everything that can go wrong in the controller service.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// Malformed input: `field` is the request field's path (e.g.
    /// `controller.potential.k1p`), `message` says what is wrong with which value.
    #[error("{field}: {message}")]
    InvalidArgument {
        /// The request field's path.
        field: String,
        /// What is wrong with which value.
        message: String,
    },
    /// An unknown robot.
    #[error("{0}")]
    NotFound(String),
    /// The robot is in the wrong state (leased by another pilot).
    #[error("{0}")]
    Precondition(String),
    /// The gateway or the robot's link cannot be reached.
    #[error("{0}")]
    Unavailable(String),
    /// Too many Follows are running.
    #[error("{0}")]
    ResourceExhausted(String),
    /// The caller is not identified (UNAUTHENTICATED): the gateway refused their
    /// credentials, or none came.
    #[error("{0}")]
    Unauthenticated(String),
    /// The caller may not do this (PERMISSION_DENIED), as the gateway decided.
    #[error("{0}")]
    PermissionDenied(String),
}

rumbo_edge::invalid_argument!(ControllerError);

impl ControllerError {
    /// A refused `recording_path` ([`rumbo_record::Recordings`]): FAILED_PRECONDITION while
    /// the controller has no recording directory, else INVALID_ARGUMENT; both name the
    /// field.
    pub fn recording(err: rumbo_record::RecordError) -> Self {
        match err {
            rumbo_record::RecordError::Off { .. } => {
                Self::Precondition(format!("recording_path: {err}"))
            }
            other => Self::invalid("recording_path", other.to_string()),
        }
    }

    /// A domain error, its field placed under the request's `controller` (spec fields)
    /// or at the top level (state, robot, reference, dt).
    pub fn from_law(err: LawError) -> Self {
        let field = err.field();
        let top = [
            "dt",
            "state.",
            "robot.t",
            "robot.pose",
            "robot.v",
            "robot.omega",
            "reference.",
            "lookahead_reference.",
        ];
        let path = if top.iter().any(|p| field.starts_with(p)) {
            field
        } else {
            format!("controller.{field}")
        };
        Self::invalid(path, err.to_string())
    }
}

impl From<ControllerError> for Status {
    fn from(err: ControllerError) -> Status {
        match &err {
            ControllerError::InvalidArgument { .. } => Status::invalid_argument(err.to_string()),
            ControllerError::NotFound(_) => Status::not_found(err.to_string()),
            ControllerError::Precondition(_) => Status::failed_precondition(err.to_string()),
            ControllerError::Unavailable(_) => Status::unavailable(err.to_string()),
            ControllerError::ResourceExhausted(_) => Status::resource_exhausted(err.to_string()),
            ControllerError::Unauthenticated(_) => Status::unauthenticated(err.to_string()),
            ControllerError::PermissionDenied(_) => Status::permission_denied(err.to_string()),
        }
    }
}
