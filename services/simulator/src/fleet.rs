//! `ConnectFleet`: many real-time robots over one stream (the contract's comment on the
//! RPC has the rules). Two tasks per call:
//! - the inbound task applies each request in field order: subscriptions
//!   ([`World::subscribe`], the receiver handed to the outbound task), unsubscriptions,
//!   and actuations ([`World::actuate`] on the robot's subscription);
//! - the outbound task ([`rumbo_kit::batch::run_outbound`]) merges the subscribed robots'
//!   observation batches (polling only the robots that woke it) and sends whatever is
//!   ready as one message.

use std::collections::HashMap;
use std::sync::Arc;

use futures::stream::{BoxStream, SelectAll, StreamExt};
use rumbo_kit::batch;
use rumbo_proto::simulator::v1 as pb;
use tokio::sync::{mpsc, oneshot};
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Status, Streaming};

use crate::convert;
use crate::error::Error;
use crate::world::{self, Batch, ClockMode, Subscription, World};

/// Most observations in one response message.
pub const MAX_BATCH: usize = 2048;
/// Response messages queued towards the client before the outbound task waits.
const RESPONSE_BUFFER: usize = 4;

/// The response stream of one call.
pub type Responses = mpsc::Receiver<Result<pb::ConnectFleetResponse, Status>>;

/// Starts a ConnectFleet call on `inbound`; its responses come out of the receiver.
pub fn start(world: Arc<World>, inbound: Streaming<pb::ConnectFleetRequest>) -> Responses {
    let (tx, rx) = mpsc::channel(RESPONSE_BUFFER);
    let (to_outbound, from_inbound) = mpsc::unbounded_channel();
    let session = Session {
        world,
        subscriptions: HashMap::new(),
        outbound: to_outbound,
    };
    tokio::spawn(session.run(inbound, tx.clone()));
    let build = |observations| pb::ConnectFleetResponse { observations };
    let never = futures::future::pending();
    tokio::spawn(batch::run_outbound(
        Outbound::default(),
        from_inbound,
        tx,
        MAX_BATCH,
        build,
        never,
    ));
    rx
}

/// What the inbound task tells the outbound one.
enum ToOutbound {
    /// Start streaming this robot's batches (TRUTH too if asked).
    Subscribe(String, mpsc::Receiver<Batch>, bool),
    /// Only change whether TRUTH is streamed.
    Truth(String, bool),
    Unsubscribe(String),
    /// A refusal to report (boxed: an observation is large and refusals are rare).
    Error(Box<pb::FleetObservation>),
}

struct Session {
    world: Arc<World>,
    subscriptions: HashMap<String, Subscription>,
    outbound: mpsc::UnboundedSender<ToOutbound>,
}

impl Session {
    async fn run(
        mut self,
        mut inbound: Streaming<pb::ConnectFleetRequest>,
        tx: mpsc::Sender<Result<pb::ConnectFleetResponse, Status>>,
    ) {
        loop {
            let message = tokio::select! {
                message = inbound.message() => message,
                () = tx.closed() => break,
            };
            match message {
                Ok(Some(request)) => self.apply(request),
                // Half-closed: observations keep streaming until the call is cancelled.
                Ok(None) => {
                    tx.closed().await;
                    break;
                }
                Err(_) => break,
            }
        }
        for sub in self.subscriptions.values() {
            self.world.unsubscribe(sub);
        }
    }

    fn apply(&mut self, request: pb::ConnectFleetRequest) {
        let pb::ConnectFleetRequest {
            subscribe,
            unsubscribe,
            actuations,
        } = request;
        for (
            i,
            pb::FleetSubscription {
                robot_id,
                include_truth,
            },
        ) in subscribe.into_iter().enumerate()
        {
            if self.subscriptions.contains_key(&robot_id) {
                let _ = self
                    .outbound
                    .send(ToOutbound::Truth(robot_id, include_truth));
                continue;
            }
            match self.subscribe(&robot_id, &format!("subscribe[{i}].robot_id")) {
                Ok((sub, rx)) => {
                    self.subscriptions.insert(robot_id.clone(), sub);
                    let _ = self
                        .outbound
                        .send(ToOutbound::Subscribe(robot_id, rx, include_truth));
                }
                Err(e) => self.refuse(robot_id, e),
            }
        }
        for robot_id in unsubscribe {
            // The outbound task drops the receiver; the world forgets a closed one.
            if self.subscriptions.remove(&robot_id).is_some() {
                let _ = self.outbound.send(ToOutbound::Unsubscribe(robot_id));
            }
        }
        for (i, request) in actuations.into_iter().enumerate() {
            let robot_id = request.robot_id.clone();
            if let Err(e) = self.actuate(request) {
                self.refuse(robot_id, e.within(&format!("actuations[{i}]")));
            }
        }
    }

