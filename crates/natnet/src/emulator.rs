//! A NatNet server for tests and the lab without Motive (feature `emulator`): frames of
//! the rigid bodies it is given, at a rate, in NatNet 3.x or 4.x, to a multicast group
//! and/or unicast addresses and to every client that connected on its command channel;
//! dropouts (a body's tracking-lost flag, silent gaps); the command channel answers
//! NAT_CONNECT with NAT_SERVERINFO, NAT_REQUEST_MODELDEF with the model description and
//! NAT_REQUEST_FRAMEOFDATA with the current frame.

use std::collections::{BTreeMap, BTreeSet};
use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::net::UdpSocket;
use tokio::task::JoinHandle;

use crate::encode::{self, FrameContent};
use crate::packet::{
    self, FrameSuffix, MAX_PACKET, NAT_CONNECT, NAT_DISCONNECT, NAT_KEEPALIVE,
    NAT_REQUEST_FRAMEOFDATA, NAT_REQUEST_MODELDEF, NAT_UNRECOGNIZED_REQUEST, RigidBody,
    RigidBodyDescription, ServerInfo, Version,
};

/// Ticks per second of the emulator's host clock (the frames' host timestamps).
pub const CLOCK_HZ: u64 = 10_000_000;

/// How the emulator serves.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorConfig {
    /// The command channel's address (port 0: any).
    pub command: SocketAddrV4,
    /// Where frames go besides the connected clients: a multicast group and port, or
    /// unicast addresses.
    pub destinations: Vec<SocketAddrV4>,
    /// The interface multicast frames leave by.
    pub interface: Ipv4Addr,
    /// The NatNet version of the stream (3.x or 4.x).
    pub version: Version,
    /// Frames per second.
    pub rate: f64,
    /// Also send frames to clients that sent NAT_CONNECT (Motive's unicast mode).
    pub unicast_to_clients: bool,
}

impl EmulatorConfig {
    /// An emulator on 127.0.0.1 (command port chosen by the system) sending NatNet
    /// `version` at `rate` Hz to `destinations`.
    pub fn new(version: Version, rate: f64, destinations: Vec<SocketAddrV4>) -> Self {
        Self {
            command: SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0),
            destinations,
            interface: Ipv4Addr::LOCALHOST,
            version,
            rate,
            unicast_to_clients: false,
        }
    }
}

/// One emulated rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatedBody {
    /// Position in Motive's frame (m).
    pub position: [f32; 3],
    /// Orientation (qx, qy, qz, qw).
    pub orientation: [f32; 4],
    /// Whether Motive tracks it (false: params bit 0x01 clear, the last pose kept).
    pub tracked: bool,
    /// Mean marker error (m).
    pub mean_error: f32,
}

#[derive(Debug)]
struct State {
    bodies: BTreeMap<i32, EmulatedBody>,
    extras: FrameContent,
    silent: bool,
    frame_number: i32,
    frames_sent: u64,
    clients: BTreeSet<SocketAddr>,
    connects: u64,
    /// When the latest frames were sent, by frame number (the last [`SENT_KEPT`]).
    sent: std::collections::VecDeque<(i32, Instant)>,
}

/// Send times kept for [`Emulator::sent_at`].
pub const SENT_KEPT: usize = 4096;

#[derive(Debug)]
struct Shared {
    state: Mutex<State>,
    config: EmulatorConfig,
    epoch: Instant,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The current frame's encoding (and the frame number advanced when `advance`).
    fn frame(&self, advance: bool) -> (Vec<u8>, Vec<SocketAddr>) {
        let mut s = self.lock();
        if advance {
            s.frame_number = s.frame_number.wrapping_add(1);
        }
        let mut content = s.extras.clone();
        content.frame_number = s.frame_number;
        content.rigid_bodies = s
            .bodies
            .iter()
            .map(|(id, b)| RigidBody {
                id: *id,
                position: b.position,
                orientation: b.orientation,
                mean_error: b.mean_error,
                params: i16::from(b.tracked),
            })
            .collect();
        let now = u64::try_from(self.epoch.elapsed().as_nanos() / 100).unwrap_or(u64::MAX);
        content.suffix = FrameSuffix {
            timestamp: f64::from(s.frame_number) / self.config.rate,
            camera_mid_exposure: Some(now.saturating_sub(CLOCK_HZ / 500)),
            camera_data_received: Some(now.saturating_sub(CLOCK_HZ / 1000)),
            transmit: Some(now),
            ..content.suffix
        };
        content.end_tag = true;
        let clients = if self.config.unicast_to_clients {
            s.clients.iter().copied().collect()
        } else {
            Vec::new()
        };
        (encode::frame(&content, self.config.version), clients)
    }

