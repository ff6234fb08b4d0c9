//! `rumbo navigate --foxglove` (issue #8) through the real binaries: an E3 lab, the
//! `rumbo` binary as a user runs it, and a Foxglove WebSocket client that sees the
//! recordings' channels advertised and receives `/robot/pose` while the mission runs.
//!
//! The subprotocol: foxglove 0.30's server negotiates only `foxglove.sdk.v1` and
//! `foxglove.sdk.v1.1` (the successors of `foxglove.websocket.v1`, which it answers with a
//! 400); the client offers `foxglove.sdk.v1`, whose `advertise` carries inline schemas.
//!
//! `cargo test -p rumbo-contract-tests --test cli_live -- --nocapture`
//! (after `cargo build --workspace --bins`).

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use futures::{SinkExt, StreamExt};
use prost::Message as _;
use rumbo_contract_tests::binary;
use rumbo_lab::experiment;
use rumbo_lab::scenario;
use rumbo_lab::stack::Lab;
use rumbo_proto::simulator::v1 as sim;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::time::timeout;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;

const SUBPROTOCOL: &str = "foxglove.sdk.v1";

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn bin_dir() -> PathBuf {
    binary("rumbo-planner").parent().unwrap().to_path_buf()
}

/// An E3 lab on the wall clock, so the mission lasts long enough to watch.
async fn e3_lab() -> Lab {
    let s = scenario::mission(&scenarios()).unwrap();
    let mut robot =
        experiment::robot("e3", &s.robot, &s.noise, experiment::mission_start(&s)).unwrap();
    robot.spawn.clock = sim::Clock::Realtime as i32;
    Lab::start(&bin_dir(), &[robot], "warn").await.unwrap()
}

/// A loopback port that nothing listens on (bound, then released).
fn free_port() -> u16 {
    let probe = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    probe.local_addr().unwrap().port()
}

#[tokio::test]
async fn navigate_serves_the_mission_live_over_the_foxglove_websocket() {
    let lab = e3_lab().await;
    let addr = format!("127.0.0.1:{}", free_port());
    let map = scenarios().join("maps/thesis.json");
    let mut child = tokio::process::Command::new(binary("rumbo"))
        .args(["navigate", "--robot", "e3", "--map"])
        .arg(&map)
        .args([
            "--to",
            "-1,0",
            "--planner",
            &lab.planner.address,
            "--foxglove",
            &addr,
        ])
        .env_remove("RUMBO_PLANNER")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap()).lines();

    // The banner says where to connect.
    let want =
        format!("Foxglove: open ws://{addr} in Foxglove (Open connection → Foxglove WebSocket)");
    let banner = timeout(Duration::from_secs(20), async {
        while let Some(line) = stdout.next_line().await.unwrap() {
            if line.starts_with("Foxglove:") {
                return Some(line);
            }
        }
        None
    })
    .await
    .expect("the banner within 20 s");
    assert_eq!(banner.as_deref(), Some(want.as_str()));
    // The rest of stdout, for the end.
    let rest = tokio::spawn(async move {
        let mut lines = Vec::new();
        while let Ok(Some(line)) = stdout.next_line().await {
            lines.push(line);
        }
        lines
    });

    let mut request = format!("ws://{addr}").into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    let (mut ws, response) = timeout(
        Duration::from_secs(10),
        tokio_tungstenite::connect_async(request),
    )
    .await
    .expect("connects within 10 s")
    .unwrap();
    assert_eq!(
        response.headers().get("Sec-WebSocket-Protocol").unwrap(),
        SUBPROTOCOL
    );

    // serverInfo, then the advertised channels; subscribe to /robot/pose and wait for a
    // binary message data frame of that subscription.
    let received = timeout(Duration::from_secs(30), async {
        let mut channels = std::collections::BTreeMap::new();
        let mut subscribed = false;
        while let Some(message) = ws.next().await {
            match message.unwrap() {
                Message::Text(text) => {
                    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
                    if doc["op"] == "advertise" {
                        for c in doc["channels"].as_array().unwrap() {
                            channels.insert(
                                c["topic"].as_str().unwrap().to_owned(),
                                (c["id"].as_u64().unwrap(), c["schemaName"].clone()),
                            );
                        }
                    }
                    if !subscribed && let Some((id, schema)) = channels.get("/robot/pose") {
                        assert_eq!(schema, "foxglove.PoseInFrame");
                        let subscribe = serde_json::json!({
                            "op": "subscribe",
                            "subscriptions": [{"id": 1, "channelId": id}],
                        });
                        ws.send(Message::Text(subscribe.to_string().into()))
                            .await
                            .unwrap();
                        subscribed = true;
                    }
                }
                // Opcode 1, message data: subscription id (u32 LE), log time (u64 LE),
                // payload.
                Message::Binary(data) if data.first() == Some(&1) && data.len() >= 13 => {
                    let subscription = u32::from_le_bytes(data[1..5].try_into().unwrap());
                    assert_eq!(subscription, 1);
                    let pose = foxglove::messages::PoseInFrame::decode(&data[13..]).unwrap();
                    assert_eq!(pose.frame_id, "map");
                    return (channels, pose);
                }
                _ => {}
            }
        }
        panic!("the server closed before a /robot/pose message");
    })
    .await
    .expect("a /robot/pose message within 30 s of connecting");
    let (channels, pose) = received;
    for topic in [
        "/robot/pose",
        "/tf",
        "/reference/pose",
        "/command",
        "/path",
        "/obstacles",
    ] {
        assert!(
            channels.contains_key(topic),
            "{topic} advertised: {channels:?}"
        );
    }
    let p = pose.pose.unwrap().position.unwrap();
    assert!(p.x.is_finite() && p.y.is_finite(), "{p:?}");
    drop(ws);

    // The mission runs to its end and the command exits by itself.
    let status = timeout(Duration::from_secs(90), child.wait())
        .await
        .expect("the mission ends within 90 s")
        .unwrap();
    let lines = rest.await.unwrap();
    assert!(status.success(), "arrived: {lines:?}");
    assert!(
        lines.iter().any(|l| l.starts_with("arrived in")),
        "{lines:?}"
    );
}
