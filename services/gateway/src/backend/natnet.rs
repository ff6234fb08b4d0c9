//! A NatNet (OptiTrack Motive) pose source in front of any backend (docs/natnet.md,
//! "Gateway"): the robot's pose from its rigid body while frames come, the backend's pose
//! continued from the last motion-capture pose when they stop.
//!
//! [`NatnetBackend`] wraps another [`Backend`]: each link it opens is the inner link with
//! its state stream merged by a [`Merger`]. A state is published for every frame that
//! carries a valid pose of the body (source MOCAP, `pose_health.fallback` false); the
//! backend's own states then only refresh the twist, wheel speeds and the odometry anchor.
//! With no valid frame for `timeout`, the backend's states are published again with the
//! pose continued from the last motion-capture pose by the odometry's motion since
//! (`pose_health.fallback` true); the first valid frame switches back. Commands go to the
//! inner link unchanged; only the state in each reply is merged the same way.
//! Robots naming the same data channel share one receiver (one socket).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::FutureExt;
use futures::future::BoxFuture;
use rumbo_math::{Pose2, wrap_angle};
use rumbo_natnet::{Calibration, Received, Receiver, ReceiverConfig};
use tokio::sync::{mpsc, oneshot};

use super::{Backend, BackendError, Link, LinkEvent, LinkRequest};
use crate::settings::NatnetSpec;
use crate::state::{BackendKind, FallbackReason, PoseHealth, PoseSource, RobotState};

/// The receivers of one gateway, one per data channel (address, interface, server).
#[derive(Debug, Clone, Default)]
pub struct Receivers {
    receivers: Arc<Mutex<HashMap<String, Receiver>>>,
}

impl Receivers {
    /// The receiver for `config`, started on first use.
    fn get(&self, config: &ReceiverConfig) -> std::io::Result<Receiver> {
        let key = format!("{} {} {:?}", config.data, config.interface, config.server);
        let mut map = self.receivers.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(r) = map.get(&key) {
            return Ok(r.clone());
        }
        let r = Receiver::start(config.clone())?;
        tracing::info!(data = %config.data, interface = %config.interface, "natnet receiver started");
        map.insert(key, r.clone());
        Ok(r)
    }
}

/// A backend whose states take their pose from NatNet.
pub struct NatnetBackend {
    /// The backend driving the robot.
    pub inner: Arc<dyn Backend>,
    /// The robot's NatNet settings.
    pub spec: NatnetSpec,
    /// The gateway's receivers.
    pub receivers: Receivers,
}

impl std::fmt::Debug for NatnetBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NatnetBackend")
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

/// The SE(2) composition a ⊕ b (b expressed in a's frame).
fn compose(a: Pose2, b: Pose2) -> Pose2 {
    let (s, c) = a.theta.sin_cos();
    Pose2::new(
        a.x + c * b.x - s * b.y,
        a.y + s * b.x + c * b.y,
        wrap_angle(a.theta + b.theta),
    )
}

/// a⁻¹ ⊕ b: b expressed in a's frame.
fn relative(a: Pose2, b: Pose2) -> Pose2 {
    let (s, c) = a.theta.sin_cos();
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    Pose2::new(
        c * dx + s * dy,
        -s * dx + c * dy,
        wrap_angle(b.theta - a.theta),
    )
}

/// The latest valid motion-capture pose.
#[derive(Debug, Clone, Copy)]
struct Fix {
    pose: Pose2,
    received: Instant,
    frame_number: i64,
    timestamp: f64,
}

/// Merges a backend's states with NatNet frames (pure: time is passed in).
#[derive(Debug)]
pub struct Merger {
    rigid_body: i32,
    calibration: Calibration,
    timeout: Duration,
    /// The latest backend state and when it arrived.
    backend: Option<(RobotState, Instant)>,
    /// The latest valid motion-capture pose.
    fix: Option<Fix>,
    /// A motion-capture pose and the backend pose at (about) the same time: the fallback
    /// continues from `.0` by the backend's motion since `.1`.
    anchor: Option<(Pose2, Pose2)>,
    /// Why the latest frame gave no valid pose (None: it did).
    last_miss: Option<FallbackReason>,
    /// In fallback since the last check.
    fallback: Option<FallbackReason>,
    /// When the link came up (robot time for states before the backend's first).
    started: Instant,
}

