//! An async ARCOS client (ARIA's `ArRobot.cpp` connection handler) and a reconnecting
//! supervisor.
//!
//! Handshake SYNC0-SYNC2 (restart on an out-of-sequence reply; CLOSE and retry when SIPs
//! arrive, the robot still open), then OPEN, ENABLE 1 and a command or PULSE at least every
//! [`ArcosConfig::pulse_interval`]; closing sends STOP and CLOSE. Nothing waits on the network
//! without a deadline (no SIP for [`ArcosConfig::sip_timeout`] ends the link). The sequence in
//! full: docs/gateway.md, "The connection".

use std::sync::Arc;
use std::time::Duration;

use bytes::BytesMut;
use rumbo_math::Pose2;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt, ReadHalf, WriteHalf};
use tokio::net::{TcpStream, ToSocketAddrs};
use tokio::sync::{mpsc, oneshot, watch};
use tokio::task::JoinHandle;
use tokio::time::{Instant, sleep, sleep_until, timeout, timeout_at};

use super::codec::{Command, Packet, PacketDecoder};
use super::sip::{ArcosUnits, PositionWrap, Sip, SipState, Unwrapper, compose};

/// A step of the SYNC handshake.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncStep {
    /// SYNC0: the first request.
    Sync0 = 0,
    /// SYNC1: the second request.
    Sync1 = 1,
    /// SYNC2: the third request, answered with the robot's identity.
    Sync2 = 2,
}

/// Errors of the ARCOS link.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ArcosError {
    /// Reading or writing the socket failed.
    #[error("i/o error: {0}")]
    Io(Arc<std::io::Error>),
    #[error("timed out {what} after {after:?}")]
    /// No answer in time.
    Timeout {
        /// What was awaited.
        what: &'static str,
        /// How long it was awaited.
        after: Duration,
    },
    /// The handshake failed at `step`; `got` is the id of the packet received instead of
    /// the echo (`None`: no reply in time).
    #[error("handshake failed at {step:?}: got {got:?}")]
    Handshake {
        /// The step that failed.
        step: SyncStep,
        /// The id of the packet received instead of the echo.
        got: Option<u8>,
    },
    /// The robot sent something the protocol does not allow.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// The link has ended (closed by either side).
    #[error("link closed: {0}")]
    Closed(String),
    /// A command argument that cannot be sent (NaN, infinite).
    #[error("invalid command: {0}")]
    InvalidCommand(String),
    /// No link to the robot right now (supervisor between connections).
    #[error("robot unavailable: {0}")]
    Unavailable(String),
}

impl From<std::io::Error> for ArcosError {
    fn from(e: std::io::Error) -> Self {
        ArcosError::Io(Arc::new(e))
    }
}

/// Who the robot says it is (SYNC2's reply).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RobotIdentity {
    /// The robot's name.
    pub name: String,
    /// Its class, e.g. `Pioneer`.
    pub class: String,
    /// Its subclass, e.g. `AmigoBot`.
    pub subclass: String,
}

impl RobotIdentity {
    /// Parses SYNC2's reply data: up to three NUL-terminated strings (missing ones empty,
    /// invalid UTF-8 replaced).
    pub fn parse(data: &[u8]) -> Self {
        let mut parts = data
            .split(|b| *b == 0)
            .map(|s| String::from_utf8_lossy(s).into_owned());
        Self {
            name: parts.next().unwrap_or_default(),
            class: parts.next().unwrap_or_default(),
            subclass: parts.next().unwrap_or_default(),
        }
    }
}

/// Settings of one ARCOS link.
#[derive(Debug, Clone, PartialEq)]
pub struct ArcosConfig {
    /// The robot's conversion factors.
    pub units: ArcosUnits,
    /// The modulus of the X/Y counters.
    pub position_wrap: PositionWrap,
    /// TCP connect deadline.
    pub connect_timeout: Duration,
    /// Deadline of each SYNC echo.
    pub sync_timeout: Duration,
    /// How many times the handshake restarts at SYNC0 before giving up.
    pub handshake_attempts: u32,
    /// After CLOSE to a robot that was still open, how long to discard what it still
    /// sends before restarting the handshake.
    pub close_settle: Duration,
    /// No SIP for this long (the first after OPEN included) ends the link.
    pub sip_timeout: Duration,
    /// Deadline of each write, and of queueing a command to the link task.
    pub write_timeout: Duration,
    /// The longest gap between two packets sent; a PULSE fills it. Keep it well within
    /// the firmware watchdog (2 s by default).
    pub pulse_interval: Duration,
    /// Send ENABLE 1 after OPEN.
    pub enable_motors: bool,
}

