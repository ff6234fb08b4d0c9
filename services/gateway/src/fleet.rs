//! `ControlFleet`: many real-time robots over one stream (the contract's comment on the
//! RPC has the rules). Two tasks per call:
//! - the inbound task applies each request in field order — subscriptions (handed to the
//!   outbound task), commands ([`Robot::command_nowait`]: checked, the lease renewed, queued
//!   on the robot's link without waiting) and ends of control ([`Robot::pilot_gone`]) —
//!   and, when the stream ends or breaks, stops every robot it commanded;
//! - the outbound task ([`rumbo_kit::batch::run_outbound`]) merges the subscribed robots'
//!   broadcasts (polling only the robots that woke it) and sends whatever is ready as one
//!   message, so that under load a message carries many robots and the per-message cost
//!   of HTTP/2 is paid once.

use std::collections::HashMap;
use std::sync::Arc;

use futures::stream::{BoxStream, SelectAll, StreamExt};
use rumbo_kit::{Shutdown, batch};
use rumbo_proto::gateway::v1 as pb;
use tokio::sync::{mpsc, oneshot};
use tokio_stream::wrappers::BroadcastStream;
use tonic::{Status, Streaming};

use crate::auth::Principal;
use crate::convert;
use crate::error::GatewayError;
use crate::hub::Gateway;
use crate::robot::Robot;
use crate::state::Update;

/// Most updates in one response message.
pub const MAX_BATCH: usize = 1024;
/// Response messages queued towards the client before the outbound task waits.
const RESPONSE_BUFFER: usize = 4;

/// The response stream of one call.
pub type Responses = mpsc::Receiver<Result<pb::ControlFleetResponse, Status>>;

/// Starts a ControlFleet call on `inbound`; its responses come out of the receiver.
pub fn start(
    gateway: Arc<Gateway>,
    principal: Principal,
    inbound: Streaming<pb::ControlFleetRequest>,
    shutdown: Shutdown,
) -> Responses {
    let (tx, rx) = mpsc::channel(RESPONSE_BUFFER);
    let (to_outbound, from_inbound) = mpsc::unbounded_channel();
    let session = Session {
        gateway,
        principal,
        controlled: HashMap::new(),
        outbound: to_outbound,
    };
    tokio::spawn(session.run(inbound, tx.clone(), shutdown.clone()));
    tokio::spawn(async move {
        let build = |updates| pb::ControlFleetResponse { updates };
        let stop = shutdown.wait_owned();
        batch::run_outbound(
            Outbound::default(),
            from_inbound,
            tx,
            MAX_BATCH,
            build,
            stop,
        )
        .await;
    });
    rx
}

/// What the inbound task tells the outbound one.
enum ToOutbound {
    /// Start streaming this robot: its current update, then its broadcast.
    Subscribe(String, Update, tokio::sync::broadcast::Receiver<Update>),
    Unsubscribe(String),
    /// A refusal to report.
    Error(pb::FleetUpdate),
}

/// The inbound side of one call.
struct Session {
    gateway: Arc<Gateway>,
    principal: Principal,
    /// The robots commanded on this stream, with the lease token of their last command.
    controlled: HashMap<String, (Arc<Robot>, String)>,
    outbound: mpsc::UnboundedSender<ToOutbound>,
}

impl Session {
    async fn run(
        mut self,
        mut inbound: Streaming<pb::ControlFleetRequest>,
        tx: mpsc::Sender<Result<pb::ControlFleetResponse, Status>>,
        shutdown: Shutdown,
    ) {
        let why = loop {
            let message = tokio::select! {
                message = inbound.message() => message,
                () = tx.closed() => break "was cancelled",
                () = shutdown.wait() => break "ended (gateway shutting down)",
            };
            match message {
                Ok(Some(request)) => self.apply(request),
                Ok(None) => break "ended",
                Err(_) => break "broke",
            }
        };
        for (id, (robot, token)) in self.controlled.drain() {
            tracing::debug!(robot = %id, principal = %self.principal.name, why, "fleet control over");
            robot.pilot_gone(&token, &format!("{why} (ControlFleet)"));
        }
    }

