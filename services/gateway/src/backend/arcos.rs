//! The ARCOS backend: a real AmigoBot/Pioneer (or MobileSim/AMRISim) over TCP, through the
//! [`crate::arcos`] client.
//!
//! The robot runs in real time and reports its odometry in every SIP (~10 Hz): each SIP
//! becomes a state (pose source ODOMETRY; `t` counts from the backend's creation, so it
//! keeps increasing across reconnects). The firmware's odometry restarts at (0, 0, 0) on
//! each connection; the published pose is in the map frame ([`MapFrame`]): from the
//! configured initial pose or the last `SetPose`, continued across reconnects. Wheel speeds go out as VEL2, twists as VEL + RVEL;
//! torques are refused (an ARCOS robot closes its own wheel-speed loop). As on the
//! simulator, a command stays valid for its hold: when the hold passes without a newer
//! command the link task sends STOP.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::FutureExt;
use futures::future::BoxFuture;
use rumbo_math::Pose2;
use rumbo_robot::Actuation;
use tokio::sync::mpsc;
use tokio::time::Instant;

use super::map_frame::MapFrame;
use super::{Backend, BackendError, Link, LinkEvent, LinkRequest};
use crate::arcos::sonar::SonarRing;
use crate::arcos::{ArcosConfig, ArcosError, ArcosRobot, ArcosUnits, SipState};
use crate::state::{BackendKind, ClockMode, Command, CommandMode, PoseSource, RobotState, Wheels};

/// An ARCOS robot.
#[derive(Debug, Clone)]
pub struct ArcosBackend {
    /// The robot's address, `host:port`.
    pub address: String,
    /// The robot's unit conversions (its ARCOS parameters).
    pub units: ArcosUnits,
    /// Wheel radius (m), to turn rad/s into the robot's m/s.
    pub wheel_radius: f64,
    /// Time zero of the robot's clock in the published states.
    pub epoch: std::time::Instant,
    /// Where the robot is in the map, kept across links.
    pub frame: Arc<Mutex<MapFrame>>,
}

impl ArcosBackend {
    /// A backend for the robot at `address`, its clock starting now, placed at `initial`
    /// in the map (else its first link's odometry is the map pose).
    pub fn new(
        address: String,
        units: ArcosUnits,
        wheel_radius: f64,
        initial: Option<Pose2>,
    ) -> Self {
        Self {
            address,
            units,
            wheel_radius,
            epoch: std::time::Instant::now(),
            frame: Arc::new(Mutex::new(MapFrame::new(initial))),
        }
    }

    fn frame(&self) -> std::sync::MutexGuard<'_, MapFrame> {
        self.frame.lock().unwrap_or_else(|p| p.into_inner())
    }
}

fn backend_error(e: ArcosError) -> BackendError {
    match e {
        ArcosError::InvalidCommand(m) => BackendError::Rejected(m),
        other => BackendError::Unavailable(format!("arcos: {other}")),
    }
}

impl Backend for ArcosBackend {
    fn kind(&self) -> BackendKind {
        BackendKind::Arcos
    }

    fn set_pose(&self, pose: Pose2) -> Result<(), BackendError> {
        self.frame().place(pose);
        Ok(())
    }

    fn connect(&self) -> BoxFuture<'_, Result<Link, BackendError>> {
        async move {
            let config = ArcosConfig {
                units: self.units,
                ..ArcosConfig::default()
            };
            // connect() bounds the TCP connect and each handshake step; bound the whole too.
            let robot = tokio::time::timeout(
                Duration::from_secs(10),
                ArcosRobot::connect(self.address.as_str(), config),
            )
            .await
            .map_err(|_| {
                BackendError::Unavailable(format!(
                    "arcos: connecting to {} timed out",
                    self.address
                ))
            })?
            .map_err(backend_error)?;
            self.frame().link_up();
            let identity = robot.identity().clone();
            let (cmd_tx, cmd_rx) = mpsc::channel(64);
            let (ev_tx, ev_rx) = mpsc::channel(1024);
            let session = Session {
                backend: self.clone(),
                events: ev_tx,
                hold_until: None,
                latest: None,
                sonar: SonarRing::new(self.units.sonars, self.units.range_conv_mm),
            };
            tokio::spawn(session.run(robot, cmd_rx));
            Ok(Link {
                clock: ClockMode::Realtime,
                capabilities: vec![CommandMode::WheelSpeeds, CommandMode::Twist],
                commands: cmd_tx,
                events: ev_rx,
                peer: format!(
                    "arcos {} ({} {} {})",
                    self.address, identity.name, identity.class, identity.subclass
                ),
            })
        }
        .boxed()
    }
}

