//! From waypoints to knot times: the thesis's uniform spacing (code E.3 line 1) and spacing
//! proportional to chord length over a given duration, or, for timing by kinematic limits,
//! the geometric curve (parametrised by chord length, m) that [`mod@crate::optimal`] times.
//! docs/curve.md, "Timing".

use crate::error::CurveError;
use crate::piecewise::PiecewiseCubic;
use crate::spline::{EndCondition, fit};
use rumbo_math::check;
use rumbo_math::{Point2, Real, Vec2};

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
    /// Bound on |ω̇| (rad/s²) of in-place turns.
    pub alpha_max: Option<Real>,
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
            ("limits.max_angular_acceleration", self.alpha_max),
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
                reason: "no limit given".into(),
            });
        }
        Ok(())
    }

    /// The bounds of an in-place turn: |ω| ≤ `omega_max` and the wheels' rim speed
    /// `b|ω| ≤ r·wheel_speed_max`; |ω̇| ≤ `alpha_max`, or the wheels' rim acceleration
    /// `b|ω̇| ≤ a_max` when no angular bound is given. Errors name the missing limit.
    pub fn turn(&self) -> Result<crate::pieces::TurnLimits, CurveError> {
        let rim = match (self.wheel_speed_max, self.wheel_radius, self.half_track) {
            (Some(w), Some(r), Some(b)) => Some(w * r / b),
            _ => None,
        };
        let omega_max = match (self.omega_max, rim) {
            (Some(w), Some(r)) => w.min(r),
            (Some(w), None) | (None, Some(w)) => w,
            (None, None) => {
                return Err(CurveError::Infeasible {
                    field: "limits.max_turn_rate",
                    reason: "is required for an in-place turn (or max_wheel_speed with wheel_radius and half_track)".into(),
                });
            }
        };
        let alpha_max = match (self.alpha_max, self.a_max, self.half_track) {
            (Some(a), _, _) => a,
            (None, Some(a), Some(b)) => a / b,
            _ => {
                return Err(CurveError::Infeasible {
                    field: "limits.max_angular_acceleration",
                    reason:
                        "is required for an in-place turn (or max_acceleration with half_track)"
                            .into(),
                });
            }
        };
        Ok(crate::pieces::TurnLimits {
            omega_max,
            alpha_max,
        })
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
    /// The fastest timing that meets the limits ([`crate::optimal::time_optimal`]);
    /// [`fit_timed`] then fits the geometric curve, parametrised by chord length (m).
    Limits {
        /// The limits to meet.
        limits: Limits,
        /// How the knots are spread along the geometric parameter.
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

/// Waypoints → spline: validation, knot times, fit, O(n). For a duration the curve is timed
/// (its parameter is time, s); for limits it is the geometric curve, its parameter the
/// chord length (m) over the whole path, a clamped end leaving along its given direction or
/// its chord, for [`crate::optimal::time_optimal`] to time.
///
/// Errors: as [`prepare_waypoints`], [`knot_times`] and [`Limits::validate`].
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
            let length: Real = waypoints.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            let times = knot_times(&waypoints, length, spacing)?;
            let curve = fit(&times, &waypoints, &geometric_end(end, &waypoints))?;
            Ok(TimedSpline {
                curve,
                waypoints,
                times,
            })
        }
    }
}

/// The end condition of the geometric curve that limits timing runs along: a clamped end
/// keeps its direction at unit parameter speed, and an end at rest leaves along its chord
/// (the time law, not the geometry, starts and stops the robot).
fn geometric_end(end: &EndCondition, waypoints: &[Point2]) -> EndCondition {
    let n = waypoints.len();
    let direction = |v: Vec2, chord: Vec2| {
        if v.norm() > 0.0 {
            v.normalize()
        } else {
            chord.normalize()
        }
    };
    match *end {
        EndCondition::Clamped { start, end } => EndCondition::Clamped {
            start: direction(start, waypoints[1] - waypoints[0]),
            end: direction(end, waypoints[n - 1] - waypoints[n - 2]),
        },
        other => other,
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
        // A turn needs a turn-rate bound, and an angular acceleration or a rim one.
        let l = Limits {
            v_max: Some(1.0),
            a_max: Some(1.0),
            ..Limits::default()
        };
        assert_eq!(l.turn().unwrap_err().field(), "limits.max_turn_rate");
        let l = Limits {
            omega_max: Some(1.0),
            ..l
        };
        assert_eq!(
            l.turn().unwrap_err().field(),
            "limits.max_angular_acceleration"
        );
        let l = Limits {
            wheel_speed_max: Some(10.0),
            wheel_radius: Some(0.05),
            half_track: Some(0.1),
            ..l
        };
        let turn = l.turn().unwrap();
        assert_relative_eq!(turn.omega_max, 1.0);
        assert_relative_eq!(turn.alpha_max, 10.0);
    }

    #[test]
    fn limits_timing_fits_the_geometry_by_chord_length() {
        let t = fit_timed(
            &path(),
            &Timing::Limits {
                limits: Limits {
                    a_max: Some(1.0),
                    ..Limits::default()
                },
                spacing: Spacing::ChordLength,
            },
            &EndCondition::at_rest(),
            Duplicates::Reject,
        )
        .unwrap();
        let total = 2.0 + 2.5f64.sqrt() * 2.0;
        assert_relative_eq!(t.curve.t_end(), total, epsilon = 1e-12);
        // Leaves along the first chord and arrives along the last, at unit parameter speed.
        let (a, b) = (t.curve.eval(0.0), t.curve.eval(total));
        assert_relative_eq!(a.dx, 1.0, epsilon = 1e-12);
        assert_relative_eq!(a.dy, 0.0, epsilon = 1e-12);
        assert_relative_eq!(b.dx, 1.5 / 2.5f64.sqrt(), epsilon = 1e-12);
    }
}
