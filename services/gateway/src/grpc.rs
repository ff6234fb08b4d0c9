//! The gRPC adapter of the robot gateway.

use std::sync::Arc;

use futures::StreamExt;
use rumbo_kit::Shutdown;
use rumbo_kit::rpc::BoxStream;
use rumbo_proto::gateway::v1 as pb;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::wrappers::errors::BroadcastStreamRecvError;
use tonic::{Request, Response, Status, Streaming};

use crate::auth::{Authenticator, Principal, Role};
use crate::convert;
use crate::error::GatewayError;
use crate::hub::Gateway;
use crate::robot::Robot;

/// The handler of `rumbo.gateway.v1.RobotGatewayService`.
#[derive(Debug, Clone)]
pub struct Handler {
    gateway: Arc<Gateway>,
    auth: Arc<Authenticator>,
    shutdown: Shutdown,
}

impl Handler {
    /// The `RobotGatewayService` over `gateway`, checking callers with `auth`, ending streams on `shutdown`.
    pub fn new(gateway: Arc<Gateway>, auth: Authenticator, shutdown: Shutdown) -> Self {
        Self {
            gateway,
            auth: Arc::new(auth),
            shutdown,
        }
    }

    fn authorize<T>(&self, request: &Request<T>, needed: Role) -> Result<Principal, GatewayError> {
        Ok(self.auth.check(request, needed)?.principal)
    }

    fn robot(&self, id: &str) -> Result<Arc<Robot>, GatewayError> {
        rumbo_edge::check::id("robot_id", id)?;
        self.gateway.get(id)
    }
}

#[tonic::async_trait]
impl pb::robot_gateway_service_server::RobotGatewayService for Handler {
    async fn list_robots(
        &self,
        request: Request<pb::ListRobotsRequest>,
    ) -> Result<Response<pb::ListRobotsResponse>, Status> {
        self.authorize(&request, Role::Observer)?;
        let pb::ListRobotsRequest { robot_ids } = request.into_inner();
        let robots = if robot_ids.is_empty() {
            self.gateway
                .robots()
                .map(|r| convert::robot_info(&r.info()))
                .collect()
        } else {
            let mut ids: Vec<&str> = robot_ids.iter().map(String::as_str).collect();
            ids.sort_unstable();
            ids.dedup();
            ids.into_iter()
                .filter_map(|id| self.gateway.get(id).ok())
                .map(|r| convert::robot_info(&r.info()))
                .collect()
        };
        Ok(Response::new(pb::ListRobotsResponse { robots }))
    }

    async fn acquire_lease(
        &self,
        request: Request<pb::AcquireLeaseRequest>,
    ) -> Result<Response<pb::AcquireLeaseResponse>, Status> {
        let principal = self.authorize(&request, Role::Pilot)?;
        let pb::AcquireLeaseRequest {
            robot_id,
            holder,
            ttl,
        } = request.into_inner();
        let robot = self.robot(&robot_id)?;
        let ttl = convert::lease_request(&holder, ttl)?;
        if let Err(e) = principal.may_drive(&robot_id) {
            rumbo_kit::auth::audit(&principal, "lease", &robot_id, Some(&e.to_string()));
            return Err(GatewayError::from(e).into());
        }
        // The lease names the person it was granted to, and the holder they gave.
        let holder = holder_of(&principal, &holder, self.auth.is_off());
        let lease = robot.acquire(&holder, ttl);
        let refused = lease.as_ref().err().map(ToString::to_string);
        rumbo_kit::auth::audit(&principal, "lease", &robot_id, refused.as_deref());
        let lease = lease?;
        Ok(Response::new(pb::AcquireLeaseResponse {
            lease: Some(convert::lease(&robot_id, &lease)),
        }))
    }

    async fn release_lease(
        &self,
        request: Request<pb::ReleaseLeaseRequest>,
    ) -> Result<Response<pb::ReleaseLeaseResponse>, Status> {
        self.authorize(&request, Role::Pilot)?;
        let pb::ReleaseLeaseRequest { robot_id, token } = request.into_inner();
        self.robot(&robot_id)?.release(&token)?;
        Ok(Response::new(pb::ReleaseLeaseResponse {}))
    }

    type StreamStateStream = BoxStream<pb::StreamStateResponse>;
    async fn stream_state(
        &self,
        request: Request<pb::StreamStateRequest>,
    ) -> Result<Response<Self::StreamStateStream>, Status> {
        self.authorize(&request, Role::Observer)?;
        let pb::StreamStateRequest { robot_id } = request.into_inner();
        let robot = self.robot(&robot_id)?;
        let (first, updates) = robot.subscribe();
        let first = convert::stream_update(&robot_id, &first);
        let shutdown = self.shutdown.wait_owned();
        let rest = tokio_stream::wrappers::BroadcastStream::new(updates).filter_map(move |u| {
            let robot_id = robot_id.clone();
            async move {
                match u {
                    Ok(u) => Some(Ok(convert::stream_update(&robot_id, &u))),
                    // A slow subscriber skips ahead.
                    Err(BroadcastStreamRecvError::Lagged(_)) => None,
                }
            }
        });
        let stream = tokio_stream::once(Ok(first))
            .chain(rest)
            .take_until(shutdown);
        Ok(Response::new(Box::pin(stream)))
    }

