//! A test-side ARCOS robot (an AmigoBot as AMRISim emulates it), on `127.0.0.1:0`.
//!
//! Written apart from `rumbo_gateway::arcos` — its own framing, checksum and argument
//! parsing — so that a codec bug shows up as a violation here instead of agreeing with
//! itself. It checks every received packet (header, length, checksum, argument shape)
//! and records violations; answers the SYNC handshake (optionally starting "still open",
//! streaming SIPs until it gets CLOSE); after OPEN streams a SIP every 100 ms with a pose
//! integrated from the commanded wheel speeds (X/Y as wrapping signed 16-bit values, as
//! AMRISim sends them); honours ENABLE, VEL2, VEL, RVEL, STOP, ESTOP, PULSE and CLOSE; and
//! runs the firmware watchdog (no command for 2 s halts motion). One client at a time,
//! like MobileSim; a test can drop the current connection or refuse new ones.

use std::f64::consts::PI;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tokio::time::{Instant, MissedTickBehavior, interval};

/// rad per TH unit.
const ANGLE_CONV: f64 = 0.001534;

/// How the emulated robot behaves.
#[derive(Debug, Clone)]
pub struct EmulatorOptions {
    /// The robot's name in SYNC2's reply.
    pub name: String,
    /// Its class in SYNC2's reply, e.g. `Pioneer`.
    pub class: String,
    /// Its subclass in SYNC2's reply, e.g. `amigo`.
    pub subclass: String,
    /// The first connection finds the robot still open from an earlier client: it streams
    /// SIPs and treats ids 0/1/2 as PULSE/OPEN/CLOSE until it receives CLOSE.
    pub still_open: bool,
    /// Answer SYNC packets at all (false: a mute robot, for timeout tests).
    pub answer_sync: bool,
    /// Stream SIPs after OPEN (false: a robot that falls silent).
    pub send_sips: bool,
    /// Firmware watchdog: motion halts when no command arrives for this long.
    pub watchdog: Duration,
    /// Time between two SIPs.
    pub sip_period: Duration,
    /// mm per position unit in SIPs (1.0 like `amigo-sh`, 0.5083 like `amigo`).
    pub dist_conv_mm: f64,
    /// mm/s per velocity unit in SIPs.
    pub vel_conv_mm_s: f64,
    /// mm/s per VEL2 unit.
    pub vel2_divisor_mm_s: f64,
    /// Half the distance between the wheels, mm.
    pub half_track_mm: f64,
    /// Odometry (mm) at which every connection starts (0, 0 like the real robot; set it
    /// near ±32767 units to exercise the X/Y wrap).
    pub start_odometry_mm: (f64, f64),
    /// Optional trailing SIP fields to append (newer firmware).
    pub sip_trailer: Vec<u8>,
    /// Sonar readings `(number, range units)`: each SIP carries every other one in turn,
    /// as the firmware sends only the sonars that fired since the last SIP.
    pub sonars: Vec<(u8, u16)>,
}

impl Default for EmulatorOptions {
    fn default() -> Self {
        Self {
            name: "AMRISim".into(),
            class: "Pioneer".into(),
            subclass: "amigo-sh".into(),
            still_open: false,
            answer_sync: true,
            send_sips: true,
            watchdog: Duration::from_secs(2),
            sip_period: Duration::from_millis(100),
            dist_conv_mm: 1.0,
            vel_conv_mm_s: 1.0,
            vel2_divisor_mm_s: 20.0,
            half_track_mm: 1.0 / 0.011,
            start_odometry_mm: (0.0, 0.0),
            sip_trailer: Vec::new(),
            sonars: Vec::new(),
        }
    }
}

/// One packet the emulator received.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceivedCommand {
    /// When it arrived.
    pub at: Instant,
    /// Which connection (1, 2, …).
    pub connection: u32,
    /// The command id.
    pub id: u8,
    /// Its integer argument, sign applied.
    pub int_arg: Option<i32>,
    /// Its string argument.
    pub str_arg: Option<Vec<u8>>,
    /// Whether it arrived during the SYNC handshake.
    pub during_sync: bool,
}

/// The current motion request.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    /// Wheel speeds, mm/s.
    Wheels(f64, f64),
    /// v mm/s, ω °/s.
    Twist(f64, f64),
}