impl Default for ArcosConfig {
    fn default() -> Self {
        Self {
            units: ArcosUnits::default(),
            position_wrap: PositionWrap::default(),
            connect_timeout: Duration::from_secs(3),
            sync_timeout: Duration::from_secs(1),
            handshake_attempts: 5,
            close_settle: Duration::from_millis(300),
            sip_timeout: Duration::from_secs(1),
            write_timeout: Duration::from_secs(1),
            pulse_interval: Duration::from_millis(500),
            enable_motors: true,
        }
    }
}

/// One wheel speed in VEL2 units: `speed / Vel2Divisor`, rounded half away from zero and
/// saturated to the signed byte range. A non-finite speed is an error.
pub fn vel2_units(speed_m_s: f64, divisor_mm_s: f64) -> Result<i8, ArcosError> {
    if !speed_m_s.is_finite() {
        return Err(ArcosError::InvalidCommand(format!(
            "wheel speed {speed_m_s} is not finite"
        )));
    }
    let units = (speed_m_s * 1000.0 / divisor_mm_s).round();
    Ok(units.clamp(f64::from(i8::MIN), f64::from(i8::MAX)) as i8)
}

/// A value rounded and saturated to `i16` (VEL in mm/s, RVEL in °/s).
fn i16_units(value: f64, what: &str) -> Result<i16, ArcosError> {
    if !value.is_finite() {
        return Err(ArcosError::InvalidCommand(format!(
            "{what} {value} is not finite"
        )));
    }
    Ok(value
        .round()
        .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16)
}

/// The framed byte stream of one link, with deadlines on every operation.
struct Link<S> {
    reader: ReadHalf<S>,
    writer: WriteHalf<S>,
    buf: BytesMut,
    decoder: PacketDecoder,
    write_timeout: Duration,
    last_sent: Instant,
    framing_errors: u64,
}

impl<S: AsyncRead + AsyncWrite> Link<S> {
    fn new(stream: S, write_timeout: Duration) -> Self {
        let (reader, writer) = tokio::io::split(stream);
        Self {
            reader,
            writer,
            buf: BytesMut::with_capacity(1024),
            decoder: PacketDecoder::new(),
            write_timeout,
            last_sent: Instant::now(),
            framing_errors: 0,
        }
    }

    async fn send(&mut self, command: &Command) -> Result<(), ArcosError> {
        let bytes = command
            .to_bytes()
            .map_err(|e| ArcosError::InvalidCommand(e.to_string()))?;
        let write = async {
            self.writer.write_all(&bytes).await?;
            self.writer.flush().await
        };
        timeout(self.write_timeout, write)
            .await
            .map_err(|_| ArcosError::Timeout {
                what: "writing to the robot",
                after: self.write_timeout,
            })??;
        self.last_sent = Instant::now();
        tracing::trace!(id = command.id, "arcos sent");
        Ok(())
    }

    /// The next complete packet already buffered; framing errors are logged and skipped
    /// (the decoder resynchronises).
    fn next_buffered(&mut self) -> Option<Packet> {
        loop {
            match self.decoder.decode(&mut self.buf) {
                Ok(p) => return p,
                Err(e) => {
                    self.framing_errors += 1;
                    tracing::debug!(error = %e, "arcos framing error");
                }
            }
        }
    }

    /// Reads more bytes (cancel-safe). End of stream is an error.
    async fn fill(&mut self) -> Result<(), ArcosError> {
        let n = self.reader.read_buf(&mut self.buf).await?;
        if n == 0 {
            return Err(ArcosError::Closed("the robot closed the connection".into()));
        }
        Ok(())
    }

