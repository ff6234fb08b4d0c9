//! The simulator backend: the robots of one simulator address share one HTTP/2 connection
//! ([`Channels`]); real-time robots share one `ConnectFleet` stream on it (many robots per
//! message, [`super::simulator_fleet`]); a lock-step robot has a `Connect` stream of its
//! own, whose answers follow each actuation.
//!
//! The simulator's observations are merged into one [`RobotState`] per the configured pose
//! source: the pose (and `t`) from MOCAP, ODOMETRY or TRUTH frames, the twist, wheel
//! speeds and torques from the latest ODOMETRY (MOCAP frames carry only the pose). A state
//! is published for every frame of the pose source.
//!
//! Lock-step: each command's answer is the simulator's observations of its hold, ending
//! with ODOMETRY (or TRUTH with `include_truth`); the reply is the merged state after that
//! last observation. Real time: the reply is the latest merged state once the actuation
//! has been handed to the stream; a stream silent for [`SILENCE`] is taken as lost.

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::FutureExt;
use futures::future::BoxFuture;
use rumbo_kit::client::ClientTls;
use rumbo_math::Pose2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::simulator::v1 as sim;
use rumbo_robot::{Actuation, RobotParams};
use sim::simulator_service_client::SimulatorServiceClient;
use tokio::sync::{mpsc, oneshot};
use tokio_stream::wrappers::ReceiverStream;
use tonic::transport::Channel;

pub use super::simulator_fleet::CALL_TIMEOUT;
use super::simulator_fleet::{Attached, FleetStreams};
use super::{Backend, BackendError, CommandReply, Link, LinkEvent, LinkRequest};
use crate::state::{
    BackendKind, ClockMode, Command, CommandMode, PoseSource, RangeReading, RobotState, Wheels,
};

/// A real-time stream with no observation for this long is lost.
pub const SILENCE: Duration = Duration::from_secs(2);

/// How to spawn the robot on each (re)connect.
#[derive(Debug, Clone, PartialEq)]
pub struct SpawnSpec {
    /// How the spawned robot's time advances.
    pub clock: ClockMode,
    /// The kinematic model instead of the dynamic one.
    pub kinematic: bool,
    /// The robot takes wheel torques instead of wheel speeds.
    pub torque_input: bool,
    /// Where it starts (m, rad, map frame).
    pub initial_pose: Pose2,
    /// Seed of its sensor noise.
    pub seed: u64,
}

/// The connections to simulators, one per address, shared by the robots of a gateway.
///
/// A connection that failed is forgotten ([`Channels::forget`]), so the next link attempt
/// dials afresh instead of waiting on a dead connection.
#[derive(Debug, Clone, Default)]
pub struct Channels {
    channels: Arc<Mutex<HashMap<String, Channel>>>,
    /// The real-time robots' shared ConnectFleet streams, one per address.
    fleets: FleetStreams,
}

impl Channels {
    /// The connection to `address` (with `tls`), dialled if there is none.
    async fn get(&self, address: &str, tls: &ClientTls) -> Result<Channel, BackendError> {
        if let Some(channel) = self.channels.lock().expect("not poisoned").get(address) {
            return Ok(channel.clone());
        }
        let endpoint = rumbo_kit::client::endpoint_with(address, tls)
            .map_err(|e| BackendError::Unavailable(e.to_string()))?
            .connect_timeout(CALL_TIMEOUT)
            .tcp_nodelay(true)
            .http2_keep_alive_interval(Duration::from_secs(1))
            .keep_alive_timeout(Duration::from_secs(1))
            .keep_alive_while_idle(true);
        let channel = tokio::time::timeout(CALL_TIMEOUT, endpoint.connect())
            .await
            .map_err(|_| BackendError::Unavailable(format!("connecting to {address} timed out")))?
            .map_err(|e| {
                BackendError::Unavailable(format!("cannot reach the simulator at {address}: {e}"))
            })?;
        // Robots dialling at once keep the first connection made.
        Ok(self
            .channels
            .lock()
            .expect("not poisoned")
            .entry(address.to_owned())
            .or_insert(channel)
            .clone())
    }