    fn server_info(&self) -> Vec<u8> {
        let group = self
            .config
            .destinations
            .iter()
            .find(|d| d.ip().is_multicast());
        encode::server_info(&ServerInfo {
            app_name: "rumbo natnet emulator".into(),
            app_version: Version::new(3, 1),
            natnet_version: self.config.version,
            clock_frequency: Some(CLOCK_HZ),
            data_port: Some(self.config.destinations.first().map_or(1511, |d| d.port())),
            multicast: Some(group.is_some()),
            multicast_group: Some(group.map_or([0; 4], |g| g.ip().octets())),
        })
    }

    fn model_def(&self) -> Vec<u8> {
        let bodies: Vec<RigidBodyDescription> = self
            .lock()
            .bodies
            .keys()
            .map(|id| RigidBodyDescription {
                name: format!("body{id}"),
                id: *id,
                parent_id: -1,
                ..RigidBodyDescription::default()
            })
            .collect();
        encode::model_def(&bodies, &[], self.config.version)
    }
}

/// A running emulator; its tasks end when it is dropped.
#[derive(Debug)]
pub struct Emulator {
    shared: Arc<Shared>,
    tasks: Vec<JoinHandle<()>>,
    command_addr: SocketAddr,
    data: Arc<UdpSocket>,
}

impl Drop for Emulator {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

impl Emulator {
    /// Binds the command channel and the sending socket and starts sending (inside a
    /// Tokio runtime).
    pub fn start(config: EmulatorConfig) -> io::Result<Self> {
        if !(config.version.is_supported() && config.rate.is_finite() && config.rate > 0.0) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "natnet emulator: a 3.x or 4.x version and a positive rate",
            ));
        }
        let command = std::net::UdpSocket::bind(config.command)?;
        command.set_nonblocking(true)?;
        let command = Arc::new(UdpSocket::from_std(command)?);
        let command_addr = command.local_addr()?;
        let data = socket2::Socket::new(
            socket2::Domain::IPV4,
            socket2::Type::DGRAM,
            Some(socket2::Protocol::UDP),
        )?;
        data.bind(&SocketAddr::V4(SocketAddrV4::new(config.interface, 0)).into())?;
        data.set_multicast_if_v4(&config.interface)?;
        data.set_multicast_loop_v4(true)?;
        // Frames stay on the local link (and on loopback in the tests).
        data.set_multicast_ttl_v4(1)?;
        data.set_nonblocking(true)?;
        let data = Arc::new(UdpSocket::from_std(data.into())?);
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                bodies: BTreeMap::new(),
                extras: FrameContent::default(),
                silent: false,
                frame_number: 0,
                frames_sent: 0,
                clients: BTreeSet::new(),
                connects: 0,
                sent: std::collections::VecDeque::with_capacity(SENT_KEPT),
            }),
            config,
            epoch: Instant::now(),
        });
        let tasks = vec![
            tokio::spawn(send_task(data.clone(), shared.clone())),
            tokio::spawn(command_task(command, shared.clone())),
        ];
        Ok(Self {
            shared,
            tasks,
            command_addr,
            data,
        })
    }

    /// The command channel's address.
    pub fn command_addr(&self) -> SocketAddr {
        self.command_addr
    }

    /// Sets (or adds) rigid body `id`.
    pub fn set_body(&self, id: i32, body: EmulatedBody) {
        self.shared.lock().bodies.insert(id, body);
    }

    /// Sets rigid body `id` from a map pose through `calibration`, level at `height` (m).
    pub fn set_map_pose(
        &self,
        id: i32,
        calibration: &crate::pose::Calibration,
        pose: crate::pose::PlanarPose,
        height: f64,
    ) {
        let (p, q) = calibration
            .from_map(pose, height)
            .expect("a valid calibration");
        #[allow(clippy::cast_possible_truncation)]
        self.set_body(
            id,
            EmulatedBody {
                position: p.map(|v| v as f32),
                orientation: q.map(|v| v as f32),
                tracked: true,
                mean_error: 0.0002,
            },
        );
    }

    /// Marks rigid body `id` tracked or lost (its pose kept).
    pub fn set_tracked(&self, id: i32, tracked: bool) {
        if let Some(b) = self.shared.lock().bodies.get_mut(&id) {
            b.tracked = tracked;
        }
    }

    /// Removes rigid body `id` from the frames.
    pub fn remove_body(&self, id: i32) {
        self.shared.lock().bodies.remove(&id);
    }

    /// Stops (true) or resumes (false) sending frames: a silent gap.
    pub fn set_silent(&self, silent: bool) {
        self.shared.lock().silent = silent;
    }

    /// What the frames carry besides the rigid bodies (marker sets, skeletons, …).
    pub fn set_extras(&self, extras: FrameContent) {
        self.shared.lock().extras = extras;
    }

    /// Frames sent so far.
    pub fn frames_sent(&self) -> u64 {
        self.shared.lock().frames_sent
    }

    /// When frame `frame_number` was sent (one of the last [`SENT_KEPT`]; for latency
    /// measurements in the same process).
    pub fn sent_at(&self, frame_number: i32) -> Option<Instant> {
        let s = self.shared.lock();
        s.sent
            .iter()
            .rev()
            .find(|(n, _)| *n == frame_number)
            .map(|(_, at)| *at)
    }

    /// NAT_CONNECT requests answered so far.
    pub fn connects(&self) -> u64 {
        self.shared.lock().connects
    }

    /// Sends `datagram` as is to every destination (to test a receiver's drop counters).
    pub async fn send_raw(&self, datagram: &[u8]) -> io::Result<()> {
        for d in &self.shared.config.destinations {
            self.data.send_to(datagram, d).await?;
        }
        Ok(())
    }
}

