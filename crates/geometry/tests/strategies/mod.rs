//! proptest strategies for the geometry laws, all with bounded ranges: maps in a 20 m ×
//! 20 m square with up to 8 random convex obstacles (which may overlap), optionally
//! snapped to a 0.25 m lattice to produce exact degeneracies (collinear vertices, shared
//! coordinates, segments through vertices).
#![allow(dead_code)]

use proptest::prelude::*;
use rumbo_geometry::minkowski::convex_hull_exact;
use rumbo_geometry::{Footprint, Polygon, WorkspaceMap};
use rumbo_math::Point2;

pub(crate) const SIDE: f64 = 20.0;

fn snap(x: f64, step: Option<f64>) -> f64 {
    match step {
        Some(s) => (x / s).round() * s,
        None => x,
    }
}

/// A convex polygon: the exact hull of 3-7 points on a jittered ellipse.
pub(crate) fn convex_polygon(
    center_range: (f64, f64),
    radius: (f64, f64),
    step: Option<f64>,
) -> impl Strategy<Value = Polygon> {
    (
        center_range.0..center_range.1,
        center_range.0..center_range.1,
        radius.0..radius.1,
        0.5f64..1.0,
        0.0f64..std::f64::consts::PI,
        prop::collection::vec((0.0f64..1.0, 0.8f64..1.0), 3..8),
    )
        .prop_filter_map(
            "degenerate hull",
            move |(cx, cy, r, aspect, rot, angles)| {
                let mut pts = Vec::new();
                let k = angles.len();
                for (i, (u, rr)) in angles.iter().enumerate() {
                    let t = (i as f64 + u * 0.8) * std::f64::consts::TAU / k as f64;
                    let (x, y) = (r * rr * t.cos(), r * rr * aspect * t.sin());
                    let (xr, yr) = (x * rot.cos() - y * rot.sin(), x * rot.sin() + y * rot.cos());
                    pts.push(Point2::new(snap(cx + xr, step), snap(cy + yr, step)));
                }
                let hull = convex_hull_exact(pts);
                if hull.len() < 3 {
                    return None;
                }
                Polygon::new_convex(hull).ok()
            },
        )
}

/// A map with 1-8 convex obstacles in [0, SIDE]².
pub(crate) fn map(step: Option<f64>) -> impl Strategy<Value = WorkspaceMap> {
    prop::collection::vec(convex_polygon((1.5, SIDE - 1.5), (0.4, 2.5), step), 1..9).prop_map(
        |obs| WorkspaceMap {
            bounds: Polygon::rectangle(0.0, 0.0, SIDE, SIDE).unwrap(),
            obstacles: obs
                .into_iter()
                .enumerate()
                .map(|(i, p)| (format!("o{i}"), p))
                .collect(),
        },
    )
}

/// A point in the map square.
pub(crate) fn point(step: Option<f64>) -> impl Strategy<Value = Point2> {
    (0.3f64..SIDE - 0.3, 0.3f64..SIDE - 0.3)
        .prop_map(move |(x, y)| Point2::new(snap(x, step), snap(y, step)))
}

/// Footprints: a point, a small square (the thesis's choice), a triangle, a coarse disc.
pub(crate) fn footprint() -> impl Strategy<Value = Footprint> {
    prop_oneof![
        Just(Footprint::point()),
        (0.05f64..0.4).prop_map(|h| Footprint::polygon(Polygon::rectangle(-h, -h, h, h).unwrap())),
        (0.05f64..0.3).prop_map(|s| Footprint::polygon(
            Polygon::new_convex(vec![
                Point2::new(2.0 * s, 0.0),
                Point2::new(-s, s),
                Point2::new(-s, -s)
            ])
            .unwrap()
        )),
        (0.05f64..0.3).prop_map(|r| {
            let mut f = Footprint::disc(r);
            f.max_circle_error = 1.0; // capped at 1 % of r: 24 sides
            f
        }),
    ]
}