    /// Drops the connection to `address` (after a failure on it).
    fn forget(&self, address: &str) {
        self.channels.lock().expect("not poisoned").remove(address);
    }
}

/// A simulator robot.
#[derive(Debug, Clone)]
pub struct SimulatorBackend {
    /// The connections it shares with the gateway's other simulator robots.
    pub channels: Channels,
    /// The simulator's address.
    pub address: String,
    /// TLS towards the simulator (empty: plaintext).
    pub tls: ClientTls,
    /// The robot's id in the simulator.
    pub robot_id: String,
    /// Whether to ask the simulator for ground truth too.
    pub include_truth: bool,
    /// Which pose the published state carries.
    pub pose_source: PoseSource,
    /// How to spawn the robot on each (re)connect; `None`: it already exists.
    pub spawn: Option<SpawnSpec>,
    /// The robot's parameters, as the gateway reports them.
    pub params: RobotParams,
}

impl Backend for SimulatorBackend {
    fn kind(&self) -> BackendKind {
        BackendKind::Simulator
    }

    fn connect(&self) -> BoxFuture<'_, Result<Link, BackendError>> {
        self.open().boxed()
    }
}

fn unavailable(what: &str, status: &tonic::Status) -> BackendError {
    BackendError::Unavailable(format!(
        "simulator {what}: {} ({:?})",
        status.message(),
        status.code()
    ))
}

impl SimulatorBackend {
    async fn open(&self) -> Result<Link, BackendError> {
        let link = self
            .open_on(self.channels.get(&self.address, &self.tls).await?)
            .await;
        if link.is_err() {
            self.channels.forget(&self.address);
        }
        link
    }

    async fn open_on(&self, channel: Channel) -> Result<Link, BackendError> {
        let client_channel = channel.clone();
        let mut client = SimulatorServiceClient::new(channel);
        if let Some(spawn) = &self.spawn {
            self.spawn(&mut client, spawn).await?;
        }
        let mut request = tonic::Request::new(sim::ListRobotsRequest {
            robot_ids: vec![self.robot_id.clone()],
        });
        request.set_timeout(CALL_TIMEOUT);
        let robots = client
            .list_robots(request)
            .await
            .map_err(|s| unavailable("ListRobots", &s))?
            .into_inner()
            .robots;
        let info = robots
            .into_iter()
            .find(|r| r.robot_id == self.robot_id)
            .ok_or_else(|| {
                BackendError::Unavailable(format!(
                    "the simulator at {} has no robot {:?}",
                    self.address, self.robot_id
                ))
            })?;
        let clock = match sim::Clock::try_from(info.clock) {
            Ok(sim::Clock::Realtime) => ClockMode::Realtime,
            _ => ClockMode::Lockstep,
        };
        let capabilities = match sim::InputMode::try_from(info.input_mode) {
            Ok(sim::InputMode::Torque) => vec![
                CommandMode::WheelTorques,
                CommandMode::WheelSpeeds,
                CommandMode::Twist,
            ],
            _ => vec![CommandMode::WheelSpeeds, CommandMode::Twist],
        };

        // Real time: the simulator's shared fleet stream; lock-step: a Connect stream of
        // its own (each actuation answered in order).
        let wire = if clock == ClockMode::Realtime {
            let attached = self
                .channels
                .fleets
                .attach(
                    &self.address,
                    client_channel,
                    &self.robot_id,
                    self.include_truth,
                )
                .await?;
            Wire::Fleet(attached)
        } else {
            let (out_tx, out_rx) = mpsc::channel::<sim::ConnectRequest>(64);
            out_tx
                .try_send(sim::ConnectRequest {
                    robot_id: self.robot_id.clone(),
                    command: None,
                    include_truth: self.include_truth,
                })
                .expect("fresh channel");
            // The stream lives as long as the link; only opening it is bounded.
            let inbound =
                tokio::time::timeout(CALL_TIMEOUT, client.connect(ReceiverStream::new(out_rx)))
                    .await
                    .map_err(|_| {
                        BackendError::Unavailable(
                            "opening the simulator's Connect stream timed out".into(),
                        )
                    })?
                    .map_err(|s| unavailable("Connect", &s))?
                    .into_inner();
            Wire::Connect {
                out: out_tx,
                inbound,
            }
        };

        let (cmd_tx, cmd_rx) = mpsc::channel::<LinkRequest>(64);
        let (ev_tx, ev_rx) = mpsc::channel::<LinkEvent>(1024);
        let session = Session {
            robot_id: self.robot_id.clone(),
            clock,
            end_source: if self.include_truth {
                PoseSource::Truth
            } else {
                PoseSource::Odometry
            },
            merger: Merger::new(self.pose_source),
            ranges: None,
            events: ev_tx,
            pending: VecDeque::new(),
            collided: info.collided,
        };
        tokio::spawn(session.run(wire, cmd_rx));
        Ok(Link {
            clock,
            capabilities,
            commands: cmd_tx,
            events: ev_rx,
            peer: format!(
                "simulator {} robot {:?} ({clock:?})",
                self.address, self.robot_id
            ),
        })
    }

