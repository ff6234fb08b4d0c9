//! The NatNet receiver: the data channel (a multicast group joined on an interface, or a
//! unicast port), and optionally the command channel (NAT_CONNECT until the server's
//! NAT_SERVERINFO names the stream's NatNet version, then keep-alives; the model
//! description; frames Motive sends there in unicast mode).
//!
//! Each frame updates the latest sample of every rigid body it carries and is published
//! to subscribers with its local receive time; packets that do not decode are dropped and
//! counted by reason ([`Stats`]). The tasks end when the last [`Receiver`] clone is dropped.

use std::collections::{BTreeMap, HashMap};
use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::task::JoinHandle;

use crate::encode;
use crate::packet::{
    self, Frame, MAX_PACKET, ModelDef, NAT_FRAMEOFDATA, NAT_MODELDEF, NAT_SERVERINFO, RigidBody,
    ServerInfo, Version,
};

/// Where and how to receive.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceiverConfig {
    /// The data channel: a multicast group and its port (joined on `interface`), or a
    /// unicast address to bind.
    pub data: SocketAddrV4,
    /// The local interface on which to join the multicast group (and from which the
    /// command channel sends).
    pub interface: Ipv4Addr,
    /// The server's command channel (`None`: no command channel; the stream's version is
    /// then `version`).
    pub server: Option<SocketAddrV4>,
    /// The stream's NatNet version until the server names it.
    pub version: Version,
    /// Period of NAT_CONNECT (until the server answers) and of keep-alives after.
    pub keepalive: Duration,
}

impl ReceiverConfig {
    /// Receive on `data` (multicast when it is a multicast address) through `interface`,
    /// NatNet 4.1 assumed, no command channel, keep-alives every second.
    pub fn new(data: SocketAddrV4, interface: Ipv4Addr) -> Self {
        Self {
            data,
            interface,
            server: None,
            version: Version::V4_1,
            keepalive: Duration::from_secs(1),
        }
    }
}

/// One rigid body's latest sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodySample {
    /// The body as the frame carried it (pose in Motive's frame, tracking flag).
    pub body: RigidBody,
    /// The frame's number.
    pub frame_number: i32,
    /// The frame's Motive timestamp (s).
    pub timestamp: f64,
    /// When the frame's datagram was received (local monotonic clock).
    pub received: Instant,
}

/// One decoded frame and when it was received.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// The frame.
    pub frame: Frame,
    /// When its datagram was received (local monotonic clock).
    pub received: Instant,
    /// Who sent it.
    pub from: SocketAddr,
}

/// The receiver's counters.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Stats {
    /// Frames decoded.
    pub frames: u64,
    /// Datagrams dropped, by reason ([`DecodeError::kind`], and `other_message` for a
    /// message the channel does not carry).
    pub dropped: BTreeMap<&'static str, u64>,
    /// Frames decoded whose 4.1 section byte counts disagreed with their layout.
    pub size_mismatch_frames: u64,
    /// The server's info, once it answered.
    pub server: Option<ServerInfo>,
    /// The model description, once received.
    pub model: Option<ModelDef>,
    /// The NatNet version frames are decoded with.
    pub version: Version,
}

impl Stats {
    /// Datagrams dropped for every reason.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.values().sum()
    }
}

#[derive(Debug)]
struct State {
    stats: Stats,
    bodies: HashMap<i32, BodySample>,
}

#[derive(Debug)]
struct Shared {
    state: Mutex<State>,
    frames: watch::Sender<Option<Arc<Received>>>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn drop_packet(&self, reason: &'static str) {
        *self.lock().stats.dropped.entry(reason).or_default() += 1;
    }