async fn send_task(socket: Arc<UdpSocket>, shared: Arc<Shared>) {
    let period = Duration::from_secs_f64(1.0 / shared.config.rate);
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tick.tick().await;
        let silent = shared.lock().silent;
        let (datagram, clients) = shared.frame(true);
        if silent {
            continue;
        }
        debug_assert!(datagram.len() <= MAX_PACKET);
        let mut sent = false;
        let number = shared.lock().frame_number;
        let at = Instant::now();
        for d in shared
            .config
            .destinations
            .iter()
            .map(|d| SocketAddr::V4(*d))
            .chain(clients)
        {
            match socket.send_to(&datagram, d).await {
                Ok(_) => sent = true,
                Err(e) => tracing::debug!(error = %e, to = %d, "natnet emulator send failed"),
            }
        }
        if sent {
            let mut s = shared.lock();
            s.frames_sent += 1;
            if s.sent.len() == SENT_KEPT {
                s.sent.pop_front();
            }
            s.sent.push_back((number, at));
        }
    }
}

async fn command_task(socket: Arc<UdpSocket>, shared: Arc<Shared>) {
    let mut buf = vec![0u8; MAX_PACKET + 1];
    loop {
        let Ok((n, from)) = socket.recv_from(&mut buf).await else {
            tokio::time::sleep(Duration::from_millis(10)).await;
            continue;
        };
        let reply = match packet::message_id(&buf[..n]) {
            Some(NAT_CONNECT) => {
                let mut s = shared.lock();
                s.connects += 1;
                s.clients.insert(from);
                drop(s);
                Some(shared.server_info())
            }
            Some(NAT_KEEPALIVE) => None,
            Some(NAT_DISCONNECT) => {
                shared.lock().clients.remove(&from);
                None
            }
            Some(NAT_REQUEST_MODELDEF) => Some(shared.model_def()),
            Some(NAT_REQUEST_FRAMEOFDATA) => Some(shared.frame(false).0),
            _ => Some(encode::raw(NAT_UNRECOGNIZED_REQUEST, &[])),
        };
        if let Some(reply) = reply
            && let Err(e) = socket.send_to(&reply, from).await
        {
            tracing::debug!(error = %e, to = %from, "natnet emulator reply failed");
        }
    }
}