    /// The next packet, waiting at most `wait`.
    async fn recv(&mut self, wait: Duration, what: &'static str) -> Result<Packet, ArcosError> {
        let deadline = Instant::now() + wait;
        loop {
            if let Some(p) = self.next_buffered() {
                return Ok(p);
            }
            timeout_at(deadline, self.fill())
                .await
                .map_err(|_| ArcosError::Timeout { what, after: wait })??;
        }
    }

    /// Discards everything received for `wait`.
    async fn drain(&mut self, wait: Duration) -> Result<(), ArcosError> {
        let deadline = Instant::now() + wait;
        loop {
            while self.next_buffered().is_some() {}
            match timeout_at(deadline, self.fill()).await {
                Err(_) => return Ok(()),
                Ok(r) => r?,
            }
        }
    }
}

/// The SYNC0-SYNC2 handshake; returns the robot's identity.
async fn handshake<S: AsyncRead + AsyncWrite>(
    link: &mut Link<S>,
    config: &ArcosConfig,
) -> Result<RobotIdentity, ArcosError> {
    let mut failure = ArcosError::Handshake {
        step: SyncStep::Sync0,
        got: None,
    };
    'attempt: for attempt in 0..config.handshake_attempts.max(1) {
        for step in [SyncStep::Sync0, SyncStep::Sync1, SyncStep::Sync2] {
            link.send(&Command::sync(step as u8)).await?;
            let reply = match link
                .recv(config.sync_timeout, "waiting for a SYNC echo")
                .await
            {
                Ok(p) => p,
                Err(ArcosError::Timeout { .. }) => {
                    tracing::debug!(?step, attempt, "arcos sync timed out, restarting");
                    failure = ArcosError::Handshake { step, got: None };
                    continue 'attempt;
                }
                Err(e) => return Err(e),
            };
            if Sip::is_sip(&reply) {
                tracing::info!(?step, attempt, "arcos robot still open, sending close");
                failure = ArcosError::Handshake {
                    step,
                    got: Some(reply.id()),
                };
                link.send(&Command::close()).await?;
                link.drain(config.close_settle).await?;
                continue 'attempt;
            }
            if reply.id() != step as u8 {
                tracing::debug!(
                    ?step,
                    got = reply.id(),
                    attempt,
                    "arcos sync out of sequence"
                );
                failure = ArcosError::Handshake {
                    step,
                    got: Some(reply.id()),
                };
                link.drain(config.close_settle).await?;
                continue 'attempt;
            }
            if step == SyncStep::Sync2 {
                return Ok(RobotIdentity::parse(reply.data()));
            }
        }
    }
    Err(failure)
}

/// What the link task is asked to do.
#[derive(Debug)]
enum Request {
    Send(Command),
}

/// A cheap, cloneable handle that sends commands over a live link. Every method fails
/// with [`ArcosError::Closed`] once the link has ended.
#[derive(Debug, Clone)]
pub struct ArcosCommander {
    tx: mpsc::Sender<Request>,
    units: ArcosUnits,
    queue_timeout: Duration,
}

impl ArcosCommander {
    /// Queues one raw command for the link task (which writes it with a deadline).
    pub async fn send(&self, command: Command) -> Result<(), ArcosError> {
        match timeout(self.queue_timeout, self.tx.send(Request::Send(command))).await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(_)) => Err(ArcosError::Closed("the link has ended".into())),
            Err(_) => Err(ArcosError::Timeout {
                what: "queueing a command",
                after: self.queue_timeout,
            }),
        }
    }

    /// Wheel speeds in m/s (VEL2): each is divided by the robot's Vel2Divisor (20 mm/s on
    /// the AmigoBot), rounded and saturated to −128..=127 units (so ±2.54 m/s at most,
    /// resolution 0.02 m/s).
    pub async fn set_wheel_speeds(&self, left_m_s: f64, right_m_s: f64) -> Result<(), ArcosError> {
        let div = self.units.vel2_divisor_mm_s;
        let left = vel2_units(left_m_s, div)?;
        let right = vel2_units(right_m_s, div)?;
        self.send(Command::vel2(left, right)).await
    }

    /// Body twist: VEL (`v` m/s → mm/s) then RVEL (`omega` rad/s → °/s, counter-clockwise
    /// positive), each rounded and saturated to `i16`. RVEL's resolution is 1 °/s.
    pub async fn set_twist(&self, v_m_s: f64, omega_rad_s: f64) -> Result<(), ArcosError> {
        let v = i16_units(v_m_s * 1000.0, "speed")?;
        let w = i16_units(omega_rad_s.to_degrees(), "turn rate")?;
        self.send(Command::vel(v)).await?;
        self.send(Command::rvel(w)).await
    }

    /// STOP: the robot stops (motors stay enabled).
    pub async fn stop(&self) -> Result<(), ArcosError> {
        self.send(Command::stop()).await
    }

    /// ESTOP: stop with maximum deceleration.
    pub async fn estop(&self) -> Result<(), ArcosError> {
        self.send(Command::estop()).await
    }

    /// ENABLE 1 or 0.
    pub async fn enable_motors(&self, on: bool) -> Result<(), ArcosError> {
        self.send(Command::enable(on)).await
    }
}

