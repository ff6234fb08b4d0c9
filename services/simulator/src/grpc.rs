//! The gRPC adapter of the simulator: convert, call the [`World`], map the error.

use std::sync::Arc;

use rumbo_kit::rpc::BoxStream;
use rumbo_proto::simulator::v1 as pb;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status, Streaming};

use crate::convert::{self, ConnectMessage};
use crate::error::Error;
use crate::world::{self, Batch, ClockMode, Report, Subscription, World};

/// The handler of `rumbo.simulator.v1.SimulatorService`.
#[derive(Debug, Clone)]
pub struct Handler {
    world: Arc<World>,
}

impl Handler {
    /// The `SimulatorService` over `world`.
    pub fn new(world: Arc<World>) -> Self {
        Self { world }
    }
}

/// Responses buffered per Connect stream before the session waits for the client.
const OUT_BUFFER: usize = 256;

#[tonic::async_trait]
impl pb::simulator_service_server::SimulatorService for Handler {
    async fn spawn_robot(
        &self,
        req: Request<pb::SpawnRobotRequest>,
    ) -> Result<Response<pb::SpawnRobotResponse>, Status> {
        let (id, spec) = convert::spawn(req.into_inner())?;
        let robot_id = self.world.spawn(&id, spec)?;
        tracing::debug!(robot = %robot_id, "robot spawned");
        Ok(Response::new(pb::SpawnRobotResponse { robot_id }))
    }

    async fn delete_robot(
        &self,
        req: Request<pb::DeleteRobotRequest>,
    ) -> Result<Response<pb::DeleteRobotResponse>, Status> {
        let pb::DeleteRobotRequest { robot_id } = req.into_inner();
        self.world.delete(&robot_id)?;
        Ok(Response::new(pb::DeleteRobotResponse {}))
    }

    async fn list_robots(
        &self,
        req: Request<pb::ListRobotsRequest>,
    ) -> Result<Response<pb::ListRobotsResponse>, Status> {
        let pb::ListRobotsRequest { robot_ids } = req.into_inner();
        let robots = if robot_ids.is_empty() {
            self.world.list()
        } else {
            self.world.list_some(&robot_ids)
        };
        let robots = robots.iter().map(convert::robot_info).collect();
        Ok(Response::new(pb::ListRobotsResponse { robots }))
    }

    async fn reset(
        &self,
        req: Request<pb::ResetRequest>,
    ) -> Result<Response<pb::ResetResponse>, Status> {
        let pb::ResetRequest { robot_id, pose } = req.into_inner();
        let pose = convert::pose(pose.as_ref(), "pose")?;
        self.world.reset(&robot_id, pose)?;
        Ok(Response::new(pb::ResetResponse {}))
    }

    async fn put_obstacle(
        &self,
        req: Request<pb::PutObstacleRequest>,
    ) -> Result<Response<pb::PutObstacleResponse>, Status> {
        let pb::PutObstacleRequest { robot_id, obstacle } = req.into_inner();
        let (id, polygon) = convert::obstacle(obstacle.as_ref())?;
        self.world.put_obstacle(&robot_id, &id, polygon)?;
        Ok(Response::new(pb::PutObstacleResponse {}))
    }

    async fn delete_obstacle(
        &self,
        req: Request<pb::DeleteObstacleRequest>,
    ) -> Result<Response<pb::DeleteObstacleResponse>, Status> {
        let pb::DeleteObstacleRequest {
            robot_id,
            obstacle_id,
        } = req.into_inner();
        self.world.delete_obstacle(&robot_id, &obstacle_id)?;
        Ok(Response::new(pb::DeleteObstacleResponse {}))
    }

    type ConnectStream = BoxStream<pb::ConnectResponse>;

