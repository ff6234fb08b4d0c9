//! Property tests (proptest; regression files in `tests/properties.proptest-regressions`).
//!
//! * A plan never enters a grown interior — checked with parry2d-f64 (ConvexPolygon point
//!   projection on dense samples), independently of the crate's predicates.
//! * Dijkstra and A* agree (found or not, and on length).
//! * The length equals a brute-force O(n³) visibility graph with a floating-point
//!   Cyrus–Beck clipping test and an O(V²) Dijkstra written here (generic coordinates);
//!   on lattice-snapped maps (exact degeneracies) it is never shorter than the brute
//!   force, whose tolerance admits grazing segments.
//! * The Minkowski sum equals the convex hull of all pairwise vertex sums (parry's
//!   `transformation::convex_hull`) and contains every pairwise sum.
//! * Signed distance is 1-Lipschitz and agrees in sign with `is_free`, and outside every
//!   part equals the parry distance to the nearest part or bounds boundary (to 1e-9 m).
//!
//! Nothing passes silently: a map whose configuration space does not build fails the
//! case, and the plan tests count what they skipped (queries with an endpoint not free;
//! on lattice maps, queries where the brute force, whose tolerance admits grazing
//! segments, finds a path the crate does not) and bound it.

mod strategies;

use approx::assert_relative_eq;
use parry2d_f64::math::Vector;
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::{ConvexPolygon, Segment};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;
use rumbo_geometry::minkowski::minkowski_sum;
use rumbo_geometry::{Algorithm, ConfigSpace, Footprint, PlanOutcome, Polygon, WorkspaceMap};
use rumbo_math::Point2;
use std::cell::RefCell;
use strategies::*;

fn v(p: Point2) -> Vector {
    Vector::new(p.x, p.y)
}

fn parry_parts(cs: &ConfigSpace) -> Vec<ConvexPolygon> {
    cs.grown_obstacles()
        .iter()
        .flat_map(|o| o.parts.iter())
        .map(|p| {
            ConvexPolygon::from_convex_hull(&p.vertices().iter().map(|&q| v(q)).collect::<Vec<_>>())
                .unwrap()
        })
        .collect()
}

/// Depth of `p` inside a parry polygon (0 outside): parry's containment test, then the
/// distance to the nearest boundary segment (parry `Segment` point queries).
fn depth(poly: &ConvexPolygon, p: Point2) -> f64 {
    if !poly.contains_local_point(v(p)) {
        return 0.0;
    }
    let pts = poly.points();
    (0..pts.len())
        .map(|k| Segment::new(pts[k], pts[(k + 1) % pts.len()]).distance_to_local_point(v(p), true))
        .fold(f64::INFINITY, f64::min)
}

fn assert_path_clear(parts: &[ConvexPolygon], waypoints: &[Point2]) {
    for w in waypoints.windows(2) {
        let n = 400;
        for i in 1..n {
            let t = i as f64 / n as f64;
            let p = w[0] + (w[1] - w[0]) * t;
            for (k, poly) in parts.iter().enumerate() {
                let d = depth(poly, p);
                assert!(d <= 1e-9, "segment {w:?} enters part {k} by {d} at {p:?}");
            }
        }
    }
}

/// Cyrus–Beck: length fraction of the open segment inside the convex CCW polygon.
fn inside_fraction(a: Point2, b: Point2, c: &[Point2]) -> f64 {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let d = b - a;
    let m = c.len();
    for k in 0..m {
        let (e0, e1) = (c[k], c[(k + 1) % m]);
        let e = e1 - e0;
        let scale = e.norm();
        // Signed distance to the edge line (positive inside) at a and its rate along d.
        let fa = e.perp(&(a - e0)) / scale;
        let fd = e.perp(&d) / scale;
        if fd.abs() < 1e-15 {
            if fa <= 1e-9 {
                return 0.0;
            }
        } else {
            let t = -fa / fd;
            if fd > 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t1 - t0).max(0.0) * d.norm()
}

/// Brute force: all grown vertices in the bounds and not inside a part, plus start and
/// goal; an edge when no part contains more than 1e-9 m of the segment.
fn brute_force_length(cs: &ConfigSpace, start: Point2, goal: Point2) -> Option<f64> {
    let parts: Vec<Vec<Point2>> = cs
        .grown_obstacles()
        .iter()
        .flat_map(|o| o.parts.iter())
        .map(|p| p.vertices().to_vec())
        .collect();
    let b = cs.shrunk_bounds().vertices().to_vec();
    let inside_bounds = |p: Point2| {
        (0..b.len()).all(|k| {
            let (e0, e1) = (b[k], b[(k + 1) % b.len()]);
            (e1 - e0).perp(&(p - e0)) >= -1e-12
        })
    };
    let point_inside = |p: Point2, c: &[Point2]| {
        (0..c.len()).all(|k| {
            let (e0, e1) = (c[k], c[(k + 1) % c.len()]);
            (e1 - e0).perp(&(p - e0)) / (e1 - e0).norm() > 1e-9
        })
    };
    let mut nodes = vec![start, goal];
    for c in &parts {
        for &p in c {
            if inside_bounds(p) && !parts.iter().any(|q| point_inside(p, q)) {
                nodes.push(p);
            }
        }
    }
    let n = nodes.len();
    let visible = |i: usize, j: usize| {
        parts
            .iter()
            .all(|c| inside_fraction(nodes[i], nodes[j], c) <= 1e-9)
    };
    let mut w = vec![vec![f64::INFINITY; n]; n];
    for i in 0..n {
        for j in (i + 1)..n {
            if visible(i, j) {
                let d = (nodes[j] - nodes[i]).norm();
                w[i][j] = d;
                w[j][i] = d;
            }
        }
    }
    // O(V²) Dijkstra from 0 to 1.
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    dist[0] = 0.0;
    loop {
        let u = (0..n)
            .filter(|&u| !done[u] && dist[u].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))?;
        if u == 1 {
            return Some(dist[1]);
        }
        done[u] = true;
        for x in 0..n {
            if w[u][x].is_finite() && dist[u] + w[u][x] < dist[x] {
                dist[x] = dist[u] + w[u][x];
            }
        }
    }
}

