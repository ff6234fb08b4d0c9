//! Emulator → receiver over real UDP sockets on loopback: unicast and multicast
//! (239.255.42.99 joined on 127.0.0.1), NatNet 3.1 and 4.1, the command channel, dropouts
//! and drop counters. Each test binds its own ports and ends by itself (deadlines).

use std::net::{Ipv4Addr, SocketAddrV4};
use std::time::Duration;

use crate::emulator::{EmulatedBody, Emulator, EmulatorConfig};
use crate::encode::{FrameContent, MarkerSet, Skeleton};
use crate::packet::{RigidBody, Version};
use crate::pose::{Calibration, PlanarPose, UpAxis};
use crate::receiver::{Receiver, ReceiverConfig};

const GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 42, 99);
const DEADLINE: Duration = Duration::from_secs(5);

/// A free UDP port on 127.0.0.1 (bound and released).
fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Waits until `f` holds, polling every 2 ms, failing after [`DEADLINE`].
async fn until(what: &str, mut f: impl FnMut() -> bool) {
    let start = tokio::time::Instant::now();
    while !f() {
        assert!(start.elapsed() < DEADLINE, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
}

fn bodies(emulator: &Emulator, n: i32) {
    for id in 1..=n {
        #[allow(clippy::cast_precision_loss)]
        let x = id as f32 * 0.5;
        emulator.set_body(
            id,
            EmulatedBody {
                position: [x, 0.05, -x],
                orientation: [0.0, 0.0, 0.0, 1.0],
                tracked: true,
                mean_error: 0.0001,
            },
        );
    }
}

async fn round_trip(version: Version, multicast: bool) {
    let port = free_port();
    let data = if multicast {
        SocketAddrV4::new(GROUP, port)
    } else {
        SocketAddrV4::new(Ipv4Addr::LOCALHOST, port)
    };
    let receiver = Receiver::start(ReceiverConfig {
        version,
        ..ReceiverConfig::new(data, Ipv4Addr::LOCALHOST)
    })
    .unwrap();
    let emulator = Emulator::start(EmulatorConfig::new(version, 240.0, vec![data])).unwrap();
    emulator.set_extras(FrameContent {
        marker_sets: vec![MarkerSet {
            name: "all".into(),
            markers: vec![[0.1; 3]; 4],
        }],
        skeletons: vec![Skeleton {
            id: 1,
            bones: vec![RigidBody::default(); 3],
        }],
        ..FrameContent::default()
    });
    bodies(&emulator, 5);
    until("five bodies", || {
        (1..=5).all(|id| receiver.latest(id).is_some())
    })
    .await;
    let s = receiver.latest(4).unwrap();
    assert_eq!(s.body.position, [2.0, 0.05, -2.0]);
    assert_eq!(s.body.orientation, [0.0, 0.0, 0.0, 1.0]);
    assert!(s.body.tracking_valid());
    let mut frames = receiver.subscribe();
    frames.changed().await.unwrap();
    let latest = frames.borrow_and_update().clone().unwrap();
    assert_eq!(latest.frame.rigid_bodies.len(), 5);
    assert_eq!(latest.frame.counts.marker_sets, 1);
    assert_eq!(latest.frame.counts.skeletons, 1);
    assert!(latest.frame.suffix.transmit.is_some());
    assert_eq!(
        latest.frame.suffix.precision.is_some(),
        version.has_section_sizes()
    );
    // Frames keep coming at about the rate: a tenth of a second gives a few dozen.
    let before = receiver.stats().frames;
    tokio::time::sleep(Duration::from_millis(100)).await;
    let got = receiver.stats().frames - before;
    assert!(got >= 5, "{got} frames in 100 ms");
    assert_eq!(
        receiver.stats().dropped_total(),
        0,
        "{:?}",
        receiver.stats()
    );
}

#[tokio::test]
async fn unicast_3_1() {
    round_trip(Version::V3_1, false).await;
}

#[tokio::test]
async fn unicast_4_1() {
    round_trip(Version::V4_1, false).await;
}

#[tokio::test]
async fn multicast_on_loopback_3_1() {
    round_trip(Version::V3_1, true).await;
}

#[tokio::test]
async fn multicast_on_loopback_4_1() {
    round_trip(Version::V4_1, true).await;
}

#[tokio::test]
async fn two_receivers_share_a_multicast_group() {
    let data = SocketAddrV4::new(GROUP, free_port());
    let a = Receiver::start(ReceiverConfig::new(data, Ipv4Addr::LOCALHOST)).unwrap();
    let b = Receiver::start(ReceiverConfig::new(data, Ipv4Addr::LOCALHOST)).unwrap();
    let emulator = Emulator::start(EmulatorConfig::new(Version::V4_1, 240.0, vec![data])).unwrap();
    bodies(&emulator, 1);
    until("both receivers", || {
        a.latest(1).is_some() && b.latest(1).is_some()
    })
    .await;
}

#[tokio::test]
async fn the_command_channel_names_the_version_and_the_bodies() {
    let data = SocketAddrV4::new(Ipv4Addr::LOCALHOST, free_port());
    // The emulator streams 3.1; the receiver assumes 4.1 until the server says otherwise.
    let emulator = Emulator::start(EmulatorConfig::new(Version::V3_1, 240.0, vec![data])).unwrap();
    bodies(&emulator, 2);
    let std::net::SocketAddr::V4(server) = emulator.command_addr() else {
        panic!("IPv4")
    };
    let receiver = Receiver::start(ReceiverConfig {
        server: Some(server),
        keepalive: Duration::from_millis(50),
        ..ReceiverConfig::new(data, Ipv4Addr::LOCALHOST)
    })
    .unwrap();
    until("server info", || receiver.stats().server.is_some()).await;
    let stats = receiver.stats();
    assert_eq!(stats.version, Version::V3_1);
    assert_eq!(stats.server.unwrap().app_name, "rumbo natnet emulator");
    until("the model", || receiver.stats().model.is_some()).await;
    assert_eq!(
        receiver.stats().model.unwrap().rigid_body_id("body2"),
        Some(2)
    );
    until("frames decoded as 3.1", || receiver.latest(2).is_some()).await;
    assert!(emulator.connects() >= 1);
}

#[tokio::test]
async fn motive_unicast_mode_sends_frames_to_the_command_socket() {
    // No data destination: frames go only to clients that connected.
    let mut config = EmulatorConfig::new(Version::V4_1, 240.0, vec![]);
    config.unicast_to_clients = true;
    let emulator = Emulator::start(config).unwrap();
    bodies(&emulator, 1);
    let std::net::SocketAddr::V4(server) = emulator.command_addr() else {
        panic!("IPv4")
    };
    let data = SocketAddrV4::new(Ipv4Addr::LOCALHOST, free_port());
    let receiver = Receiver::start(ReceiverConfig {
        server: Some(server),
        keepalive: Duration::from_millis(50),
        ..ReceiverConfig::new(data, Ipv4Addr::LOCALHOST)
    })
    .unwrap();
    until("a frame on the command socket", || {
        receiver.latest(1).is_some()
    })
    .await;
}

#[tokio::test]
async fn dropouts_and_drop_counters() {
    let data = SocketAddrV4::new(Ipv4Addr::LOCALHOST, free_port());
    let receiver = Receiver::start(ReceiverConfig::new(data, Ipv4Addr::LOCALHOST)).unwrap();
    let emulator = Emulator::start(EmulatorConfig::new(Version::V4_1, 240.0, vec![data])).unwrap();
    let cal = Calibration {
        up: UpAxis::Y,
        ..Calibration::default()
    };
    let pose = PlanarPose {
        x: 1.0,
        y: -0.5,
        theta: 0.7,
    };
    emulator.set_map_pose(3, &cal, pose, 0.1);
    until("body 3", || receiver.latest(3).is_some()).await;
    let got = cal.body_to_map(&receiver.latest(3).unwrap().body).unwrap();
    assert!((got.x - pose.x).abs() < 1e-6 && (got.y - pose.y).abs() < 1e-6);
    assert!((got.theta - pose.theta).abs() < 1e-6);
    // Tracking lost: frames go on, the body's flag clears.
    emulator.set_tracked(3, false);
    until("tracking lost", || {
        !receiver.latest(3).unwrap().body.tracking_valid()
    })
    .await;
    emulator.set_tracked(3, true);
    until("tracking back", || {
        receiver.latest(3).unwrap().body.tracking_valid()
    })
    .await;
    // A silent gap: no frames for a while, then frames again.
    emulator.set_silent(true);
    tokio::time::sleep(Duration::from_millis(30)).await;
    let during = receiver.stats().frames;
    tokio::time::sleep(Duration::from_millis(60)).await;
    assert!(
        receiver.stats().frames <= during + 1,
        "frames during the gap"
    );
    emulator.set_silent(false);
    until("frames after the gap", || {
        receiver.stats().frames > during + 3
    })
    .await;
    // Garbage: counted by reason, never fatal.
    emulator.send_raw(&[7, 0, 200, 0, 1]).await.unwrap();
    emulator.send_raw(&[7]).await.unwrap();
    emulator
        .send_raw(&crate::encode::raw(8, b"hello\0"))
        .await
        .unwrap();
    let mut cut = crate::encode::frame(&FrameContent::default(), Version::V4_1);
    cut.truncate(cut.len() - 3);
    let n = u16::try_from(cut.len() - 4).unwrap();
    cut[2..4].copy_from_slice(&n.to_le_bytes());
    emulator.send_raw(&cut).await.unwrap();
    until("four drops", || receiver.stats().dropped_total() == 4).await;
    let dropped = receiver.stats().dropped;
    assert_eq!(dropped.get("length_mismatch"), Some(&1));
    assert_eq!(dropped.get("truncated"), Some(&2));
    assert_eq!(dropped.get("other_message"), Some(&1));
    let before = receiver.stats().frames;
    until("frames after the garbage", || {
        receiver.stats().frames > before
    })
    .await;
}
