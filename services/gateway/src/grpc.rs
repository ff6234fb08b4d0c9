//! The gRPC adapter of the robot gateway.

use rumbo_kit::rpc::{BoxStream, not_yet};
use rumbo_proto::gateway::v1 as pb;
use tonic::{Request, Response, Status, Streaming};

/// The handler of `rumbo.gateway.v1.RobotGatewayService`.
#[derive(Debug, Default, Clone)]
pub struct Handler;

const ISSUE: u32 = 6;

#[tonic::async_trait]
impl pb::robot_gateway_service_server::RobotGatewayService for Handler {
    async fn list_robots(
        &self,
        _: Request<pb::ListRobotsRequest>,
    ) -> Result<Response<pb::ListRobotsResponse>, Status> {
        Err(not_yet("RobotGatewayService.ListRobots", ISSUE))
    }
    async fn acquire_lease(
        &self,
        _: Request<pb::AcquireLeaseRequest>,
    ) -> Result<Response<pb::AcquireLeaseResponse>, Status> {
        Err(not_yet("RobotGatewayService.AcquireLease", ISSUE))
    }
    async fn release_lease(
        &self,
        _: Request<pb::ReleaseLeaseRequest>,
    ) -> Result<Response<pb::ReleaseLeaseResponse>, Status> {
        Err(not_yet("RobotGatewayService.ReleaseLease", ISSUE))
    }
    type StreamStateStream = BoxStream<pb::StreamStateResponse>;
    async fn stream_state(
        &self,
        _: Request<pb::StreamStateRequest>,
    ) -> Result<Response<Self::StreamStateStream>, Status> {
        Err(not_yet("RobotGatewayService.StreamState", ISSUE))
    }
    type ControlStream = BoxStream<pb::ControlResponse>;
    async fn control(
        &self,
        _: Request<Streaming<pb::ControlRequest>>,
    ) -> Result<Response<Self::ControlStream>, Status> {
        Err(not_yet("RobotGatewayService.Control", ISSUE))
    }
    async fn stop(
        &self,
        _: Request<pb::StopRequest>,
    ) -> Result<Response<pb::StopResponse>, Status> {
        Err(not_yet("RobotGatewayService.Stop", ISSUE))
    }
}
