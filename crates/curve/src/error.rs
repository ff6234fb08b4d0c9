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
        /// The input field.
        field: &'static str,
        /// The fewest points it needs.
        min: usize,
        /// How many it has.
        got: usize,
    },
    /// Two parallel inputs (times and values) have different lengths.
    #[error("{field}: expected {expected} entries, got {got}")]
    LengthMismatch {
        /// The field whose length is wrong.
        field: &'static str,
        /// The length it must have (that of its partner field).
        expected: usize,
        /// Its length.
        got: usize,
    },
    /// A NaN or infinite number; `component` is `"x"`, `"y"` or `""` for a scalar.
    #[error("{field}[{index}]{} is not finite ({value})", dotted(component))]
    NonFinite {
        /// The input field.
        field: &'static str,
        /// The index of the entry.
        index: usize,
        /// `"x"`, `"y"` or `""` for a scalar.
        component: &'static str,
        /// The offending value.
        value: Real,
    },
    /// A waypoint (closer than [`crate::timing::MIN_SEPARATION`] to its predecessor).
    #[error("waypoints[{index}] repeats waypoints[{}] (they are {distance} m apart)", index - 1)]
    RepeatedWaypoint {
        /// The index of the repeating waypoint.
        index: usize,
        /// Its distance to the previous waypoint (m).
        distance: Real,
    },
    /// Knot times must be strictly increasing.
    #[error("{field}[{index}] = {value} s is not after {field}[{}] = {previous} s", index - 1)]
    NonIncreasingTime {
        /// The input field (knot times, s).
        field: &'static str,
        /// The index of the time that is not after its predecessor.
        index: usize,
        /// That time (s).
        value: Real,
        /// The time before it (s).
        previous: Real,
    },
    /// A scalar outside its admissible range (non-positive durations, periods, limits…).
    #[error("{field} = {value} is out of range: must be {expected}")]
    OutOfRange {
        /// The input field.
        field: &'static str,
        /// The offending value.
        value: Real,
        /// The admissible range, in words.
        expected: &'static str,
    },
    /// A field that another given field requires (wheel radius for a wheel-speed limit).
    #[error("{field} is required when {because} is given")]
    MissingField {
        /// The missing field.
        field: &'static str,
        /// The given field that requires it.
        because: &'static str,
    },
    /// Piecewise segments that do not join in time.
    #[error("segments[{index}].t0 = {t0} s does not continue segments[{}].t1 = {previous_t1} s", index - 1)]
    Discontinuous {
        /// The index of the segment that does not continue its predecessor.
        index: usize,
        /// Its start time (s).
        t0: Real,
        /// The end time of the previous segment (s).
        previous_t1: Real,
    },
    /// The limits cannot be met by any duration, or do not bound it at all.
    #[error("{field}: {reason}")]
    Infeasible {
        /// The field to blame (`limits`).
        field: &'static str,
        /// Why no duration fits.
        reason: String,
    },
    /// Sampling would produce more samples than allowed.
    #[error(
        "sample_period {period} s over {duration} s gives {count} samples, above the maximum {max}"
    )]
    TooManySamples {
        /// The requested sample period (s).
        period: Real,
        /// The curve's duration (s).
        duration: Real,
        /// How many samples that would give.
        count: u64,
        /// The most samples allowed.
        max: usize,
    },
    /// The clearance repair ran out of rounds; where the curve still cuts in.
    #[error(
        "clearance {min_clearance} m below the required {required} m at t = {t} s, ({x}, {y}), after {rounds} repair rounds"
    )]
    Collision {
        /// How many repair rounds ran.
        rounds: usize,
        /// The clearance required (m).
        required: Real,
        /// The smallest clearance left (m).
        min_clearance: Real,
        /// Where it is, on the curve (s).
        t: Real,
        /// Where it is, x (m, the curve's frame).
        x: Real,
        /// Where it is, y (m, the curve's frame).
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