#[derive(Debug)]
struct Shared {
    options: EmulatorOptions,
    violations: Vec<String>,
    commands: Vec<ReceivedCommand>,
    connections: u32,
    refuse: bool,
    motors_enabled: bool,
    motion: Motion,
    /// The last VEL2 as received, in units.
    last_vel2: Option<(i8, i8)>,
    /// Motion halted by the watchdog (until the next motion command).
    halted: bool,
    watchdog_trips: u32,
    /// Odometry, mm and rad: restarts at `start_odometry_mm` and heading 0 on every
    /// connection, as the firmware's does.
    pose: (f64, f64, f64),
    /// Where the robot really is (mm, rad, in the emulator's world), across connections.
    world: (f64, f64, f64),
    sips_sent: u64,
    open: bool,
}

impl Shared {
    /// The wheel speeds in effect (mm/s): the request unless halted or motors off.
    fn applied_wheels(&self) -> (f64, f64) {
        if !self.motors_enabled || self.halted {
            return (0.0, 0.0);
        }
        self.commanded_wheels()
    }

    fn commanded_wheels(&self) -> (f64, f64) {
        match self.motion {
            Motion::Wheels(l, r) => (l, r),
            Motion::Twist(v, w) => {
                let d = w.to_radians() * self.options.half_track_mm;
                (v - d, v + d)
            }
        }
    }
}

/// A running emulated robot.
pub struct ArcosEmulator {
    addr: SocketAddr,
    shared: Arc<Mutex<Shared>>,
    drop_tx: watch::Sender<u64>,
    task: JoinHandle<()>,
}

impl ArcosEmulator {
    /// Starts listening on `127.0.0.1:0`.
    pub async fn start(options: EmulatorOptions) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind emulator");
        let addr = listener.local_addr().expect("local addr");
        let shared = Arc::new(Mutex::new(Shared {
            options,
            violations: Vec::new(),
            commands: Vec::new(),
            connections: 0,
            refuse: false,
            motors_enabled: false,
            motion: Motion::Wheels(0.0, 0.0),
            last_vel2: None,
            halted: false,
            watchdog_trips: 0,
            pose: (0.0, 0.0, 0.0),
            world: (0.0, 0.0, 0.0),
            sips_sent: 0,
            open: false,
        }));
        let (drop_tx, _) = watch::channel(0u64);
        let task = {
            let shared = shared.clone();
            let drop_tx = drop_tx.clone();
            tokio::spawn(async move {
                loop {
                    let Ok((stream, _)) = listener.accept().await else {
                        continue;
                    };
                    if shared.lock().unwrap().refuse {
                        drop(stream);
                        continue;
                    }
                    let _ = stream.set_nodelay(true);
                    serve(stream, shared.clone(), drop_tx.subscribe()).await;
                }
            })
        };
        Self {
            addr,
            shared,
            drop_tx,
            task,
        }
    }

    /// `127.0.0.1:port`.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Framing, checksum and argument violations seen so far (should stay empty).
    pub fn violations(&self) -> Vec<String> {
        self.shared.lock().unwrap().violations.clone()
    }

    /// Every packet received, in order.
    pub fn commands(&self) -> Vec<ReceivedCommand> {
        self.shared.lock().unwrap().commands.clone()
    }

    /// The ids received on `connection`, in order.
    pub fn command_ids(&self, connection: u32) -> Vec<u8> {
        self.commands()
            .iter()
            .filter(|c| c.connection == connection)
            .map(|c| c.id)
            .collect()
    }

    /// The last commanded wheel speeds (mm/s), as the robot understood them.
    pub fn commanded_wheel_speeds_mm_s(&self) -> (f64, f64) {
        self.shared.lock().unwrap().commanded_wheels()
    }

    /// The wheel speeds in effect (mm/s): zero while motors are off or the watchdog halted.
    pub fn applied_wheel_speeds_mm_s(&self) -> (f64, f64) {
        self.shared.lock().unwrap().applied_wheels()
    }

    /// The last VEL2 as decoded by the robot, in Vel2Divisor units.
    pub fn last_vel2(&self) -> Option<(i8, i8)> {
        self.shared.lock().unwrap().last_vel2
    }

    /// Whether the motors are enabled (ENABLE 1 received since the last disable).
    pub fn motors_enabled(&self) -> bool {
        self.shared.lock().unwrap().motors_enabled
    }

    /// How many times the watchdog halted motion.
    pub fn watchdog_trips(&self) -> u32 {
        self.shared.lock().unwrap().watchdog_trips
    }

    /// Connections accepted (and served) so far.
    pub fn connections(&self) -> u32 {
        self.shared.lock().unwrap().connections
    }

    /// Whether a client has OPENed the current connection.
    pub fn is_open(&self) -> bool {
        self.shared.lock().unwrap().open
    }

    /// Odometry (mm, mm, rad) of the current connection.
    pub fn pose(&self) -> (f64, f64, f64) {
        self.shared.lock().unwrap().pose
    }

    /// Where the robot really is (mm, mm, rad): its motion over every connection, from
    /// (0, 0, 0) when the emulator started.
    pub fn world_pose(&self) -> (f64, f64, f64) {
        self.shared.lock().unwrap().world
    }

    /// SIPs sent so far, on all connections.
    pub fn sips_sent(&self) -> u64 {
        self.shared.lock().unwrap().sips_sent
    }

    /// Drops the current connection (as a cable pull or a simulator restart would).
    pub fn drop_connection(&self) {
        self.drop_tx.send_modify(|g| *g += 1);
    }

    /// Refuse (accept and close at once) new connections, or accept them again.
    pub fn set_refuse(&self, refuse: bool) {
        self.shared.lock().unwrap().refuse = refuse;
    }

    /// Changes the behaviour for the following connections (and, for timing fields, the
    /// current one).
    pub fn update_options(&self, f: impl FnOnce(&mut EmulatorOptions)) {
        f(&mut self.shared.lock().unwrap().options);
    }
}