    /// Decodes and publishes one frame datagram.
    fn on_frame(&self, datagram: &[u8], from: SocketAddr, received: Instant) {
        let version = self.lock().stats.version;
        match packet::decode_frame(datagram, version) {
            Ok(frame) => {
                {
                    let mut s = self.lock();
                    s.stats.frames += 1;
                    if frame.size_mismatches > 0 {
                        s.stats.size_mismatch_frames += 1;
                    }
                    for body in &frame.rigid_bodies {
                        s.bodies.insert(
                            body.id,
                            BodySample {
                                body: *body,
                                frame_number: frame.frame_number,
                                timestamp: frame.suffix.timestamp,
                                received,
                            },
                        );
                    }
                }
                self.frames.send_replace(Some(Arc::new(Received {
                    frame,
                    received,
                    from,
                })));
            }
            Err(e) => {
                tracing::debug!(error = %e, %from, "natnet frame dropped");
                self.drop_packet(e.kind());
            }
        }
    }

    fn on_server_info(&self, datagram: &[u8]) -> bool {
        match packet::decode_server_info(datagram) {
            Ok(info) if info.natnet_version.is_supported() => {
                tracing::info!(
                    app = %info.app_name, app_version = %info.app_version,
                    natnet = %info.natnet_version, "natnet server info"
                );
                let mut s = self.lock();
                s.stats.version = info.natnet_version;
                s.stats.server = Some(info);
                true
            }
            Ok(info) => {
                tracing::warn!(natnet = %info.natnet_version, "natnet server streams an unsupported version");
                let mut s = self.lock();
                *s.stats.dropped.entry("unknown_version").or_default() += 1;
                s.stats.server = Some(info);
                true
            }
            Err(e) => {
                self.drop_packet(e.kind());
                false
            }
        }
    }

    fn on_model_def(&self, datagram: &[u8]) {
        let version = self.lock().stats.version;
        match packet::decode_model_def(datagram, version) {
            Ok(model) => self.lock().stats.model = Some(model),
            Err(e) => {
                tracing::debug!(error = %e, "natnet model description dropped");
                self.drop_packet(e.kind());
            }
        }
    }
}

#[derive(Debug)]
struct Inner {
    shared: Arc<Shared>,
    tasks: Vec<JoinHandle<()>>,
    data_addr: SocketAddr,
    command_addr: Option<SocketAddr>,
}

impl Drop for Inner {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// A running NatNet receiver (cheap to clone; the tasks end with the last clone).
#[derive(Debug, Clone)]
pub struct Receiver {
    inner: Arc<Inner>,
}

/// Binds the data socket: a multicast group's port with address reuse (several receivers
/// on one host), joined on `interface`; or the unicast address itself.
fn data_socket(config: &ReceiverConfig) -> io::Result<UdpSocket> {
    use socket2::{Domain, Protocol, Socket, Type};
    let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
    let group = *config.data.ip();
    if group.is_multicast() {
        socket.set_reuse_address(true)?;
        // Bound to the group (not INADDR_ANY) so that only its datagrams arrive.
        socket.bind(&SocketAddr::V4(config.data).into())?;
        socket.join_multicast_v4(&group, &config.interface)?;
    } else {
        socket.bind(&SocketAddr::V4(config.data).into())?;
    }
    // 240 Hz frames of tens of bodies: a deeper queue than the default rides out a
    // scheduling hiccup (best effort; the kernel may cap it).
    let _ = socket.set_recv_buffer_size(1 << 20);
    socket.set_nonblocking(true)?;
    UdpSocket::from_std(socket.into())
}

impl Receiver {
    /// Binds the sockets and starts the tasks (inside a Tokio runtime).
    pub fn start(config: ReceiverConfig) -> io::Result<Self> {
        let data = data_socket(&config)?;
        let data_addr = data.local_addr()?;
        let (frames, _) = watch::channel(None);
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                stats: Stats {
                    version: config.version,
                    ..Stats::default()
                },
                bodies: HashMap::new(),
            }),
            frames,
        });
        let mut tasks = vec![tokio::spawn(data_task(data, shared.clone()))];
        let mut command_addr = None;
        if let Some(server) = config.server {
            let std = std::net::UdpSocket::bind(SocketAddrV4::new(config.interface, 0))?;
            std.set_nonblocking(true)?;
            let command = UdpSocket::from_std(std)?;
            command_addr = Some(command.local_addr()?);
            tasks.push(tokio::spawn(command_task(
                command,
                server,
                config.keepalive,
                shared.clone(),
            )));
        }
        Ok(Self {
            inner: Arc::new(Inner {
                shared,
                tasks,
                data_addr,
                command_addr,
            }),
        })
    }

    /// The data socket's local address.
    pub fn data_addr(&self) -> SocketAddr {
        self.inner.data_addr
    }

    /// The command socket's local address (with a command channel).
    pub fn command_addr(&self) -> Option<SocketAddr> {
        self.inner.command_addr
    }

    /// The latest frame, and the next ones as they come (a slow reader skips to the
    /// latest).
    pub fn subscribe(&self) -> watch::Receiver<Option<Arc<Received>>> {
        self.inner.shared.frames.subscribe()
    }

    /// The latest sample of rigid body `id` (tracked or not: see
    /// [`RigidBody::tracking_valid`]).
    pub fn latest(&self, id: i32) -> Option<BodySample> {
        self.inner.shared.lock().bodies.get(&id).copied()
    }

    /// The counters.
    pub fn stats(&self) -> Stats {
        self.inner.shared.lock().stats.clone()
    }

    /// The NatNet version frames are decoded with.
    pub fn version(&self) -> Version {
        self.inner.shared.lock().stats.version
    }
}