fn plan_both(cs: &ConfigSpace, s: Point2, g: Point2) -> (PlanOutcome, PlanOutcome) {
    (
        cs.plan(s, g, Algorithm::AStar).unwrap(),
        cs.plan(s, g, Algorithm::Dijkstra).unwrap(),
    )
}

fn len(o: &PlanOutcome) -> Option<f64> {
    match o {
        PlanOutcome::Found { length, .. } => Some(*length),
        PlanOutcome::NoPath { .. } => None,
    }
}

/// What [`check_map`] looked at.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    /// Queries planned and compared with the brute force.
    checked: usize,
    /// Queries skipped because the start or the goal is not free.
    skipped: usize,
    /// Queries (lattice maps only) where the brute force found a path and the crate none.
    brute_only: usize,
}

impl Counts {
    fn add(&mut self, o: Counts) {
        self.checked += o.checked;
        self.skipped += o.skipped;
        self.brute_only += o.brute_only;
    }
}

fn check_map(
    map: &WorkspaceMap,
    fp: &Footprint,
    queries: &[(Point2, Point2)],
    exact_brute: bool,
) -> Result<Counts, TestCaseError> {
    let cs = match ConfigSpace::build(map, fp) {
        Ok(cs) => cs,
        Err(e) => return Err(TestCaseError::fail(format!("the map does not build: {e}"))),
    };
    let parts = parry_parts(&cs);
    let mut counts = Counts::default();
    for &(s, g) in queries {
        if !cs.is_free(s) || !cs.is_free(g) {
            counts.skipped += 1;
            continue;
        }
        counts.checked += 1;
        let (a, d) = plan_both(&cs, s, g);
        match (&a, &d) {
            (
                PlanOutcome::Found { waypoints: wa, .. },
                PlanOutcome::Found { waypoints: wd, .. },
            ) => {
                assert_relative_eq!(len(&a).unwrap(), len(&d).unwrap(), max_relative = 1e-9);
                assert_path_clear(&parts, wa);
                assert_path_clear(&parts, wd);
            }
            (PlanOutcome::NoPath { .. }, PlanOutcome::NoPath { .. }) => {}
            _ => prop_assert!(false, "A* {a:?} vs Dijkstra {d:?}"),
        }
        let brute = brute_force_length(&cs, s, g);
        match (len(&a), brute) {
            (Some(l), Some(b)) if exact_brute => {
                prop_assert!(
                    ((l - b) / b.max(1e-12)).abs() <= 1e-9,
                    "length {l} vs brute force {b}"
                )
            }
            (Some(l), Some(b)) => prop_assert!(
                l >= b * (1.0 - 1e-9),
                "length {l} shorter than brute force {b}"
            ),
            (None, None) => {}
            (None, Some(_)) if !exact_brute => counts.brute_only += 1,
            (l, b) => prop_assert!(false, "crate {l:?} vs brute force {b:?}"),
        }
    }
    Ok(counts)
}