impl Drop for ArcosEmulator {
    fn drop(&mut self) {
        self.task.abort();
        self.drop_connection();
    }
}

/// The emulator's own checksum: big-endian words summed modulo 2¹⁶, last odd byte XORed.
fn emu_checksum(payload: &[u8]) -> u16 {
    let mut sum: u32 = 0;
    let mut i = 0;
    while i + 1 < payload.len() {
        sum = (sum + (u32::from(payload[i]) << 8) + u32::from(payload[i + 1])) & 0xFFFF;
        i += 2;
    }
    let mut ck = sum as u16;
    if i < payload.len() {
        ck ^= u16::from(payload[i]);
    }
    ck
}

/// Frames `id` and `data` for sending.
fn emu_frame(id: u8, data: &[u8]) -> Vec<u8> {
    let mut payload = vec![id];
    payload.extend_from_slice(data);
    let ck = emu_checksum(&payload);
    let mut out = vec![0xFA, 0xFB, (payload.len() + 2) as u8];
    out.extend_from_slice(&payload);
    out.push((ck >> 8) as u8);
    out.push((ck & 0xFF) as u8);
    out
}

/// Takes complete packets off the front of `buf`, strictly: anything that is not a
/// well-formed packet is a violation (and skipped byte by byte).
fn take_packets(buf: &mut Vec<u8>, violations: &mut Vec<String>) -> Vec<(u8, Vec<u8>)> {
    let mut out = Vec::new();
    loop {
        if buf.is_empty() {
            return out;
        }
        if buf[0] != 0xFA || (buf.len() >= 2 && buf[1] != 0xFB) {
            violations.push(format!("garbage byte {:#04x} outside a packet", buf[0]));
            buf.remove(0);
            continue;
        }
        if buf.len() < 3 {
            return out;
        }
        let n = buf[2] as usize;
        if !(3..=200).contains(&n) {
            violations.push(format!("bad length byte {n}"));
            buf.remove(0);
            continue;
        }
        if buf.len() < 3 + n {
            return out;
        }
        let payload = buf[3..1 + n].to_vec();
        let sent = (u16::from(buf[1 + n]) << 8) | u16::from(buf[2 + n]);
        let computed = emu_checksum(&payload);
        if sent != computed {
            violations.push(format!(
                "bad checksum {sent:#06x} (computed {computed:#06x}) on {:02X?}",
                &buf[..3 + n]
            ));
            buf.remove(0);
            continue;
        }
        buf.drain(..3 + n);
        out.push((payload[0], payload[1..].to_vec()));
    }
}

