//! The gateway's NatNet pose source through the real `rumbo-gateway` binary: an ARCOS
//! robot (the test ARCOS emulator, odometry at 10 Hz) whose pose comes from the NatNet
//! emulator (rumbo-natnet's, 240 Hz, multicast 239.255.42.99 on 127.0.0.1, with its
//! command channel). The state shows the motion-capture pose (source MOCAP); a lost
//! tracking flag and a silent gap make it fall back to odometry with the health flag,
//! continuing from the last motion-capture pose; frames bring it back. Bad settings exit 64
//! naming the field. `natnet_latency_report` prints emulator-send to StreamState-receipt
//! latencies (run with `--nocapture`).

use std::net::{Ipv4Addr, SocketAddrV4};
use std::time::{Duration, Instant};

use rumbo_contract_tests::arcos_emulator::{ArcosEmulator, EmulatorOptions};
use rumbo_contract_tests::*;
use rumbo_natnet::emulator::{Emulator, EmulatorConfig};
use rumbo_natnet::{Calibration, PlanarPose, UpAxis, Version};
use rumbo_proto::common::v1 as common;
use rumbo_proto::gateway::v1 as pb;
use tonic::Streaming;

type Client =
    pb::robot_gateway_service_client::RobotGatewayServiceClient<tonic::transport::Channel>;

const ROBOT: &str = "amigo-1";
const BODY: i32 = 3;
const WAIT: Duration = Duration::from_secs(10);
const GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 42, 99);

/// The calibration the gateway is configured with (Motive Y up, Motive's origin at map
/// (0.5, −0.5), its planar x axis 0.3 rad from the map's).
fn calibration() -> Calibration {
    Calibration {
        up: UpAxis::Y,
        offset: [0.5, -0.5],
        yaw: 0.3,
        ..Calibration::default()
    }
}

struct Fixture {
    natnet: Emulator,
    _arcos: ArcosEmulator,
    gateway: Server,
}

fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Fixture {
    async fn start() -> Self {
        let data = SocketAddrV4::new(GROUP, free_port());
        // The emulator streams NatNet 3.1; the gateway assumes 4.1 until the command
        // channel's server info says otherwise.
        let natnet =
            Emulator::start(EmulatorConfig::new(Version::V3_1, 240.0, vec![data])).unwrap();
        natnet.set_map_pose(BODY, &calibration(), pose(1.0, 2.0, 0.5), 0.1);
        let arcos = ArcosEmulator::start(EmulatorOptions::default()).await;
        let config = format!(
            r#"
[gateway]
auth = "off"
[[gateway.robots]]
id = "{ROBOT}"
backend = "arcos"
[gateway.robots.arcos]
address = "{arcos}"
[gateway.robots.natnet]
address = "{data}"
interface = "127.0.0.1"
server = "{server}"
rigid_body = {BODY}
up_axis = "y"
offset = [0.5, -0.5]
yaw = 0.3
timeout = 0.1
"#,
            arcos = arcos.addr(),
            server = natnet.command_addr(),
        );
        let gateway = Server::start_with(
            "rumbo-gateway",
            StartOptions {
                config_toml: Some(config),
                ..Default::default()
            },
        )
        .await;
        Self {
            natnet,
            _arcos: arcos,
            gateway,
        }
    }

    async fn states(&self) -> Streaming<pb::StreamStateResponse> {
        Client::new(self.gateway.channel())
            .stream_state(pb::StreamStateRequest {
                robot_id: ROBOT.into(),
            })
            .await
            .expect("StreamState")
            .into_inner()
    }
}

fn pose(x: f64, y: f64, theta: f64) -> PlanarPose {
    PlanarPose { x, y, theta }
}

/// The next state satisfying `pred`, within [`WAIT`].
async fn next_state(
    stream: &mut Streaming<pb::StreamStateResponse>,
    what: &str,
    pred: impl Fn(&common::RobotState) -> bool,
) -> common::RobotState {
    tokio::time::timeout(WAIT, async {
        while let Ok(Some(m)) = stream.message().await {
            if let Some(s) = m.state
                && pred(&s)
            {
                return s;
            }
        }
        panic!("the state stream ended before {what}");
    })
    .await
    .unwrap_or_else(|_| panic!("no state with {what} within {WAIT:?}"))
}

fn mocap(s: &common::RobotState) -> bool {
    s.source() == common::PoseSource::Mocap && s.pose_health.as_ref().is_some_and(|h| !h.fallback)
}

fn fallback(s: &common::RobotState) -> bool {
    s.source() == common::PoseSource::Odometry && s.pose_health.as_ref().is_some_and(|h| h.fallback)
}

fn near(s: &common::RobotState, p: PlanarPose) -> bool {
    let q = s.pose.as_ref().expect("pose");
    // f32 positions and quaternions on the wire: about 10⁻⁷ relative.
    (q.x - p.x).abs() < 1e-5 && (q.y - p.y).abs() < 1e-5 && (q.theta - p.theta).abs() < 1e-5
}