    async fn connect(
        &self,
        req: Request<Streaming<pb::ConnectRequest>>,
    ) -> Result<Response<Self::ConnectStream>, Status> {
        let inbound = req.into_inner();
        let (tx, rx) = mpsc::channel(OUT_BUFFER);
        tokio::spawn(session(self.world.clone(), inbound, tx));
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    type ConnectFleetStream = BoxStream<pb::ConnectFleetResponse>;

    async fn connect_fleet(
        &self,
        req: Request<Streaming<pb::ConnectFleetRequest>>,
    ) -> Result<Response<Self::ConnectFleetStream>, Status> {
        let responses = crate::fleet::start(self.world.clone(), req.into_inner());
        Ok(Response::new(Box::pin(ReceiverStream::new(responses))))
    }
}

type Out = mpsc::Sender<Result<pb::ConnectResponse, Status>>;

/// Sends `reports` (TRUTH only if asked for); false once the client has gone.
async fn forward(out: &Out, robot_id: &str, reports: &[Report], include_truth: bool) -> bool {
    for r in reports {
        if !include_truth && world::is_truth(r) {
            continue;
        }
        if out
            .send(Ok(convert::observation(robot_id, r)))
            .await
            .is_err()
        {
            return false;
        }
    }
    true
}

/// One Connect stream: the first message names the robot; then actuations and
/// subscription batches until the client goes, the robot is deleted or an error.
async fn session(world: Arc<World>, mut inbound: Streaming<pb::ConnectRequest>, out: Out) {
    let first = tokio::select! {
        _ = out.closed() => return,
        m = inbound.message() => m,
    };
    let (robot_id, first) = match first {
        Ok(Some(m)) => match convert::connect(m) {
            Ok(v) => v,
            Err(err) => return drop(out.send(Err(err.into())).await),
        },
        Ok(None) => {
            let err = Error::invalid(
                "robot_id",
                "the stream ended before its first message named a robot",
            );
            return drop(out.send(Err(err.into())).await);
        }
        Err(_) => return,
    };
    let (sub, rx) = match rumbo_edge::check::id("robot_id", &robot_id)
        .map_err(Error::from)
        .and_then(|()| world.subscribe(&robot_id))
    {
        Ok(v) => v,
        Err(err) => return drop(out.send(Err(err.into())).await),
    };
    tracing::debug!(robot = %robot_id, subscriber = sub.id, "connect stream opened");
    let result = serve(&world, &sub, rx, &robot_id, first, inbound, &out).await;
    world.unsubscribe(&sub);
    if let Err(status) = result {
        let _ = out.send(Err(status)).await;
    }
    tracing::debug!(robot = %robot_id, subscriber = sub.id, "connect stream closed");
}

/// Applies one message; false once the client has gone.
async fn apply(
    world: &World,
    sub: &Subscription,
    robot_id: &str,
    msg: ConnectMessage,
    include_truth: &mut bool,
    out: &Out,
) -> Result<bool, Status> {
    *include_truth = msg.include_truth;
    let Some((act, hold)) = msg.command else {
        return Ok(true);
    };
    let answer = world.actuate(sub, act, hold)?;
    Ok(forward(out, robot_id, &answer, *include_truth).await)
}

async fn serve(
    world: &World,
    sub: &Subscription,
    mut rx: mpsc::Receiver<Batch>,
    robot_id: &str,
    first: ConnectMessage,
    mut inbound: Streaming<pb::ConnectRequest>,
    out: &Out,
) -> Result<(), Status> {
    let mut include_truth = false;
    if !apply(world, sub, robot_id, first, &mut include_truth, out).await? {
        return Ok(());
    }
    let mut inbound_open = true;
    loop {
        tokio::select! {
            _ = out.closed() => return Ok(()),
            msg = inbound.message(), if inbound_open => match msg {
                Ok(Some(m)) => {
                    let (id, msg) = convert::connect(m)?;
                    if !id.is_empty() && id != robot_id {
                        return Err(Error::invalid(
                            "robot_id",
                            format!("{id:?}: this stream is connected to {robot_id:?}"),
                        ).into());
                    }
                    if !apply(world, sub, robot_id, msg, &mut include_truth, out).await? {
                        return Ok(());
                    }
                }
                Ok(None) => {
                    if sub.clock == ClockMode::Lockstep {
                        return Ok(());
                    }
                    inbound_open = false;
                }
                Err(_) => return Ok(()),
            },
            batch = rx.recv() => match batch {
                Some(batch) => {
                    if !forward(out, robot_id, &batch, include_truth).await {
                        return Ok(());
                    }
                }
                None => return Err(Error::RobotNotFound(robot_id.to_owned()).into()),
            },
        }
    }
}