/// Parses an argument strictly: none, an integer (type byte and exactly two bytes) or a
/// string (type byte, length byte matching the packet).
fn parse_arg(id: u8, data: &[u8], violations: &mut Vec<String>) -> (Option<i32>, Option<Vec<u8>>) {
    match data {
        [] => (None, None),
        [0x3B, lo, hi] => (Some(i32::from(*lo) | (i32::from(*hi) << 8)), None),
        [0x1B, lo, hi] => (Some(-(i32::from(*lo) | (i32::from(*hi) << 8))), None),
        [0x2B, len, rest @ ..] if rest.len() == *len as usize => (None, Some(rest.to_vec())),
        _ => {
            violations.push(format!("command {id}: malformed argument {data:02X?}"));
            (None, None)
        }
    }
}

/// Commands that must carry an integer argument.
fn needs_int(id: u8) -> bool {
    matches!(id, 4 | 5 | 6 | 10 | 11 | 21 | 23 | 32)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Expecting SYNC n.
    Sync(u8),
    /// Synced, waiting for OPEN.
    Ready,
    /// Streaming SIPs.
    Open,
}

async fn serve(
    mut stream: TcpStream,
    shared: Arc<Mutex<Shared>>,
    mut drop_rx: watch::Receiver<u64>,
) {
    drop_rx.borrow_and_update();
    let (connection, mut phase, period) = {
        let mut s = shared.lock().unwrap();
        s.connections += 1;
        let start = s.options.start_odometry_mm;
        s.pose = (start.0, start.1, 0.0);
        s.motors_enabled = false;
        s.motion = Motion::Wheels(0.0, 0.0);
        s.halted = false;
        let phase = if s.options.still_open && s.connections == 1 {
            Phase::Open
        } else {
            Phase::Sync(0)
        };
        s.open = phase == Phase::Open;
        (s.connections, phase, s.options.sip_period)
    };
    let mut ticker = interval(period);
    ticker.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut last_tick = Instant::now();
    let mut last_command = Instant::now();
    let mut buf = Vec::new();
    let mut chunk = [0u8; 512];
    loop {
        tokio::select! {
            _ = drop_rx.changed() => break,
            read = stream.read(&mut chunk) => {
                let n = match read { Ok(0) | Err(_) => break, Ok(n) => n };
                buf.extend_from_slice(&chunk[..n]);
                let mut replies = Vec::new();
                {
                    let mut guard = shared.lock().unwrap();
                    let s = &mut *guard;
                    let packets = take_packets(&mut buf, &mut s.violations);
                    for (id, data) in packets {
                        let (int_arg, str_arg) = parse_arg(id, &data, &mut s.violations);
                        let during_sync = !matches!(phase, Phase::Open);
                        s.commands.push(ReceivedCommand { at: Instant::now(), connection, id, int_arg, str_arg, during_sync });
                        match phase {
                            Phase::Sync(_) | Phase::Ready if id <= 2 => {
                                let expected = match phase { Phase::Sync(e) => e, _ => 0 };
                                if !data.is_empty() {
                                    s.violations.push(format!("SYNC{id} with arguments"));
                                }
                                if id == expected && s.options.answer_sync {
                                    if id == 2 {
                                        let mut d = Vec::new();
                                        for part in [&s.options.name, &s.options.class, &s.options.subclass] {
                                            d.extend_from_slice(part.as_bytes());
                                            d.push(0);
                                        }
                                        replies.push(emu_frame(2, &d));
                                        phase = Phase::Ready;
                                    } else {
                                        replies.push(emu_frame(id, &[]));
                                        phase = Phase::Sync(id + 1);
                                    }
                                } else if phase == Phase::Ready && id == 1 {
                                    phase = Phase::Open;
                                    s.open = true;
                                    last_command = Instant::now();
                                    last_tick = Instant::now();
                                } else {
                                    // out of sequence: ARCOS restarts at SYNC0
                                    phase = Phase::Sync(0);
                                }
                            }
                            Phase::Sync(_) | Phase::Ready => {}
                            Phase::Open => {
                                if needs_int(id) && int_arg.is_none() {
                                    s.violations.push(format!("command {id} without an integer argument"));
                                }
                                last_command = Instant::now();
                                let arg = f64::from(int_arg.unwrap_or(0));
                                match id {
                                    0 => {} // PULSE
                                    2 => {
                                        // CLOSE: stop, stop SIPs, back to the handshake
                                        s.motion = Motion::Wheels(0.0, 0.0);
                                        s.motors_enabled = false;
                                        s.open = false;
                                        phase = Phase::Sync(0);
                                    }
                                    4 => s.motors_enabled = int_arg.unwrap_or(0) != 0,
                                    11 => {
                                        let w = match s.motion { Motion::Twist(_, w) => w, Motion::Wheels(..) => 0.0 };
                                        s.motion = Motion::Twist(arg, w);
                                        s.halted = false;
                                    }
                                    21 => {
                                        let v = match s.motion { Motion::Twist(v, _) => v, Motion::Wheels(..) => 0.0 };
                                        s.motion = Motion::Twist(v, arg);
                                        s.halted = false;
                                    }
                                    32 => {
                                        // sign applied, then high byte left, low byte right
                                        let bits = int_arg.unwrap_or(0) as u16;
                                        let left = (bits >> 8) as u8 as i8;
                                        let right = (bits & 0xFF) as u8 as i8;
                                        s.last_vel2 = Some((left, right));
                                        let div = s.options.vel2_divisor_mm_s;
                                        s.motion = Motion::Wheels(f64::from(left) * div, f64::from(right) * div);
                                        s.halted = false;
                                    }
                                    29 | 55 => s.motion = Motion::Wheels(0.0, 0.0),
                                    _ => {}
                                }
                            }
                        }
                    }
                }
                for r in replies {
                    if stream.write_all(&r).await.is_err() {
                        return;
                    }
                }
            }
            _ = ticker.tick(), if phase == Phase::Open => {
                let sip = {
                    let mut s = shared.lock().unwrap();
                    let now = Instant::now();
                    let dt = (now - last_tick).as_secs_f64();
                    last_tick = now;
                    if !s.halted && now - last_command > s.options.watchdog {
                        s.halted = true;
                        s.watchdog_trips += 1;
                    }
                    let (l, r) = s.applied_wheels();
                    let v = (l + r) / 2.0;
                    let w = (r - l) / (2.0 * s.options.half_track_mm);
                    let (x, y, th) = s.pose;
                    let th = th + w * dt;
                    s.pose = (x + v * th.cos() * dt, y + v * th.sin() * dt, th);
                    let (x, y, th) = s.world;
                    let th = th + w * dt;
                    s.world = (x + v * th.cos() * dt, y + v * th.sin() * dt, th);
                    if !s.options.send_sips {
                        None
                    } else {
                        s.sips_sent += 1;
                        Some(encode_sip(&s, l, r))
                    }
                };
                if let Some(sip) = sip
                    && stream.write_all(&sip).await.is_err()
                {
                    return;
                }
            }
        }
    }
    let mut s = shared.lock().unwrap();
    s.open = false;
}