#[tokio::test]
async fn natnet_pose_fallback_and_return() {
    let f = Fixture::start().await;
    let mut states = f.states().await;
    let s = next_state(&mut states, "the motion-capture pose", mocap).await;
    assert!(near(&s, pose(1.0, 2.0, 0.5)), "{s:?}");
    let h = s.pose_health.unwrap();
    assert!(h.age >= 0.0 && h.age < 0.1, "{h:?}");
    assert!(h.frame_number > 0 && h.message.is_empty());
    // The emulator connected the gateway's command channel (that is how 3.1 decodes).
    assert!(f.natnet.connects() >= 1);

    // Tracking lost: after the timeout, odometry with the health flag, continuing from
    // the last motion-capture pose (the robot stands still: no jump at all).
    f.natnet.set_tracked(BODY, false);
    let s = next_state(&mut states, "a fallback", fallback).await;
    assert!(near(&s, pose(1.0, 2.0, 0.5)), "{s:?}");
    let h = s.pose_health.unwrap();
    assert_eq!(h.message, "the rigid body is not tracked");
    assert!(h.age >= 0.1, "{h:?}");

    // Tracked again, elsewhere: the new motion-capture pose at once.
    f.natnet
        .set_map_pose(BODY, &calibration(), pose(1.2, 1.9, -0.4), 0.1);
    let s = next_state(&mut states, "the pose back", mocap).await;
    assert!(near(&s, pose(1.2, 1.9, -0.4)), "{s:?}");

    // A silent gap: no frames.
    f.natnet.set_silent(true);
    let s = next_state(&mut states, "a fallback for silence", fallback).await;
    assert!(near(&s, pose(1.2, 1.9, -0.4)), "{s:?}");
    assert_eq!(s.pose_health.unwrap().message, "no motion-capture frames");
    // Odometry states keep coming in fallback (10 Hz SIPs), the flag stays up.
    let s = next_state(&mut states, "more fallback states", fallback).await;
    assert!(s.pose_health.unwrap().age > 0.1);
    f.natnet.set_silent(false);
    let s = next_state(&mut states, "frames after the gap", mocap).await;
    assert!(near(&s, pose(1.2, 1.9, -0.4)), "{s:?}");
}

#[tokio::test]
async fn bad_natnet_settings_exit_64_naming_the_field() {
    let cases = [
        (
            "address = \"mocap.lab:1511\"\nrigid_body = 3",
            "natnet.address",
        ),
        (
            "address = \"239.255.42.99:1511\"\nrigid_body = 3\nup_axis = \"x\"",
            "natnet.up_axis",
        ),
        (
            "address = \"239.255.42.99:1511\"\nrigid_body = 3\ntimeout = 0",
            "natnet.timeout",
        ),
    ];
    for (table, field) in cases {
        let config = format!(
            "[gateway]\nauth = \"off\"\n[[gateway.robots]]\nid = \"a\"\nbackend = \"arcos\"\n\
             [gateway.robots.arcos]\naddress = \"127.0.0.1:8101\"\n[gateway.robots.natnet]\n{table}\n"
        );
        let (status, stderr) = run_to_exit("rumbo-gateway", &[], Some(&config)).await;
        assert_eq!(status.code(), Some(64), "{table}: {stderr}");
        assert!(stderr.contains(field), "{field} not named: {stderr}");
    }
}

/// Emulator send → gateway (receive, decode, merge, publish) → StreamState at the client,
/// per frame, in one process's clock (an upper bound of the gateway's receive-to-state
/// latency). Prints the median, 99th percentile and maximum over 500 frames.
#[tokio::test]
async fn natnet_latency_report() {
    let f = Fixture::start().await;
    let mut states = f.states().await;
    next_state(&mut states, "the motion-capture pose", mocap).await;
    let mut latencies = Vec::new();
    let deadline = Instant::now() + WAIT;
    while latencies.len() < 500 && Instant::now() < deadline {
        let Ok(Some(m)) = states.message().await else {
            break;
        };
        let at = Instant::now();
        let Some(h) = m.state.as_ref().and_then(|s| s.pose_health.as_ref()) else {
            continue;
        };
        if h.fallback {
            continue;
        }
        if let Some(sent) = f.natnet.sent_at(i32::try_from(h.frame_number).unwrap()) {
            latencies.push(at.duration_since(sent).as_secs_f64() * 1e6);
        }
    }
    assert!(
        latencies.len() >= 100,
        "{} frames measured",
        latencies.len()
    );
    latencies.sort_by(f64::total_cmp);
    let q = |p: f64| latencies[((latencies.len() - 1) as f64 * p).round() as usize];
    println!(
        "natnet send → StreamState receipt over {} frames: median {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        latencies.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    );
}
