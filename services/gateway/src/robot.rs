//! One robot as the gateway serves it: its link supervisor (connect, reconnect with
//! backoff), its lease, its watchdog, and the broadcast of its states.
//!
//! Two tasks per robot. The supervisor opens links through the [`Backend`] and publishes
//! every state it reports; when a link drops it says UNAVAILABLE, fails what was pending,
//! and tries again (backoff 50 ms doubling to 1 s). The guard sleeps until the next lease
//! or watchdog deadline (woken early by every command) and stops the robot when one
//! lapses. Commands go from the Control handler straight to the link's channel, so a stop
//! is one channel send away from the backend.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use rumbo_kit::Shutdown;
use rumbo_robot::RobotParams;
use tokio::sync::{Notify, broadcast, mpsc, oneshot};
use tokio::time::Instant;

use crate::backend::{Backend, BackendError, LinkEvent, LinkRequest};
use crate::error::GatewayError;
use crate::lease::{Lease, LeaseSlot, new_token};
use crate::state::{
    BackendKind, ClockMode, Command, CommandMode, Health, Link, RobotState, Update,
};
use crate::watchdog::Watchdog;

/// First wait before reconnecting; doubles up to [`MAX_BACKOFF`].
pub const INITIAL_BACKOFF: Duration = Duration::from_millis(50);
/// Longest wait before reconnecting.
pub const MAX_BACKOFF: Duration = Duration::from_secs(1);
/// Longest wait for a backend to open a link.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(15);
/// Longest wait for a real-time command's reply, and the slack beyond the hold in
/// lock-step.
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(5);
/// States buffered per subscriber; a slower one skips ahead.
pub const BROADCAST_CAPACITY: usize = 1024;

/// What the configuration says about a robot.
#[derive(Debug, Clone)]
pub struct RobotSpec {
    /// The robot's id.
    pub id: String,
    /// Which kind of backend drives it.
    pub backend: BackendKind,
    /// Its physical parameters.
    pub params: RobotParams,
    /// How long without a command before the robot is stopped.
    pub watchdog: Duration,
    /// Hold of the zero-speed command that stops the robot (s).
    pub stop_hold: f64,
    /// The steps its commands resolve.
    pub resolution: Resolution,
}

/// The smallest steps a robot's commands take effect in (0: continuous).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Resolution {
    /// Wheel speed (rad/s).
    pub wheel_speed: f64,
    /// Forward speed of a twist (m/s).
    pub speed: f64,
    /// Turn rate of a twist (rad/s).
    pub turn_rate: f64,
}

/// A robot as ListRobots shows it.
#[derive(Debug, Clone)]
pub struct RobotInfo {
    /// The robot's id.
    pub id: String,
    /// Which kind of backend drives it.
    pub backend: BackendKind,
    /// The command modes it accepts (empty while no link is up).
    pub capabilities: Vec<CommandMode>,
    /// Its physical parameters.
    pub params: RobotParams,
    /// The state of its link.
    pub link: Link,
    /// How its time advances (`None` while no link is up).
    pub clock: Option<ClockMode>,
    /// Who holds its lease (empty when free).
    pub lease_holder: String,
    /// How long without a command before the robot is stopped.
    pub watchdog: Duration,
    /// Whether the robot has collided (the latest report).
    pub collided: bool,
    /// The steps its commands resolve.
    pub resolution: Resolution,
    /// Why its link last failed or ended, and when (kept after the link comes back).
    pub last_error: Option<(String, Instant)>,
}

struct Shared {
    link: Link,
    message: String,
    /// The latest reading of each range sensor.
    ranges: Option<Arc<[crate::state::RangeReading]>>,
    last_error: Option<(String, Instant)>,
    clock: Option<ClockMode>,
    capabilities: Vec<CommandMode>,
    commands: Option<mpsc::Sender<LinkRequest>>,
    lease: LeaseSlot,
    watchdog: Watchdog,
    latest: Option<RobotState>,
    collided: bool,
    /// The last command was cut down to the robot's limits.
    command_limited: bool,
}

/// One robot.
pub struct Robot {
    spec: RobotSpec,
    /// Its backend, once started.
    backend: std::sync::OnceLock<Arc<dyn Backend>>,
    shared: Mutex<Shared>,
    updates: broadcast::Sender<Update>,
    wake: Notify,
}

