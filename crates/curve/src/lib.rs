//! Time-parametrised reference curves: the navigator of thesis section 2.7 (annex C, code E.3)
//! and the test curves of chapter 4 — [`spline`], [`piecewise`], [`sample`] ((2.19)-(2.20)),
//! [`timing`], [`optimal`] and [`pieces`] (time-optimal timing, in-place turns), [`mod@peaks`], [`mod@reference`] ((4.1)-(4.2)), [`clearance`], and the [`Curve`]
//! the controller tracks. Units SI; positions in the caller's frame (`map` in rumbo); times in
//! s. The mathematics: docs/curve.md.
//!
//! ```
//! use rumbo_curve::{Curve, Duplicates, EndCondition, Limits, OptimalOptions, Spacing, Timing};
//! use rumbo_curve::{fit_timed, time_optimal};
//! use rumbo_math::Point2;
//!
//! let path = [Point2::new(0.0, 0.0), Point2::new(2.0, 0.0), Point2::new(2.0, 2.0)];
//! let limits = Limits { v_max: Some(0.5), a_max: Some(0.3), ..Limits::default() };
//! let timing = Timing::Limits { limits, spacing: Spacing::ChordLength };
//! let geometry = fit_timed(&path, &timing, &EndCondition::at_rest(), Duplicates::Reject)?;
//! let timed = time_optimal(&geometry.curve, &limits, &OptimalOptions::default())?;
//! let samples = timed.pieces.sample(0.1, 100_000)?;
//! assert!(samples.iter().all(|s| s.v <= 0.5 + 1e-9 && s.theta.is_finite()));
//! # Ok::<(), rumbo_curve::CurveError>(())
//! ```

pub mod clearance;
pub mod curve;
pub mod error;
mod heap;
mod interval;
pub mod optimal;
pub mod peaks;
pub mod pieces;
pub mod piecewise;
mod poly;
pub mod reference;
pub mod sample;
pub mod spline;
pub mod timing;

pub use clearance::{
    ClearanceReport, DistanceField, RepairOptions, Repaired, min_clearance, repair,
};
pub use curve::{Cursor, Curve, sample_times};
pub use error::CurveError;
pub use optimal::{Attained, Options as OptimalOptions, Timed, time_optimal};
pub use peaks::{Peak, Peaks, peaks};
pub use pieces::{Motion, Piece, Pieces, TurnLimits, turn_in_place};
pub use piecewise::{PiecewiseCubic, Segment};
pub use reference::{Circle, Epicycle, Line};
pub use sample::{Derivatives, Sample, Side, kinematics};
pub use spline::{EndCondition, ScalarEnd, fit, fit_scalar};
pub use timing::{Duplicates, Limits, Spacing, TimedSpline, Timing, fit_timed, knot_times};
