//! Live oracle: random free start/goal queries on the small benchmark maps and on
//! `tests/maps/nonconvex_25.json` (non-convex obstacles: L-, U-, T-shapes and stars, made
//! by `tests/maps/make_nonconvex.py`), answered by pyvisgraph and extremitypathfinder
//! (tests/oracle/visgraph_oracle.py) and by the crate; lengths must agree to 1e-9 relative.
//!
//! The interpreter is `$RUMBO_PYTHON`, else `target/oracle-venv/bin/python` (created by
//! `scripts/oracle-venv.sh`). If neither runs the script, the test FAILS with a message —
//! it never passes silently.

mod common;

use common::{Rng, run_oracle};

use rumbo_geometry::{Algorithm, ConfigSpace, Footprint, PlanOutcome};
use rumbo_math::Point2;

#[test]
fn random_queries_match_pyvisgraph_and_extremitypathfinder() {
    let names = [
        "thesis",
        "random_10",
        "random_50",
        "maze_50",
        "nonconvex_25",
    ];
    let mut maps = Vec::new();
    let mut ours = Vec::new();
    for (mi, name) in names.iter().enumerate() {
        let (map, start, goal) = common::load(name);
        let cs = ConfigSpace::build(&map, &Footprint::point()).unwrap();
        let (lo, hi) = cs.shrunk_bounds().aabb();
        let mut rng = Rng(1234 + mi as u64);
        let mut pick = || loop {
            let p = Point2::new(
                lo.x + (hi.x - lo.x) * rng.next(),
                lo.y + (hi.y - lo.y) * rng.next(),
            );
            if cs.signed_distance(p) > 0.05 {
                return p;
            }
        };
        let mut queries = vec![(start, goal)];
        queries.extend((0..25).map(|_| (pick(), pick())));
        let lengths: Vec<f64> = queries
            .iter()
            .map(|&(s, g)| match cs.plan(s, g, Algorithm::AStar).unwrap() {
                PlanOutcome::Found { length, .. } => length,
                other => panic!("{name}: {other:?}"),
            })
            .collect();
        if *name == "nonconvex_25" {
            let non_convex = map.obstacles.iter().filter(|(_, p)| !p.is_convex()).count();
            assert!(
                non_convex >= 15,
                "{name}: {non_convex} non-convex obstacles"
            );
        }
        let text = std::fs::read_to_string(common::map_path(name)).unwrap();
        let file: common::MapFile = serde_json::from_str(&text).unwrap();
        maps.push(serde_json::json!({
            "name": name,
            "bounds": file.bounds,
            "obstacles": file.obstacles,
            "queries": queries.iter().map(|(s, g)| [[s.x, s.y], [g.x, g.y]]).collect::<Vec<_>>(),
        }));
        ours.push(lengths);
    }
    let v = run_oracle(
        "visgraph_oracle.py",
        "oracle",
        &serde_json::json!({ "maps": maps }),
    );
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), names.len());
    for (r, lengths) in results.iter().zip(&ours) {
        let name = r["name"].as_str().unwrap();
        for lib in ["pyvisgraph", "extremitypathfinder"] {
            let theirs = r[lib].as_array().unwrap();
            assert_eq!(theirs.len(), lengths.len());
            for (i, (t, &l)) in theirs.iter().zip(lengths).enumerate() {
                let t = t
                    .as_f64()
                    .unwrap_or_else(|| panic!("{name} query {i}: {lib} found no path"));
                assert!(
                    ((l - t) / t).abs() <= 1e-9,
                    "{name} query {i}: crate {l} vs {lib} {t}"
                );
            }
        }
    }
}