/// A live ARCOS connection. Dropping it closes the link (STOP, CLOSE) in the background;
/// [`close`](ArcosRobot::close) does so and waits.
pub struct ArcosRobot {
    identity: RobotIdentity,
    commander: ArcosCommander,
    states: watch::Receiver<Option<SipState>>,
    end: watch::Receiver<Option<ArcosError>>,
    shutdown: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<()>>,
    close_timeout: Duration,
}

impl std::fmt::Debug for ArcosRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArcosRobot")
            .field("identity", &self.identity)
            .finish_non_exhaustive()
    }
}

impl ArcosRobot {
    /// Connects over TCP (with [`ArcosConfig::connect_timeout`]) and runs the handshake.
    pub async fn connect(
        addr: impl ToSocketAddrs,
        config: ArcosConfig,
    ) -> Result<Self, ArcosError> {
        let stream = timeout(config.connect_timeout, TcpStream::connect(addr))
            .await
            .map_err(|_| ArcosError::Timeout {
                what: "connecting to the robot",
                after: config.connect_timeout,
            })??;
        stream.set_nodelay(true)?;
        Self::from_stream(stream, config).await
    }

    /// Runs the handshake, OPEN and ENABLE over any byte stream, waits for the first SIP,
    /// and starts the link task.
    pub async fn from_stream<S>(stream: S, config: ArcosConfig) -> Result<Self, ArcosError>
    where
        S: AsyncRead + AsyncWrite + Send + 'static,
    {
        let mut link = Link::new(stream, config.write_timeout);
        let identity = handshake(&mut link, &config).await?;
        tracing::info!(name = %identity.name, class = %identity.class, subclass = %identity.subclass, "arcos handshake done");
        link.send(&Command::open()).await?;
        if config.enable_motors {
            link.send(&Command::enable(true)).await?;
        }
        let mut odometry = Odometry::new(&config);
        let deadline = Instant::now() + config.sip_timeout;
        let first = loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let p = link.recv(left, "waiting for the first SIP").await?;
            if Sip::is_sip(&p) {
                break odometry.convert(&p);
            }
        };
        let first = first.ok_or_else(|| ArcosError::Protocol("malformed first SIP".into()))?;

