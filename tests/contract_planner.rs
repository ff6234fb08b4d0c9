//! Contract tests of `rumbo-planner`, through the real binary.

use std::time::Duration;

use pb::planner_service_server::SERVICE_NAME;
use rumbo_contract_tests::maps::bench_map;
use rumbo_contract_tests::*;
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;
use tonic::Code;
use tonic::transport::Channel;

const BIN: &str = "rumbo-planner";
/// The thesis map's shortest start→goal length (the peer baseline, docs/benchmarks.md).
const THESIS_LENGTH: f64 = 2.2994373774267745;

type Client = pb::planner_service_client::PlannerServiceClient<Channel>;

fn client(channel: Channel) -> Client {
    pb::planner_service_client::PlannerServiceClient::new(channel)
}

async fn probe(channel: Channel) -> Result<(), tonic::Status> {
    client(channel)
        .list_maps(pb::ListMapsRequest {})
        .await
        .map(drop)
}

fn v(x: f64, y: f64) -> common::Vec2 {
    common::Vec2 { x, y }
}

fn poly(points: &[(f64, f64)]) -> common::Polygon {
    common::Polygon {
        points: points.iter().map(|&(x, y)| v(x, y)).collect(),
    }
}

fn obstacle(id: &str, points: &[(f64, f64)]) -> common::Obstacle {
    common::Obstacle {
        id: id.into(),
        polygon: Some(poly(points)),
    }
}

fn square_bounds(h: f64) -> common::Polygon {
    poly(&[(-h, -h), (h, -h), (h, h), (-h, h)])
}

/// A planner with its own data directory (kept by the caller across restarts).
async fn planner_in(dir: &std::path::Path) -> Server {
    Server::start_with(
        BIN,
        StartOptions {
            config_toml: Some(format!(
                "[planner]\ndata_dir = {:?}\n",
                dir.display().to_string()
            )),
            ..Default::default()
        },
    )
    .await
}

fn plan_on(map_id: &str, start: common::Vec2, goal: common::Vec2) -> pb::PlanRequest {
    pb::PlanRequest {
        map_source: Some(pb::plan_request::MapSource::MapId(map_id.into())),
        start: Some(start),
        goal: Some(goal),
        ..Default::default()
    }
}

#[tokio::test]
async fn health_and_reflection() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    assert_serving(&server, SERVICE_NAME).await;
    assert_reflection(
        &server,
        SERVICE_NAME,
        &[
            "PutMap",
            "GetMap",
            "ListMaps",
            "DeleteMap",
            "Plan",
            "Navigate",
        ],
    )
    .await;
}

#[tokio::test]
async fn maps_are_stored_versioned_listed_and_deleted() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    let thesis = bench_map("thesis").map;
    let first = c
        .put_map(pb::PutMapRequest {
            map: Some(thesis.clone()),
        })
        .await
        .unwrap()
        .into_inner()
        .info
        .unwrap();
    assert_eq!(
        (first.id.as_str(), first.obstacle_count, first.vertex_count),
        ("thesis", 2, 6)
    );
    let second = c
        .put_map(pb::PutMapRequest {
            map: Some(thesis.clone()),
        })
        .await
        .unwrap()
        .into_inner()
        .info
        .unwrap();
    assert!(
        second.version > first.version,
        "version changes on every put"
    );

    let got = c
        .get_map(pb::GetMapRequest {
            map_id: "thesis".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.info.unwrap().version, second.version);
    assert_eq!(got.map.unwrap().obstacles.len(), 2);

    let mut other = bench_map("random_10").map;
    other.id = "r10".into();
    c.put_map(pb::PutMapRequest { map: Some(other) })
        .await
        .unwrap();
    let list = c
        .list_maps(pb::ListMapsRequest {})
        .await
        .unwrap()
        .into_inner()
        .maps;
    let ids: Vec<&str> = list.iter().map(|m| m.id.as_str()).collect();
    assert_eq!(ids, ["r10", "thesis"]);

    c.delete_map(pb::DeleteMapRequest {
        map_id: "r10".into(),
    })
    .await
    .unwrap();
    for status in [
        c.get_map(pb::GetMapRequest {
            map_id: "r10".into(),
        })
        .await
        .unwrap_err(),
        c.delete_map(pb::DeleteMapRequest {
            map_id: "r10".into(),
        })
        .await
        .unwrap_err(),
        c.plan(plan_on("r10", v(1.0, 1.0), v(2.0, 2.0)))
            .await
            .unwrap_err(),
    ] {
        assert_eq!(status.code(), Code::NotFound, "{status}");
        assert!(status.message().contains("r10"), "{status}");
    }
}

