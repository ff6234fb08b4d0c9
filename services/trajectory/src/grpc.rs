//! The gRPC adapter of the navigator.

use rumbo_kit::rpc::not_yet;
use rumbo_proto::trajectory::v1 as pb;
use tonic::{Request, Response, Status};

/// The handler of `rumbo.trajectory.v1.TrajectoryService`.
#[derive(Debug, Default, Clone)]
pub struct Handler;

const ISSUE: u32 = 4;

#[tonic::async_trait]
impl pb::trajectory_service_server::TrajectoryService for Handler {
    async fn generate(
        &self,
        _: Request<pb::GenerateRequest>,
    ) -> Result<Response<pb::GenerateResponse>, Status> {
        Err(not_yet("TrajectoryService.Generate", ISSUE))
    }
    async fn reference(
        &self,
        _: Request<pb::ReferenceRequest>,
    ) -> Result<Response<pb::ReferenceResponse>, Status> {
        Err(not_yet("TrajectoryService.Reference", ISSUE))
    }
}
