//! Issue #20 through the real binaries and a real etcd (tests/harness/etcd.rs): planner
//! replicas that share one map store. Maps stored through one replica are planned on by
//! the others; new versions and deletes reach every replica within a second; a replica
//! that starts serves at once; etcd killed and restarted; concurrent puts of one id; a
//! 50,000-vertex map in chunks; keys that do not decode; the start without a store.

use std::time::{Duration, Instant};

use rumbo_contract_tests::etcd::Etcd;
use rumbo_contract_tests::*;
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as plan;
use rumbo_proto::planner::v1::planner_service_client::PlannerServiceClient;
use tonic::Code;
use tonic::transport::Channel;
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

const PREFIX: &str = "/test/maps/";
const STORE_HEALTH: &str = "rumbo.planner.v1.PlannerService/store";
/// What the issue asks: a change through one replica is seen by every other within this.
const SEEN_WITHIN: Duration = Duration::from_secs(1);

fn config(etcd: &str, extra: &str) -> String {
    format!(
        "[auth]\nmode = \"off\"\n[planner]\ndata_dir = \"\"\n[planner.store]\nkind = \"etcd\"\nendpoints = [\"{etcd}\"]\nprefix = \"{PREFIX}\"\ntimeout = 2.0\n{extra}"
    )
}

async fn replica(etcd: &Etcd) -> Server {
    Server::start_with(
        "rumbo-planner",
        StartOptions {
            config_toml: Some(config(&etcd.endpoint(), "")),
            ..Default::default()
        },
    )
    .await
}

fn client(server: &Server) -> PlannerServiceClient<Channel> {
    PlannerServiceClient::new(server.channel()).max_decoding_message_size(64 << 20)
}

fn v(x: f64, y: f64) -> common::Vec2 {
    common::Vec2 { x, y }
}

/// A room with one square obstacle of side `side` at the middle.
fn room(id: &str, side: f64) -> common::Map {
    let h = side / 2.0;
    common::Map {
        id: id.into(),
        bounds: Some(common::Polygon {
            points: vec![v(-3.0, -3.0), v(3.0, -3.0), v(3.0, 3.0), v(-3.0, 3.0)],
        }),
        obstacles: vec![common::Obstacle {
            id: "box".into(),
            polygon: Some(common::Polygon {
                points: vec![v(-h, -h), v(h, -h), v(h, h), v(-h, h)],
            }),
        }],
    }
}

/// `n` × `n` small squares: 4 n² vertices.
fn grid(id: &str, n: usize) -> common::Map {
    let pitch = 0.5;
    let half = pitch * n as f64 / 2.0 + 1.0;
    let mut obstacles = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (x, y) = (
                -half + 1.0 + pitch * (i as f64 + 0.25),
                -half + 1.0 + pitch * (j as f64 + 0.25),
            );
            let s = pitch * 0.5;
            obstacles.push(common::Obstacle {
                id: format!("s{i}-{j}"),
                polygon: Some(common::Polygon {
                    points: vec![v(x, y), v(x + s, y), v(x + s, y + s), v(x, y + s)],
                }),
            });
        }
    }
    common::Map {
        id: id.into(),
        bounds: Some(common::Polygon {
            points: vec![
                v(-half, -half),
                v(half, -half),
                v(half, half),
                v(-half, half),
            ],
        }),
        obstacles,
    }
}

async fn put(planner: &mut PlannerServiceClient<Channel>, map: common::Map) -> u64 {
    planner
        .put_map(plan::PutMapRequest { map: Some(map) })
        .await
        .expect("PutMap")
        .into_inner()
        .info
        .expect("info")
        .version
}

fn plan_by_id(id: &str) -> plan::PlanRequest {
    plan::PlanRequest {
        map_source: Some(plan::plan_request::MapSource::MapId(id.into())),
        start: Some(v(-2.5, -2.5)),
        goal: Some(v(2.5, 2.5)),
        footprint: Some(common::Footprint {
            shape: Some(common::footprint::Shape::Polygon(common::Polygon {
                points: vec![v(-0.1, -0.1), v(0.1, -0.1), v(0.1, 0.1), v(-0.1, 0.1)],
            })),
            margin: 0.0,
        }),
        ..Default::default()
    }
}