    fn apply(&mut self, request: pb::ControlFleetRequest) {
        let pb::ControlFleetRequest {
            subscribe,
            unsubscribe,
            commands,
            end_control,
        } = request;
        for (i, id) in subscribe.into_iter().enumerate() {
            match self.robot(&id, &format!("subscribe[{i}]")) {
                Ok(robot) => {
                    let (first, updates) = robot.subscribe();
                    let _ = self
                        .outbound
                        .send(ToOutbound::Subscribe(id, first, updates));
                }
                Err(e) => self.refuse(id, e),
            }
        }
        for id in unsubscribe {
            let _ = self.outbound.send(ToOutbound::Unsubscribe(id));
        }
        for (i, command) in commands.into_iter().enumerate() {
            let id = command.robot_id.clone();
            if let Err(e) = self.command(i, command) {
                if let Some((robot, token)) = self.controlled.remove(&id) {
                    robot.pilot_gone(&token, "ended with an error (ControlFleet)");
                }
                self.refuse(id, e);
            }
        }
        for id in end_control {
            if let Some((robot, token)) = self.controlled.remove(&id) {
                robot.pilot_gone(&token, "ended (end_control on ControlFleet)");
            }
        }
    }

    fn robot(&self, id: &str, field: &str) -> Result<Arc<Robot>, GatewayError> {
        rumbo_edge::check::id(field, id)?;
        self.gateway.get(id)
    }

    fn command(&mut self, i: usize, request: pb::ControlRequest) -> Result<(), GatewayError> {
        let pb::ControlRequest {
            robot_id,
            lease,
            command,
        } = request;
        let robot = self.robot(&robot_id, &format!("commands[{i}].robot_id"))?;
        self.principal.may_drive(&robot_id)?;
        let command = convert::command(command.as_ref(), &format!("commands[{i}].command"))?;
        if lease.is_empty() {
            return Err(GatewayError::invalid(
                format!("commands[{i}].lease"),
                "is required (the token from AcquireLease)",
            ));
        }
        robot.command_nowait(&lease, command)?;
        self.controlled.insert(robot_id, (robot, lease));
        Ok(())
    }

    fn refuse(&self, robot_id: String, error: GatewayError) {
        let status = Status::from(error);
        let _ = self.outbound.send(ToOutbound::Error(pb::FleetUpdate {
            robot_id,
            state: None,
            health: None,
            error: Some(rumbo_proto::common::v1::FleetError {
                code: status.code() as i32,
                message: status.message().to_owned(),
            }),
        }));
    }
}

/// The outbound side: the subscribed robots' updates; dropping a robot's sender in
/// `cancels` ends its subscription.
#[derive(Default)]
struct Outbound {
    cancels: HashMap<String, oneshot::Sender<()>>,
}

impl batch::Outbound for Outbound {
    type Order = ToOutbound;
    type Event = (String, Update);
    type Item = pb::FleetUpdate;

    fn order(
        &mut self,
        order: ToOutbound,
        merged: &mut SelectAll<BoxStream<'static, (String, Update)>>,
        batch: &mut Vec<pb::FleetUpdate>,
    ) {
        match order {
            ToOutbound::Subscribe(id, first, updates) => {
                if self.cancels.contains_key(&id) {
                    return;
                }
                batch.push(convert::fleet_update(&id, &first));
                let (cancel, cancelled) = oneshot::channel::<()>();
                self.cancels.insert(id.clone(), cancel);
                let stream = BroadcastStream::new(updates)
                    // A slow subscriber skips ahead (a lag is the only error).
                    .filter_map(|u| futures::future::ready(u.ok()))
                    .map(move |u| (id.clone(), u))
                    .take_until(cancelled)
                    .boxed();
                merged.push(stream);
            }
            ToOutbound::Unsubscribe(id) => {
                self.cancels.remove(&id);
            }
            ToOutbound::Error(update) => batch.push(update),
        }
    }

    fn event(&mut self, (id, update): (String, Update), batch: &mut Vec<pb::FleetUpdate>) {
        batch.push(convert::fleet_update(&id, &update));
    }
}
