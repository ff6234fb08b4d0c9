//! What every service's error enum says about a malformed field, written once: the
//! `invalid(field, message)` constructor and the conversion from [`crate::FieldError`].

/// For a service error enum with a variant `InvalidArgument { field: String, message:
/// String }`: implements `invalid(field, message)` and `From<rumbo_edge::FieldError>`, so
/// that `?` on an edge conversion gives the service's INVALID_ARGUMENT.
///
/// ```
/// #[derive(Debug)]
/// enum ServiceError {
///     InvalidArgument { field: String, message: String },
/// }
/// rumbo_edge::invalid_argument!(ServiceError);
///
/// let err = ServiceError::from(rumbo_edge::FieldError::new("goal", "is required"));
/// assert!(matches!(err, ServiceError::InvalidArgument { field, .. } if field == "goal"));
/// assert!(matches!(ServiceError::invalid("rate_hz", "-1"), ServiceError::InvalidArgument { .. }));
/// ```
#[macro_export]
macro_rules! invalid_argument {
    ($error:ty) => {
        impl $error {
            /// Malformed input: `field` is the request field's path (e.g.
            /// `map.obstacles[2].polygon`), `message` says what is wrong with which value.
            pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
                Self::InvalidArgument {
                    field: field.into(),
                    message: message.into(),
                }
            }
        }

        impl From<$crate::FieldError> for $error {
            fn from(err: $crate::FieldError) -> Self {
                Self::InvalidArgument {
                    field: err.field,
                    message: err.message,
                }
            }
        }
    };
}