    async fn spawn(
        &self,
        client: &mut SimulatorServiceClient<Channel>,
        spawn: &SpawnSpec,
    ) -> Result<(), BackendError> {
        let p = &self.params;
        let mut request = tonic::Request::new(sim::SpawnRobotRequest {
            robot_id: self.robot_id.clone(),
            params: Some(rumbo_edge::robot::robot_params_pb(p)),
            initial_pose: Some(common::Pose2 {
                x: spawn.initial_pose.x,
                y: spawn.initial_pose.y,
                theta: spawn.initial_pose.theta,
            }),
            model: if spawn.kinematic {
                sim::Model::Kinematic
            } else {
                sim::Model::Dynamic
            } as i32,
            input_mode: if spawn.torque_input {
                sim::InputMode::Torque
            } else {
                sim::InputMode::WheelSpeed
            } as i32,
            clock: match spawn.clock {
                ClockMode::Realtime => sim::Clock::Realtime,
                ClockMode::Lockstep => sim::Clock::Lockstep,
            } as i32,
            seed: spawn.seed,
            ..Default::default()
        });
        request.set_timeout(CALL_TIMEOUT);
        match client.spawn_robot(request).await {
            Ok(_) => {
                tracing::info!(robot = %self.robot_id, address = %self.address, "spawned the robot in the simulator");
                Ok(())
            }
            Err(s) if s.code() == tonic::Code::AlreadyExists => Ok(()),
            Err(s) if s.code() == tonic::Code::InvalidArgument => {
                Err(BackendError::Unavailable(format!(
                    "the simulator refused the spawn parameters: {}",
                    s.message()
                )))
            }
            Err(s) => Err(unavailable("SpawnRobot", &s)),
        }
    }
}

/// Merges observations into states per the pose source.
#[derive(Debug, Clone)]
pub struct Merger {
    source: PoseSource,
    pose: Option<RobotState>,
    odometry: Option<RobotState>,
}

impl Merger {
    /// A merger that publishes poses from `source`.
    pub fn new(source: PoseSource) -> Self {
        Self {
            source,
            pose: None,
            odometry: None,
        }
    }

    /// Takes one observation; returns the state to publish when it is of the pose source.
    pub fn observe(&mut self, obs: RobotState) -> Option<RobotState> {
        // Each source's frames come in time order, so a robot clock that went back is a
        // Reset (or a respawn): what was kept describes the robot before it and must not
        // be published as its state now (after a Reset the first lock-step answer may hold
        // odometry only, the first motion-capture frame being still in flight).
        let kept = if obs.source == PoseSource::Odometry {
            self.odometry
        } else if obs.source == self.source {
            self.pose
        } else {
            None
        };
        if kept.is_some_and(|k| obs.t < k.t) {
            self.pose = None;
            self.odometry = None;
        }
        if obs.source == PoseSource::Odometry {
            self.odometry = Some(obs);
        }
        if obs.source == self.source {
            self.pose = Some(obs);
            return self.current();
        }
        None
    }