#[tokio::test]
async fn normalises_clockwise_and_redundant_vertices() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    let map = common::Map {
        id: "cw".into(),
        bounds: Some(square_bounds(2.0)),
        // Clockwise, with a repeated and a collinear vertex.
        obstacles: vec![obstacle(
            "box",
            &[
                (0.0, 0.0),
                (0.0, 0.5),
                (0.0, 0.5),
                (0.5, 0.5),
                (0.5, 0.25),
                (0.5, 0.0),
            ],
        )],
    };
    c.put_map(pb::PutMapRequest { map: Some(map) })
        .await
        .unwrap();
    let stored = c
        .get_map(pb::GetMapRequest {
            map_id: "cw".into(),
        })
        .await
        .unwrap()
        .into_inner()
        .map
        .unwrap();
    let pts = &stored.obstacles[0].polygon.as_ref().unwrap().points;
    assert_eq!(pts.len(), 4, "{pts:?}");
    let area2: f64 = (0..pts.len())
        .map(|i| {
            let (a, b) = (&pts[i], &pts[(i + 1) % pts.len()]);
            a.x * b.y - b.x * a.y
        })
        .sum();
    assert!(area2 > 0.0, "stored counter-clockwise");
}

#[tokio::test]
async fn every_validation_error_names_its_field() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    let thesis = bench_map("thesis");
    c.put_map(pb::PutMapRequest {
        map: Some(thesis.map.clone()),
    })
    .await
    .unwrap();

    let with = |f: &dyn Fn(&mut common::Map)| {
        let mut m = thesis.map.clone();
        f(&mut m);
        pb::PutMapRequest { map: Some(m) }
    };
    let bad_maps: Vec<(pb::PutMapRequest, &[&str])> = vec![
        (pb::PutMapRequest { map: None }, &["map", "required"]),
        (with(&|m| m.id = "a/b".into()), &["map.id", "a/b"]),
        (with(&|m| m.id = String::new()), &["map.id"]),
        (
            with(&|m| m.bounds = Some(poly(&[(0.0, 0.0), (1.0, 0.0)]))),
            &["map.bounds", "fewer than 3"],
        ),
        (
            with(&|m| {
                m.bounds = Some(poly(&[
                    (-2.0, -2.0),
                    (2.0, -2.0),
                    (0.0, 0.0),
                    (2.0, 2.0),
                    (-2.0, 2.0),
                ]))
            }),
            &["map.bounds", "not convex"],
        ),
        (
            with(&|m| {
                m.obstacles[1] = obstacle("bow", &[(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)])
            }),
            &["map.obstacles[1].polygon", "\"bow\"", "cross"],
        ),
        (
            with(&|m| m.obstacles[0].polygon.as_mut().unwrap().points[1].x = f64::NAN),
            &["map.obstacles[0].polygon", "not finite"],
        ),
        (
            with(&|m| m.obstacles[1].id = m.obstacles[0].id.clone()),
            &["map.obstacles[1].id", "earlier obstacle"],
        ),
        (
            with(&|m| m.obstacles[0].polygon.as_mut().unwrap().points.truncate(2)),
            &["map.obstacles[0].polygon", "fewer than 3"],
        ),
    ];
    for (request, needles) in bad_maps {
        let status = c.put_map(request).await.unwrap_err();
        assert_eq!(status.code(), Code::InvalidArgument, "{status}");
        for needle in needles {
            assert!(
                status.message().contains(needle),
                "{:?} lacks {needle:?}",
                status.message()
            );
        }
    }

    let base = plan_on("thesis", thesis.start, thesis.goal);
    let plan_with = |f: &dyn Fn(&mut pb::PlanRequest)| {
        let mut r = base.clone();
        f(&mut r);
        r
    };
    let bad_plans: Vec<(pb::PlanRequest, &[&str])> = vec![
        (plan_with(&|r| r.map_source = None), &["map_source"]),
        (plan_with(&|r| r.start = None), &["start", "required"]),
        (
            plan_with(&|r| r.goal = Some(v(f64::INFINITY, 0.0))),
            &["goal", "not finite"],
        ),
        (
            plan_with(&|r| r.goal = Some(v(0.45, 0.0))),
            &["goal", "inside", "o0"],
        ),
        (
            plan_with(&|r| r.start = Some(v(5.0, 0.0))),
            &["start", "outside the bounds"],
        ),
        (plan_with(&|r| r.algorithm = 42), &["algorithm", "42"]),
        (
            plan_with(&|r| {
                r.footprint = Some(common::Footprint {
                    shape: Some(common::footprint::Shape::Radius(-1.0)),
                    margin: 0.0,
                })
            }),
            &["footprint.radius", "-1"],
        ),
        (
            plan_with(&|r| {
                r.footprint = Some(common::Footprint {
                    shape: None,
                    margin: f64::NAN,
                })
            }),
            &["footprint.margin", "NaN"],
        ),
        (
            plan_with(&|r| {
                r.footprint = Some(common::Footprint {
                    shape: Some(common::footprint::Shape::Polygon(poly(&[
                        (0.0, 0.0),
                        (1.0, 0.0),
                        (0.2, 0.2),
                        (0.0, 1.0),
                    ]))),
                    margin: 0.0,
                })
            }),
            &["footprint.polygon", "not convex"],
        ),
        (
            plan_with(&|r| {
                r.footprint = Some(common::Footprint {
                    shape: Some(common::footprint::Shape::Radius(3.0)),
                    margin: 0.0,
                })
            }),
            &["footprint", "does not fit"],
        ),
        (
            plan_with(&|r| {
                let mut m = thesis.map.clone();
                m.obstacles[0].polygon.as_mut().unwrap().points.truncate(1);
                r.map_source = Some(pb::plan_request::MapSource::Map(m));
            }),
            &["map.obstacles[0].polygon"],
        ),
    ];
    for (request, needles) in bad_plans {
        let status = c.plan(request.clone()).await.unwrap_err();
        assert_eq!(
            status.code(),
            Code::InvalidArgument,
            "{request:?}: {status}"
        );
        for needle in needles {
            assert!(
                status.message().contains(needle),
                "{:?} lacks {needle:?}",
                status.message()
            );
        }
    }
    // The server is still fine after all that.
    let ok = c.plan(base).await.unwrap().into_inner();
    assert_eq!(ok.outcome(), pb::PlanOutcome::Found);
}

