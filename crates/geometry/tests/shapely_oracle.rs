//! Shapely oracle (tests/oracle/shapely_oracle.py, run with `$RUMBO_PYTHON`, else
//! `target/oracle-venv/bin/python`; FAILS with a message when neither runs the script):
//!
//! * Footprint growth on maps with convex and non-convex obstacles: for a disc, the
//!   AmigoBot's square and an asymmetric convex polygon, the union of the crate's grown
//!   parts of each obstacle equals Shapely's P ⊕ (−R), computed from a constrained
//!   Delaunay triangulation of P (not the crate's decomposition) as the union of the hulls
//!   of pairwise vertex sums: area and symmetric-difference area to 1e-9 relative. For the
//!   disc the polygon R is rebuilt by the script from the documented rule (its side count
//!   must equal `Footprint::circle_sides`), and the growth must contain Shapely's buffer
//!   by ρ and lie inside the buffer by ρ/cos(π/n).
//! * Convex decomposition of random simple non-convex polygons: the parts are convex, their
//!   union is the polygon (symmetric difference ≈ 0) and they do not overlap (pairwise
//!   intersection area ≈ 0).

mod common;

use common::Rng;

use rumbo_geometry::decompose::convex_decomposition;
use rumbo_geometry::{Footprint, FreeSpace, Polygon};
use rumbo_math::Point2;
use serde_json::{Value, json};