impl std::fmt::Debug for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Robot")
            .field("id", &self.spec.id)
            .finish_non_exhaustive()
    }
}

impl Robot {
    /// A robot of `spec`, not yet linked to a backend.
    pub fn new(spec: RobotSpec) -> Arc<Self> {
        let watchdog = Watchdog::new(spec.watchdog, true);
        let (updates, _) = broadcast::channel(BROADCAST_CAPACITY);
        Arc::new(Self {
            spec,
            backend: std::sync::OnceLock::new(),
            shared: Mutex::new(Shared {
                link: Link::Connecting,
                message: "connecting".into(),
                ranges: None,
                last_error: None,
                clock: None,
                capabilities: Vec::new(),
                commands: None,
                lease: LeaseSlot::default(),
                watchdog,
                latest: None,
                collided: false,
                command_limited: false,
            }),
            updates,
            wake: Notify::new(),
        })
    }

    /// Starts the supervisor and the guard; both end with `shutdown`.
    pub fn start(self: &Arc<Self>, backend: Arc<dyn Backend>, shutdown: Shutdown) {
        let _ = self.backend.set(backend.clone());
        tokio::spawn(self.clone().supervise(backend, shutdown.clone()));
        tokio::spawn(self.clone().guard(shutdown));
    }

    /// The robot's id.
    pub fn id(&self) -> &str {
        &self.spec.id
    }

    /// Places the robot in the map: its current pose is `pose` from now on (its next state
    /// shows it). [`GatewayError::Precondition`] when its backend's pose is not the
    /// gateway's to place.
    pub fn set_pose(&self, pose: rumbo_math::Pose2) -> Result<(), GatewayError> {
        let backend = self
            .backend
            .get()
            .ok_or_else(|| GatewayError::unavailable(&self.spec.id, "not started"))?;
        backend.set_pose(pose).map_err(|e| match e {
            BackendError::Rejected(message) | BackendError::Unavailable(message) => {
                GatewayError::Precondition {
                    robot: self.spec.id.clone(),
                    message,
                }
            }
        })?;
        tracing::info!(robot = %self.spec.id, x = pose.x, y = pose.y, theta = pose.theta, "robot placed in the map");
        Ok(())
    }

    fn lock(&self) -> MutexGuard<'_, Shared> {
        self.shared
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn health(s: &Shared) -> Health {
        Health {
            link: s.link,
            watchdog_stopped: s.watchdog.stopped(),
            collided: s.collided,
            lease_holder: s.lease.holder(Instant::now()),
            message: s.message.clone(),
            command_limited: s.command_limited,
        }
    }

    fn publish(&self, s: &Shared) {
        let _ = self.updates.send(Update {
            state: s.latest,
            ranges: s.ranges.clone(),
            health: Self::health(s),
        });
    }

    /// The robot as ListRobots shows it.
    pub fn info(&self) -> RobotInfo {
        let s = self.lock();
        RobotInfo {
            id: self.spec.id.clone(),
            backend: self.spec.backend,
            capabilities: s.capabilities.clone(),
            params: self.spec.params,
            link: s.link,
            clock: s.clock,
            lease_holder: s.lease.holder(Instant::now()),
            watchdog: self.spec.watchdog,
            collided: s.collided,
            resolution: self.spec.resolution,
            last_error: s.last_error.clone(),
        }
    }

    /// The latest update and a receiver of the next ones.
    pub fn subscribe(&self) -> (Update, broadcast::Receiver<Update>) {
        let s = self.lock();
        let rx = self.updates.subscribe();
        (
            Update {
                state: s.latest,
                ranges: s.ranges.clone(),
                health: Self::health(&s),
            },
            rx,
        )
    }

    /// Sends the zero-speed command without waiting (watchdog, disconnect, lease end).
    fn send_stop(&self, s: &Shared) {
        let Some(commands) = &s.commands else { return };
        let request = LinkRequest {
            command: Command::stop(self.spec.stop_hold),
            reply: None,
        };
        if let Err(mpsc::error::TrySendError::Full(request)) = commands.try_send(request) {
            let commands = commands.clone();
            tokio::spawn(async move {
                let _ = tokio::time::timeout(REPLY_TIMEOUT, commands.send(request)).await;
            });
        }
    }

