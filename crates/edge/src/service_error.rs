//! What every service's error enum says about a malformed field, written once: the
//! `invalid(field, message)` constructor and the conversions from [`crate::FieldError`]
//! and from a numeric check's [`crate::check::Invalid`].

/// For a service error enum with a variant `InvalidArgument { field: String, message:
/// String }`: implements `invalid(field, message)`, `From<rumbo_edge::FieldError>` and
/// `From<rumbo_edge::check::Invalid<'_>>` (its [`message`](crate::check::Invalid::message)),
/// so that `?` on an edge conversion or a numeric check gives the service's
/// INVALID_ARGUMENT.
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
///
/// let err = ServiceError::from(rumbo_edge::check::positive("dt", -1.0).unwrap_err());
/// assert!(matches!(
///     err,
///     ServiceError::InvalidArgument { field, message }
///         if field == "dt" && message == "-1 must be finite and > 0"
/// ));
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

        impl From<$crate::check::Invalid<'_>> for $error {
            fn from(err: $crate::check::Invalid<'_>) -> Self {
                Self::invalid(err.field, err.message())
            }
        }
    };
}