impl Merger {
    /// A merger for `spec`'s rigid body, starting at `now` in fallback (no pose yet).
    pub fn new(spec: &NatnetSpec, now: Instant) -> Self {
        Self {
            rigid_body: spec.rigid_body,
            calibration: spec.calibration,
            timeout: spec.timeout,
            backend: None,
            fix: None,
            anchor: None,
            last_miss: None,
            fallback: Some(FallbackReason::NoValidPose),
            started: now,
        }
    }

    fn fresh(&self, now: Instant) -> bool {
        self.fix
            .is_some_and(|f| now.saturating_duration_since(f.received) <= self.timeout)
    }

    /// Whether the published pose is the backend's (and why).
    pub fn fallback(&self) -> Option<FallbackReason> {
        self.fallback
    }

    fn health(&self, now: Instant) -> PoseHealth {
        match self.fix {
            Some(f) => PoseHealth {
                fallback: self.fallback,
                age: now.saturating_duration_since(f.received).as_secs_f64(),
                frame_number: f.frame_number,
                frame_timestamp: f.timestamp,
            },
            None => PoseHealth {
                fallback: self.fallback,
                age: -1.0,
                frame_number: 0,
                frame_timestamp: 0.0,
            },
        }
    }

    /// The state to publish at `now` on top of `base` (a backend state): the fix's pose
    /// (source MOCAP) when fresh, else `base` with its pose continued from the anchor.
    pub fn compose(&self, base: RobotState, now: Instant) -> RobotState {
        let mut s = base;
        match (self.fallback, self.fix) {
            (None, Some(fix)) => {
                s.pose = fix.pose;
                s.source = PoseSource::Mocap;
            }
            _ => {
                if let Some((mocap, odom)) = self.anchor {
                    s.pose = compose(mocap, relative(odom, base.pose));
                }
            }
        }
        s.pose_health = Some(self.health(now));
        s
    }

    /// The robot's time at `now`: the backend state's time plus the wall time since it
    /// arrived (real-time robots), or the time since the link came up.
    fn base(&self, now: Instant) -> RobotState {
        match self.backend {
            Some((s, at)) => RobotState {
                t: s.t + now.saturating_duration_since(at).as_secs_f64(),
                ..s
            },
            None => RobotState {
                t: now.saturating_duration_since(self.started).as_secs_f64(),
                ..RobotState::default()
            },
        }
    }

    /// A backend state arrived: the state to publish, if any (in fallback, or before any
    /// valid frame; while motion capture is fresh its frames are published instead).
    pub fn on_backend(&mut self, state: RobotState, now: Instant) -> Option<RobotState> {
        self.backend = Some((state, now));
        self.check(now);
        if self.fallback.is_none() {
            if let Some(fix) = self.fix {
                self.anchor = Some((fix.pose, state.pose));
            }
            None
        } else {
            Some(self.compose(state, now))
        }
    }

    /// A frame arrived: the state to publish when it carries a valid pose of the body.
    pub fn on_frame(&mut self, received: &Received) -> Option<RobotState> {
        let frame = &received.frame;
        let miss = match frame.body(self.rigid_body) {
            None => Some(FallbackReason::NotStreamed),
            Some(b) if !b.tracking_valid() => Some(FallbackReason::NotTracked),
            Some(b) => match self.calibration.body_to_map(b) {
                Ok(p) => {
                    let pose = Pose2::new(p.x, p.y, p.theta);
                    let first = self.fix.is_none() || self.fallback.is_some();
                    self.fix = Some(Fix {
                        pose,
                        received: received.received,
                        frame_number: i64::from(frame.frame_number),
                        timestamp: frame.suffix.timestamp,
                    });
                    if first && let Some((s, _)) = self.backend {
                        self.anchor = Some((pose, s.pose));
                    }
                    None
                }
                Err(_) => Some(FallbackReason::Degenerate),
            },
        };
        self.last_miss = miss;
        if miss.is_some() {
            self.check(received.received);
            return None;
        }
        if let Some(reason) = self.fallback.take() {
            tracing::info!(rigid_body = self.rigid_body, was = ?reason, "natnet pose back");
        }
        let now = received.received;
        Some(self.compose(self.base(now), now))
    }

