//! The one error type of the crate: what is wrong, naming the YAML key and its value.

/// Why a map cannot be read, imported or written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridMapError {
    /// The YAML text does not parse, or is not a mapping of keys.
    #[error("not a map_server YAML file: {reason}")]
    Yaml {
        /// What the parser said.
        reason: String,
    },
    /// A required key is absent.
    #[error("{key}: missing (a map_server YAML needs image, resolution and origin)")]
    Missing {
        /// The key.
        key: &'static str,
    },
    /// A key (or an option) has a value that cannot be used.
    #[error("{key}: {value}: {reason}")]
    Value {
        /// The YAML key or option, e.g. `resolution`, `image`, `simplify`.
        key: String,
        /// The value as given.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {reason}")]
    Write {
        /// The file.
        path: String,
        /// The system's reason.
        reason: String,
    },
    /// A broken invariant of the import (a bug): the message says which.
    #[error("internal error of the grid import: {0}")]
    Internal(String),
}

impl GridMapError {
    /// A [`GridMapError::Value`] for `key` with `value` and `reason`.
    pub fn value(key: impl Into<String>, value: impl ToString, reason: impl Into<String>) -> Self {
        Self::Value {
            key: key.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// The key or option the error is about, if any.
    pub fn key(&self) -> Option<&str> {
        match self {
            Self::Missing { key } => Some(key),
            Self::Value { key, .. } => Some(key),
            Self::Yaml { .. } | Self::Write { .. } | Self::Internal(_) => None,
        }
    }
}
