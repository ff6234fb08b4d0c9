//! The field checks of every service, spelt once: the numeric rules of
//! [`rumbo_math::check`] (re-exported here, so a service writes `rumbo_edge::check::positive`)
//! and the contract's id rules.
//!
//! An id ([`id`]: robots, obstacles) is 1-128 characters of `[A-Za-z0-9._-]`; a map id
//! ([`map_id`]) also does not start with `.` (the planner stores a map under its id).

pub use rumbo_math::check::*;

use crate::FieldError;

/// The longest id, in characters (ASCII, so also in bytes).
pub const MAX_ID_LEN: usize = 128;

/// Whether every character of `id` is one of `[A-Za-z0-9._-]`.
fn id_characters(id: &str) -> bool {
    id.bytes()
        .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-'))
}

/// Checks an id of the contract (a robot's, an obstacle's): 1-128 characters of
/// `[A-Za-z0-9._-]`. The error names `field` and quotes the id.
pub fn id(field: &str, id: &str) -> Result<(), FieldError> {
    if (1..=MAX_ID_LEN).contains(&id.len()) && id_characters(id) {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("{id:?} must be 1-128 characters of letters, digits, '.', '_' and '-'"),
        ))
    }
}

/// Checks a map id: an [`id`] that does not start with `.` (it names a file).
pub fn map_id(field: &str, id: &str) -> Result<(), FieldError> {
    if (1..=MAX_ID_LEN).contains(&id.len()) && id_characters(id) && !id.starts_with('.') {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!(
                "{id:?} must be 1-128 characters of letters, digits, '.', '_' and '-', not starting with '.'"
            ),
        ))
    }
}

/// A numeric check's error as the edge's.
impl From<Invalid<'_>> for FieldError {
    fn from(e: Invalid<'_>) -> Self {
        FieldError::new(e.field, e.message())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_1_to_128_characters_of_the_set() {
        let longest = "a".repeat(128);
        for good in [
            "a",
            "amigo-1",
            "lab.v2_x",
            "A-Z.0_9",
            longest.as_str(),
            ".hidden",
        ] {
            assert!(id("robot_id", good).is_ok(), "{good:?}");
        }
        for bad in [
            String::new(),
            "a".repeat(129),
            "no spaces".into(),
            "a/b".into(),
            "é".into(),
            "bad id!".into(),
            "tab\t".into(),
        ] {
            let err = id("robot_id", &bad).unwrap_err();
            assert_eq!(err.field, "robot_id");
            assert!(err.message.contains(&format!("{bad:?}")), "{err}");
            assert!(err.message.contains("1-128 characters"), "{err}");
        }
    }

    #[test]
    fn map_ids_also_do_not_start_with_a_dot() {
        let longest = "m".repeat(128);
        for good in ["m", "lab-1.v2_x", "a.", longest.as_str()] {
            assert!(map_id("map.id", good).is_ok(), "{good:?}");
        }
        for bad in [
            String::new(),
            "m".repeat(129),
            ".hidden".into(),
            "..".into(),
            "a/b".into(),
            "a b".into(),
        ] {
            let err = map_id("map.id", &bad).unwrap_err();
            assert_eq!(err.field, "map.id");
            assert!(err.message.contains(&format!("{bad:?}")), "{err}");
        }
    }

    #[test]
    fn numeric_errors_become_field_errors() {
        let err: FieldError = positive("params.mass", -1.0).unwrap_err().into();
        assert_eq!(
            err,
            FieldError::new("params.mass", "-1 must be finite and > 0")
        );
    }
}
