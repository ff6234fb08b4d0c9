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

/// A box with integer corners, clipped to [2, 18]² (2 m from the map's bounds).
fn lattice_box(x: i32, y: i32, w: i32, h: i32) -> Polygon {
    let (x1, y1) = ((x + w).min(18), (y + h).min(18));
    Polygon::rectangle(x as f64, y as f64, x1 as f64, y1 as f64).unwrap()
}

/// An L of two boxes as one non-convex polygon (its convex parts share an edge).
fn lattice_l(x: i32, y: i32, w: i32, h: i32) -> Polygon {
    let (x1, y1) = ((x + w + 1).min(18), (y + h + 1).min(18));
    let (xm, ym) = (x + 1, y + 1);
    let pts = [(x, y), (x1, y), (x1, ym), (xm, ym), (xm, y1), (x, y1)];
    Polygon::new_validated(
        pts.iter()
            .map(|&(a, b)| Point2::new(a as f64, b as f64))
            .collect(),
    )
    .unwrap()
}

/// Degenerate maps for the navigation mesh (tests/mesh_oracle.rs) in [0, SIDE]², obstacles
/// inside [2, 18]²: 1-14 boxes and Ls with integer corners (they overlap, share edges and
/// corners, and line up along common lines), or rows of unit boxes with collinear bottoms and
/// tops, touching or a metre apart, or convex polygons on the 0.5 m lattice.
pub(crate) fn degenerate_map() -> impl Strategy<Value = WorkspaceMap> {
    let boxes = prop::collection::vec(
        (
            2i32..17,
            2i32..17,
            1i32..5,
            1i32..5,
            prop::bool::weighted(0.2),
        ),
        1..15,
    )
    .prop_map(|v| {
        v.into_iter()
            .map(|(x, y, w, h, l)| {
                if l {
                    lattice_l(x, y, w, h)
                } else {
                    lattice_box(x, y, w, h)
                }
            })
            .collect::<Vec<_>>()
    });
    let rows = prop::collection::vec(
        (2i32..6, 3i32..15, prop::collection::vec(0i32..2, 2..10)),
        1..4,
    )
    .prop_map(|rows| {
        let mut out = Vec::new();
        for (x0, y, gaps) in rows {
            let mut x = x0;
            for g in gaps {
                if x + 1 > 18 {
                    break;
                }
                out.push(lattice_box(x, y, 1, 1));
                x += 1 + g;
            }
        }
        out
    });
    let polygons = prop::collection::vec(convex_polygon((4.5, 15.5), (0.4, 2.0), Some(0.5)), 1..9);
    prop_oneof![boxes, rows, polygons].prop_map(|obs| WorkspaceMap {
        bounds: Polygon::rectangle(0.0, 0.0, SIDE, SIDE).unwrap(),
        obstacles: obs
            .into_iter()
            .enumerate()
            .map(|(i, p)| (format!("o{i}"), p))
            .collect(),
    })
}

/// Footprints for the degenerate maps: a point, a square of half-side 0.25 (grown lattice
/// boxes stay on the 0.25 m lattice), a coarse disc and an asymmetric pentagon.
pub(crate) fn mesh_footprint() -> impl Strategy<Value = Footprint> {
    prop_oneof![
        Just(Footprint::point()),
        Just(Footprint::polygon(
            Polygon::rectangle(-0.25, -0.25, 0.25, 0.25).unwrap()
        )),
        Just({
            let mut f = Footprint::disc(0.3);
            f.max_circle_error = 1.0;
            f
        }),
        Just(Footprint::polygon(
            Polygon::new_convex(vec![
                Point2::new(0.25, 0.0),
                Point2::new(0.05, 0.15),
                Point2::new(-0.12, 0.12),
                Point2::new(-0.15, -0.05),
                Point2::new(0.02, -0.16),
            ])
            .unwrap()
        )),
    ]
}

/// Query points on the 0.5 m lattice (on edges, at corners, collinear with walls) or anywhere.
pub(crate) fn mesh_point() -> impl Strategy<Value = Point2> {
    prop_oneof![point(Some(0.5)), point(Some(0.25)), point(None)]
}
