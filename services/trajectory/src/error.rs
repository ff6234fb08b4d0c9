//! The navigator's one error type and its one mapping to gRPC status codes.

use rumbo_curve::CurveError;
use tonic::Status;

/// Everything that can go wrong in the navigator.
#[derive(Debug, thiserror::Error)]
pub enum NavigatorError {
    /// Malformed input, naming the request field and the value.
    #[error("{field}: {message}")]
    InvalidArgument {
        /// The request field's path, e.g. `limits.max_speed`.
        field: String,
        /// What is wrong, with the offending value.
        message: String,
    },
    /// The curve library rejected the input (its message names the field).
    #[error("{0}")]
    Curve(CurveError),
    /// The smoothed curve cannot be made clear of the grown obstacles.
    #[error("{0}")]
    NotClear(String),
}

rumbo_edge::invalid_argument!(NavigatorError);

impl From<CurveError> for NavigatorError {
    fn from(err: CurveError) -> Self {
        match err {
            CurveError::Collision { .. } => Self::NotClear(format!(
                "the smoothed curve cannot be made clear of the obstacles: {err}"
            )),
            other => Self::Curve(other),
        }
    }
}

impl From<NavigatorError> for Status {
    fn from(err: NavigatorError) -> Status {
        match &err {
            NavigatorError::InvalidArgument { .. } | NavigatorError::Curve(_) => {
                Status::invalid_argument(err.to_string())
            }
            NavigatorError::NotClear(_) => Status::failed_precondition(err.to_string()),
        }
    }
}
