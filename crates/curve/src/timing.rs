//! From waypoints to knot times: the thesis's uniform spacing (code E.3 line 1), spacing
//! proportional to chord length, and the shortest uniformly scaled duration that respects
//! kinematic limits on the whole continuous curve:
//! `k = max(v̂/v_max, ω̂/ω_max, √(â/a_max), r̂/(r · wheel_speed_max))` from the certified peaks
//! ([`mod@crate::peaks`]) of the fit at unit duration, or bisection for clamped splines with
//! non-zero end velocities. Why scaling commutes and the bisection's assumption:
//! docs/curve.md, "Timing".

use crate::error::CurveError;
use crate::peaks::{Peaks, peaks};
use crate::piecewise::PiecewiseCubic;
use crate::spline::{EndCondition, fit};
use rumbo_math::check;
use rumbo_math::{Point2, Real};

/// Consecutive waypoints closer than this (m) are repeats.
pub const MIN_SEPARATION: Real = 1e-9;
/// The largest accepted duration (s), about 116 days.
pub const MAX_DURATION: Real = 1e7;

/// How knot times are spread over the duration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Spacing {
    /// Proportional to the cumulative chord length (default): about uniform speed.
    #[default]
    ChordLength,
    /// Equal time between consecutive waypoints whatever their distance (thesis, E.3 line 1).
    Uniform,
}

/// What to do with consecutive repeated waypoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Duplicates {
    /// An error naming the index (default).
    #[default]
    Reject,
    /// Drop the repeats, keeping the first of each run.
    Merge,
}

/// Kinematic limits; any subset may be given (`None` = unlimited). All in SI: m/s, rad/s,
/// m/s², wheel speed in rad/s, wheel radius and half track in m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Limits {
    /// Speed limit |v| (m/s).
    pub v_max: Option<Real>,
    /// Turn-rate limit |ω| (rad/s).
    pub omega_max: Option<Real>,
    /// Bound on the acceleration vector's norm √(ẍ² + ÿ²).
    pub a_max: Option<Real>,
    /// Bound on each wheel's speed |v ± bω|/r; needs `wheel_radius` and `half_track`.
    pub wheel_speed_max: Option<Real>,
    /// Wheel radius r (m), for `wheel_speed_max`.
    pub wheel_radius: Option<Real>,
    /// Half the distance between the wheels b (m), for `wheel_speed_max`.
    pub half_track: Option<Real>,
}

impl Limits {
    /// Checks every given limit is finite and positive, and that a wheel-speed limit comes
    /// with the wheel radius and half track.
    pub fn validate(&self) -> Result<(), CurveError> {
        let fields = [
            ("limits.max_speed", self.v_max),
            ("limits.max_turn_rate", self.omega_max),
            ("limits.max_acceleration", self.a_max),
            ("limits.max_wheel_speed", self.wheel_speed_max),
            ("limits.wheel_radius", self.wheel_radius),
            ("limits.half_track", self.half_track),
        ];
        for (field, value) in fields {
            if let Some(value) = value {
                check::positive_at_most(field, value, 1e9, "")?;
            }
        }
        if self.wheel_speed_max.is_some() {
            for (field, value) in [
                ("limits.wheel_radius", self.wheel_radius),
                ("limits.half_track", self.half_track),
            ] {
                if value.is_none() {
                    return Err(CurveError::MissingField {
                        field,
                        because: "limits.max_wheel_speed",
                    });
                }
            }
        }
        if self.v_max.is_none()
            && self.omega_max.is_none()
            && self.a_max.is_none()
            && self.wheel_speed_max.is_none()
        {
            return Err(CurveError::Infeasible {
                field: "limits",
                reason: "no limit given",
            });
        }
        Ok(())
    }

    /// The half track to compute rim speeds with, when a wheel limit is given.
    fn wheel(&self) -> Option<(Real, Real, Real)> {
        Some((self.wheel_speed_max?, self.wheel_radius?, self.half_track?))
    }

    /// The smallest time-scale factor k ≥ 0 with which a curve of these peaks meets every
    /// limit: the curve run k times slower is the fastest admissible one.
    pub fn scale_for(&self, p: &Peaks) -> Real {
        let mut k: Real = 0.0;
        if let Some(v) = self.v_max {
            k = k.max(p.speed.bound / v);
        }
        if let Some(w) = self.omega_max {
            k = k.max(p.turn_rate.bound / w);
        }
        if let Some(a) = self.a_max {
            k = k.max((p.acceleration.bound / a).sqrt());
        }
        if let (Some((w, r, _)), Some(rim)) = (self.wheel(), p.rim_speed) {
            k = k.max(rim.bound / (r * w));
        }
        k
    }

    /// Whether a curve of these peaks respects every limit (to `1e-9` relative).
    pub fn admits(&self, p: &Peaks) -> bool {
        self.scale_for(p) <= 1.0 + 1e-9
    }
}

