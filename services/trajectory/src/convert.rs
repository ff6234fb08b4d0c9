//! Conversions between `rumbo.trajectory.v1` and the navigator's domain, with the checks of
//! the service edge.

use rumbo_curve::{Duplicates, EndCondition, Limits, Spacing, Timing};
use rumbo_edge::check;
use rumbo_edge::trajectory::{pieces_pb, sample_pb, segments_pb};
use rumbo_geometry::FreeSpace;
use rumbo_math::Real;
use rumbo_proto::common::v1 as common;
use rumbo_proto::trajectory::v1 as pb;

use crate::error::NavigatorError;
use crate::navigator::{ClearanceCheck, ClearancePolicy, Exact, GenerateQuery, Generated, Summary};

/// The longest duration (s) a request may ask for: a day.
pub const MAX_DURATION: Real = 86_400.0;

/// Default sampling period (s): the thesis's 10 Hz.
pub const DEFAULT_SAMPLE_PERIOD: Real = 0.1;

/// `sample_period`, 0 meaning the default.
pub fn sample_period(value: Real) -> Result<Real, NavigatorError> {
    Ok(check::positive_at_most_or(
        "sample_period",
        value,
        DEFAULT_SAMPLE_PERIOD,
        3600.0,
        "s",
    )?)
}

/// The smallest limit (and wheel radius, half track) a request may set. Below it a limit
/// is lost in the rounding of the certified peaks: a straight line's turn rate is 0 only up
/// to ~1e-16 rad/s, so a `max_turn_rate` of 5e-309 (found by the `trajectory_request`
/// fuzz target) was accepted and then exceeded.
pub const MIN_LIMIT: Real = 1e-6;

/// A limit: 0 is not limited (`None`), otherwise finite and at least [`MIN_LIMIT`].
fn limit(value: Real, field: &str) -> Result<Option<Real>, NavigatorError> {
    Ok(check::unless_zero(value, |v| {
        check::at_least(field, v, MIN_LIMIT, "")
    })?)
}

/// Motion limits (0 = not limited; at least one must be set).
pub fn limits(l: &pb::Limits) -> Result<Limits, NavigatorError> {
    let pb::Limits {
        max_speed,
        max_acceleration,
        max_turn_rate,
        max_wheel_speed,
        wheel_radius,
        half_track,
        max_angular_acceleration,
    } = *l;
    let limits = Limits {
        v_max: limit(max_speed, "limits.max_speed")?,
        a_max: limit(max_acceleration, "limits.max_acceleration")?,
        omega_max: limit(max_turn_rate, "limits.max_turn_rate")?,
        wheel_speed_max: limit(max_wheel_speed, "limits.max_wheel_speed")?,
        wheel_radius: limit(wheel_radius, "limits.wheel_radius")?,
        half_track: limit(half_track, "limits.half_track")?,
        alpha_max: limit(max_angular_acceleration, "limits.max_angular_acceleration")?,
    };
    if limits.v_max.is_none()
        && limits.a_max.is_none()
        && limits.omega_max.is_none()
        && limits.wheel_speed_max.is_none()
    {
        return Err(NavigatorError::invalid(
            "limits",
            "set at least one of max_speed, max_acceleration, max_turn_rate, max_wheel_speed",
        ));
    }
    limits.validate()?;
    Ok(limits)
}