    /// Checks the timeout at `now`: when it has just lapsed, the state to publish (the
    /// first of the fallback).
    pub fn on_tick(&mut self, now: Instant) -> Option<RobotState> {
        let was = self.fallback;
        self.check(now);
        (was.is_none() && self.fallback.is_some()).then(|| self.compose(self.base(now), now))
    }

    fn check(&mut self, now: Instant) {
        if self.fallback.is_none() && !self.fresh(now) {
            let reason = self.last_miss.unwrap_or(FallbackReason::NoFrames);
            tracing::warn!(
                rigid_body = self.rigid_body,
                ?reason,
                "natnet pose lost; falling back to the backend's pose"
            );
            self.fallback = Some(reason);
        }
    }

    /// When the timeout lapses (while the pose is motion capture's).
    pub fn deadline(&self) -> Option<Instant> {
        match (self.fallback, self.fix) {
            (None, Some(f)) => Some(f.received + self.timeout),
            _ => None,
        }
    }
}

impl Backend for NatnetBackend {
    fn kind(&self) -> BackendKind {
        self.inner.kind()
    }

    fn set_pose(&self, _pose: rumbo_math::Pose2) -> Result<(), BackendError> {
        Err(BackendError::Rejected(format!(
            "the pose comes from motion capture (NatNet rigid body {}), not from odometry \
             the gateway places",
            self.spec.rigid_body
        )))
    }

    fn connect(&self) -> BoxFuture<'_, Result<Link, BackendError>> {
        async move {
            let receiver = self.receivers.get(&self.spec.receiver).map_err(|e| {
                BackendError::Unavailable(format!(
                    "natnet: cannot receive on {}: {e}",
                    self.spec.receiver.data
                ))
            })?;
            let inner = self.inner.connect().await?;
            let merger = Arc::new(Mutex::new(Merger::new(&self.spec, Instant::now())));
            let (cmd_tx, cmd_rx) = mpsc::channel(64);
            let (ev_tx, ev_rx) = mpsc::channel(1024);
            tokio::spawn(forward_commands(cmd_rx, inner.commands, merger.clone()));
            tokio::spawn(merge_states(inner.events, ev_tx, receiver, merger));
            Ok(Link {
                clock: inner.clock,
                capabilities: inner.capabilities,
                commands: cmd_tx,
                events: ev_rx,
                peer: format!(
                    "{} with natnet {} (rigid body {})",
                    inner.peer, self.spec.receiver.data, self.spec.rigid_body
                ),
            })
        }
        .boxed()
    }
}

fn lock(m: &Mutex<Merger>) -> std::sync::MutexGuard<'_, Merger> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Passes commands to the inner link unchanged; merges the state of each reply.
async fn forward_commands(
    mut rx: mpsc::Receiver<LinkRequest>,
    inner: mpsc::Sender<LinkRequest>,
    merger: Arc<Mutex<Merger>>,
) {
    while let Some(LinkRequest { command, reply }) = rx.recv().await {
        let reply = reply.map(|outer| {
            let (tx, rx) = oneshot::channel::<super::CommandReply>();
            let merger = merger.clone();
            tokio::spawn(async move {
                if let Ok(r) = rx.await {
                    let r = r.map(|s| lock(&merger).compose(s, Instant::now()));
                    let _ = outer.send(r);
                }
            });
            tx
        });
        if inner.send(LinkRequest { command, reply }).await.is_err() {
            return;
        }
    }
}