    /// Takes the lease.
    pub fn acquire(&self, holder: &str, ttl: Duration) -> Result<Lease, GatewayError> {
        let mut s = self.lock();
        let lease = s
            .lease
            .acquire(Instant::now(), holder, ttl, new_token())
            .map_err(|source| GatewayError::Lease {
                robot: self.spec.id.clone(),
                source,
            })?;
        s.message = format!("leased by {holder:?}");
        tracing::info!(robot = %self.spec.id, holder, ?ttl, "lease acquired");
        self.publish(&s);
        drop(s);
        self.wake.notify_one();
        Ok(lease)
    }

    /// Gives the lease back and stops the robot.
    pub fn release(&self, token: &str) -> Result<(), GatewayError> {
        let mut s = self.lock();
        let lease =
            s.lease
                .release(Instant::now(), token)
                .map_err(|source| GatewayError::Lease {
                    robot: self.spec.id.clone(),
                    source,
                })?;
        s.watchdog.disarm();
        s.message = format!("lease of {:?} released; stopped", lease.holder);
        tracing::info!(robot = %self.spec.id, holder = %lease.holder, "lease released; stopping");
        self.send_stop(&s);
        self.publish(&s);
        Ok(())
    }

    /// Checks a command under the lease `token` and renews the lease, and cuts it down to
    /// the robot's limits ([`rumbo_robot::limits::saturate`], as the pilot does: no command
    /// beyond them reaches a backend); the link to send it on and the robot's clock.
    fn admit(
        &self,
        token: &str,
        command: &mut Command,
    ) -> Result<(mpsc::Sender<LinkRequest>, ClockMode), GatewayError> {
        let robot = || self.spec.id.clone();
        let mut s = self.lock();
        let now = Instant::now();
        s.lease
            .renew(now, token)
            .map_err(|source| GatewayError::Lease {
                robot: robot(),
                source,
            })?;
        let Some(commands) = s.commands.clone().filter(|_| s.link == Link::Connected) else {
            return Err(GatewayError::unavailable(&self.spec.id, s.message.clone()));
        };
        let mode = CommandMode::of(&command.actuation);
        if !s.capabilities.contains(&mode) {
            return Err(GatewayError::Precondition {
                robot: robot(),
                message: format!(
                    "does not take {} commands (it takes {:?})",
                    command.actuation.kind(),
                    s.capabilities
                ),
            });
        }
        let asked = command.actuation;
        let (within, limited) = rumbo_robot::limits::saturate(&self.spec.params, asked);
        command.actuation = within;
        let was_stopped = s.watchdog.stopped();
        s.watchdog.on_command(now);
        let newly_limited = limited != s.command_limited;
        s.command_limited = limited;
        if limited && newly_limited {
            tracing::warn!(robot = %self.spec.id, ?asked, sent = ?within, "a command beyond the robot's limits was cut down to them");
        }
        if was_stopped || newly_limited {
            if was_stopped {
                s.message = "commanded".into();
            }
            self.publish(&s);
        }
        Ok((commands, s.clock.unwrap_or(ClockMode::Realtime)))
    }

    /// Applies a command of a real-time robot without waiting for the backend (the
    /// fleet stream): the same checks as [`Robot::command`], then the command is queued on
    /// the link. FAILED_PRECONDITION for a lock-step robot (its commands need answers),
    /// UNAVAILABLE when the link's queue is full.
    pub fn command_nowait(&self, token: &str, mut command: Command) -> Result<(), GatewayError> {
        if self.lock().clock == Some(ClockMode::Lockstep) {
            return Err(GatewayError::Precondition {
                robot: self.spec.id.clone(),
                message: "runs in lock-step: its commands go on Control, which answers each".into(),
            });
        }
        let (commands, _) = self.admit(token, &mut command)?;
        self.wake.notify_one();
        commands
            .try_send(LinkRequest {
                command,
                reply: None,
            })
            .map_err(|e| match e {
                mpsc::error::TrySendError::Full(_) => {
                    GatewayError::unavailable(&self.spec.id, "the backend does not take commands")
                }
                mpsc::error::TrySendError::Closed(_) => {
                    GatewayError::unavailable(&self.spec.id, "the link dropped")
                }
            })
    }