#[tokio::test]
async fn plans_the_thesis_map_with_every_algorithm_and_the_graph() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    let thesis = bench_map("thesis");
    let algorithms = [
        pb::Algorithm::Unspecified,
        pb::Algorithm::Dijkstra,
        pb::Algorithm::AStar,
        pb::Algorithm::Mesh,
    ];
    for (k, algorithm) in algorithms.into_iter().enumerate() {
        let reply = c
            .plan(pb::PlanRequest {
                map_source: Some(pb::plan_request::MapSource::Map(thesis.map.clone())),
                start: Some(thesis.start),
                goal: Some(thesis.goal),
                algorithm: algorithm as i32,
                include_graph: true,
                ..Default::default()
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(reply.outcome(), pb::PlanOutcome::Found);
        let path = reply.path.unwrap();
        assert!(
            (path.length - THESIS_LENGTH).abs() < 1e-12 * THESIS_LENGTH,
            "{}",
            path.length
        );
        let xs: Vec<(f64, f64)> = path.waypoints.iter().map(|p| (p.x, p.y)).collect();
        assert_eq!(
            xs,
            [
                (1.2, 0.0),
                (0.35, -0.3),
                (-0.15, -0.25),
                (-0.55, -0.2),
                (-1.0, 0.0)
            ]
        );
        let stats = reply.stats.unwrap();
        let graph = reply.graph.unwrap();
        assert_eq!(
            graph.nodes.len() as u32,
            stats.nodes + 2,
            "grown vertices, then start and goal"
        );
        assert!(graph.edges.len() as u32 >= stats.edges);
        assert!(
            graph
                .edges
                .iter()
                .all(|e| (e.from_node as usize) < graph.nodes.len()
                    && (e.to_node as usize) < graph.nodes.len())
        );
        assert_eq!(reply.inflated_obstacles.len(), 2);
        assert_eq!(reply.map_version, 0, "inline map");
        assert!(stats.expanded > 0);
        let ran = match algorithm {
            pb::Algorithm::Unspecified => pb::Algorithm::Mesh,
            other => other,
        };
        assert_eq!(stats.algorithm(), ran);
        assert!(
            stats.mesh_vertices >= 10 && stats.mesh_triangles > 0,
            "{stats:?}"
        );
        assert!(stats.memory_bytes > 0);
        // The first plan grew, triangulated and (for the graph) built the graph; the later
        // ones found all of it cached by the inline map's content.
        if k == 0 {
            assert!(!stats.cache_hit);
            assert!(stats.grow_time > 0.0 && stats.mesh_time > 0.0 && stats.graph_time > 0.0);
            let sum = stats.grow_time + stats.mesh_time + stats.graph_time;
            assert!((stats.build_time - sum).abs() < 1e-12, "{stats:?}");
        } else {
            assert!(stats.cache_hit);
            assert_eq!(stats.build_time, 0.0, "{stats:?}");
        }
    }
}

/// Andrew's monotone chain: the counter-clockwise convex hull, collinear points dropped.
fn convex_hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let it: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in it {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// The signed area of a polygon (positive counter-clockwise).
fn shoelace(p: &[(f64, f64)]) -> f64 {
    (0..p.len())
        .map(|k| {
            let (a, b) = (p[k], p[(k + 1) % p.len()]);
            a.0 * b.1 - a.1 * b.0
        })
        .sum::<f64>()
        / 2.0
}

#[tokio::test]
async fn a_footprint_grows_the_obstacles() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    let thesis = bench_map("thesis");
    let square = common::Footprint {
        shape: Some(common::footprint::Shape::Polygon(poly(&[
            (-0.18, -0.18),
            (0.18, -0.18),
            (0.18, 0.18),
            (-0.18, 0.18),
        ]))),
        margin: 0.0,
    };
    let reply = c
        .plan(pb::PlanRequest {
            map_source: Some(pb::plan_request::MapSource::Map(thesis.map.clone())),
            start: Some(thesis.start),
            goal: Some(thesis.goal),
            footprint: Some(square),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(reply.outcome(), pb::PlanOutcome::Found);
    // A triangle grown by a square has up to 3 + 4 vertices and contains the original.
    for grown in &reply.inflated_obstacles {
        let n = grown.parts[0].points.len();
        assert!((4..=7).contains(&n), "{n}");
    }
    // Each grown triangle is P ⊕ (−R), computed here independently as the convex hull of
    // the pairwise vertex differences: the same vertices (to 1e-12 m) and area.
    assert_eq!(reply.inflated_obstacles.len(), thesis.map.obstacles.len());
    let r = [(-0.18, -0.18), (0.18, -0.18), (0.18, 0.18), (-0.18, 0.18)];
    for (grown, obstacle) in reply.inflated_obstacles.iter().zip(&thesis.map.obstacles) {
        assert_eq!(grown.obstacle_id, obstacle.id);
        assert_eq!(grown.parts.len(), 1, "a convex obstacle stays one part");
        let p = &obstacle.polygon.as_ref().unwrap().points;
        let sums: Vec<(f64, f64)> = p
            .iter()
            .flat_map(|a| r.iter().map(move |&(x, y)| (a.x - x, a.y - y)))
            .collect();
        let hull = convex_hull(sums);
        let ours: Vec<(f64, f64)> = grown.parts[0].points.iter().map(|q| (q.x, q.y)).collect();
        assert_eq!(ours.len(), hull.len(), "{ours:?} vs hull {hull:?}");
        for q in &ours {
            assert!(
                hull.iter()
                    .any(|h| (h.0 - q.0).abs() <= 1e-12 && (h.1 - q.1).abs() <= 1e-12),
                "{}: grown vertex {q:?} is not a vertex of the hull {hull:?}",
                obstacle.id
            );
        }
        let (a, b) = (shoelace(&ours), shoelace(&hull));
        assert!(
            (a - b).abs() <= 1e-12 * b,
            "{}: area {a} vs {b}",
            obstacle.id
        );
    }
    let length = reply.path.unwrap().length;
    assert!(
        length > THESIS_LENGTH,
        "a larger robot takes a longer path: {length}"
    );
    let free = reply.free_bounds.unwrap();
    assert!(
        free.points
            .iter()
            .all(|p| p.x.abs() <= 2.0 - 0.18 + 1e-12 && p.y.abs() <= 2.0 - 0.18 + 1e-12)
    );
}

#[tokio::test]
async fn an_enclosed_goal_has_no_path() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    // Four walls that touch at their corners enclose the goal.
    let map = common::Map {
        id: "cage".into(),
        bounds: Some(square_bounds(5.0)),
        obstacles: vec![
            obstacle("s", &[(-2.0, -2.0), (2.0, -2.0), (2.0, -1.0), (-2.0, -1.0)]),
            obstacle("n", &[(-2.0, 1.0), (2.0, 1.0), (2.0, 2.0), (-2.0, 2.0)]),
            obstacle("w", &[(-2.0, -1.0), (-1.0, -1.0), (-1.0, 1.0), (-2.0, 1.0)]),
            obstacle("e", &[(1.0, -1.0), (2.0, -1.0), (2.0, 1.0), (1.0, 1.0)]),
        ],
    };
    let reply = c
        .plan(pb::PlanRequest {
            map_source: Some(pb::plan_request::MapSource::Map(map)),
            start: Some(v(-4.0, -4.0)),
            goal: Some(v(0.0, 0.0)),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(reply.outcome(), pb::PlanOutcome::NoPath);
    assert!(!reply.reason.is_empty());
    assert!(reply.path.is_none());
}

#[tokio::test]
async fn a_repeated_plan_hits_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    let map = bench_map("random_50");
    c.put_map(pb::PutMapRequest {
        map: Some(map.map.clone()),
    })
    .await
    .unwrap();
    let first = c
        .plan(plan_on("random_50", map.start, map.goal))
        .await
        .unwrap()
        .into_inner();
    let second = c
        .plan(plan_on("random_50", map.start, map.goal))
        .await
        .unwrap()
        .into_inner();
    let (s1, s2) = (first.stats.unwrap(), second.stats.unwrap());
    assert!(!s1.cache_hit && s1.build_time > 0.0);
    assert!(s2.cache_hit, "second plan on a stored map reuses the graph");
    assert_eq!(s2.build_time, 0.0);
    let l = second.path.unwrap().length;
    assert!((l - 89.78225471378695).abs() < 1e-9 * l, "{l}");
    // The path only, without the grown obstacles.
    let path_only = c
        .plan(pb::PlanRequest {
            omit_inflated_obstacles: true,
            ..plan_on("random_50", map.start, map.goal)
        })
        .await
        .unwrap()
        .into_inner();
    assert!(path_only.inflated_obstacles.is_empty());
    assert_eq!(path_only.path.unwrap().length, l);
    assert_eq!(second.inflated_obstacles.len(), 50);
    // A different footprint is a different configuration space.
    let mut other = plan_on("random_50", map.start, map.goal);
    other.footprint = Some(common::Footprint {
        shape: Some(common::footprint::Shape::Radius(0.1)),
        margin: 0.0,
    });
    assert!(
        !c.plan(other)
            .await
            .unwrap()
            .into_inner()
            .stats
            .unwrap()
            .cache_hit
    );
    // A new version of the map is too.
    c.put_map(pb::PutMapRequest {
        map: Some(map.map.clone()),
    })
    .await
    .unwrap();
    let third = c
        .plan(plan_on("random_50", map.start, map.goal))
        .await
        .unwrap()
        .into_inner();
    assert!(!third.stats.unwrap().cache_hit);
}

/// Issue #21: an inline map sent again (the same bounds, obstacles and ids, the same
/// footprint) hits the cache like a stored map; one changed coordinate, or another
/// footprint, does not; a hit answers what the first plan answered.
#[tokio::test]
async fn a_repeated_inline_plan_hits_the_cache_by_content() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    let map = bench_map("random_50");
    let inline = |m: &common::Map| pb::PlanRequest {
        map_source: Some(pb::plan_request::MapSource::Map(m.clone())),
        ..plan_on("", map.start, map.goal)
    };
    let plan = |request: pb::PlanRequest| {
        let mut c = c.clone();
        async move { c.plan(request).await.unwrap().into_inner() }
    };
    let first = plan(inline(&map.map)).await;
    let second = plan(inline(&map.map)).await;
    let (s1, s2) = (first.stats.unwrap(), second.stats.unwrap());
    assert!(!s1.cache_hit && s1.build_time > 0.0);
    assert!(s2.cache_hit && s2.build_time == 0.0, "{s2:?}");
    assert_eq!(first.path, second.path);
    assert_eq!(first.inflated_obstacles, second.inflated_obstacles);
    assert_eq!(second.map_version, 0);

    // One coordinate moved by one bit: another map.
    let mut moved = map.map.clone();
    let p = &mut moved.obstacles[3].polygon.as_mut().unwrap().points[0];
    p.x = f64::from_bits(p.x.to_bits() + 1);
    assert!(!plan(inline(&moved)).await.stats.unwrap().cache_hit);
    // Another footprint: another space.
    let mut disc = inline(&map.map);
    disc.footprint = Some(common::Footprint {
        shape: Some(common::footprint::Shape::Radius(0.1)),
        margin: 0.0,
    });
    assert!(!plan(disc.clone()).await.stats.unwrap().cache_hit);
    assert!(plan(disc).await.stats.unwrap().cache_hit);
    // A cached map is still refused when its request is wrong elsewhere.
    let mut bad = inline(&map.map);
    bad.goal = Some(v(f64::NAN, 0.0));
    let status = c.plan(bad).await.unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument, "{status}");
    assert!(status.message().contains("goal"), "{status}");
}

/// `known_map_version`: a client that holds the grown obstacles of the map's current version
/// gets the path only; after a PutMap (a new version) it gets them again, with the new
/// version; an inline map (version 0) always carries them.
#[tokio::test]
async fn a_client_holding_the_grown_obstacles_gets_them_once_per_map_version() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    let map = bench_map("random_50");
    async fn put(c: &mut Client, map: &common::Map) -> u64 {
        let put = pb::PutMapRequest {
            map: Some(map.clone()),
        };
        c.put_map(put)
            .await
            .unwrap()
            .into_inner()
            .info
            .unwrap()
            .version
    }
    let v1 = put(&mut c, &map.map).await;
    let plan = |known: u64| pb::PlanRequest {
        known_map_version: known,
        ..plan_on("random_50", map.start, map.goal)
    };
    let first = c.plan(plan(0)).await.unwrap().into_inner();
    assert_eq!(first.map_version, v1);
    assert_eq!(first.inflated_obstacles.len(), 50);
    let held = c.plan(plan(v1)).await.unwrap().into_inner();
    assert_eq!(held.map_version, v1, "the version held is still the map's");
    assert!(held.inflated_obstacles.is_empty());
    assert_eq!(held.path, first.path);
    assert_eq!(
        held.free_bounds, first.free_bounds,
        "the bounds are always sent"
    );
    // A version the client never had (an older or a made-up one) gets them.
    let stale = c.plan(plan(v1 + 1000)).await.unwrap().into_inner();
    assert_eq!(stale.inflated_obstacles, first.inflated_obstacles);
    // The map changes: the client's version is now stale.
    let v2 = put(&mut c, &map.map).await;
    assert_ne!(v1, v2);
    let changed = c.plan(plan(v1)).await.unwrap().into_inner();
    assert_eq!(changed.map_version, v2);
    assert_eq!(changed.inflated_obstacles, first.inflated_obstacles);
    let held = c.plan(plan(v2)).await.unwrap().into_inner();
    assert!(held.inflated_obstacles.is_empty());
    // omit_inflated_obstacles wins over a stale version.
    let omitted = c
        .plan(pb::PlanRequest {
            omit_inflated_obstacles: true,
            ..plan(v1)
        })
        .await
        .unwrap()
        .into_inner();
    assert!(omitted.inflated_obstacles.is_empty());
    // An inline map has version 0 and always carries them, whatever the client says.
    let inline = c
        .plan(pb::PlanRequest {
            map_source: Some(pb::plan_request::MapSource::Map(map.map.clone())),
            ..plan(v2)
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(inline.map_version, 0);
    assert_eq!(inline.inflated_obstacles.len(), 50);
}

/// Raw bytes in, raw bytes out: a client that sends whatever it is given.
#[derive(Default)]
struct RawCodec;

impl tonic::codec::Codec for RawCodec {
    type Encode = Vec<u8>;
    type Decode = Vec<u8>;
    type Encoder = RawCodec;
    type Decoder = RawCodec;
    fn encoder(&mut self) -> RawCodec {
        RawCodec
    }
    fn decoder(&mut self) -> RawCodec {
        RawCodec
    }
}

impl tonic::codec::Encoder for RawCodec {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn encode(
        &mut self,
        item: Vec<u8>,
        dst: &mut tonic::codec::EncodeBuf<'_>,
    ) -> Result<(), tonic::Status> {
        use prost::bytes::BufMut;
        dst.put_slice(&item);
        Ok(())
    }
}

impl tonic::codec::Decoder for RawCodec {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn decode(
        &mut self,
        src: &mut tonic::codec::DecodeBuf<'_>,
    ) -> Result<Option<Vec<u8>>, tonic::Status> {
        use prost::bytes::Buf;
        Ok(Some(src.copy_to_bytes(src.remaining()).to_vec()))
    }
}

/// Bytes that are not a PlanRequest are INTERNAL (as gRPC's status codes say of a parse
/// error), and the planner goes on answering; the same request well-formed is answered
/// exactly as the generated client's.
#[tokio::test]
async fn a_request_that_is_not_protobuf_is_internal_and_the_server_goes_on() {
    use prost::Message;
    let server = Server::start(BIN).await;
    let mut grpc = tonic::client::Grpc::new(server.channel());
    let path = http::uri::PathAndQuery::from_static("/rumbo.planner.v1.PlannerService/Plan");
    let thesis = bench_map("thesis");
    let good = pb::PlanRequest {
        map_source: Some(pb::plan_request::MapSource::Map(thesis.map.clone())),
        ..plan_on("", thesis.start, thesis.goal)
    };
    let mut truncated = good.encode_to_vec();
    truncated.truncate(truncated.len() - 3);
    for bad in [vec![0x0f], vec![0x1a, 0x50, 0x01], truncated] {
        grpc.ready().await.unwrap();
        let status = grpc
            .unary(tonic::Request::new(bad.clone()), path.clone(), RawCodec)
            .await
            .expect_err("garbage planned");
        assert_eq!(status.code(), Code::Internal, "{bad:?}: {status:?}");
    }
    grpc.ready().await.unwrap();
    let raw = grpc
        .unary(tonic::Request::new(good.encode_to_vec()), path, RawCodec)
        .await
        .unwrap()
        .into_inner();
    let reply = pb::PlanResponse::decode(raw.as_slice()).unwrap();
    let typed = client(server.channel())
        .plan(good)
        .await
        .unwrap()
        .into_inner();
    assert_eq!(reply.outcome(), pb::PlanOutcome::Found);
    assert_eq!(reply.path, typed.path);
    assert_eq!(reply.inflated_obstacles, typed.inflated_obstacles);
    assert!((reply.path.unwrap().length - THESIS_LENGTH).abs() < 1e-9);
}

#[tokio::test]
async fn maps_survive_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let thesis = bench_map("thesis");
    let version = {
        let server = planner_in(dir.path()).await;
        let mut c = client(server.channel());
        c.put_map(pb::PutMapRequest {
            map: Some(thesis.map.clone()),
        })
        .await
        .unwrap()
        .into_inner()
        .info
        .unwrap()
        .version
    };
    let server = planner_in(dir.path()).await;
    let mut c = client(server.channel());
    let got = c
        .get_map(pb::GetMapRequest {
            map_id: "thesis".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.info.unwrap().version, version);
    let reply = c
        .plan(plan_on("thesis", thesis.start, thesis.goal))
        .await
        .unwrap()
        .into_inner();
    assert!((reply.path.unwrap().length - THESIS_LENGTH).abs() < 1e-12);
    let again = c
        .put_map(pb::PutMapRequest {
            map: Some(thesis.map),
        })
        .await
        .unwrap()
        .into_inner()
        .info
        .unwrap();
    assert!(
        again.version > version,
        "versions keep increasing after a restart"
    );
}

#[tokio::test]
async fn a_deadline_shorter_than_the_work_is_exceeded() {
    let dir = tempfile::tempdir().unwrap();
    let server = planner_in(dir.path()).await;
    let big = bench_map("random_1000");
    let request = with_grpc_timeout(
        pb::PlanRequest {
            map_source: Some(pb::plan_request::MapSource::Map(big.map)),
            start: Some(big.start),
            goal: Some(big.goal),
            ..Default::default()
        },
        "5m",
    );
    // Without tonic's client-side timer: the DEADLINE_EXCEEDED can only come from the
    // server, and not before the 5 ms (its timer starts when the request arrives). How
    // soon after is a benchmark's question, not a wall-clock assert's.
    let (raw, origin) = raw_channel(server.address());
    let started = std::time::Instant::now();
    let status = pb::planner_service_client::PlannerServiceClient::with_origin(raw, origin)
        .plan(request)
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::DeadlineExceeded, "{status}");
    assert!(
        started.elapsed() >= Duration::from_millis(5),
        "answered before the deadline, after {:?}",
        started.elapsed()
    );
    // The server keeps answering.
    probe(server.channel()).await.unwrap();
}

/// Issue #19: `planner.max_map_vertices` (here from `RUMBO_PLANNER_MAX_MAP_VERTICES`)
/// refuses a larger map wherever it enters, RESOURCE_EXHAUSTED naming the bound and the
/// count: `PutMap`, an inline map of `Plan` or `Navigate`, and a map stored before the
/// bound was lowered.
#[tokio::test]
async fn maps_beyond_the_vertex_bound_are_resource_exhausted() {
    let dir = tempfile::tempdir().unwrap();
    // The thesis map: 6 obstacle vertices and 4 of the bounds.
    let thesis = bench_map("thesis");
    {
        let server = planner_in(dir.path()).await;
        client(server.channel())
            .put_map(pb::PutMapRequest {
                map: Some(thesis.map.clone()),
            })
            .await
            .unwrap();
    }
    let server = Server::start_with(
        BIN,
        StartOptions {
            config_toml: Some(format!(
                "[planner]\ndata_dir = {:?}\n",
                dir.path().display().to_string()
            )),
            env: vec![("RUMBO_PLANNER_MAX_MAP_VERTICES".into(), "9".into())],
            ..Default::default()
        },
    )
    .await;
    let mut c = client(server.channel());
    let expect = |status: tonic::Status, field: &str| {
        assert_eq!(status.code(), Code::ResourceExhausted, "{status}");
        assert_eq!(
            status.message(),
            format!(
                "{field}: 10 vertices (bounds and obstacles) exceed this planner's bound of 9 \
                 (planner.max_map_vertices)"
            )
        );
    };
    let put = c
        .put_map(pb::PutMapRequest {
            map: Some(thesis.map.clone()),
        })
        .await;
    expect(put.unwrap_err(), "map");
    let inline = pb::PlanRequest {
        map_source: Some(pb::plan_request::MapSource::Map(thesis.map.clone())),
        ..plan_on("thesis", thesis.start, thesis.goal)
    };
    expect(c.plan(inline).await.unwrap_err(), "map");
    let stored = plan_on("thesis", thesis.start, thesis.goal);
    expect(c.plan(stored).await.unwrap_err(), "stored map \"thesis\"");
    let navigate = pb::NavigateRequest {
        robot_id: "amigo-1".into(),
        map_source: Some(pb::navigate_request::MapSource::Map(thesis.map.clone())),
        goal: Some(thesis.goal),
        ..Default::default()
    };
    expect(c.navigate(navigate.clone()).await.unwrap_err(), "map");
    let navigate_stored = pb::NavigateRequest {
        map_source: Some(pb::navigate_request::MapSource::MapId("thesis".into())),
        ..navigate
    };
    expect(
        c.navigate(navigate_stored).await.unwrap_err(),
        "stored map \"thesis\"",
    );
    // Within the bound: one triangle and the bounds, 7 vertices.
    let mut small = thesis.map;
    small.id = "small".into();
    small.obstacles.truncate(1);
    let info = c
        .put_map(pb::PutMapRequest { map: Some(small) })
        .await
        .unwrap()
        .into_inner()
        .info
        .unwrap();
    assert_eq!(info.vertex_count, 3);
    let reply = c
        .plan(plan_on("small", thesis.start, thesis.goal))
        .await
        .unwrap()
        .into_inner();
    assert!(reply.path.is_some());
}

#[tokio::test]
async fn navigate_checks_its_request_and_reports_an_unreachable_gateway() {
    let dir = tempfile::tempdir().unwrap();
    // Nothing listens on the gateway port given here.
    let dead = unreachable_address();
    let server = Server::start_with(
        BIN,
        StartOptions {
            config_toml: Some(format!(
                "[planner]\ndata_dir = {:?}\ngateway_address = \"{dead}\"\n",
                dir.path().display().to_string()
            )),
            ..Default::default()
        },
    )
    .await;
    let mut c = client(server.channel());
    let thesis = bench_map("thesis");
    let good = pb::NavigateRequest {
        robot_id: "amigo-1".into(),
        map_source: Some(pb::navigate_request::MapSource::Map(thesis.map.clone())),
        goal: Some(thesis.goal),
        ..Default::default()
    };
    let cases: Vec<(pb::NavigateRequest, Code, &str)> = vec![
        (
            pb::NavigateRequest {
                robot_id: String::new(),
                ..good.clone()
            },
            Code::InvalidArgument,
            "robot_id",
        ),
        (
            pb::NavigateRequest {
                map_source: None,
                ..good.clone()
            },
            Code::InvalidArgument,
            "map_source",
        ),
        (
            pb::NavigateRequest {
                goal: None,
                ..good.clone()
            },
            Code::InvalidArgument,
            "goal",
        ),
        (
            pb::NavigateRequest {
                rate_hz: -1.0,
                ..good.clone()
            },
            Code::InvalidArgument,
            "rate_hz",
        ),
        (
            pb::NavigateRequest {
                map_source: Some(pb::navigate_request::MapSource::MapId("nope".into())),
                ..good.clone()
            },
            Code::NotFound,
            "nope",
        ),
    ];
    for (request, code, needle) in cases {
        let status = c.navigate(request).await.unwrap_err();
        assert_eq!(status.code(), code, "{status}");
        assert!(status.message().contains(needle), "{status}");
    }
    // A well-formed mission whose gateway is unreachable fails with a reason, as an event.
    let mut events = c.navigate(good).await.unwrap().into_inner();
    let first = tokio::time::timeout(
        Duration::from_secs(20),
        futures::StreamExt::next(&mut events),
    )
    .await
    .expect("an event")
    .expect("not the end")
    .expect("an event, not an error");
    match first.event.unwrap().event.unwrap() {
        pb::mission_event::Event::Failed(f) => {
            assert!(f.reason.contains("pose of robot"), "{}", f.reason)
        }
        other => panic!("expected a failure, got {other:?}"),
    }
}

#[tokio::test]
async fn sigterm_exits_zero_with_a_stream_open() {
    assert_sigterm_with_open_stream(BIN).await;
}

#[tokio::test]
async fn bad_config_exits_64() {
    assert_bad_config_exits_64(BIN, "planner").await;
}

#[tokio::test]
async fn deadlines_are_enforced() {
    assert_deadlines(BIN).await;
}

#[tokio::test]
async fn load_is_shed() {
    assert_load_shed(BIN, probe).await;
}