struct Session {
    backend: ArcosBackend,
    events: mpsc::Sender<LinkEvent>,
    hold_until: Option<Instant>,
    latest: Option<RobotState>,
    /// This link's sonar readings.
    sonar: SonarRing,
}

impl Session {
    fn state(&self, sip: &SipState) -> RobotState {
        let r = self.backend.wheel_radius;
        let (pose, frame) = {
            let mut frame = self.backend.frame();
            (frame.pose(sip.pose), frame.status())
        };
        RobotState {
            t: sip
                .received_at
                .saturating_duration_since(self.backend.epoch)
                .as_secs_f64(),
            pose,
            v: sip.v,
            omega: sip.omega,
            wheel_speeds: Some(Wheels {
                left: sip.left_m_s / r,
                right: sip.right_m_s / r,
            }),
            wheel_torques: None,
            source: PoseSource::Odometry,
            pose_health: None,
            frame: Some(frame),
        }
    }

    async fn apply(&mut self, robot: &ArcosRobot, command: &Command) -> Result<(), BackendError> {
        let r = self.backend.wheel_radius;
        match command.actuation {
            Actuation::WheelSpeeds { left, right } if left == 0.0 && right == 0.0 => {
                robot.stop().await
            }
            Actuation::WheelSpeeds { left, right } => {
                robot.set_wheel_speeds(left * r, right * r).await
            }
            Actuation::Twist { v, omega } => robot.set_twist(v, omega).await,
            Actuation::WheelTorques { .. } => {
                return Err(BackendError::Rejected(
                    "an ARCOS robot takes wheel speeds or twists, not torques".into(),
                ));
            }
        }
        .map_err(backend_error)?;
        self.hold_until = Some(Instant::now() + Duration::from_secs_f64(command.hold));
        Ok(())
    }

    async fn run(mut self, robot: ArcosRobot, mut commands: mpsc::Receiver<LinkRequest>) {
        let mut states = robot.states();
        let reason = loop {
            let hold = async {
                match self.hold_until {
                    Some(at) => tokio::time::sleep_until(at).await,
                    None => futures::future::pending().await,
                }
            };
            tokio::select! {
                changed = states.changed() => {
                    if changed.is_err() { break "the ARCOS link task ended".to_owned() }
                    let sip = states.borrow_and_update().clone();
                    if let Some(sip) = sip {
                        let state = self.state(&sip);
                        self.latest = Some(state);
                        self.sonar.update(&sip.raw.sonars, state.t);
                        let collided = sip.bumpers != 0;
                        let ranges = self.sonar.readings();
                        let _ = self.events.send(LinkEvent::State { state, collided, ranges }).await;
                    }
                }
                request = commands.recv() => match request {
                    None => break "the gateway closed the link".to_owned(),
                    Some(LinkRequest { command, reply }) => {
                        let result = self.apply(&robot, &command).await;
                        let lost = matches!(result, Err(BackendError::Unavailable(_)));
                        if let Some(reply) = reply {
                            let _ = reply.send(result.clone().map(|()| self.latest.unwrap_or_default()));
                        }
                        if lost && let Err(BackendError::Unavailable(m)) = result { break m }
                    }
                },
                () = hold => {
                    self.hold_until = None;
                    if let Err(e) = robot.stop().await { break format!("arcos: {e}") }
                }
                e = robot.closed() => break format!("arcos: {e}"),
            }
        };
        self.backend.frame().link_down();
        tracing::warn!(address = %self.backend.address, %reason, "arcos link down");
        let _ = self.events.send(LinkEvent::Down(reason)).await;
        let _ = tokio::time::timeout(Duration::from_secs(2), robot.close()).await;
    }
}