    /// Applies a command under the lease `token`, renewing it; answers with the state to
    /// give the pilot (lock-step: after the hold; real time: the latest after sending).
    pub async fn command(&self, token: &str, mut command: Command) -> Result<Update, GatewayError> {
        let (reply_tx, reply_rx) = oneshot::channel();
        let (commands, clock) = self.admit(token, &mut command)?;
        self.wake.notify_one();
        let request = LinkRequest {
            command,
            reply: Some(reply_tx),
        };
        match tokio::time::timeout(REPLY_TIMEOUT, commands.send(request)).await {
            Ok(Ok(())) => {}
            Ok(Err(_)) => return Err(GatewayError::unavailable(&self.spec.id, "the link dropped")),
            Err(_) => {
                return Err(GatewayError::unavailable(
                    &self.spec.id,
                    "the backend does not take commands",
                ));
            }
        }
        let wait = match clock {
            ClockMode::Lockstep => REPLY_TIMEOUT + Duration::from_secs_f64(command.hold),
            ClockMode::Realtime => REPLY_TIMEOUT,
        };
        let state = match tokio::time::timeout(wait, reply_rx).await {
            Err(_) => {
                return Err(GatewayError::unavailable(
                    &self.spec.id,
                    format!("no answer within {wait:?}"),
                ));
            }
            Ok(Err(_)) => return Err(GatewayError::unavailable(&self.spec.id, "the link dropped")),
            Ok(Ok(Err(BackendError::Unavailable(m)))) => {
                return Err(GatewayError::unavailable(&self.spec.id, m));
            }
            Ok(Ok(Err(BackendError::Rejected(m)))) => {
                return Err(GatewayError::invalid("command", m));
            }
            Ok(Ok(Ok(state))) => state,
        };
        let s = self.lock();
        Ok(Update {
            state: Some(state),
            ranges: s.ranges.clone(),
            health: Self::health(&s),
        })
    }

    /// Stops the robot now and waits until the backend has taken the stop.
    pub async fn stop(&self, why: &str) -> Result<(), GatewayError> {
        let (reply_tx, reply_rx) = oneshot::channel();
        let commands = {
            let mut s = self.lock();
            let Some(commands) = s.commands.clone().filter(|_| s.link == Link::Connected) else {
                return Err(GatewayError::unavailable(&self.spec.id, s.message.clone()));
            };
            s.watchdog.disarm();
            s.message = format!("stopped: {why}");
            self.publish(&s);
            commands
        };
        tracing::info!(robot = %self.spec.id, why, "stopping");
        let request = LinkRequest {
            command: Command::stop(self.spec.stop_hold),
            reply: Some(reply_tx),
        };
        if tokio::time::timeout(REPLY_TIMEOUT, commands.send(request))
            .await
            .map_or(true, |r| r.is_err())
        {
            return Err(GatewayError::unavailable(
                &self.spec.id,
                "the stop could not be sent",
            ));
        }
        match tokio::time::timeout(
            REPLY_TIMEOUT + Duration::from_secs_f64(self.spec.stop_hold),
            reply_rx,
        )
        .await
        {
            Ok(Ok(Ok(_))) => Ok(()),
            Ok(Ok(Err(e))) => Err(GatewayError::unavailable(&self.spec.id, e.to_string())),
            _ => Err(GatewayError::unavailable(
                &self.spec.id,
                "the backend did not confirm the stop",
            )),
        }
    }

    /// A pilot's Control stream has ended or broken: if its lease is still the robot's,
    /// the robot is stopped at once (and reported `watchdog_stopped`).
    pub fn pilot_gone(&self, token: &str, why: &str) {
        let mut s = self.lock();
        if !s.lease.is_current(Instant::now(), token) {
            return;
        }
        s.watchdog.trip();
        s.message = format!("stopped: the pilot's Control stream {why}");
        tracing::info!(robot = %self.spec.id, why, "pilot gone; stopping");
        self.send_stop(&s);
        self.publish(&s);
    }

    async fn guard(self: Arc<Self>, shutdown: Shutdown) {
        loop {
            let deadline = {
                let s = self.lock();
                [s.lease.deadline(), s.watchdog.deadline()]
                    .into_iter()
                    .flatten()
                    .min()
            };
            let sleep = async {
                match deadline {
                    Some(at) => tokio::time::sleep_until(at).await,
                    None => futures::future::pending().await,
                }
            };
            tokio::select! {
                () = sleep => {}
                () = self.wake.notified() => {}
                () = shutdown.wait() => return,
            }
            let now = Instant::now();
            let mut s = self.lock();
            if let Some(lapsed) = s.lease.expire(now) {
                s.watchdog.disarm();
                s.message = format!("lease of {:?} expired; stopped", lapsed.holder);
                tracing::info!(robot = %self.spec.id, holder = %lapsed.holder, "lease expired; stopping");
                self.send_stop(&s);
                self.publish(&s);
            }
            if s.watchdog.poll(now) {
                s.message = format!("watchdog: no command for {:?}; stopped", self.spec.watchdog);
                tracing::info!(robot = %self.spec.id, "watchdog fired; stopping");
                self.send_stop(&s);
                self.publish(&s);
            }
        }
    }