        let (states_tx, states) = watch::channel(Some(first));
        let (end_tx, end) = watch::channel(None);
        let (tx, rx) = mpsc::channel(64);
        let (shutdown_tx, shutdown_rx) = oneshot::channel();
        let task = tokio::spawn(run_link(
            link,
            config.clone(),
            odometry,
            rx,
            shutdown_rx,
            states_tx,
            end_tx,
        ));
        Ok(Self {
            identity,
            commander: ArcosCommander {
                tx,
                units: config.units,
                queue_timeout: config.write_timeout,
            },
            states,
            end,
            shutdown: Some(shutdown_tx),
            task: Some(task),
            close_timeout: config.write_timeout * 3,
        })
    }

    /// Who the robot said it is.
    pub fn identity(&self) -> &RobotIdentity {
        &self.identity
    }

    /// A cloneable command handle.
    pub fn commander(&self) -> ArcosCommander {
        self.commander.clone()
    }

    /// The latest state (one per SIP); `Some` from the start.
    pub fn states(&self) -> watch::Receiver<Option<SipState>> {
        self.states.clone()
    }

    /// See [`ArcosCommander::set_wheel_speeds`].
    pub async fn set_wheel_speeds(&self, left_m_s: f64, right_m_s: f64) -> Result<(), ArcosError> {
        self.commander.set_wheel_speeds(left_m_s, right_m_s).await
    }

    /// See [`ArcosCommander::set_twist`].
    pub async fn set_twist(&self, v_m_s: f64, omega_rad_s: f64) -> Result<(), ArcosError> {
        self.commander.set_twist(v_m_s, omega_rad_s).await
    }

    /// See [`ArcosCommander::stop`].
    pub async fn stop(&self) -> Result<(), ArcosError> {
        self.commander.stop().await
    }

    /// Whether the link is still up.
    pub fn is_open(&self) -> bool {
        self.end.borrow().is_none()
    }

    /// Waits until the link ends and returns why.
    pub async fn closed(&self) -> ArcosError {
        let mut end = self.end.clone();
        loop {
            if let Some(e) = end.borrow_and_update().clone() {
                return e;
            }
            if end.changed().await.is_err() {
                return end
                    .borrow()
                    .clone()
                    .unwrap_or_else(|| ArcosError::Closed("the link task ended".into()));
            }
        }
    }

    /// Sends STOP and CLOSE and waits (bounded) for the link task to finish.
    pub async fn close(mut self) -> Result<(), ArcosError> {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(task) = self.task.take() {
            timeout(self.close_timeout, task)
                .await
                .map_err(|_| ArcosError::Timeout {
                    what: "closing the link",
                    after: self.close_timeout,
                })?
                .map_err(|e| ArcosError::Protocol(format!("link task failed: {e}")))?;
        }
        Ok(())
    }
}

impl Drop for ArcosRobot {
    fn drop(&mut self) {
        // Dropping the sender wakes the task, which sends STOP and CLOSE and exits.
        self.shutdown.take();
    }
}

/// Per-connection odometry: unwrappers and the SIP counter.
struct Odometry {
    units: ArcosUnits,
    x: Unwrapper,
    y: Unwrapper,
    seq: u64,
}

impl Odometry {
    fn new(config: &ArcosConfig) -> Self {
        Self {
            units: config.units,
            x: Unwrapper::new(config.position_wrap),
            y: Unwrapper::new(config.position_wrap),
            seq: 0,
        }
    }

    fn convert(&mut self, packet: &Packet) -> Option<SipState> {
        match Sip::parse(packet) {
            Ok(sip) => {
                self.seq += 1;
                Some(SipState::from_sip(
                    sip,
                    &self.units,
                    &mut self.x,
                    &mut self.y,
                    self.seq,
                    std::time::Instant::now(),
                ))
            }
            Err(e) => {
                tracing::warn!(error = %e, "arcos malformed sip");
                None
            }
        }
    }
}

/// The link task: writes queued commands, PULSEs when idle, reads SIPs, and ends on the
/// first error, SIP timeout or shutdown (sending STOP and CLOSE on shutdown).
async fn run_link<S: AsyncRead + AsyncWrite>(
    mut link: Link<S>,
    config: ArcosConfig,
    mut odometry: Odometry,
    mut rx: mpsc::Receiver<Request>,
    mut shutdown: oneshot::Receiver<()>,
    states: watch::Sender<Option<SipState>>,
    end: watch::Sender<Option<ArcosError>>,
) {
    let mut last_sip = Instant::now();
    let reason = loop {
        let pulse_at = link.last_sent + config.pulse_interval;
        let sip_deadline = last_sip + config.sip_timeout;
        tokio::select! {
            biased;
            _ = &mut shutdown => {
                let _ = link.send(&Command::stop()).await;
                let _ = link.send(&Command::close()).await;
                break ArcosError::Closed("closed by the client".into());
            }
            read = link.fill() => {
                if let Err(e) = read {
                    break e;
                }
                while let Some(packet) = link.next_buffered() {
                    if Sip::is_sip(&packet) {
                        if let Some(state) = odometry.convert(&packet) {
                            last_sip = Instant::now();
                            states.send_replace(Some(state));
                        }
                    } else {
                        tracing::trace!(id = packet.id(), "arcos packet ignored");
                    }
                }
            }
            request = rx.recv() => match request {
                Some(Request::Send(command)) => {
                    if let Err(e) = link.send(&command).await {
                        break e;
                    }
                }
                None => {
                    let _ = link.send(&Command::close()).await;
                    break ArcosError::Closed("every handle dropped".into());
                }
            },
            _ = sleep_until(pulse_at) => {
                if let Err(e) = link.send(&Command::pulse()).await {
                    break e;
                }
            }
            _ = sleep_until(sip_deadline) => {
                break ArcosError::Timeout { what: "waiting for a SIP", after: config.sip_timeout };
            }
        }
    };
    tracing::info!(reason = %reason, framing_errors = link.framing_errors, "arcos link ended");
    let _ = link.writer.shutdown().await.ok();
    end.send_replace(Some(reason));
}

