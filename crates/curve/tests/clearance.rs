//! Clearance: a spline through a polyline's corner cuts into an obstacle the polyline
//! clears; the certified check reports it, and the repair returns a clear curve.

use rumbo_curve::{
    Curve, DistanceField, Duplicates, EndCondition, RepairOptions, Spacing, Timing, fit_timed,
    min_clearance, repair,
};
use rumbo_math::{Point2, Real};

/// Test-only field: the union of discs and convex polygons (counter-clockwise), with the
/// exact signed distance of each shape and the minimum over shapes (1-Lipschitz).
struct Shapes {
    discs: Vec<(Point2, Real)>,
    polygons: Vec<Vec<Point2>>,
}

fn segment_distance(p: Point2, a: Point2, b: Point2) -> Real {
    let ab = b - a;
    let f = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + ab * f)).norm()
}

impl DistanceField for Shapes {
    fn signed_distance(&self, p: Point2) -> Real {
        let discs = self.discs.iter().map(|(c, r)| (p - c).norm() - r);
        let polygons = self.polygons.iter().map(|poly| {
            let edges = || poly.iter().zip(poly.iter().cycle().skip(1));
            let boundary = edges()
                .map(|(a, b)| segment_distance(p, *a, *b))
                .fold(Real::INFINITY, Real::min);
            let inside = edges().all(|(a, b)| (b - a).perp(&(p - a)) >= 0.0);
            if inside { -boundary } else { boundary }
        });
        discs.chain(polygons).fold(Real::INFINITY, Real::min)
    }
}

fn corner() -> Vec<Point2> {
    vec![
        Point2::new(0.0, 0.0),
        Point2::new(2.0, 0.0),
        Point2::new(2.0, 2.0),
    ]
}

fn polyline_clearance(path: &[Point2], field: &Shapes) -> Real {
    path.windows(2)
        .flat_map(|w| (0..=1000).map(move |i| w[0] + (w[1] - w[0]) * (i as Real / 1000.0)))
        .map(|p| field.signed_distance(p))
        .fold(Real::INFINITY, Real::min)
}

fn dense_clearance(curve: &impl Curve, field: &Shapes) -> Real {
    let (a, b) = curve.t_range();
    (0..=100_000)
        .map(|i| field.signed_distance(curve.eval(a + (b - a) * i as Real / 100_000.0).position()))
        .fold(Real::INFINITY, Real::min)
}

fn cases() -> Vec<(&'static str, Shapes)> {
    vec![
        (
            "disc",
            Shapes {
                discs: vec![(Point2::new(1.5, -0.3), 0.2)],
                polygons: vec![],
            },
        ),
        (
            "square",
            Shapes {
                discs: vec![],
                polygons: vec![vec![
                    Point2::new(2.1, 1.3),
                    Point2::new(2.5, 1.3),
                    Point2::new(2.5, 1.7),
                    Point2::new(2.1, 1.7),
                ]],
            },
        ),
    ]
}

#[test]
fn corner_cut_is_reported_and_repaired() {
    let timing = Timing::Duration {
        duration: 8.0,
        spacing: Spacing::ChordLength,
    };
    for (name, field) in cases() {
        let path = corner();
        assert!(
            polyline_clearance(&path, &field) > 0.05,
            "{name}: the polyline itself must be clear"
        );
        let spline =
            fit_timed(&path, &timing, &EndCondition::NotAKnot, Duplicates::Reject).unwrap();
        let report = min_clearance(&spline.curve, &field, 1e-6).unwrap();
        assert!(
            report.min_clearance < -0.01,
            "{name}: expected a cut, got {report:?}"
        );
        // Certified: the dense minimum lies within [lower_bound, min_clearance].
        let dense = dense_clearance(&spline.curve, &field);
        assert!(
            report.lower_bound <= dense + 1e-12 && report.min_clearance <= dense + 1e-9,
            "{name}: {report:?} dense {dense}"
        );
        assert!(report.min_clearance - report.lower_bound <= 1e-6 + 1e-12);
        assert!((field.signed_distance(report.point) - report.min_clearance).abs() < 1e-12);

        let repaired = repair(
            &path,
            &timing,
            &EndCondition::NotAKnot,
            Duplicates::Reject,
            &field,
            &RepairOptions::default(),
        )
        .unwrap();
        assert!(
            repaired.clearance.min_clearance >= 0.0,
            "{name}: {:?}",
            repaired.clearance
        );
        assert!(dense_clearance(&repaired.timed.curve, &field) >= -1e-9);
        assert!(repaired.added_waypoints > 0 && repaired.rounds > 0);
        // The added knots lie on the original polyline.
        for p in &repaired.timed.waypoints {
            let on = path
                .windows(2)
                .any(|w| (w[1] - w[0]).perp(&(p - w[0])).abs() < 1e-9);
            assert!(on, "{name}: knot {p} is off the polyline");
        }
        eprintln!(
            "{name}: clearance {:.4} m → {:.4} m after {} rounds, {} knots added",
            report.min_clearance,
            repaired.clearance.min_clearance,
            repaired.rounds,
            repaired.added_waypoints
        );
    }
}

#[test]
fn repair_gives_up_with_the_place_of_the_violation() {
    // An obstacle on a vertex of the polyline cannot be repaired by knots on it.
    let field = Shapes {
        discs: vec![(Point2::new(2.0, 0.0), 0.1)],
        polygons: vec![],
    };
    let timing = Timing::Duration {
        duration: 8.0,
        spacing: Spacing::ChordLength,
    };
    let options = RepairOptions {
        max_rounds: 3,
        ..RepairOptions::default()
    };
    let err = repair(
        &corner(),
        &timing,
        &EndCondition::NotAKnot,
        Duplicates::Reject,
        &field,
        &options,
    )
    .unwrap_err();
    match err {
        rumbo_curve::CurveError::Collision {
            min_clearance,
            x,
            y,
            ..
        } => {
            assert!(min_clearance < 0.0);
            assert!((Point2::new(x, y) - Point2::new(2.0, 0.0)).norm() <= 0.1 + 1e-9);
        }
        other => panic!("unexpected {other}"),
    }
}