    fn link_down(&self, link: Link, message: String) {
        let mut s = self.lock();
        s.link = link;
        s.last_error = Some((message.clone(), Instant::now()));
        s.message = message;
        s.commands = None;
        self.publish(&s);
    }

    async fn supervise(self: Arc<Self>, backend: Arc<dyn Backend>, shutdown: Shutdown) {
        let mut backoff = INITIAL_BACKOFF;
        // Connect failures are told at warn, the first and then at most every
        // FAILURE_REPORT (the rest at debug), with how many there were meanwhile.
        let mut failures = FailureReport::default();
        loop {
            // CONNECTING until the first link; after a loss the robot stays UNAVAILABLE
            // (commands fail) while the supervisor retries.
            let attempt = tokio::select! {
                attempt = tokio::time::timeout(CONNECT_TIMEOUT, backend.connect()) => attempt,
                () = shutdown.wait() => return,
            };
            match attempt {
                Ok(Ok(mut link)) => {
                    backoff = INITIAL_BACKOFF;
                    failures = FailureReport::default();
                    tracing::info!(robot = %self.spec.id, peer = %link.peer, "robot link up");
                    {
                        let mut s = self.lock();
                        s.link = Link::Connected;
                        s.message = format!("connected to {}", link.peer);
                        s.clock = Some(link.clock);
                        s.capabilities = link.capabilities.clone();
                        s.commands = Some(link.commands.clone());
                        s.watchdog.set_wall_clock(link.clock == ClockMode::Realtime);
                        self.publish(&s);
                    }
                    drop(link.commands);
                    let reason = loop {
                        tokio::select! {
                            event = link.events.recv() => match event {
                                Some(LinkEvent::State { state, collided, ranges }) => {
                                    let mut s = self.lock();
                                    if collided && !s.collided {
                                        s.message = "collided; stopped".into();
                                    }
                                    s.latest = Some(state);
                                    s.ranges = ranges;
                                    s.collided = collided;
                                    self.publish(&s);
                                }
                                Some(LinkEvent::Down(reason)) => break reason,
                                None => break "the link ended".to_owned(),
                            },
                            () = shutdown.wait() => {
                                // Leave the robot at rest when the gateway goes away.
                                self.send_stop(&self.lock());
                                return;
                            }
                        }
                    };
                    tracing::warn!(robot = %self.spec.id, %reason, "robot link down; reconnecting");
                    self.link_down(Link::Unavailable, reason);
                }
                Ok(Err(err)) => {
                    failures.failed(&self.spec.id, &err.to_string());
                    self.link_down(Link::Unavailable, err.to_string());
                }
                Err(_) => {
                    let reason = format!("connecting took longer than {CONNECT_TIMEOUT:?}");
                    failures.failed(&self.spec.id, &reason);
                    self.link_down(Link::Unavailable, reason);
                }
            }
            tokio::select! {
                () = tokio::time::sleep(backoff) => {}
                () = shutdown.wait() => return,
            }
            backoff = (backoff * 2).min(MAX_BACKOFF);
        }
    }
}

/// How often a robot that does not connect is reported at warn.
const FAILURE_REPORT: Duration = Duration::from_secs(30);

/// Rate-limited reports of a robot's failed connects.
#[derive(Default)]
struct FailureReport {
    last_warned: Option<Instant>,
    since: u32,
}

impl FailureReport {
    fn failed(&mut self, robot: &str, reason: &str) {
        let now = Instant::now();
        if self
            .last_warned
            .is_some_and(|at| now.duration_since(at) < FAILURE_REPORT)
        {
            self.since += 1;
            tracing::debug!(robot, %reason, "connect failed");
            return;
        }
        tracing::warn!(
            robot,
            %reason,
            failed_since_last_report = self.since,
            "cannot connect to the robot; trying again"
        );
        self.last_warned = Some(now);
        self.since = 0;
    }
}