    /// The pose (and its time) of the latest pose-source frame with the twist, wheel speeds
    /// and torques of the latest odometry.
    pub fn current(&self) -> Option<RobotState> {
        let pose = self.pose.or(self.odometry)?;
        let measured = self.odometry.unwrap_or(pose);
        Some(RobotState {
            t: pose.t,
            pose: pose.pose,
            v: measured.v,
            omega: measured.omega,
            wheel_speeds: measured.wheel_speeds,
            wheel_torques: measured.wheel_torques,
            source: pose.source,
            pose_health: None,
            frame: None,
        })
    }
}

/// The range readings of one observation, those with a finite range, position and
/// angle and a positive maximum (others are dropped and logged); none when it has none.
fn ranges(readings: Vec<common::RangeReading>) -> Option<Arc<[RangeReading]>> {
    if readings.is_empty() {
        return None;
    }
    let total = readings.len();
    let kept: Arc<[RangeReading]> = readings
        .into_iter()
        .filter_map(|r| {
            let position = r.position.unwrap_or_default();
            let reading = RangeReading {
                sensor: r.sensor,
                position: (position.x, position.y),
                angle: r.angle,
                range: r.range,
                max_range: r.max_range,
                t: r.t,
                beam_width: r.beam_width,
            };
            let finite = [
                position.x,
                position.y,
                r.angle,
                r.range,
                r.max_range,
                r.t,
                r.beam_width,
            ]
            .iter()
            .all(|v| v.is_finite());
            (finite && r.max_range > 0.0).then_some(reading)
        })
        .collect();
    if kept.len() < total {
        tracing::warn!(
            dropped = total - kept.len(),
            "simulator range readings not finite: dropped"
        );
    }
    Some(kept)
}

fn observation(o: common::RobotState) -> RobotState {
    let common::RobotState {
        robot_id: _,
        t,
        pose,
        v,
        omega,
        wheel_speeds,
        wheel_torques,
        source,
        pose_health: _,
        pose_frame: _,
        ranges: _,
    } = o;
    let pose = pose
        .map(|p| Pose2::new(p.x, p.y, p.theta))
        .unwrap_or_default();
    let wheels = |w: Option<common::WheelPair>| {
        w.map(|w| Wheels {
            left: w.left,
            right: w.right,
        })
    };
    RobotState {
        t,
        pose,
        v,
        omega,
        wheel_speeds: wheels(wheel_speeds),
        wheel_torques: wheels(wheel_torques),
        source: match common::PoseSource::try_from(source) {
            Ok(common::PoseSource::Mocap) => PoseSource::Mocap,
            Ok(common::PoseSource::Odometry) => PoseSource::Odometry,
            Ok(common::PoseSource::Truth) => PoseSource::Truth,
            _ => PoseSource::Unknown,
        },
        pose_health: None,
        frame: None,
    }
}

/// The contract shape of a command.
pub fn motion_command(command: &Command) -> common::MotionCommand {
    use common::motion_command::Command as C;
    let inner = match command.actuation {
        Actuation::WheelTorques { left, right } => {
            C::WheelTorques(common::WheelPair { left, right })
        }
        Actuation::WheelSpeeds { left, right } => C::WheelSpeeds(common::WheelPair { left, right }),
        Actuation::Twist { v, omega } => C::Twist(common::Twist { v, omega }),
    };
    common::MotionCommand {
        command: Some(inner),
        hold: command.hold,
    }
}

/// How a link talks to its robot in the simulator.
enum Wire {
    /// A Connect stream of its own (lock-step).
    Connect {
        out: mpsc::Sender<sim::ConnectRequest>,
        inbound: tonic::Streaming<sim::ConnectResponse>,
    },
    /// The simulator's shared fleet stream (real time).
    Fleet(Attached),
}

impl Wire {
    /// The next observation; `Ok(None)` when the simulator ended the stream.
    async fn recv(&mut self) -> Result<Option<sim::ConnectResponse>, String> {
        match self {
            Wire::Connect { inbound, .. } => inbound.message().await.map_err(|status| {
                format!(
                    "the simulator's Connect stream failed: {} ({:?})",
                    status.message(),
                    status.code()
                )
            }),
            Wire::Fleet(attached) => match attached.inbound.recv().await {
                Some(Ok(message)) => Ok(Some(message)),
                Some(Err(reason)) => Err(reason),
                None => Ok(None),
            },
        }
    }
}