/// The state of a supervised link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkStatus {
    /// Connecting or running the handshake.
    Connecting,
    /// Connected; commands reach the robot.
    Connected {
        /// Who the robot said it is.
        identity: RobotIdentity,
    },
    /// No link; the supervisor retries after a backoff.
    Unavailable {
        /// Why the last attempt failed.
        reason: String,
    },
}

/// Exponential backoff between connection attempts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backoff {
    /// The first wait.
    pub initial: Duration,
    /// The longest wait.
    pub max: Duration,
    /// What each failure multiplies the wait by.
    pub factor: f64,
}

impl Default for Backoff {
    fn default() -> Self {
        Self {
            initial: Duration::from_millis(200),
            max: Duration::from_secs(5),
            factor: 2.0,
        }
    }
}

impl Backoff {
    /// The delay after `delay`.
    pub fn next(&self, delay: Duration) -> Duration {
        delay.mul_f64(self.factor.max(1.0)).min(self.max)
    }
}

/// Keeps an [`ArcosRobot`] connected: connects, and after every failure or lost link
/// reports [`LinkStatus::Unavailable`] and retries with exponential backoff (reset after a
/// successful connection). Each new connection sends ENABLE again (motors are off after a
/// reconnect).
///
/// Pose across reconnects: odometry restarts at (0, 0, 0) on each connection, so the
/// supervisor takes the last pose of the previous connection as the origin of the new
/// one and publishes `pose = origin ⊕ odometry` ([`compose`]). The pose is therefore
/// continuous if the robot did not move while the link was down (it should not: the
/// firmware watchdog stops it); `SipState::odometry` keeps the raw per-connection value.
pub struct ArcosSupervisor {
    status: watch::Receiver<LinkStatus>,
    states: watch::Receiver<Option<SipState>>,
    current: watch::Receiver<Option<ArcosCommander>>,
    shutdown: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<()>>,
}

impl ArcosSupervisor {
    /// Starts supervising the robot at `addr` (`host:port`).
    pub fn spawn(addr: String, config: ArcosConfig, backoff: Backoff) -> Self {
        let (status_tx, status) = watch::channel(LinkStatus::Connecting);
        let (states_tx, states) = watch::channel(None);
        let (current_tx, current) = watch::channel(None);
        let (shutdown_tx, shutdown_rx) = oneshot::channel();
        let task = tokio::spawn(supervise(
            addr,
            config,
            backoff,
            shutdown_rx,
            status_tx,
            states_tx,
            current_tx,
        ));
        Self {
            status,
            states,
            current,
            shutdown: Some(shutdown_tx),
            task: Some(task),
        }
    }

    /// The link status.
    pub fn status(&self) -> watch::Receiver<LinkStatus> {
        self.status.clone()
    }

    /// The latest state, with the pose continued across reconnects (stale while the link is
    /// down: check [`status`](Self::status)).
    pub fn states(&self) -> watch::Receiver<Option<SipState>> {
        self.states.clone()
    }

