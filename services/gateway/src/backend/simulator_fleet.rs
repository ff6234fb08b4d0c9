//! The gateway's `ConnectFleet` streams: one per simulator address, shared by that
//! simulator's real-time robots, so that a fleet's observations arrive many per message
//! instead of one HTTP/2 message each (lock-step robots keep their own Connect stream,
//! whose answers follow each actuation).
//!
//! [`FleetStreams::attach`] subscribes a robot (opening the stream on first use, or again
//! after it ended) and answers an [`Attached`]: the robot's observations in order, or the
//! reason its link ended (the simulator refused it, deleted it, or the stream broke).
//! Dropping the `Attached` unsubscribes the robot. Operations go out batched by
//! [`rumbo_kit::batch::requests`].

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, Weak};

use rumbo_proto::common::v1 as common;
use rumbo_proto::simulator::v1 as sim;
use sim::simulator_service_client::SimulatorServiceClient;
use tokio::sync::mpsc;
use tonic::transport::Channel;

use super::BackendError;

/// Deadline of each unary call to the simulator and of opening a stream.
pub const CALL_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// Most operations in one request message.
const MAX_BATCH: usize = 1024;
/// Observations buffered per robot; beyond, a robot that lags loses observations.
const ROBOT_BUFFER: usize = 1024;

/// What a robot's link receives: an observation, or why the link ends.
pub type Inbound = Result<sim::ConnectResponse, String>;

/// The fleet streams of a gateway, one per simulator address.
#[derive(Debug, Clone, Default)]
pub struct FleetStreams(Arc<tokio::sync::Mutex<HashMap<String, Weak<FleetStream>>>>);

enum Op {
    Subscribe(String, bool),
    Unsubscribe(String),
    Actuate(sim::ConnectRequest),
}

impl rumbo_kit::batch::Ranked for Op {
    fn rank(&self) -> u8 {
        match self {
            Op::Subscribe(..) => 0,
            Op::Unsubscribe(_) => 1,
            Op::Actuate(_) => 2,
        }
    }
}

fn request(ops: Vec<Op>) -> sim::ConnectFleetRequest {
    let mut request = sim::ConnectFleetRequest::default();
    for op in ops {
        match op {
            Op::Subscribe(robot_id, include_truth) => {
                request.subscribe.push(sim::FleetSubscription {
                    robot_id,
                    include_truth,
                })
            }
            Op::Unsubscribe(id) => request.unsubscribe.push(id),
            Op::Actuate(a) => request.actuations.push(a),
        }
    }
    request
}

/// One open stream to one simulator.
pub struct FleetStream {
    ops: mpsc::UnboundedSender<Op>,
    /// Each subscribed robot: its serial (to tell a re-attached robot apart) and inbox.
    robots: Mutex<HashMap<String, (u64, mpsc::Sender<Inbound>)>>,
    serial: AtomicU64,
    /// Set when the stream has ended: robots attach to a new one.
    dead: AtomicBool,
}

impl std::fmt::Debug for FleetStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FleetStream").finish_non_exhaustive()
    }
}

impl FleetStream {
    fn route(&self, o: sim::FleetObservation) {
        let robots = self.robots.lock().expect("fleet robots");
        let Some((_, inbox)) = robots.get(&o.robot_id) else {
            return;
        };
        let message = match o.error {
            Some(e) => Err(format!(
                "the simulator refused robot {:?}: {} ({:?})",
                o.robot_id,
                e.message,
                tonic::Code::from(e.code)
            )),
            None => Ok(sim::ConnectResponse {
                observation: o.observation,
                collided: o.collided,
            }),
        };
        // A robot whose link task lags loses observations rather than stall the others.
        let _ = inbox.try_send(message);
    }

    fn close(&self, reason: &str) {
        self.dead.store(true, Ordering::SeqCst);
        let robots = self.robots.lock().expect("fleet robots");
        for (_, inbox) in robots.values() {
            let _ = inbox.try_send(Err(reason.to_owned()));
        }
    }
}

