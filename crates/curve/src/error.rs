//! The one error type of the crate.
//!
//! Every variant carries the name of the offending input field (as the trajectory
//! service's proto spells it, e.g. `waypoints`, `duration`, `limits.max_speed`,
//! `sample_period`) and, where it applies, the index, so that an adapter can build an
//! `INVALID_ARGUMENT` message that names the field and the value without parsing text.

use rumbo_math::Real;
use rumbo_math::check::{Invalid, Rule};

/// What can go wrong when building, timing, sampling or checking a curve.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CurveError {
    /// Fewer points than the operation needs (a spline needs 2 waypoints).
    #[error("{field}: need at least {min} points, got {got}")]
    TooFewPoints {
        field: &'static str,
        min: usize,
        got: usize,
    },
    /// Two parallel inputs (times and values) have different lengths.
    #[error("{field}: expected {expected} entries, got {got}")]
    LengthMismatch {
        field: &'static str,
        expected: usize,
        got: usize,
    },
    /// A NaN or infinite number; `component` is `"x"`, `"y"` or `""` for a scalar.
    #[error("{field}[{index}]{} is not finite ({value})", dotted(component))]
    NonFinite {
        field: &'static str,
        index: usize,
        component: &'static str,
        value: Real,
    },
    /// A waypoint (closer than [`crate::timing::MIN_SEPARATION`] to its predecessor).
    #[error("waypoints[{index}] repeats waypoints[{}] (they are {distance} m apart)", index - 1)]
    RepeatedWaypoint { index: usize, distance: Real },
    /// Knot times must be strictly increasing.
    #[error("{field}[{index}] = {value} s is not after {field}[{}] = {previous} s", index - 1)]
    NonIncreasingTime {
        field: &'static str,
        index: usize,
        value: Real,
        previous: Real,
    },
    /// A scalar outside its admissible range (non-positive durations, periods, limits…).
    #[error("{field} = {value} is out of range: must be {expected}")]
    OutOfRange {
        field: &'static str,
        value: Real,
        expected: &'static str,
    },
    /// A field that another given field requires (wheel radius for a wheel-speed limit).
    #[error("{field} is required when {because} is given")]
    MissingField {
        field: &'static str,
        because: &'static str,
    },
    /// Piecewise segments that do not join in time.
    #[error("segments[{index}].t0 = {t0} s does not continue segments[{}].t1 = {previous_t1} s", index - 1)]
    Discontinuous {
        index: usize,
        t0: Real,
        previous_t1: Real,
    },
    /// The limits cannot be met by any duration, or do not bound it at all.
    #[error("limits: {reason}")]
    Infeasible {
        field: &'static str,
        reason: &'static str,
    },
    /// Sampling would produce more samples than allowed.
    #[error(
        "sample_period {period} s over {duration} s gives {count} samples, above the maximum {max}"
    )]
    TooManySamples {
        period: Real,
        duration: Real,
        count: u64,
        max: usize,
    },
    /// The clearance repair ran out of rounds; where the curve still cuts in.
    #[error(
        "clearance {min_clearance} m below the required {required} m at t = {t} s, ({x}, {y}), after {rounds} repair rounds"
    )]
    Collision {
        rounds: usize,
        required: Real,
        min_clearance: Real,
        t: Real,
        x: Real,
        y: Real,
    },
}

fn dotted(component: &str) -> String {
    if component.is_empty() {
        String::new()
    } else {
        format!(".{component}")
    }
}

impl CurveError {
    /// The input field the error is about (proto spelling), for adapters.
    pub fn field(&self) -> &'static str {
        match self {
            CurveError::TooFewPoints { field, .. }
            | CurveError::LengthMismatch { field, .. }
            | CurveError::NonFinite { field, .. }
            | CurveError::NonIncreasingTime { field, .. }
            | CurveError::OutOfRange { field, .. }
            | CurveError::MissingField { field, .. }
            | CurveError::Infeasible { field, .. } => field,
            CurveError::RepeatedWaypoint { .. } | CurveError::Collision { .. } => "waypoints",
            CurveError::Discontinuous { .. } => "segments",
            CurveError::TooManySamples { .. } => "sample_period",
        }
    }
}

/// A broken [`rumbo_math::check`] rule: a non-finite scalar is [`CurveError::NonFinite`]
/// (index 0, no component), any other rule [`CurveError::OutOfRange`] with the rule's
/// [summary](Rule::summary).
impl From<Invalid<'static>> for CurveError {
    fn from(e: Invalid<'static>) -> Self {
        let Invalid {
            field, value, rule, ..
        } = e;
        match rule {
            Rule::Finite => CurveError::NonFinite {
                field,
                index: 0,
                component: "",
                value,
            },
            rule => CurveError::OutOfRange {
                field,
                value,
                expected: rule.summary(),
            },
        }
    }
}