/// Merges the inner link's states with the receiver's frames into `out`.
async fn merge_states(
    mut inner: mpsc::Receiver<LinkEvent>,
    out: mpsc::Sender<LinkEvent>,
    receiver: Receiver,
    merger: Arc<Mutex<Merger>>,
) {
    let mut frames = receiver.subscribe();
    frames.mark_unchanged();
    let mut collided = false;
    let mut ranges = None;
    loop {
        let deadline = lock(&merger).deadline();
        let timeout = async {
            match deadline {
                Some(at) => tokio::time::sleep_until(at.into()).await,
                None => futures::future::pending().await,
            }
        };
        let publish = tokio::select! {
            event = inner.recv() => match event {
                Some(LinkEvent::State { state, collided: c, ranges: r }) => {
                    let changed = c != collided;
                    collided = c;
                    ranges = r;
                    let mut m = lock(&merger);
                    let now = Instant::now();
                    match m.on_backend(state, now) {
                        Some(s) => Some(s),
                        // A collision is news even while the frames carry the pose.
                        None if changed => Some(m.compose(m.base(now), now)),
                        None => None,
                    }
                }
                Some(down @ LinkEvent::Down(_)) => {
                    let _ = out.send(down).await;
                    return;
                }
                None => return,
            },
            changed = frames.changed() => {
                if changed.is_err() {
                    let _ = out.send(LinkEvent::Down("natnet: the receiver stopped".into())).await;
                    return;
                }
                let latest = frames.borrow_and_update().clone();
                latest.and_then(|r| lock(&merger).on_frame(&r))
            }
            () = timeout => lock(&merger).on_tick(Instant::now()),
        };
        if let Some(state) = publish
            && out
                .send(LinkEvent::State {
                    state,
                    collided,
                    ranges: ranges.clone(),
                })
                .await
                .is_err()
        {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rumbo_natnet::packet::{Frame, RigidBody};
    use std::f64::consts::FRAC_PI_2;

    fn spec() -> NatnetSpec {
        NatnetSpec {
            receiver: ReceiverConfig::new(
                "127.0.0.1:1511".parse().unwrap(),
                std::net::Ipv4Addr::LOCALHOST,
            ),
            rigid_body: 3,
            calibration: Calibration {
                up: rumbo_natnet::UpAxis::Z,
                ..Calibration::default()
            },
            timeout: Duration::from_millis(100),
        }
    }

    /// A frame with body 3 at map (x, y, θ) (Z up, no offset), tracked or not.
    fn frame(at: Instant, n: i32, x: f64, y: f64, theta: f64, tracked: bool) -> Received {
        let (s, c) = (0.5 * theta).sin_cos();
        #[allow(clippy::cast_possible_truncation)]
        let body = RigidBody {
            id: 3,
            position: [x as f32, y as f32, 0.1],
            orientation: [0.0, 0.0, s as f32, c as f32],
            mean_error: 0.0,
            params: i16::from(tracked),
        };
        Received {
            frame: Frame {
                frame_number: n,
                rigid_bodies: vec![body],
                ..Frame::default()
            },
            received: at,
            from: "127.0.0.1:1".parse().unwrap(),
        }
    }

    fn odom(t: f64, x: f64, y: f64, theta: f64) -> RobotState {
        RobotState {
            t,
            pose: Pose2::new(x, y, theta),
            v: 0.2,
            source: PoseSource::Odometry,
            ..RobotState::default()
        }
    }

    #[test]
    fn frames_carry_the_pose_then_odometry_continues_from_the_last() {
        let t0 = Instant::now();
        let ms = |n: u64| t0 + Duration::from_millis(n);
        let mut m = Merger::new(&spec(), t0);
        // Before any frame: the backend's state, in fallback.
        let s = m.on_backend(odom(0.0, 10.0, 0.0, 0.0), t0).unwrap();
        assert_eq!(s.source, PoseSource::Odometry);
        assert_eq!(
            s.pose_health.unwrap().fallback,
            Some(FallbackReason::NoValidPose)
        );
        // A valid frame: its pose, source MOCAP.
        let s = m
            .on_frame(&frame(ms(1), 1, 1.0, 2.0, FRAC_PI_2, true))
            .unwrap();
        assert_eq!(s.source, PoseSource::Mocap);
        assert_abs_diff_eq!(s.pose.x, 1.0, epsilon = 1e-6);
        assert_abs_diff_eq!(s.pose.theta, FRAC_PI_2, epsilon = 1e-6);
        assert!(s.pose_health.unwrap().fallback.is_none());
        assert_abs_diff_eq!(s.v, 0.2);
        // Backend states while frames are fresh are not published; they anchor.
        assert!(m.on_backend(odom(0.1, 10.0, 0.0, 0.0), ms(2)).is_none());
        // Untracked frames: nothing published, and after the timeout the fallback.
        assert!(
            m.on_frame(&frame(ms(50), 2, 5.0, 5.0, 0.0, false))
                .is_none()
        );
        assert_eq!(m.deadline(), Some(ms(101)));
        assert!(m.on_tick(ms(90)).is_none());
        let s = m.on_tick(ms(102)).unwrap();
        assert_eq!(
            s.pose_health.unwrap().fallback,
            Some(FallbackReason::NotTracked)
        );
        // At the switch, the pose is the last motion-capture pose: no jump.
        assert_abs_diff_eq!(s.pose.x, 1.0, epsilon = 1e-6);
        assert_abs_diff_eq!(s.pose.y, 2.0, epsilon = 1e-6);
        // Odometry moves 0.5 m forward (its +x); the fallback moves 0.5 m along the
        // motion-capture heading (+y) from the last motion-capture pose.
        let s = m.on_backend(odom(0.2, 10.5, 0.0, 0.0), ms(110)).unwrap();
        assert_eq!(s.source, PoseSource::Odometry);
        assert_abs_diff_eq!(s.pose.x, 1.0, epsilon = 1e-6);
        assert_abs_diff_eq!(s.pose.y, 2.5, epsilon = 1e-6);
        assert_abs_diff_eq!(s.pose.theta, FRAC_PI_2, epsilon = 1e-6);
        let h = s.pose_health.unwrap();
        assert_abs_diff_eq!(h.age, 0.109, epsilon = 1e-6);
        assert_eq!(h.frame_number, 1);
        // A valid frame again: back to motion capture at once.
        let s = m
            .on_frame(&frame(ms(120), 9, 1.0, 2.52, FRAC_PI_2, true))
            .unwrap();
        assert_eq!(s.source, PoseSource::Mocap);
        assert!(m.fallback().is_none());
        assert_abs_diff_eq!(s.pose.y, 2.52, epsilon = 1e-6);
    }

    #[test]
    fn silence_falls_back_with_no_frames() {
        let t0 = Instant::now();
        let mut m = Merger::new(&spec(), t0);
        m.on_backend(odom(0.0, 0.0, 0.0, 0.0), t0);
        m.on_frame(&frame(t0, 1, 1.0, 0.0, 0.0, true)).unwrap();
        let s = m.on_tick(t0 + Duration::from_millis(150)).unwrap();
        assert_eq!(
            s.pose_health.unwrap().fallback,
            Some(FallbackReason::NoFrames)
        );
        // Another body's frames do not bring the pose back.
        let mut other = frame(t0 + Duration::from_millis(160), 2, 0.0, 0.0, 0.0, true);
        other.frame.rigid_bodies[0].id = 4;
        assert!(m.on_frame(&other).is_none());
        assert!(m.fallback().is_some());
    }

    #[test]
    fn se2_helpers() {
        let a = Pose2::new(1.0, 2.0, FRAC_PI_2);
        let b = Pose2::new(0.5, 0.0, 0.1);
        let c = compose(a, b);
        assert_abs_diff_eq!(c.x, 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(c.y, 2.5, epsilon = 1e-12);
        let back = relative(a, c);
        assert_abs_diff_eq!(back.x, b.x, epsilon = 1e-12);
        assert_abs_diff_eq!(back.y, b.y, epsilon = 1e-12);
        assert_abs_diff_eq!(back.theta, b.theta, epsilon = 1e-12);
    }
}