struct Session {
    robot_id: String,
    clock: ClockMode,
    end_source: PoseSource,
    merger: Merger,
    events: mpsc::Sender<LinkEvent>,
    /// Lock-step commands awaiting the end of their answers, in order.
    pending: VecDeque<Option<oneshot::Sender<CommandReply>>>,
    collided: bool,
    /// The range sensors' latest readings (the simulator sends them with ODOMETRY).
    ranges: Option<Arc<[RangeReading]>>,
}

impl Session {
    async fn run(mut self, mut wire: Wire, mut commands: mpsc::Receiver<LinkRequest>) {
        let reason = loop {
            let silence = async {
                match self.clock {
                    ClockMode::Realtime => tokio::time::sleep(SILENCE).await,
                    ClockMode::Lockstep => futures::future::pending().await,
                }
            };
            tokio::select! {
                request = commands.recv() => match request {
                    None => break "the gateway closed the link".to_owned(),
                    Some(request) => if let Err(reason) = self.send(&wire, request).await { break reason },
                },
                message = wire.recv() => match message {
                    Ok(Some(message)) => self.receive(message).await,
                    Ok(None) => break "the simulator ended the stream".to_owned(),
                    Err(reason) => break reason,
                },
                () = silence => break format!("no observation from the simulator for {SILENCE:?}"),
            }
        };
        // Off the stream before the supervisor hears of it (and links again).
        drop(wire);
        tracing::warn!(robot = %self.robot_id, %reason, "simulator link down");
        for reply in self.pending.drain(..).flatten() {
            let _ = reply.send(Err(BackendError::Unavailable(reason.clone())));
        }
        let _ = self.events.send(LinkEvent::Down(reason)).await;
    }

    async fn send(&mut self, wire: &Wire, request: LinkRequest) -> Result<(), String> {
        let command = motion_command(&request.command);
        match wire {
            Wire::Connect { out, .. } => {
                let message = sim::ConnectRequest {
                    robot_id: String::new(),
                    command: Some(command),
                    // Each message sets it again (the simulator's contract).
                    include_truth: self.end_source == PoseSource::Truth,
                };
                match tokio::time::timeout(CALL_TIMEOUT, out.send(message)).await {
                    Ok(Ok(())) => {}
                    Ok(Err(_)) => return Err("the simulator's Connect stream closed".into()),
                    Err(_) => {
                        return Err("the simulator does not take commands (send timed out)".into());
                    }
                }
            }
            Wire::Fleet(attached) => {
                if !attached.actuate(command) {
                    return Err("the simulator's ConnectFleet stream closed".into());
                }
            }
        }
        match self.clock {
            ClockMode::Lockstep => self.pending.push_back(request.reply),
            ClockMode::Realtime => {
                if let Some(reply) = request.reply {
                    let state = self.merger.current().unwrap_or_default();
                    let _ = reply.send(Ok(state));
                }
            }
        }
        Ok(())
    }