    type ControlStream = BoxStream<pb::ControlResponse>;
    async fn control(
        &self,
        request: Request<Streaming<pb::ControlRequest>>,
    ) -> Result<Response<Self::ControlStream>, Status> {
        let principal = self.authorize(&request, Role::Pilot)?;
        let inbound = request.into_inner();
        let (tx, rx) = mpsc::channel(16);
        let session = ControlSession {
            handler: self.clone(),
            principal,
            robot: None,
            token: String::new(),
        };
        tokio::spawn(session.run(inbound, tx));
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    type ControlFleetStream = BoxStream<pb::ControlFleetResponse>;
    async fn control_fleet(
        &self,
        request: Request<Streaming<pb::ControlFleetRequest>>,
    ) -> Result<Response<Self::ControlFleetStream>, Status> {
        let principal = self.authorize(&request, Role::Pilot)?;
        let responses = crate::fleet::start(
            self.gateway.clone(),
            principal,
            request.into_inner(),
            self.shutdown.clone(),
        );
        Ok(Response::new(Box::pin(ReceiverStream::new(responses))))
    }

    async fn stop(
        &self,
        request: Request<pb::StopRequest>,
    ) -> Result<Response<pb::StopResponse>, Status> {
        let principal = self.authorize(&request, Role::Pilot)?;
        let pb::StopRequest { robot_id } = request.into_inner();
        let robot = self.robot(&robot_id)?;
        if let Err(e) = principal.may_drive(&robot_id) {
            rumbo_kit::auth::audit(&principal, "stop", &robot_id, Some(&e.to_string()));
            return Err(GatewayError::from(e).into());
        }
        rumbo_kit::auth::audit(&principal, "stop", &robot_id, None);
        robot
            .stop(&format!("Stop by {:?}", principal.display()))
            .await?;
        Ok(Response::new(pb::StopResponse {}))
    }

    async fn set_pose(
        &self,
        request: Request<pb::SetPoseRequest>,
    ) -> Result<Response<pb::SetPoseResponse>, Status> {
        let principal = self.authorize(&request, Role::Pilot)?;
        let pb::SetPoseRequest { robot_id, pose } = request.into_inner();
        let robot = self.robot(&robot_id)?;
        let pose = rumbo_edge::pose(pose.as_ref(), "pose").map_err(GatewayError::from)?;
        if let Err(e) = principal.may_drive(&robot_id) {
            rumbo_kit::auth::audit(&principal, "set_pose", &robot_id, Some(&e.to_string()));
            return Err(GatewayError::from(e).into());
        }
        let placed = robot.set_pose(pose);
        let refused = placed.as_ref().err().map(ToString::to_string);
        rumbo_kit::auth::audit(&principal, "set_pose", &robot_id, refused.as_deref());
        placed?;
        Ok(Response::new(pb::SetPoseResponse {}))
    }
}

/// The holder a lease records: with auth on, the principal it was granted to (with the
/// service that asked for it), and the holder the caller gave when that says more.
fn holder_of(principal: &Principal, holder: &str, auth_off: bool) -> String {
    if auth_off || holder == principal.display() {
        holder.to_owned()
    } else if holder.is_empty() || holder == principal.name {
        principal.display()
    } else {
        format!("{holder} for {}", principal.display())
    }
}

/// One Control call: commands in order, each answered before the next is read.
struct ControlSession {
    handler: Handler,
    principal: Principal,
    /// The robot this stream commands (fixed by its first message).
    robot: Option<Arc<Robot>>,
    /// The lease token of the last accepted command.
    token: String,
}

impl ControlSession {
    async fn run(
        mut self,
        mut inbound: Streaming<pb::ControlRequest>,
        tx: mpsc::Sender<Result<pb::ControlResponse, Status>>,
    ) {
        let shutdown = self.handler.shutdown.clone();
        let why = loop {
            let message = tokio::select! {
                message = inbound.message() => message,
                () = tx.closed() => break "was cancelled",
                () = shutdown.wait() => break "ended (gateway shutting down)",
            };
            match message {
                Ok(Some(message)) => match self.handle(message).await {
                    Ok(reply) => {
                        if tx.send(Ok(reply)).await.is_err() {
                            break "was cancelled";
                        }
                    }
                    Err(err) => {
                        let _ = tx.send(Err(err.into())).await;
                        break "ended with an error";
                    }
                },
                Ok(None) => break "ended",
                Err(_) => break "broke",
            }
        };
        if let Some(robot) = &self.robot
            && !self.token.is_empty()
        {
            tracing::debug!(robot = robot.id(), principal = %self.principal.name, why, "control stream over");
            robot.pilot_gone(&self.token, why);
        }
    }

    async fn handle(
        &mut self,
        message: pb::ControlRequest,
    ) -> Result<pb::ControlResponse, GatewayError> {
        let pb::ControlRequest {
            robot_id,
            lease,
            command,
        } = message;
        let robot = match &self.robot {
            Some(robot) => {
                if !robot_id.is_empty() && robot_id != robot.id() {
                    return Err(GatewayError::invalid(
                        "robot_id",
                        format!(
                            "{robot_id:?}: this stream commands {:?}; open another stream for another robot",
                            robot.id()
                        ),
                    ));
                }
                robot.clone()
            }
            None => {
                let robot = self.handler.robot(&robot_id)?;
                self.principal.may_drive(&robot_id)?;
                self.robot = Some(robot.clone());
                robot
            }
        };
        let command = convert::command(command.as_ref(), "command")?;
        if lease.is_empty() {
            return Err(GatewayError::invalid(
                "lease",
                "is required (the token from AcquireLease)",
            ));
        }
        let update = robot.command(&lease, command).await?;
        self.token = lease;
        Ok(convert::control_update(robot.id(), &update))
    }
}