impl FleetStreams {
    /// Subscribes `robot_id` on the fleet stream to `address` (over `channel`).
    pub async fn attach(
        &self,
        address: &str,
        channel: Channel,
        robot_id: &str,
        include_truth: bool,
    ) -> Result<Attached, BackendError> {
        let stream = self.stream(address, channel).await?;
        let (inbox, inbound) = mpsc::channel(ROBOT_BUFFER);
        let serial = stream.serial.fetch_add(1, Ordering::Relaxed);
        stream
            .robots
            .lock()
            .expect("fleet robots")
            .insert(robot_id.to_owned(), (serial, inbox));
        if stream
            .ops
            .send(Op::Subscribe(robot_id.to_owned(), include_truth))
            .is_err()
        {
            return Err(BackendError::Unavailable(
                "the simulator's ConnectFleet stream closed".into(),
            ));
        }
        Ok(Attached {
            stream,
            serial,
            robot_id: robot_id.to_owned(),
            inbound,
        })
    }

    async fn stream(
        &self,
        address: &str,
        channel: Channel,
    ) -> Result<Arc<FleetStream>, BackendError> {
        let mut streams = self.0.lock().await;
        if let Some(stream) = streams.get(address).and_then(Weak::upgrade)
            && !stream.ops.is_closed()
            && !stream.dead.load(Ordering::SeqCst)
        {
            return Ok(stream);
        }
        let (ops, queue) = mpsc::unbounded_channel::<Op>();
        let requests = rumbo_kit::batch::requests(queue, MAX_BATCH, request);
        let mut client = SimulatorServiceClient::new(channel);
        let mut responses = tokio::time::timeout(CALL_TIMEOUT, client.connect_fleet(requests))
            .await
            .map_err(|_| {
                BackendError::Unavailable(
                    "opening the simulator's ConnectFleet stream timed out".into(),
                )
            })?
            .map_err(|s| {
                BackendError::Unavailable(format!(
                    "simulator ConnectFleet: {} ({:?})",
                    s.message(),
                    s.code()
                ))
            })?
            .into_inner();
        let stream = Arc::new(FleetStream {
            ops,
            robots: Mutex::new(HashMap::new()),
            serial: AtomicU64::new(0),
            dead: AtomicBool::new(false),
        });
        let weak = Arc::downgrade(&stream);
        let address_ = address.to_owned();
        tokio::spawn(async move {
            let reason = loop {
                match responses.message().await {
                    Ok(Some(message)) => {
                        let Some(stream) = weak.upgrade() else { return };
                        for o in message.observations {
                            stream.route(o);
                        }
                    }
                    Ok(None) => break "the simulator ended the ConnectFleet stream".to_owned(),
                    Err(status) => {
                        break format!(
                            "the simulator's ConnectFleet stream failed: {} ({:?})",
                            status.message(),
                            status.code()
                        );
                    }
                }
            };
            if let Some(stream) = weak.upgrade() {
                tracing::warn!(simulator = %address_, %reason, "fleet stream down");
                stream.close(&reason);
            }
        });
        streams.insert(address.to_owned(), Arc::downgrade(&stream));
        Ok(stream)
    }
}

/// One robot on a fleet stream; dropping it unsubscribes the robot.
pub struct Attached {
    stream: Arc<FleetStream>,
    serial: u64,
    robot_id: String,
    /// The robot's observations, or why its link ended.
    pub inbound: mpsc::Receiver<Inbound>,
}

impl std::fmt::Debug for Attached {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Attached")
            .field("robot_id", &self.robot_id)
            .finish_non_exhaustive()
    }
}

impl Attached {
    /// Queues an actuation. `false`: the stream is gone.
    pub fn actuate(&self, command: common::MotionCommand) -> bool {
        let request = sim::ConnectRequest {
            robot_id: self.robot_id.clone(),
            command: Some(command),
            include_truth: false,
        };
        self.stream.ops.send(Op::Actuate(request)).is_ok()
    }
}

impl Drop for Attached {
    fn drop(&mut self) {
        let mut robots = self.stream.robots.lock().expect("fleet robots");
        if robots
            .get(&self.robot_id)
            .is_some_and(|(serial, _)| *serial == self.serial)
        {
            robots.remove(&self.robot_id);
            let _ = self.stream.ops.send(Op::Unsubscribe(self.robot_id.clone()));
        }
    }
}