fn pts(p: &Polygon) -> Value {
    json!(p.vertices().iter().map(|q| [q.x, q.y]).collect::<Vec<_>>())
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// The AmigoBot's bounding square (half-side 0.18 m, the planner's default footprint).
fn amigobot_square() -> Polygon {
    Polygon::rectangle(-0.18, -0.18, 0.18, 0.18).unwrap()
}

/// An asymmetric convex pentagon (x forward), so that the reflection −R matters.
fn asymmetric() -> Polygon {
    Polygon::new_convex(
        [
            (0.32, 0.02),
            (0.05, 0.21),
            (-0.17, 0.12),
            (-0.12, -0.15),
            (0.14, -0.19),
        ]
        .iter()
        .map(|&(x, y)| Point2::new(x, y))
        .collect(),
    )
    .unwrap()
}

#[test]
fn grown_obstacles_match_shapely() {
    let maps = ["thesis", "random_10", "maze_50", "nonconvex_25"];
    let disc_radius = 0.19;
    let footprints: [(&str, Footprint, Value); 3] = [
        (
            "disc",
            Footprint::disc(disc_radius),
            json!({"kind": "disc", "radius": disc_radius,
                   "max_error": Footprint::DEFAULT_MAX_CIRCLE_ERROR}),
        ),
        (
            "amigobot square",
            Footprint::polygon(amigobot_square()),
            json!({"kind": "polygon", "vertices": pts(&amigobot_square())}),
        ),
        (
            "asymmetric pentagon",
            Footprint::polygon(asymmetric()),
            json!({"kind": "polygon", "vertices": pts(&asymmetric())}),
        ),
    ];
    let mut cases = Vec::new();
    let mut non_convex = 0;
    for name in maps {
        let (map, _, _) = common::load(name);
        non_convex += map.obstacles.iter().filter(|(_, p)| !p.is_convex()).count();
        for (fp_name, fp, spec) in &footprints {
            let fs = FreeSpace::build(&map, fp).unwrap();
            assert_eq!(fs.grown_obstacles().len(), map.obstacles.len());
            cases.push(json!({
                "name": format!("{name} / {fp_name}"),
                "footprint": spec,
                "obstacles": map.obstacles.iter().map(|(_, p)| pts(p)).collect::<Vec<_>>(),
                "grown": fs.grown_obstacles().iter()
                    .map(|g| g.parts.iter().map(pts).collect::<Vec<_>>())
                    .collect::<Vec<_>>(),
            }));
        }
    }
    assert!(non_convex >= 15, "only {non_convex} non-convex obstacles");
    let out = common::run_oracle("shapely_oracle.py", "shapely", &json!({ "growth": cases }));
    let results = out["growth"].as_array().unwrap();
    assert_eq!(results.len(), maps.len() * footprints.len());
    let sides = Footprint::circle_sides(disc_radius, Footprint::DEFAULT_MAX_CIRCLE_ERROR);
    let mut checked = 0;
    for r in results {
        let name = r["name"].as_str().unwrap();
        if name.ends_with("/ disc") {
            assert_eq!(
                r["sides"].as_u64(),
                Some(sides as u64),
                "{name}: side count"
            );
        }
        for (i, o) in r["obstacles"].as_array().unwrap().iter().enumerate() {
            let (reference, ours) = (f(o, "reference_area"), f(o, "crate_area"));
            assert!(reference > 0.0, "{name} obstacle {i}: empty reference");
            assert!(
                (ours - reference).abs() <= 1e-9 * reference,
                "{name} obstacle {i}: area {ours} vs Shapely {reference}"
            );
            let sym = f(o, "symmetric_difference");
            assert!(
                sym <= 1e-9 * reference,
                "{name} obstacle {i}: symmetric difference {sym} (area {reference})"
            );
            if name.ends_with("/ disc") {
                let (inner, outer) = (f(o, "inner_outside"), f(o, "crate_outside"));
                assert!(
                    inner <= 1e-9 * reference,
                    "{name} obstacle {i}: {inner} m² of the buffer by ρ is not grown"
                );
                assert!(
                    outer <= 1e-9 * reference,
                    "{name} obstacle {i}: {outer} m² beyond the buffer by ρ/cos(π/n)"
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked} obstacles checked");
}

/// A random simple polygon, star-shaped about the origin: `n` vertices at increasing
/// angles with radii in [0.2, 1] (so most are non-convex), optionally snapped to a lattice
/// (collinear vertices, repeated coordinates) and stretched.
fn random_polygon(rng: &mut Rng, n: usize, snap: Option<f64>) -> Option<Polygon> {
    let (sx, sy) = (0.5 + 2.0 * rng.next(), 0.5 + 2.0 * rng.next());
    let mut angles: Vec<f64> = (0..n)
        .map(|k| (k as f64 + 0.9 * rng.next()) * std::f64::consts::TAU / n as f64)
        .collect();
    angles.sort_by(f64::total_cmp);
    let pts = angles
        .iter()
        .map(|&t| {
            let r = 0.2 + 0.8 * rng.next();
            let (x, y) = (sx * r * t.cos(), sy * r * t.sin());
            match snap {
                Some(s) => Point2::new((x / s).round() * s, (y / s).round() * s),
                None => Point2::new(x, y),
            }
        })
        .collect();
    Polygon::new_validated(pts).ok()
}

#[test]
fn convex_decomposition_is_an_exact_partition_by_shapely() {
    let mut rng = Rng(16);
    let mut cases = Vec::new();
    let mut rejected = 0;
    for k in 0..240 {
        let n = 5 + k % 20;
        let snap = if k % 3 == 2 { Some(0.125) } else { None };
        let Some(p) = random_polygon(&mut rng, n, snap) else {
            rejected += 1;
            continue;
        };
        if p.is_convex() {
            continue;
        }
        let parts = convex_decomposition(&p);
        for (j, q) in parts.iter().enumerate() {
            assert!(q.is_convex(), "polygon {k}: part {j} not convex: {q:?}");
        }
        cases.push(json!({
            "polygon": pts(&p),
            "parts": parts.iter().map(pts).collect::<Vec<_>>(),
        }));
    }
    // Snapping may make a polygon non-simple (the crate rejects it); most survive.
    assert!(rejected <= 20, "{rejected} of 240 random polygons rejected");
    assert!(
        cases.len() >= 180,
        "only {} non-convex polygons",
        cases.len()
    );
    let out = common::run_oracle(
        "shapely_oracle.py",
        "decompose",
        &json!({ "decomposition": cases }),
    );
    let results = out["decomposition"].as_array().unwrap();
    assert_eq!(results.len(), cases.len());
    for (k, r) in results.iter().enumerate() {
        let area = f(r, "area");
        assert!(area > 0.0);
        let tol = 1e-12 * area;
        assert_eq!(r["invalid_parts"].as_u64(), Some(0), "case {k}: {r}");
        assert!(
            (f(r, "union_area") - area).abs() <= tol,
            "case {k}: union {r}"
        );
        assert!(
            f(r, "symmetric_difference") <= tol,
            "case {k}: the parts do not make up the polygon: {r}"
        );
        assert!(f(r, "max_overlap") <= tol, "case {k}: parts overlap: {r}");
        assert!(
            f(r, "max_convexity_defect") <= tol,
            "case {k}: a part is not convex for Shapely: {r}"
        );
    }
}