/// The version of map `id` a replica reports (`None`: not found).
async fn version(planner: &mut PlannerServiceClient<Channel>, id: &str) -> Option<u64> {
    match planner
        .get_map(plan::GetMapRequest { map_id: id.into() })
        .await
    {
        Ok(reply) => Some(reply.into_inner().info.expect("info").version),
        Err(status) if status.code() == Code::NotFound => None,
        Err(status) => panic!("GetMap: {status}"),
    }
}

/// Waits until every replica reports `want` for map `id`; how long that took.
async fn seen_by_all(
    replicas: &mut [PlannerServiceClient<Channel>],
    id: &str,
    want: Option<u64>,
    within: Duration,
) -> Duration {
    let started = Instant::now();
    for planner in replicas.iter_mut() {
        loop {
            let got = version(planner, id).await;
            if got == want {
                break;
            }
            assert!(
                started.elapsed() < within,
                "map {id:?}: a replica still reports {got:?}, not {want:?}, after {within:?}"
            );
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    }
    started.elapsed()
}

async fn store_health(server: &Server) -> ServingStatus {
    HealthClient::new(server.channel())
        .check(HealthCheckRequest {
            service: STORE_HEALTH.into(),
        })
        .await
        .expect("health check")
        .into_inner()
        .status()
}

async fn wait_health(server: &Server, want: ServingStatus, within: Duration) {
    let started = Instant::now();
    while store_health(server).await != want {
        assert!(
            started.elapsed() < within,
            "the store's health is not {want:?} after {within:?}; stderr:\n{}",
            server.stderr()
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test]
async fn replicas_share_maps_and_see_every_change_within_a_second() {
    let etcd = Etcd::start().await.expect("etcd");
    let servers = [
        replica(&etcd).await,
        replica(&etcd).await,
        replica(&etcd).await,
    ];
    let mut replicas: Vec<_> = servers.iter().map(client).collect();
    for server in &servers {
        assert_eq!(store_health(server).await, ServingStatus::Serving);
    }

    // Stored through the first, planned on by the others, at the version it was given.
    let v1 = put(&mut replicas[0], room("lab", 1.0)).await;
    seen_by_all(&mut replicas, "lab", Some(v1), SEEN_WITHIN).await;
    for planner in &mut replicas[1..] {
        let reply = planner
            .plan(plan_by_id("lab"))
            .await
            .expect("plan by id on another replica")
            .into_inner();
        assert_eq!(reply.outcome(), plan::PlanOutcome::Found);
        assert_eq!(reply.map_version, v1);
    }

    // A new version through the second, seen by all; the grown obstacle is the new one.
    let v2 = put(&mut replicas[1], room("lab", 2.0)).await;
    assert!(v2 > v1, "versions increase: {v1} then {v2}");
    let took = seen_by_all(&mut replicas, "lab", Some(v2), SEEN_WITHIN).await;
    eprintln!("new version seen by every replica in {took:?}");
    let reply = replicas[2]
        .plan(plan_by_id("lab"))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(reply.map_version, v2);
    let grown = &reply.inflated_obstacles[0];
    let xs: Vec<f64> = grown.parts[0].points.iter().map(|p| p.x).collect();
    let width =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!(
        (width - 2.2).abs() < 1e-6,
        "the 2 m box grown by 0.1 m: {width}"
    );

    // A delete through the third, seen by all.
    replicas[2]
        .delete_map(plan::DeleteMapRequest {
            map_id: "lab".into(),
        })
        .await
        .expect("DeleteMap");
    seen_by_all(&mut replicas, "lab", None, SEEN_WITHIN).await;
    let status = replicas[0].plan(plan_by_id("lab")).await.unwrap_err();
    assert_eq!(status.code(), Code::NotFound, "{status}");

    // A replica that starts now serves the current maps from its first call.
    let v3 = put(&mut replicas[0], room("hall", 1.0)).await;
    let late = replica(&etcd).await;
    let reply = client(&late)
        .plan(plan_by_id("hall"))
        .await
        .expect("a new replica plans on the stored map at once")
        .into_inner();
    assert_eq!(reply.map_version, v3);
}

#[tokio::test]
async fn concurrent_puts_of_one_id_end_with_one_winner_everywhere() {
    let etcd = Etcd::start().await.expect("etcd");
    let servers = [replica(&etcd).await, replica(&etcd).await];
    let mut replicas: Vec<_> = servers.iter().map(client).collect();
    for round in 0..10 {
        let (mut a, mut b) = (replicas[0].clone(), replicas[1].clone());
        let small = 1.0 + round as f64 * 0.01;
        let (va, vb) = tokio::join!(
            put(&mut a, room("race", small)),
            put(&mut b, room("race", 2.0))
        );
        assert_ne!(va, vb, "two puts, two versions");
        let winner = va.max(vb);
        seen_by_all(&mut replicas, "race", Some(winner), SEEN_WITHIN).await;
        // Both replicas hold the winner's map, not a mix.
        let want = if winner == va { small } else { 2.0 };
        for planner in &mut replicas {
            let map = planner
                .get_map(plan::GetMapRequest {
                    map_id: "race".into(),
                })
                .await
                .unwrap()
                .into_inner()
                .map
                .unwrap();
            let xs: Vec<f64> = map.obstacles[0]
                .polygon
                .as_ref()
                .unwrap()
                .points
                .iter()
                .map(|p| p.x)
                .collect();
            let side = xs.iter().cloned().fold(f64::MIN, f64::max)
                - xs.iter().cloned().fold(f64::MAX, f64::min);
            assert!(
                (side - want).abs() < 1e-9,
                "round {round}: side {side}, want {want}"
            );
        }
    }
}

#[tokio::test]
async fn a_map_beyond_etcd_s_request_limit_is_stored_in_chunks() {
    let etcd = Etcd::start().await.expect("etcd");
    let servers = [replica(&etcd).await, replica(&etcd).await];
    let mut replicas: Vec<_> = servers.iter().map(client).collect();
    let big = grid("floor", 112); // 12,544 squares: 50,176 vertices
    let version = put(&mut replicas[0], big.clone()).await;
    seen_by_all(
        &mut replicas,
        "floor",
        Some(version),
        Duration::from_secs(10),
    )
    .await;
    let copy = replicas[1]
        .get_map(plan::GetMapRequest {
            map_id: "floor".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(copy.info.unwrap().vertex_count, 50_176);
    assert_eq!(copy.map.unwrap().obstacles.len(), big.obstacles.len());
    // In etcd: the map's key and its chunks.
    let prefix = PREFIX.as_bytes().to_vec();
    let keys = etcd
        .kv()
        .range(rumbo_etcd::etcdserverpb::RangeRequest {
            range_end: rumbo_etcd::prefix_end(&prefix),
            key: prefix,
            keys_only: true,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner()
        .kvs;
    let chunks = keys
        .iter()
        .filter(|kv| {
            kv.key
                .starts_with(format!("{PREFIX}.chunks/floor/").as_bytes())
        })
        .count();
    assert!(chunks >= 2, "{chunks} chunks");

    // A smaller version replaces it and its chunks are collected.
    put(&mut replicas[1], room("floor", 1.0)).await;
    let left = etcd
        .kv()
        .range(rumbo_etcd::etcdserverpb::RangeRequest {
            key: format!("{PREFIX}.chunks/").into_bytes(),
            range_end: rumbo_etcd::prefix_end(format!("{PREFIX}.chunks/").as_bytes()),
            count_only: true,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner()
        .count;
    assert_eq!(left, 0, "old chunks are deleted");
}

#[tokio::test]
async fn plans_go_on_while_etcd_is_down_and_every_replica_resynchronises() {
    let mut etcd = Etcd::start().await.expect("etcd");
    let servers = [replica(&etcd).await, replica(&etcd).await];
    let mut replicas: Vec<_> = servers.iter().map(client).collect();
    let v1 = put(&mut replicas[0], room("lab", 1.0)).await;
    seen_by_all(&mut replicas, "lab", Some(v1), SEEN_WITHIN).await;

    etcd.kill().await;
    for server in &servers {
        wait_health(server, ServingStatus::NotServing, Duration::from_secs(10)).await;
        // The server as a whole still serves: plans on loaded maps go on.
        assert_serving(server, "").await;
    }
    for planner in &mut replicas {
        let reply = planner
            .plan(plan_by_id("lab"))
            .await
            .expect("plan from the cache")
            .into_inner();
        assert_eq!(reply.map_version, v1, "the reply names the version it used");
    }
    let status = replicas[1]
        .put_map(plan::PutMapRequest {
            map: Some(room("lab", 2.0)),
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unavailable, "{status}");
    assert!(
        status.message().contains("planner.store.endpoints"),
        "{status}"
    );
    let status = replicas[1]
        .delete_map(plan::DeleteMapRequest {
            map_id: "lab".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unavailable, "{status}");

    // Back: a change made before the replicas reconnect (written straight into etcd, as
    // another replica would) reaches both by their resynchronisation.
    etcd.restart().await.expect("etcd restarts");
    let map = r#"{"format":"rumbo.map/1","map":{"id":"lab","version":0,"bounds":[[-3,-3],[3,-3],[3,3],[-3,3]],"obstacles":[{"id":"wide","points":[[-1.5,-0.5],[1.5,-0.5],[1.5,0.5],[-1.5,0.5]]}]}}"#;
    let written = etcd
        .kv()
        .put(rumbo_etcd::etcdserverpb::PutRequest {
            key: format!("{PREFIX}lab").into_bytes(),
            value: map.as_bytes().to_vec(),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let v2 = written.header.unwrap().revision as u64;
    for server in &servers {
        wait_health(server, ServingStatus::Serving, Duration::from_secs(10)).await;
    }
    seen_by_all(&mut replicas, "lab", Some(v2), Duration::from_secs(5)).await;
    let v3 = put(&mut replicas[1], room("lab", 2.0)).await;
    seen_by_all(&mut replicas, "lab", Some(v3), SEEN_WITHIN).await;
}

#[tokio::test]
async fn keys_that_do_not_decode_are_logged_and_skipped() {
    let etcd = Etcd::start().await.expect("etcd");
    let mut kv = etcd.kv();
    for (key, value) in [
        ("junk", "not json"),
        ("old", r#"{"format":"rumbo.map/0"}"#),
        (
            "other",
            r#"{"format":"rumbo.map/1","map":{"id":"elsewhere","version":0,"bounds":[],"obstacles":[]}}"#,
        ),
        ("bad key!", "{}"),
    ] {
        kv.put(rumbo_etcd::etcdserverpb::PutRequest {
            key: format!("{PREFIX}{key}").into_bytes(),
            value: value.as_bytes().to_vec(),
            ..Default::default()
        })
        .await
        .unwrap();
    }
    let server = replica(&etcd).await;
    let mut planner = client(&server);
    let v1 = put(&mut planner, room("lab", 1.0)).await;
    let maps = planner
        .list_maps(plan::ListMapsRequest {})
        .await
        .unwrap()
        .into_inner()
        .maps;
    assert_eq!(
        maps.iter()
            .map(|m| (m.id.as_str(), m.version))
            .collect::<Vec<_>>(),
        vec![("lab", v1)]
    );
    // Written while it watches: skipped too, and the replica goes on.
    kv.put(rumbo_etcd::etcdserverpb::PutRequest {
        key: format!("{PREFIX}lab").into_bytes(),
        value: b"{\"format\":".to_vec(),
        ..Default::default()
    })
    .await
    .unwrap();
    let v2 = put(&mut planner, room("lab", 2.0)).await;
    assert_eq!(version(&mut planner, "lab").await, Some(v2));
    let log = server.stderr();
    assert!(log.contains("does not decode"), "{log}");
    assert!(log.contains("not a map's"), "{log}");
}

#[tokio::test]
async fn a_store_that_does_not_answer_at_start_is_a_configuration_error_unless_degraded() {
    // Nothing listens on this port.
    let endpoint = format!("http://{}", unreachable_address());
    let config_file = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(config_file.path(), config(&endpoint, "")).unwrap();
    let output = tokio::process::Command::new(binary("rumbo-planner"))
        .args(["--listen", "127.0.0.1:0", "--config"])
        .arg(config_file.path())
        .env("XDG_STATE_HOME", tempfile::tempdir().unwrap().path())
        .output()
        .await
        .unwrap();
    assert_eq!(output.status.code(), Some(64));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("planner.store.endpoints"), "{stderr}");

    // Degraded: it starts, says the store is down, and loads the maps once etcd is there.
    let mut etcd = Etcd::start().await.expect("etcd");
    put(&mut client(&replica(&etcd).await), room("lab", 1.0)).await;
    etcd.kill().await;
    let server = Server::start_with(
        "rumbo-planner",
        StartOptions {
            config_toml: Some(config(&etcd.endpoint(), "start_degraded = true\n")),
            ..Default::default()
        },
    )
    .await;
    assert_eq!(store_health(&server).await, ServingStatus::NotServing);
    let mut planner = client(&server);
    assert_eq!(version(&mut planner, "lab").await, None);
    etcd.restart().await.expect("etcd restarts");
    wait_health(&server, ServingStatus::Serving, Duration::from_secs(10)).await;
    assert!(version(&mut planner, "lab").await.is_some());
}