    /// The command handle of the current connection.
    pub fn commander(&self) -> Result<ArcosCommander, ArcosError> {
        self.current.borrow().clone().ok_or_else(|| {
            let reason = match &*self.status.borrow() {
                LinkStatus::Unavailable { reason } => reason.clone(),
                LinkStatus::Connecting => "connecting".into(),
                LinkStatus::Connected { .. } => "reconnecting".into(),
            };
            ArcosError::Unavailable(reason)
        })
    }

    /// Sets the wheel speeds (m/s) over the current connection (VEL2).
    pub async fn set_wheel_speeds(&self, left_m_s: f64, right_m_s: f64) -> Result<(), ArcosError> {
        self.commander()?
            .set_wheel_speeds(left_m_s, right_m_s)
            .await
    }

    /// Sets the forward speed (m/s) and turn rate (rad/s) over the current connection (VEL, RVEL).
    pub async fn set_twist(&self, v_m_s: f64, omega_rad_s: f64) -> Result<(), ArcosError> {
        self.commander()?.set_twist(v_m_s, omega_rad_s).await
    }

    /// Stops the robot over the current connection (STOP).
    pub async fn stop(&self) -> Result<(), ArcosError> {
        self.commander()?.stop().await
    }

    /// Closes the current link (STOP, CLOSE) and stops retrying; bounded.
    pub async fn shutdown(mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(task) = self.task.take() {
            let _ = timeout(Duration::from_secs(5), task).await;
        }
    }
}

impl Drop for ArcosSupervisor {
    fn drop(&mut self) {
        self.shutdown.take();
    }
}