/// A SIP of the current state: X/Y as wrapping signed 16-bit counts, TH in (−π, π].
fn encode_sip(s: &Shared, l: f64, r: f64) -> Vec<u8> {
    let o = &s.options;
    let wrap16 = |mm: f64| ((mm / o.dist_conv_mm).round() as i64).rem_euclid(65_536) as u16;
    let mut th = s.pose.2.rem_euclid(2.0 * PI);
    if th > PI {
        th -= 2.0 * PI;
    }
    let mut d = Vec::new();
    d.extend(wrap16(s.pose.0).to_le_bytes());
    d.extend(wrap16(s.pose.1).to_le_bytes());
    d.extend(((th / ANGLE_CONV).round() as i16).to_le_bytes());
    d.extend(((l / o.vel_conv_mm_s).round() as i16).to_le_bytes());
    d.extend(((r / o.vel_conv_mm_s).round() as i16).to_le_bytes());
    d.push(130); // 13.0 V
    d.extend(0u16.to_le_bytes()); // stall and bumpers
    d.extend(0i16.to_le_bytes()); // control
    d.extend(u16::from(s.motors_enabled).to_le_bytes()); // flags
    d.push(0); // compass
    // Half the sonars in each SIP, alternately.
    let half = s.sips_sent % 2;
    let fired: Vec<&(u8, u16)> = o
        .sonars
        .iter()
        .enumerate()
        .filter(|(k, _)| *k as u64 % 2 == half)
        .map(|(_, r)| r)
        .collect();
    d.push(fired.len() as u8);
    for &&(number, range) in &fired {
        d.push(number);
        d.extend(range.to_le_bytes());
    }
    d.extend_from_slice(&o.sip_trailer);
    let moving = l != 0.0 || r != 0.0;
    emu_frame(if moving { 0x33 } else { 0x32 }, &d)
}