/// How the duration is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timing {
    /// A given total duration (s).
    Duration {
        /// The total duration (s).
        duration: Real,
        /// How the knot times are spread over it.
        spacing: Spacing,
    },
    /// The shortest uniformly scaled duration that meets the limits.
    Limits {
        /// The limits to meet.
        limits: Limits,
        /// How the knot times are spread before scaling.
        spacing: Spacing,
    },
}

/// A timed spline: the curve, and the waypoints and knot times it went through.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedSpline {
    /// The interpolating curve (m, over s).
    pub curve: PiecewiseCubic,
    /// The waypoints it passes through (m).
    pub waypoints: Vec<Point2>,
    /// The knot time of each waypoint (s).
    pub times: Vec<Real>,
}

/// Checks waypoints: at least 2, finite, no consecutive repeats (closer than
/// [`MIN_SEPARATION`]) unless `duplicates` is [`Duplicates::Merge`]. Returns the waypoints
/// to use. O(n).
pub fn prepare_waypoints(
    waypoints: &[Point2],
    duplicates: Duplicates,
) -> Result<Vec<Point2>, CurveError> {
    for (index, p) in waypoints.iter().enumerate() {
        for (component, value) in [("x", p.x), ("y", p.y)] {
            if !value.is_finite() {
                return Err(CurveError::NonFinite {
                    field: "waypoints",
                    index,
                    component,
                    value,
                });
            }
        }
    }
    let mut out: Vec<Point2> = Vec::with_capacity(waypoints.len());
    for (index, &p) in waypoints.iter().enumerate() {
        if let Some(last) = out.last() {
            let distance = (p - last).norm();
            if distance < MIN_SEPARATION {
                match duplicates {
                    Duplicates::Reject => {
                        return Err(CurveError::RepeatedWaypoint { index, distance });
                    }
                    Duplicates::Merge => continue,
                }
            }
        }
        out.push(p);
    }
    if out.len() < 2 {
        return Err(CurveError::TooFewPoints {
            field: "waypoints",
            min: 2,
            got: out.len(),
        });
    }
    Ok(out)
}

/// Knot times from 0 to `duration` (s): proportional to cumulative chord length, or uniform
/// (E.3 line 1: `t = 0 : T/(n−1) : T`). The last is exactly `duration`. O(n).
pub fn knot_times(
    waypoints: &[Point2],
    duration: Real,
    spacing: Spacing,
) -> Result<Vec<Real>, CurveError> {
    check::positive_at_most("duration", duration, MAX_DURATION, "s")?;
    let n = waypoints.len();
    if n < 2 {
        return Err(CurveError::TooFewPoints {
            field: "waypoints",
            min: 2,
            got: n,
        });
    }
    let mut times: Vec<Real> = match spacing {
        Spacing::Uniform => (0..n)
            .map(|i| duration * i as Real / (n - 1) as Real)
            .collect(),
        Spacing::ChordLength => {
            let mut cumulative = Vec::with_capacity(n);
            let mut total = 0.0;
            cumulative.push(0.0);
            for w in waypoints.windows(2) {
                total += (w[1] - w[0]).norm();
                cumulative.push(total);
            }
            cumulative
                .into_iter()
                .map(|l| duration * l / total)
                .collect()
        }
    };
    times[n - 1] = duration;
    crate::spline::validate_times(&times)?;
    Ok(times)
}