async fn supervise(
    addr: String,
    config: ArcosConfig,
    backoff: Backoff,
    mut shutdown: oneshot::Receiver<()>,
    status: watch::Sender<LinkStatus>,
    states: watch::Sender<Option<SipState>>,
    current: watch::Sender<Option<ArcosCommander>>,
) {
    let mut origin = Pose2::default();
    let mut delay = backoff.initial;
    loop {
        status.send_replace(LinkStatus::Connecting);
        let attempt = tokio::select! {
            _ = &mut shutdown => break,
            r = ArcosRobot::connect(addr.as_str(), config.clone()) => r,
        };
        match attempt {
            Ok(robot) => {
                delay = backoff.initial;
                let mut robot_states = robot.states();
                let mut last_pose = origin;
                let publish = |state: Option<SipState>, last_pose: &mut Pose2| {
                    if let Some(mut s) = state {
                        s.pose = compose(&origin, &s.odometry);
                        *last_pose = s.pose;
                        states.send_replace(Some(s));
                    }
                };
                publish(robot_states.borrow_and_update().clone(), &mut last_pose);
                current.send_replace(Some(robot.commander()));
                status.send_replace(LinkStatus::Connected {
                    identity: robot.identity().clone(),
                });
                tracing::info!(addr = %addr, "arcos robot connected");
                let reason = loop {
                    tokio::select! {
                        _ = &mut shutdown => {
                            current.send_replace(None);
                            let _ = robot.close().await;
                            status.send_replace(LinkStatus::Unavailable { reason: "shut down".into() });
                            return;
                        }
                        changed = robot_states.changed() => {
                            if changed.is_err() {
                                break robot.closed().await;
                            }
                            publish(robot_states.borrow_and_update().clone(), &mut last_pose);
                        }
                        e = robot.closed() => break e,
                    }
                };
                origin = last_pose;
                current.send_replace(None);
                tracing::warn!(addr = %addr, reason = %reason, "arcos link lost");
                status.send_replace(LinkStatus::Unavailable {
                    reason: reason.to_string(),
                });
            }
            Err(e) => {
                tracing::warn!(addr = %addr, error = %e, retry_in = ?delay, "arcos connect failed");
                status.send_replace(LinkStatus::Unavailable {
                    reason: e.to_string(),
                });
            }
        }
        tokio::select! {
            _ = &mut shutdown => break,
            _ = sleep(delay) => {}
        }
        delay = backoff.next(delay);
    }
    current.send_replace(None);
    status.send_replace(LinkStatus::Unavailable {
        reason: "shut down".into(),
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vel2_units_round_and_saturate() {
        assert_eq!(vel2_units(0.2, 20.0).unwrap(), 10);
        assert_eq!(vel2_units(0.1, 20.0).unwrap(), 5);
        assert_eq!(vel2_units(-0.2, 20.0).unwrap(), -10);
        assert_eq!(vel2_units(0.029, 20.0).unwrap(), 1);
        assert_eq!(vel2_units(0.031, 20.0).unwrap(), 2);
        assert_eq!(vel2_units(10.0, 20.0).unwrap(), 127);
        assert_eq!(vel2_units(-10.0, 20.0).unwrap(), -128);
        assert!(vel2_units(f64::NAN, 20.0).is_err());
        assert!(vel2_units(f64::INFINITY, 20.0).is_err());
    }

    #[test]
    fn identity_parses_nul_terminated_strings() {
        let id = RobotIdentity::parse(b"AMRISim\0Pioneer\0amigo\0");
        assert_eq!(
            id,
            RobotIdentity {
                name: "AMRISim".into(),
                class: "Pioneer".into(),
                subclass: "amigo".into()
            }
        );
        assert_eq!(RobotIdentity::parse(b"x").name, "x");
        assert_eq!(RobotIdentity::parse(b"").class, "");
    }

    #[test]
    fn backoff_grows_to_its_cap() {
        let b = Backoff::default();
        let mut d = b.initial;
        for _ in 0..20 {
            d = b.next(d);
        }
        assert_eq!(d, b.max);
        assert_eq!(
            b.next(Duration::from_millis(200)),
            Duration::from_millis(400)
        );
    }

    /// A duplex peer that answers the handshake and one SIP, then goes silent: the client
    /// must end the link with a SIP timeout rather than hang.
    #[tokio::test]
    async fn sip_silence_ends_the_link() {
        let (client, mut server) = tokio::io::duplex(4096);
        let peer = tokio::spawn(async move {
            let mut buf = BytesMut::new();
            let mut dec = PacketDecoder::new();
            let mut opened = false;
            loop {
                let n = server.read_buf(&mut buf).await.unwrap_or(0);
                if n == 0 {
                    return;
                }
                while let Ok(Some(p)) = dec.decode(&mut buf) {
                    let reply = match p.id() {
                        0 | 1 if !opened => Some(Packet::new(p.id(), vec![]).unwrap()),
                        2 if !opened => {
                            opened = true;
                            Some(Packet::new(2, b"dup\0Pioneer\0amigo-sh\0".to_vec()).unwrap())
                        }
                        1 => Some(
                            Sip {
                                id: 0x32,
                                ..Default::default()
                            }
                            .to_packet()
                            .unwrap(),
                        ),
                        _ => None,
                    };
                    if let Some(r) = reply {
                        server.write_all(&r.to_bytes()).await.unwrap();
                    }
                }
            }
        });
        let config = ArcosConfig {
            sip_timeout: Duration::from_millis(300),
            ..Default::default()
        };
        let robot = ArcosRobot::from_stream(client, config).await.unwrap();
        assert_eq!(robot.identity().subclass, "amigo-sh");
        assert!(robot.states().borrow().is_some());
        let reason = timeout(Duration::from_secs(3), robot.closed())
            .await
            .unwrap();
        assert!(
            matches!(
                reason,
                ArcosError::Timeout {
                    what: "waiting for a SIP",
                    ..
                }
            ),
            "{reason}"
        );
        assert!(robot.set_wheel_speeds(0.1, 0.1).await.is_err());
        drop(robot);
        peer.abort();
    }

    /// A peer that never answers: the handshake gives up with a typed error in bounded time.
    #[tokio::test]
    async fn silent_peer_fails_the_handshake() {
        let (client, _server) = tokio::io::duplex(4096);
        let config = ArcosConfig {
            sync_timeout: Duration::from_millis(50),
            handshake_attempts: 3,
            ..Default::default()
        };
        let err = timeout(
            Duration::from_secs(2),
            ArcosRobot::from_stream(client, config),
        )
        .await
        .unwrap()
        .unwrap_err();
        assert!(
            matches!(
                err,
                ArcosError::Handshake {
                    step: SyncStep::Sync0,
                    got: None
                }
            ),
            "{err}"
        );
    }
}
