//! The planner's one error type and its one mapping to gRPC status codes.

use rumbo_geometry::QueryError;
use tonic::Status;

use crate::store::StoreError;

/// Everything that can go wrong in the planner.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// Malformed input: `field` is the request field's path (e.g.
    /// `map.obstacles[2].polygon`), `message` says what is wrong with which value.
    #[error("{field}: {message}")]
    InvalidArgument { field: String, message: String },
    /// Start or goal not usable (outside the bounds, inside a grown obstacle, non-finite).
    #[error("{0}")]
    Query(#[from] QueryError),
    #[error("map {0:?} not found")]
    MapNotFound(String),
    /// The data directory failed; details are logged, not sent.
    #[error("storage failure: {0}")]
    Storage(StoreError),
}

impl PlannerError {
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::InvalidArgument {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl From<rumbo_edge::FieldError> for PlannerError {
    fn from(err: rumbo_edge::FieldError) -> Self {
        Self::InvalidArgument {
            field: err.field,
            message: err.message,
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