/// Waypoints → timed spline: validation, knot times, fit. O(n) for a given duration; for
/// limits O(n) plus the certified peaks (and ~100 refits for non-zero clamped velocities).
///
/// Errors: as [`prepare_waypoints`], [`knot_times`], [`Limits::validate`], and
/// [`CurveError::Infeasible`] when the limits do not bound the duration (e.g. only
/// `omega_max` on a straight path) or no duration meets them (clamped end speeds above
/// `v_max`).
pub fn fit_timed(
    waypoints: &[Point2],
    timing: &Timing,
    end: &EndCondition,
    duplicates: Duplicates,
) -> Result<TimedSpline, CurveError> {
    let waypoints = prepare_waypoints(waypoints, duplicates)?;
    let fit_at = |duration: Real, spacing: Spacing| -> Result<TimedSpline, CurveError> {
        let times = knot_times(&waypoints, duration, spacing)?;
        let curve = fit(&times, &waypoints, end)?;
        Ok(TimedSpline {
            curve,
            waypoints: waypoints.clone(),
            times,
        })
    };
    match *timing {
        Timing::Duration { duration, spacing } => fit_at(duration, spacing),
        Timing::Limits { limits, spacing } => {
            limits.validate()?;
            let half_track = limits.wheel().map(|(_, _, b)| b);
            let scale_free = match end {
                // At rest (to 1e-12 m/s): the fit commutes with time scaling.
                EndCondition::Clamped { start, end } => start.norm().max(end.norm()) <= 1e-12,
                EndCondition::Natural | EndCondition::NotAKnot => true,
            };
            let unit = fit_at(1.0, spacing)?;
            let k = limits.scale_for(&peaks(&unit.curve, half_track));
            if !(k.is_finite() && k > 0.0) {
                return Err(CurveError::Infeasible {
                    field: "limits",
                    reason: "the given limits do not bound the duration (e.g. only omega_max on a straight path)",
                });
            }
            if scale_free {
                return fit_at(k, spacing);
            }
            let feasible = |d: Real| -> Result<bool, CurveError> {
                let t = fit_at(d, spacing)?;
                Ok(limits.admits(&peaks(&t.curve, half_track)))
            };
            let (mut lo, mut hi) = (k, k);
            let mut rounds = 0;
            while !feasible(hi)? {
                hi *= 2.0;
                rounds += 1;
                if rounds > 60 || hi > MAX_DURATION {
                    return Err(CurveError::Infeasible {
                        field: "limits",
                        reason: "no duration meets the limits with these clamped end velocities",
                    });
                }
            }
            while lo > 1e-9 && feasible(lo)? {
                lo *= 0.5;
            }
            while hi - lo > 1e-9 * hi {
                let mid = 0.5 * (lo + hi);
                if feasible(mid)? {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            fit_at(hi, spacing)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curve::Curve;
    use approx::assert_relative_eq;

    fn path() -> Vec<Point2> {
        vec![
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.5, 1.5),
            Point2::new(4.0, 1.0),
        ]
    }

    #[test]
    fn uniform_and_chord_spacing() {
        let p = path();
        let u = knot_times(&p, 6.0, Spacing::Uniform).unwrap();
        assert_relative_eq!(u[1], 2.0, epsilon = 1e-15);
        let c = knot_times(&p, 6.0, Spacing::ChordLength).unwrap();
        let total = 2.0 + (0.25f64 + 2.25).sqrt() + (2.25f64 + 0.25).sqrt();
        assert_relative_eq!(c[1], 6.0 * 2.0 / total, epsilon = 1e-14);
        assert!(c[3].to_bits() == 6.0f64.to_bits());
    }

    #[test]
    fn waypoint_errors_name_the_index() {
        let mut p = path();
        p.insert(2, p[1]);
        assert!(matches!(
            prepare_waypoints(&p, Duplicates::Reject),
            Err(CurveError::RepeatedWaypoint { index: 2, .. })
        ));
        assert_eq!(prepare_waypoints(&p, Duplicates::Merge).unwrap().len(), 4);
        assert!(matches!(
            prepare_waypoints(&[Point2::new(1.0, 1.0)], Duplicates::Reject),
            Err(CurveError::TooFewPoints { got: 1, .. })
        ));
        assert!(matches!(
            knot_times(&path(), -1.0, Spacing::Uniform),
            Err(CurveError::OutOfRange {
                field: "duration",
                ..
            })
        ));
        assert!(matches!(
            knot_times(&path(), Real::INFINITY, Spacing::Uniform),
            Err(CurveError::OutOfRange {
                field: "duration",
                ..
            })
        ));
    }

    #[test]
    fn limits_validation() {
        let l = Limits {
            wheel_speed_max: Some(5.0),
            wheel_radius: Some(0.05),
            ..Limits::default()
        };
        assert!(matches!(
            l.validate(),
            Err(CurveError::MissingField {
                field: "limits.half_track",
                ..
            })
        ));
        assert!(matches!(
            Limits::default().validate(),
            Err(CurveError::Infeasible { .. })
        ));
        let l = Limits {
            v_max: Some(-1.0),
            ..Limits::default()
        };
        assert!(matches!(
            l.validate(),
            Err(CurveError::OutOfRange {
                field: "limits.max_speed",
                ..
            })
        ));
        // Only a turn-rate limit on a straight path bounds nothing.
        let straight = [Point2::new(0.0, 0.0), Point2::new(1.0, 1.0)];
        let timing = Timing::Limits {
            limits: Limits {
                omega_max: Some(1.0),
                ..Limits::default()
            },
            spacing: Spacing::ChordLength,
        };
        assert!(matches!(
            fit_timed(
                &straight,
                &timing,
                &EndCondition::NotAKnot,
                Duplicates::Reject
            ),
            Err(CurveError::Infeasible { .. })
        ));
    }

    #[test]
    fn clamped_moving_ends_are_timed_by_bisection() {
        let end = EndCondition::Clamped {
            start: rumbo_math::Vec2::new(0.2, 0.0),
            end: rumbo_math::Vec2::new(0.2, 0.0),
        };
        let limits = Limits {
            v_max: Some(0.5),
            a_max: Some(0.4),
            ..Limits::default()
        };
        let t = fit_timed(
            &path(),
            &Timing::Limits {
                limits,
                spacing: Spacing::ChordLength,
            },
            &end,
            Duplicates::Reject,
        )
        .unwrap();
        let p = peaks(&t.curve, None);
        assert!(limits.admits(&p));
        assert!(limits.scale_for(&p) > 0.99);
        assert_relative_eq!(t.curve.eval(0.0).dx, 0.2, epsilon = 1e-12);
    }
}
