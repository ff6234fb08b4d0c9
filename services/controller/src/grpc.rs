//! The gRPC adapter of the pilot.

use rumbo_kit::rpc::{BoxStream, not_yet};
use rumbo_proto::controller::v1 as pb;
use tonic::{Request, Response, Status};

/// The handler of `rumbo.controller.v1.ControllerService`.
#[derive(Debug, Default, Clone)]
pub struct Handler;

const ISSUE: u32 = 7;

#[tonic::async_trait]
impl pb::controller_service_server::ControllerService for Handler {
    type FollowStream = BoxStream<pb::FollowResponse>;
    async fn follow(
        &self,
        _: Request<pb::FollowRequest>,
    ) -> Result<Response<Self::FollowStream>, Status> {
        Err(not_yet("ControllerService.Follow", ISSUE))
    }
    async fn step(
        &self,
        _: Request<pb::StepRequest>,
    ) -> Result<Response<pb::StepResponse>, Status> {
        Err(not_yet("ControllerService.Step", ISSUE))
    }
}
