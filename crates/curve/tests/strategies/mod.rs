//! The proptest strategies of the crate's property tests, all with bounded ranges.

use proptest::prelude::*;
use rumbo_curve::EndCondition;
use rumbo_math::{Point2, Real, Vec2};

/// Knot times (start in [−10, 10], gaps in [0.1, 3] s) and points in [−20, 20]², n knots.
pub(crate) fn knots(
    n: std::ops::RangeInclusive<usize>,
) -> impl Strategy<Value = (Vec<Real>, Vec<Point2>)> {
    n.prop_flat_map(|n| {
        (
            -10.0..10.0f64,
            prop::collection::vec(0.1..3.0f64, n - 1),
            prop::collection::vec((-20.0..20.0f64, -20.0..20.0f64), n),
        )
    })
    .prop_map(|(start, gaps, points)| {
        let mut times = vec![start];
        for g in gaps {
            times.push(times.last().unwrap() + g);
        }
        (
            times,
            points.into_iter().map(|(x, y)| Point2::new(x, y)).collect(),
        )
    })
}

/// One of the three end conditions, clamped with velocities in [−3, 3]² or at rest.
pub(crate) fn end_condition() -> impl Strategy<Value = EndCondition> {
    prop_oneof![
        Just(EndCondition::Natural),
        Just(EndCondition::NotAKnot),
        Just(EndCondition::at_rest()),
        ((-3.0..3.0f64, -3.0..3.0f64), (-3.0..3.0f64, -3.0..3.0f64)).prop_map(|(a, b)| {
            EndCondition::Clamped {
                start: Vec2::new(a.0, a.1),
                end: Vec2::new(b.0, b.1),
            }
        }),
    ]
}

/// A time-scale factor in [0.2, 5].
pub(crate) fn scale() -> impl Strategy<Value = Real> {
    0.2..5.0f64
}
