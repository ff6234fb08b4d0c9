//! `rumbo navigate --record FILE` (issue #19) through the real binaries: the mission's
//! MCAP written on the caller's side from the Navigate events, read back with the `mcap`
//! crate — the planner's topics and schemas (no grown obstacles: the events do not carry
//! them), one pose per step at robot time, the stored map's obstacles fetched by id — and a
//! `--record` path that cannot be written failing before the robot moves.
//!
//! `cargo test -p rumbo-contract-tests --test cli_record -- --nocapture`
//! (after `cargo build --workspace --bins`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use prost::Message as _;
use rumbo_contract_tests::binary;
use rumbo_lab::experiment;
use rumbo_lab::scenario;
use rumbo_lab::stack::Lab;
use rumbo_proto::planner::v1 as pb;

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// An E3 lab (lock-step robot `e3` at the mission's start) with the E3 map stored as `e3`.
async fn e3_lab() -> Lab {
    let s = scenario::mission(&scenarios()).unwrap();
    let robot = experiment::robot("e3", &s.robot, &s.noise, experiment::mission_start(&s)).unwrap();
    let bin = binary("rumbo-planner").parent().unwrap().to_path_buf();
    let lab = Lab::start(&bin, &[robot], "warn").await.unwrap();
    let map = experiment::bench_map(&scenarios().join(&s.map), "e3").unwrap();
    pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone())
        .put_map(pb::PutMapRequest { map: Some(map) })
        .await
        .unwrap();
    lab
}

async fn navigate(lab: &Lab, record: &Path) -> std::process::Output {
    tokio::time::timeout(
        Duration::from_secs(120),
        tokio::process::Command::new(binary("rumbo"))
            .args([
                "navigate", "--robot", "e3", "--map-id", "e3", "--to", "-1,0",
            ])
            .args(["--planner", &lab.planner.address, "--record"])
            .arg(record)
            .env_remove("RUMBO_PLANNER")
            .kill_on_drop(true)
            .output(),
    )
    .await
    .expect("navigate ends within 120 s")
    .unwrap()
}

#[tokio::test]
async fn navigate_records_the_mission_on_the_callers_side() {
    let lab = e3_lab().await;
    let dir = tempfile::tempdir().unwrap();

    // A path that cannot be written fails before the mission starts.
    let out = navigate(&lab, &dir.path().join("no/such/dir/x.mcap")).await;
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{said}");
    assert!(said.contains("--record"), "{said}");

    let file = dir.path().join("mission.mcap");
    let out = navigate(&lab, &file).await;
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{said}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(said.contains("arrived in"), "{said}");
    let recorded = said
        .lines()
        .find(|l| l.starts_with("recorded "))
        .unwrap_or_else(|| panic!("no 'recorded' line: {said}"));
    assert!(
        recorded.ends_with(&file.display().to_string()),
        "{recorded}"
    );

    let bytes = std::fs::read(&file).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let schemas: BTreeMap<String, (String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            (
                c.topic.clone(),
                (s.name.clone(), c.message_encoding.clone()),
            )
        })
        .collect();
    let want = [
        ("/robot/pose", "foxglove.PoseInFrame", "protobuf"),
        ("/tf", "foxglove.FrameTransform", "protobuf"),
        ("/reference/pose", "foxglove.PoseInFrame", "protobuf"),
        ("/command", "rumbo.MotionCommand", "json"),
        ("/path", "foxglove.SceneUpdate", "protobuf"),
        ("/obstacles", "foxglove.SceneUpdate", "protobuf"),
    ];
    assert_eq!(schemas.len(), want.len(), "{schemas:?}");
    for (topic, schema, encoding) in want {
        assert_eq!(
            schemas.get(topic),
            Some(&(schema.to_owned(), encoding.to_owned())),
            "{topic}"
        );
    }
    let mut messages: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        messages
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.into_owned()));
    }
    let total: usize = messages.values().map(Vec::len).sum();
    assert_eq!(summary.stats.unwrap().message_count as usize, total);
    assert!(
        recorded.starts_with(&format!("recorded {total} messages")),
        "{recorded}"
    );

    // One pose, transform, reference and command per step, at increasing robot times.
    let poses = &messages["/robot/pose"];
    assert!(poses.len() > 20, "{} steps", poses.len());
    for topic in ["/tf", "/reference/pose", "/command"] {
        assert_eq!(messages[topic].len(), poses.len(), "{topic}");
    }
    assert!(
        poses.windows(2).all(|w| w[0].0 < w[1].0),
        "lock-step times advance"
    );
    // The map and the first path at the first step's time; the robot ends near the goal.
    assert_eq!(messages["/obstacles"].len(), 1);
    assert_eq!(messages["/obstacles"][0].0, poses[0].0);
    assert_eq!(messages["/path"][0].0, poses[0].0);
    let map = foxglove::messages::SceneUpdate::decode(&messages["/obstacles"][0].1[..]).unwrap();
    assert!(
        map.entities.len() >= 2,
        "bounds and the stored map's obstacles"
    );
    assert_eq!(map.entities[0].id, "bounds");
    let last = foxglove::messages::PoseInFrame::decode(&poses.last().unwrap().1[..]).unwrap();
    assert_eq!(last.frame_id, "map");
    let p = last.pose.unwrap().position.unwrap();
    assert!((p.x + 1.0).hypot(p.y) < 0.1, "ends at ({}, {})", p.x, p.y);
    let command: serde_json::Value = serde_json::from_slice(&messages["/command"][0].1).unwrap();
    assert!(command["hold"].as_f64().unwrap() > 0.0, "{command}");
    println!("{recorded}: {} steps", poses.len());
    lab.stop().await;
}
