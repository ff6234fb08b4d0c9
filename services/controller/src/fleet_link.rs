//! The controller's one `ControlFleet` stream to the gateway, shared by every real-time
//! Follow: each robot's states arrive on it and its commands leave on it, many robots per
//! HTTP/2 message. [`FleetLink::attach`] registers a robot; dropping the [`Attached`] ends
//! its control. The design: `docs/pilot.md`.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, Weak};
use std::time::Instant;

use rumbo_math::Real;
use rumbo_pilot::follow::Observation;
use rumbo_proto::gateway::v1 as gw;
use rumbo_robot::Actuation;
use tokio::sync::{mpsc, oneshot, watch};
use tonic::{Code, Status};

use crate::convert;
use crate::gateway_client::{GatewayClient, failure_reason};

/// The latest observation of a robot, when it arrived, and its range sensors' readings.
pub type Latest = Option<(Observation, Instant, convert::Ranges)>;

/// Most operations in one request message.
const MAX_BATCH: usize = 1024;

/// One operation on the stream, in the gateway's field order.
#[derive(Debug)]
enum Op {
    Subscribe(String),
    Unsubscribe(String),
    Command(gw::ControlRequest),
    EndControl(String),
}

impl rumbo_kit::batch::Ranked for Op {
    fn rank(&self) -> u8 {
        match self {
            Op::Subscribe(_) => 0,
            Op::Unsubscribe(_) => 1,
            Op::Command(_) => 2,
            Op::EndControl(_) => 3,
        }
    }
}

/// One request of the stream's operations (in the gateway's field order).
fn request(ops: Vec<Op>) -> gw::ControlFleetRequest {
    let mut request = gw::ControlFleetRequest::default();
    for op in ops {
        match op {
            Op::Subscribe(id) => request.subscribe.push(id),
            Op::Unsubscribe(id) => request.unsubscribe.push(id),
            Op::Command(c) => request.commands.push(c),
            Op::EndControl(id) => request.end_control.push(id),
        }
    }
    request
}

/// A robot registered on the stream.
struct Slot {
    serial: u64,
    latest: watch::Sender<Latest>,
    failure: Option<oneshot::Sender<String>>,
}

/// One open ControlFleet stream.
struct FleetStream {
    ops: mpsc::UnboundedSender<Op>,
    robots: Mutex<HashMap<String, Slot>>,
    serial: std::sync::atomic::AtomicU64,
}

impl FleetStream {
    fn fail(&self, robot_id: &str, reason: String) {
        let mut robots = self.robots.lock().expect("fleet robots");
        if let Some(failure) = robots.get_mut(robot_id).and_then(|s| s.failure.take()) {
            let _ = failure.send(reason);
        }
    }

    /// Routes one update to its robot.
    fn route(&self, update: gw::FleetUpdate) {
        if let Some(error) = &update.error {
            let status = Status::new(Code::from(error.code), error.message.clone());
            self.fail(&update.robot_id, failure_reason(&status));
            return;
        }
        if update.health.as_ref().is_some_and(|h| h.collided) {
            self.fail(&update.robot_id, crate::follow_task::COLLIDED.into());
            return;
        }
        let Some(state) = update.state.as_ref() else {
            return;
        };
        let Some(obs) = convert::observation(state) else {
            return;
        };
        let ranges = convert::ranges(state);
        let robots = self.robots.lock().expect("fleet robots");
        if let Some(slot) = robots.get(&update.robot_id) {
            slot.latest
                .send_replace(Some((obs, Instant::now(), ranges)));
        }
    }

    /// The stream is over: every robot on it fails with `reason`.
    fn close(&self, reason: &str) {
        let mut robots = self.robots.lock().expect("fleet robots");
        for slot in robots.values_mut() {
            if let Some(failure) = slot.failure.take() {
                let _ = failure.send(reason.to_owned());
            }
        }
    }
}

/// The controller's shared ControlFleet stream (opened lazily, reopened after a break).
#[derive(Debug)]
pub struct FleetLink {
    gateway: GatewayClient,
    current: tokio::sync::Mutex<Weak<FleetStream>>,
}

impl std::fmt::Debug for FleetStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FleetStream").finish_non_exhaustive()
    }
}

impl FleetLink {
    /// A link that opens its stream on `gateway` at the first attach.
    pub fn new(gateway: GatewayClient) -> Self {
        Self {
            gateway,
            current: tokio::sync::Mutex::new(Weak::new()),
        }
    }