    async fn receive(&mut self, message: sim::ConnectResponse) {
        let sim::ConnectResponse {
            observation: obs,
            collided,
        } = message;
        self.collided = collided;
        let Some(mut obs) = obs else { return };
        if let Some(readings) = ranges(std::mem::take(&mut obs.ranges)) {
            self.ranges = Some(readings);
        }
        let obs = observation(obs);
        if let Some(state) = self.merger.observe(obs) {
            let _ = self
                .events
                .send(LinkEvent::State {
                    state,
                    collided,
                    ranges: self.ranges.clone(),
                })
                .await;
        }
        if self.clock == ClockMode::Lockstep
            && obs.source == self.end_source
            && let Some(reply) = self.pending.pop_front()
            && let Some(reply) = reply
        {
            let state = self.merger.current().unwrap_or(obs);
            let _ = reply.send(Ok(state));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(source: PoseSource, t: f64, x: f64, v: f64) -> RobotState {
        RobotState {
            t,
            pose: Pose2::new(x, 0.0, 0.0),
            v,
            source,
            ..Default::default()
        }
    }

    #[test]
    fn mocap_pose_with_odometry_twist() {
        let mut m = Merger::new(PoseSource::Mocap);
        let first = m.observe(obs(PoseSource::Mocap, 0.1, 1.0, 0.0)).unwrap();
        assert_eq!((first.t, first.pose.x, first.v), (0.1, 1.0, 0.0));
        assert_eq!(
            m.observe(obs(PoseSource::Odometry, 0.2, 5.0, 0.3)),
            None,
            "odometry does not publish"
        );
        let next = m.observe(obs(PoseSource::Mocap, 0.25, 1.1, 0.0)).unwrap();
        assert_eq!(
            (next.t, next.pose.x, next.v, next.source),
            (0.25, 1.1, 0.3, PoseSource::Mocap)
        );
        assert_eq!(m.observe(obs(PoseSource::Truth, 0.3, 9.0, 9.0)), None);
    }

    #[test]
    fn a_reset_robot_is_not_published_with_its_old_pose() {
        let mut m = Merger::new(PoseSource::Mocap);
        m.observe(obs(PoseSource::Mocap, 15.0, -1.0, 0.0)).unwrap();
        m.observe(obs(PoseSource::Odometry, 15.1, -1.0, 0.0));
        // Reset to x = 1.2: the first answer holds odometry only.
        assert_eq!(m.observe(obs(PoseSource::Odometry, 0.001, 1.2, 0.0)), None);
        let now = m.current().unwrap();
        assert_eq!(
            (now.t, now.pose.x, now.source),
            (0.001, 1.2, PoseSource::Odometry),
            "the state after the Reset, not the old frame"
        );
        let next = m.observe(obs(PoseSource::Mocap, 0.008, 1.2, 0.0)).unwrap();
        assert_eq!((next.t, next.source), (0.008, PoseSource::Mocap));
        // A first motion-capture frame after a Reset clears the old odometry too.
        let mut m = Merger::new(PoseSource::Mocap);
        m.observe(obs(PoseSource::Mocap, 9.0, -1.0, 0.0)).unwrap();
        m.observe(obs(PoseSource::Odometry, 9.1, -1.0, 0.4));
        let after = m.observe(obs(PoseSource::Mocap, 0.01, 1.2, 0.0)).unwrap();
        assert_eq!((after.pose.x, after.v), (1.2, 0.0));
        // Motion-capture frames older than the latest odometry (their latency) are normal.
        let mut m = Merger::new(PoseSource::Mocap);
        m.observe(obs(PoseSource::Odometry, 1.0, 0.5, 0.3));
        let late = m.observe(obs(PoseSource::Mocap, 0.995, 0.49, 0.0)).unwrap();
        assert_eq!((late.t, late.v), (0.995, 0.3), "odometry kept");
    }

    #[test]
    fn odometry_source() {
        let mut m = Merger::new(PoseSource::Odometry);
        assert_eq!(m.observe(obs(PoseSource::Mocap, 0.1, 1.0, 0.0)), None);
        let s = m.observe(obs(PoseSource::Odometry, 0.2, 5.0, 0.3)).unwrap();
        assert_eq!((s.pose.x, s.v, s.source), (5.0, 0.3, PoseSource::Odometry));
    }

    /// The simulator's range readings become the state's (issue #24 item 2); a reading
    /// that is not finite is dropped, never forwarded; an observation without readings
    /// leaves the latest ones standing.
    #[test]
    fn simulator_range_readings_become_the_states() {
        let reading = |sensor: u32, range: f64| common::RangeReading {
            sensor,
            position: Some(common::Vec2 { x: 0.15, y: -0.03 }),
            angle: -0.25,
            range,
            max_range: 5.0,
            t: 0.4,
            beam_width: 0.5,
        };
        assert!(ranges(Vec::new()).is_none());
        let kept = ranges(vec![
            reading(3, 1.25),
            reading(4, f64::NAN),
            reading(300, 5.0),
        ])
        .unwrap();
        assert_eq!(
            kept.iter().map(|r| (r.sensor, r.range)).collect::<Vec<_>>(),
            [(3, 1.25), (300, 5.0)]
        );
        assert_eq!(kept[0].position, (0.15, -0.03));
        assert_eq!(
            (kept[0].angle, kept[0].max_range, kept[0].t),
            (-0.25, 5.0, 0.4)
        );
    }
}
