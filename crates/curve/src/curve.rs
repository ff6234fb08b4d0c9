//! The common interface of every time-parametrised reference: the piecewise spline and
//! the analytic test curves. A controller tracks a `&dyn Curve` without knowing which.

use crate::error::CurveError;
use crate::sample::{Sample, unwrap_near};
use rumbo_math::Real;

/// A planar reference curve `p(t)` on a closed time interval, with exact derivatives.
pub trait Curve {
    /// The time interval `[t_start, t_end]` (s) on which the curve is defined.
    fn t_range(&self) -> (Real, Real);

    /// The sample at `t` (s). Outside [`Curve::t_range`] the time is clamped to it: the
    /// returned sample is the one at the nearest end (and its `t` is that end's time).
    /// θ is in (−π, π]; use a [`Cursor`] or [`Curve::sample`] for a continuous θ.
    fn eval(&self, t: Real) -> Sample;

    /// As [`Curve::eval`], with a lookup hint the implementation may read and update
    /// (the index of the segment used last); for monotone sampling in O(1) per call.
    fn eval_hinted(&self, t: Real, hint: &mut usize) -> Sample {
        let _ = hint;
        self.eval(t)
    }

    /// `t_end − t_start` (s).
    fn duration(&self) -> Real {
        let (a, b) = self.t_range();
        b - a
    }

    /// Samples at `t_start + i·period` for `i = 0, 1, …` and always at `t_end` exactly,
    /// with θ unwrapped (continuous from sample to sample). O(samples).
    ///
    /// Errors: `period` not finite or not positive; more than `max_samples` samples.
    fn sample(&self, period: Real, max_samples: usize) -> Result<Vec<Sample>, CurveError> {
        let (t0, t1) = self.t_range();
        let times = sample_times(t0, t1, period, max_samples)?;
        let mut cursor = Cursor::new(self);
        Ok(times.into_iter().map(|t| cursor.eval(t)).collect())
    }
}

/// A stateful evaluator for (mostly) monotone sampling: it keeps the segment hint and the
/// previous heading, and returns θ unwrapped to within π of the previous sample's θ.
pub struct Cursor<'a, C: Curve + ?Sized> {
    curve: &'a C,
    hint: usize,
    theta: Option<Real>,
}

impl<'a, C: Curve + ?Sized> Cursor<'a, C> {
    /// A cursor at the start of `curve`, with no lookup hint yet.
    pub fn new(curve: &'a C) -> Self {
        Self {
            curve,
            hint: 0,
            theta: None,
        }
    }

    /// The sample at `t`, θ continuous with the previous call's.
    pub fn eval(&mut self, t: Real) -> Sample {
        let mut s = self.curve.eval_hinted(t, &mut self.hint);
        if let Some(previous) = self.theta {
            s.theta = unwrap_near(s.theta, previous);
        }
        self.theta = Some(s.theta);
        s
    }
}

/// Relative slack under which the last regular sample time counts as `t_end`.
const END_SLACK: Real = 1e-9;

/// The sample times `t0 + i·period` (computed by multiplication, no drift) up to `t1`,
/// ending exactly at `t1`. A regular time within `1e-9·period` of `t1` is replaced by it.
pub fn sample_times(
    t0: Real,
    t1: Real,
    period: Real,
    max_samples: usize,
) -> Result<Vec<Real>, CurveError> {
    rumbo_math::check::positive("sample_period", period)?;
    let duration = t1 - t0;
    let steps = (duration / period).floor();
    let exact_end = duration - steps * period <= END_SLACK * period;
    let total = if exact_end { steps + 1.0 } else { steps + 2.0 };
    if total.is_nan() || total > max_samples as Real {
        return Err(CurveError::TooManySamples {
            period,
            duration,
            count: if total.is_finite() {
                total as u64
            } else {
                u64::MAX
            },
            max: max_samples,
        });
    }
    let steps = steps as usize;
    let mut times: Vec<Real> = (0..=steps).map(|i| t0 + i as Real * period).collect();
    if exact_end {
        times[steps] = t1;
    } else {
        times.push(t1);
    }
    Ok(times)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn sample_times_end_exactly() {
        let ts = sample_times(0.0, 1.0, 0.3, 100).unwrap();
        assert_eq!(ts.len(), 5);
        assert_relative_eq!(ts[3], 0.9, epsilon = 1e-15);
        assert!(ts[4].to_bits() == 1.0f64.to_bits());
        let ts = sample_times(0.0, 1.0, 0.1, 100).unwrap();
        assert_eq!(ts.len(), 11);
        assert!(ts[10].to_bits() == 1.0f64.to_bits());
    }

    #[test]
    fn sample_times_reject_bad_periods_and_counts() {
        assert!(matches!(
            sample_times(0.0, 1.0, 0.0, 10),
            Err(CurveError::OutOfRange {
                field: "sample_period",
                ..
            })
        ));
        assert!(matches!(
            sample_times(0.0, 1.0, Real::NAN, 10),
            Err(CurveError::OutOfRange { .. })
        ));
        assert!(matches!(
            sample_times(0.0, 1.0, 0.01, 50),
            Err(CurveError::TooManySamples {
                count: 101,
                max: 50,
                ..
            })
        ));
        assert!(matches!(
            sample_times(0.0, 1.0, 1e-300, 50),
            Err(CurveError::TooManySamples { .. })
        ));
    }
}
