//! The gRPC adapter of the simulator.

use rumbo_kit::rpc::{BoxStream, not_yet};
use rumbo_proto::simulator::v1 as pb;
use tonic::{Request, Response, Status, Streaming};

/// The handler of `rumbo.simulator.v1.SimulatorService`.
#[derive(Debug, Default, Clone)]
pub struct Handler;

const ISSUE: u32 = 5;

#[tonic::async_trait]
impl pb::simulator_service_server::SimulatorService for Handler {
    async fn spawn_robot(
        &self,
        _: Request<pb::SpawnRobotRequest>,
    ) -> Result<Response<pb::SpawnRobotResponse>, Status> {
        Err(not_yet("SimulatorService.SpawnRobot", ISSUE))
    }
    async fn delete_robot(
        &self,
        _: Request<pb::DeleteRobotRequest>,
    ) -> Result<Response<pb::DeleteRobotResponse>, Status> {
        Err(not_yet("SimulatorService.DeleteRobot", ISSUE))
    }
    async fn list_robots(
        &self,
        _: Request<pb::ListRobotsRequest>,
    ) -> Result<Response<pb::ListRobotsResponse>, Status> {
        Err(not_yet("SimulatorService.ListRobots", ISSUE))
    }
    async fn reset(
        &self,
        _: Request<pb::ResetRequest>,
    ) -> Result<Response<pb::ResetResponse>, Status> {
        Err(not_yet("SimulatorService.Reset", ISSUE))
    }
    type ConnectStream = BoxStream<pb::ConnectResponse>;
    async fn connect(
        &self,
        _: Request<Streaming<pb::ConnectRequest>>,
    ) -> Result<Response<Self::ConnectStream>, Status> {
        Err(not_yet("SimulatorService.Connect", ISSUE))
    }
}