/// Runs [`check_map`] on 48 cases of `strategy` (and the committed regressions) and sums
/// the counts of the cases.
fn run_plans(
    strategy: impl Strategy<Value = (WorkspaceMap, Footprint, Vec<(Point2, Point2)>)>,
    exact_brute: bool,
) -> Counts {
    let totals = RefCell::new(Counts::default());
    let mut runner = TestRunner::new(ProptestConfig {
        cases: 48,
        source_file: Some(file!()),
        ..ProptestConfig::default()
    });
    runner
        .run(&strategy, |(map, fp, queries)| {
            let c = check_map(&map, &fp, &queries, exact_brute)?;
            totals.borrow_mut().add(c);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    totals.into_inner()
}

#[test]
fn plans_are_clear_optimal_and_agree() {
    let c = run_plans(
        (
            map(None),
            footprint(),
            prop::collection::vec((point(None), point(None)), 1..4),
        ),
        true,
    );
    eprintln!("{c:?}");
    // About 2 queries a case, most with free endpoints.
    assert!(
        c.checked >= 40 && c.checked >= c.skipped,
        "too few queries checked: {c:?}"
    );
}

#[test]
fn degenerate_lattice_maps_are_safe() {
    let c = run_plans(
        (
            map(Some(0.25)),
            prop_oneof![
                Just(Footprint::point()),
                Just(Footprint::polygon(
                    Polygon::rectangle(-0.25, -0.25, 0.25, 0.25).unwrap()
                ))
            ],
            prop::collection::vec((point(Some(0.25)), point(Some(0.25))), 1..4),
        ),
        false,
    );
    eprintln!("{c:?}");
    assert!(
        c.checked >= 40 && c.checked >= c.skipped,
        "too few queries checked: {c:?}"
    );
    // A grazing brute-force path the crate rightly refuses is rare; more would hide a
    // crate that misses paths.
    assert!(
        c.brute_only * 10 <= c.checked,
        "the brute force found paths the crate did not in {} of {} queries",
        c.brute_only,
        c.checked
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn minkowski_sum_is_the_hull_of_pairwise_sums(
        a in convex_polygon((-3.0, 3.0), (0.1, 3.0), None),
        b in convex_polygon((-3.0, 3.0), (0.1, 3.0), None),
    ) {
        let s = minkowski_sum(&a, &b);
        prop_assert!(s.is_convex());
        let sums: Vec<Vector> = a.vertices().iter()
            .flat_map(|p| b.vertices().iter().map(move |q| Vector::new(p.x + q.x, p.y + q.y)))
            .collect();
        let hull = parry2d_f64::transformation::convex_hull(&sums);
        // Membership is checked against the sum's own edges, exactly as the sum is: parry's
        // `ConvexPolygon` drops vertices whose edges turn by less than its angular epsilon,
        // and a pairwise sum 5e-6 m outside such a dropped vertex's chord failed this test.
        let outside = |p: Vector| -> f64 {
            let w = s.vertices();
            (0..w.len())
                .map(|k| {
                    let (a, b) = (w[k], w[(k + 1) % w.len()]);
                    let (ex, ey) = (b.x - a.x, b.y - a.y);
                    -(ex * (p.y - a.y) - ey * (p.x - a.x)) / ex.hypot(ey)
                })
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let area = |h: &[Vector]| {
            let mut acc = 0.0;
            for k in 0..h.len() {
                let (p, q) = (h[k], h[(k + 1) % h.len()]);
                acc += p.x * q.y - p.y * q.x;
            }
            0.5 * acc
        };
        prop_assert!((area(&hull) - s.area()).abs() <= 1e-9 * s.area().max(1.0));
        for p in &sums {
            let d = outside(*p);
            prop_assert!(d <= 1e-9, "pairwise sum {p:?} {d} m outside");
        }
        // Every vertex is one of the pairwise sums (bit for bit): with convexity, the
        // containment above and the area, the sum is their hull.
        for p in s.vertices() {
            prop_assert!(sums.iter().any(|q| q.x == p.x && q.y == p.y), "vertex {p:?} is not a pairwise sum");
        }
    }

    #[test]
    fn signed_distance_is_lipschitz_and_signed(
        map in map(None),
        fp in footprint(),
        pts in prop::collection::vec((point(None), -0.5f64..0.5, -0.5f64..0.5), 1..20),
    ) {
        let cs = match ConfigSpace::build(&map, &fp) {
            Ok(cs) => cs,
            Err(e) => return Err(TestCaseError::fail(format!("the map does not build: {e}"))),
        };
        let parts = parry_parts(&cs);
        let bounds = ConvexPolygon::from_convex_hull(
            &cs.shrunk_bounds().vertices().iter().map(|&q| v(q)).collect::<Vec<_>>(),
        ).unwrap();
        for (p, dx, dy) in pts {
            let q = Point2::new(p.x + dx, p.y + dy);
            let (sp, sq) = (cs.signed_distance(p), cs.signed_distance(q));
            prop_assert!((sp - sq).abs() <= (q - p).norm() * (1.0 + 1e-9) + 1e-12);
            if sp > 1e-12 { prop_assert!(cs.is_free(p)); }
            if sp < -1e-12 { prop_assert!(!cs.is_free(p)); }
            // Outside every part and inside the bounds: equals the parry distance to the
            // nearest part or to the bounds' boundary, to 1e-9 m.
            let d_parts = parts.iter().map(|c| c.distance_to_local_point(v(p), true)).fold(f64::INFINITY, f64::min);
            let d_bounds = bounds.distance_to_local_point(v(p), false).abs();
            if sp > 0.0 {
                let parry = d_parts.min(d_bounds);
                prop_assert!((sp - parry).abs() <= 1e-9, "signed distance {sp} vs parry {parry} at {p:?}");
            }
        }
    }
}