async fn data_task(socket: UdpSocket, shared: Arc<Shared>) {
    // One byte more than the largest packet, so that an oversized datagram shows as such.
    let mut buf = vec![0u8; MAX_PACKET + 1];
    loop {
        match socket.recv_from(&mut buf).await {
            Ok((n, from)) => {
                let received = Instant::now();
                let datagram = &buf[..n];
                match packet::message_id(datagram) {
                    Some(NAT_FRAMEOFDATA) => shared.on_frame(datagram, from, received),
                    Some(_) => shared.drop_packet("other_message"),
                    None => shared.drop_packet("truncated"),
                }
            }
            Err(e) => {
                // ICMP errors and the like: keep receiving, without spinning.
                tracing::debug!(error = %e, "natnet data socket error");
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        }
    }
}

async fn command_task(
    socket: UdpSocket,
    server: SocketAddrV4,
    period: Duration,
    shared: Arc<Shared>,
) {
    let connect = encode::connect("rumbo", Version::new(0, 1), Version::V4_1);
    let keepalive = encode::keepalive();
    let model_request = encode::request_model_def();
    let mut buf = vec![0u8; MAX_PACKET + 1];
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut answered = false;
    let mut have_model = false;
    loop {
        tokio::select! {
            _ = tick.tick() => {
                let message = if !answered {
                    &connect
                } else if !have_model {
                    &model_request
                } else {
                    &keepalive
                };
                if let Err(e) = socket.send_to(message, server).await {
                    tracing::debug!(error = %e, %server, "natnet command send failed");
                }
            }
            got = socket.recv_from(&mut buf) => match got {
                Ok((n, from)) => {
                    let received = Instant::now();
                    let datagram = &buf[..n];
                    match packet::message_id(datagram) {
                        Some(NAT_SERVERINFO) if shared.on_server_info(datagram) && !answered => {
                            answered = true;
                            let _ = socket.send_to(&model_request, server).await;
                        }
                        Some(NAT_MODELDEF) => {
                            shared.on_model_def(datagram);
                            have_model = true;
                        }
                        // Motive's unicast mode sends the frames to the command socket.
                        Some(NAT_FRAMEOFDATA) => shared.on_frame(datagram, from, received),
                        _ => {}
                    }
                }
                Err(e) => {
                    tracing::debug!(error = %e, "natnet command socket error");
                    tokio::time::sleep(Duration::from_millis(10)).await;
                }
            }
        }
    }
}