    /// Registers `robot_id` (commanded under `lease`) on the stream and subscribes to its
    /// states. Errors: the gateway refused the stream (the status).
    pub async fn attach(&self, robot_id: &str, lease: &str) -> Result<Attached, Status> {
        let stream = self.stream().await?;
        let (latest_tx, latest) = watch::channel(None);
        let (failure_tx, failure) = oneshot::channel();
        let serial = stream
            .serial
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        stream.robots.lock().expect("fleet robots").insert(
            robot_id.to_owned(),
            Slot {
                serial,
                latest: latest_tx,
                failure: Some(failure_tx),
            },
        );
        if stream.ops.send(Op::Subscribe(robot_id.to_owned())).is_err() {
            stream.fail(
                robot_id,
                "gateway lost: the ControlFleet stream ended".into(),
            );
        }
        Ok(Attached {
            commander: Commander {
                stream,
                robot_id: robot_id.to_owned(),
                lease: lease.to_owned(),
            },
            serial,
            latest,
            failure,
        })
    }

    /// The open stream, or a new one.
    async fn stream(&self) -> Result<Arc<FleetStream>, Status> {
        let mut current = self.current.lock().await;
        if let Some(stream) = current.upgrade()
            && !stream.ops.is_closed()
        {
            return Ok(stream);
        }
        let (ops, queue) = mpsc::unbounded_channel::<Op>();
        let requests = rumbo_kit::batch::requests(queue, MAX_BATCH, request);
        let mut responses = self.gateway.control_fleet(requests).await?;
        let stream = Arc::new(FleetStream {
            ops,
            robots: Mutex::new(HashMap::new()),
            serial: std::sync::atomic::AtomicU64::new(0),
        });
        let weak = Arc::downgrade(&stream);
        tokio::spawn(async move {
            let reason = loop {
                match responses.message().await {
                    Ok(Some(message)) => {
                        let Some(stream) = weak.upgrade() else { return };
                        for update in message.updates {
                            stream.route(update);
                        }
                    }
                    Ok(None) => break "gateway lost: the ControlFleet stream ended".to_owned(),
                    Err(status) => break failure_reason(&status),
                }
            };
            if let Some(stream) = weak.upgrade() {
                tracing::warn!(%reason, "the ControlFleet stream is over");
                stream.close(&reason);
            }
        });
        *current = Arc::downgrade(&stream);
        Ok(stream)
    }
}

/// One robot on the fleet stream. Dropping it ends the robot's control there (the gateway
/// stops the robot) and its subscription.
pub struct Attached {
    commander: Commander,
    serial: u64,
    /// The robot's latest observation.
    pub latest: watch::Receiver<Latest>,
    /// Why the robot's link on the stream failed (sent once).
    pub failure: oneshot::Receiver<String>,
}

impl Attached {
    /// Queues a command held `hold` s. `false`: the stream is gone.
    pub fn command(&self, command: &Actuation, hold: Real) -> bool {
        self.commander.command(command, hold)
    }

    /// A sender of this robot's commands, for a loop that runs elsewhere (it does not
    /// keep the robot attached).
    pub fn commander(&self) -> Commander {
        self.commander.clone()
    }
}

/// Sends one attached robot's commands on the fleet stream.
#[derive(Clone)]
pub struct Commander {
    stream: Arc<FleetStream>,
    robot_id: String,
    lease: String,
}

impl Commander {
    /// Queues a command held `hold` s. `false`: the stream is gone.
    pub fn command(&self, command: &Actuation, hold: Real) -> bool {
        let request = gw::ControlRequest {
            robot_id: self.robot_id.clone(),
            lease: self.lease.clone(),
            command: Some(convert::pb_command(command, hold)),
        };
        self.stream.ops.send(Op::Command(request)).is_ok()
    }
}

impl Drop for Attached {
    fn drop(&mut self) {
        let Commander {
            stream, robot_id, ..
        } = &self.commander;
        let _ = stream.ops.send(Op::EndControl(robot_id.clone()));
        let _ = stream.ops.send(Op::Unsubscribe(robot_id.clone()));
        let mut robots = stream.robots.lock().expect("fleet robots");
        if robots
            .get(robot_id)
            .is_some_and(|s| s.serial == self.serial)
        {
            robots.remove(robot_id);
        }
    }
}
