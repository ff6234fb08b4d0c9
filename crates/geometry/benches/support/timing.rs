//! What the geometry benches share: the median of timings, their printing, a plan's length.

use rumbo_geometry::PlanOutcome;
use std::time::Duration;

/// The median of `v` (the upper one of an even count).
pub(crate) fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

/// `d` in s, ms or µs.
pub(crate) fn fmt(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s >= 1.0 {
        format!("{s:.3} s")
    } else if s >= 1e-3 {
        format!("{:.3} ms", s * 1e3)
    } else {
        format!("{:.2} µs", s * 1e6)
    }
}

/// A found path's length, NaN for none.
pub(crate) fn length(o: &PlanOutcome) -> f64 {
    match o {
        PlanOutcome::Found { length, .. } => *length,
        PlanOutcome::NoPath { .. } => f64::NAN,
    }
}