/// A Generate request as a query.
pub fn generate_query(req: &pb::GenerateRequest) -> Result<GenerateQuery, NavigatorError> {
    let pb::GenerateRequest {
        waypoints,
        timing,
        spline,
        knot_spacing,
        sample_period: period,
        map,
        footprint,
        clearance_policy,
        merge_repeated_waypoints,
        start_heading,
        end_heading,
    } = req;
    let waypoints = rumbo_edge::points_of(waypoints, "waypoints")?;
    let spacing = match pb::KnotSpacing::try_from(*knot_spacing) {
        Ok(pb::KnotSpacing::Unspecified | pb::KnotSpacing::ChordLength) => Spacing::ChordLength,
        Ok(pb::KnotSpacing::Uniform) => Spacing::Uniform,
        Err(_) => {
            return Err(NavigatorError::invalid(
                "knot_spacing",
                format!("{knot_spacing} is not a known KnotSpacing"),
            ));
        }
    };
    let timing = match timing {
        None => {
            return Err(NavigatorError::invalid(
                "timing",
                "one of duration or limits is required",
            ));
        }
        Some(pb::generate_request::Timing::Duration(d)) => Timing::Duration {
            duration: check::positive_at_most("duration", *d, MAX_DURATION, "s")?,
            spacing,
        },
        Some(pb::generate_request::Timing::Limits(l)) => Timing::Limits {
            limits: limits(l)?,
            spacing,
        },
    };
    let end = match pb::SplineType::try_from(*spline) {
        Ok(pb::SplineType::Unspecified | pb::SplineType::Clamped) => EndCondition::at_rest(),
        Ok(pb::SplineType::Natural) => EndCondition::Natural,
        Ok(pb::SplineType::NotAKnot) => EndCondition::NotAKnot,
        Err(_) => {
            return Err(NavigatorError::invalid(
                "spline",
                format!("{spline} is not a known SplineType"),
            ));
        }
    };
    let policy = match pb::ClearancePolicy::try_from(*clearance_policy) {
        Ok(pb::ClearancePolicy::Unspecified | pb::ClearancePolicy::Repair) => {
            ClearancePolicy::Repair
        }
        Ok(pb::ClearancePolicy::Reject) => ClearancePolicy::Reject,
        Ok(pb::ClearancePolicy::Report) => ClearancePolicy::Report,
        Err(_) => {
            return Err(NavigatorError::invalid(
                "clearance_policy",
                format!("{clearance_policy} is not a known ClearancePolicy"),
            ));
        }
    };
    let clearance = match map {
        None if footprint.is_some() => {
            return Err(NavigatorError::invalid(
                "map",
                "is required when footprint is given",
            ));
        }
        None => None,
        Some(m) => {
            let map = rumbo_edge::map(m, "map")?;
            let footprint = rumbo_edge::footprint(footprint.as_ref(), "footprint")?;
            let space = FreeSpace::build(&map, &footprint)
                .map_err(|e| rumbo_edge::geometry_error(e, "map", "footprint"))?;
            Some(ClearanceCheck {
                space,
                policy,
                margin: footprint.margin,
            })
        }
    };
    Ok(GenerateQuery {
        waypoints,
        timing,
        end,
        duplicates: if *merge_repeated_waypoints {
            Duplicates::Merge
        } else {
            Duplicates::Reject
        },
        sample_period: sample_period(*period)?,
        clearance,
        start_heading: heading(*start_heading, "start_heading")?,
        end_heading: heading(*end_heading, "end_heading")?,
    })
}

/// An optional heading (rad): finite when given.
fn heading(value: Option<Real>, field: &str) -> Result<Option<Real>, NavigatorError> {
    value
        .map(|v| check::finite(field, v))
        .transpose()
        .map_err(Into::into)
}

/// The summary as the contract's message.
pub fn summary_pb(s: &Summary) -> common::TrajectorySummary {
    let Summary {
        duration,
        length,
        max_speed,
        max_turn_rate,
        max_acceleration,
        min_clearance,
    } = *s;
    common::TrajectorySummary {
        duration,
        length,
        max_speed,
        max_turn_rate,
        max_acceleration,
        min_clearance,
    }
}

/// A generated trajectory as the response.
pub fn generate_response(g: &Generated) -> pb::GenerateResponse {
    pb::GenerateResponse {
        trajectory: Some(common::Trajectory {
            samples: g.samples.iter().map(sample_pb).collect(),
            segments: match &g.exact {
                Exact::Segments(c) => segments_pb(c),
                Exact::Pieces(_) => Vec::new(),
            },
            pieces: match &g.exact {
                Exact::Segments(_) => Vec::new(),
                Exact::Pieces(p) => pieces_pb(p),
            },
            summary: Some(summary_pb(&g.summary)),
            curve: None,
        }),
        repair_knots: g.repair_knots as u32,
        unrepaired_min_clearance: g.unrepaired_min_clearance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by the `trajectory_request` fuzz target: `max_turn_rate` 5.2e-309 rad/s
    /// (subnormal) was accepted, and the straight line timed with it exceeded it by 8e299
    /// (rounding). Limits below [`MIN_LIMIT`] are refused, naming the field.
    #[test]
    fn limits_below_the_rounding_of_the_peaks_are_refused() {
        let l = |max_turn_rate| pb::Limits {
            max_speed: 2.0,
            max_turn_rate,
            ..Default::default()
        };
        for bad in [
            5.21640156214926e-309,
            1e-12,
            MIN_LIMIT / 2.0,
            -1.0,
            f64::NAN,
        ] {
            let err = limits(&l(bad)).expect_err("refused");
            assert!(
                matches!(&err, NavigatorError::InvalidArgument { field, .. } if field == "limits.max_turn_rate"),
                "{err}"
            );
        }
        assert_eq!(limits(&l(0.0)).unwrap().omega_max, None);
        assert_eq!(limits(&l(MIN_LIMIT)).unwrap().omega_max, Some(MIN_LIMIT));
    }
}