    fn subscribe(
        &self,
        robot_id: &str,
        field: &str,
    ) -> Result<(Subscription, mpsc::Receiver<Batch>), Error> {
        rumbo_edge::check::id(field, robot_id)?;
        let (sub, rx) = self.world.subscribe(robot_id)?;
        if sub.clock == ClockMode::Lockstep {
            self.world.unsubscribe(&sub);
            return Err(Error::Precondition(format!(
                "robot {robot_id:?} runs in lock-step: its actuations need answers; use Connect"
            )));
        }
        Ok((sub, rx))
    }

    fn actuate(&self, request: pb::ConnectRequest) -> Result<(), Error> {
        let (robot_id, message) = convert::connect(request)?;
        let Some(sub) = self.subscriptions.get(&robot_id) else {
            rumbo_edge::check::id("robot_id", &robot_id)?;
            return Err(Error::Precondition(format!(
                "robot {robot_id:?} is not subscribed on this stream: subscribe first"
            )));
        };
        let Some((act, hold)) = message.command else {
            return Err(Error::invalid("command", "is required"));
        };
        // Real time: the observations reach the subscription (none answer directly).
        self.world.actuate(sub, act, hold).map(drop)
    }

    fn refuse(&self, robot_id: String, error: Error) {
        let _ = self
            .outbound
            .send(ToOutbound::Error(Box::new(refusal(robot_id, error))));
    }
}

fn refusal(robot_id: String, error: Error) -> pb::FleetObservation {
    let status = Status::from(error);
    pb::FleetObservation {
        robot_id,
        observation: None,
        collided: false,
        error: Some(rumbo_proto::common::v1::FleetError {
            code: status.code() as i32,
            message: status.message().to_owned(),
        }),
    }
}

/// What one subscribed robot yields: a batch, or `None` once the robot is deleted.
type Event = (Arc<str>, Option<Batch>);

/// The outbound side: per subscribed robot, the sender whose drop ends its stream and
/// whether TRUTH is sent.
#[derive(Default)]
struct Outbound {
    robots: HashMap<String, (oneshot::Sender<()>, bool)>,
}

impl batch::Outbound for Outbound {
    type Order = ToOutbound;
    type Event = Event;
    type Item = pb::FleetObservation;

    fn order(
        &mut self,
        order: ToOutbound,
        merged: &mut SelectAll<BoxStream<'static, Event>>,
        batch: &mut Vec<pb::FleetObservation>,
    ) {
        match order {
            ToOutbound::Subscribe(id, rx, truth) => {
                let (cancel, cancelled) = oneshot::channel::<()>();
                self.robots.insert(id.clone(), (cancel, truth));
                let name: Arc<str> = id.into();
                let ended = name.clone();
                // The batches, then `None` when the robot's sender closes (deleted) —
                // unless the subscription was cancelled first.
                let stream = ReceiverStream::new(rx)
                    .map(move |b| (name.clone(), Some(b)))
                    .chain(futures::stream::once(async move { (ended, None) }))
                    .take_until(cancelled)
                    .boxed();
                merged.push(stream);
            }
            ToOutbound::Truth(id, truth) => {
                if let Some(r) = self.robots.get_mut(&id) {
                    r.1 = truth;
                }
            }
            ToOutbound::Unsubscribe(id) => {
                self.robots.remove(&id);
            }
            ToOutbound::Error(update) => batch.push(*update),
        }
    }

    /// Adds a robot's batch (or the news of its deletion) to the message being built.
    fn event(&mut self, (id, reports): Event, batch: &mut Vec<pb::FleetObservation>) {
        let Some(reports) = reports else {
            self.robots.remove(&*id);
            batch.push(refusal(
                id.to_string(),
                Error::RobotNotFound(id.to_string()),
            ));
            return;
        };
        let truth = self.robots.get(&*id).is_some_and(|r| r.1);
        for r in reports.iter() {
            if !truth && world::is_truth(r) {
                continue;
            }
            let pb::ConnectResponse {
                observation,
                collided,
            } = convert::observation(&id, r);
            batch.push(pb::FleetObservation {
                robot_id: id.to_string(),
                observation,
                collided,
                error: None,
            });
        }
    }
}
