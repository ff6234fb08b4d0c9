//! The gRPC adapter of the planner.

use rumbo_kit::rpc::{BoxStream, not_yet};
use rumbo_proto::planner::v1 as pb;
use tonic::{Request, Response, Status};

/// The handler of `rumbo.planner.v1.PlannerService`.
#[derive(Debug, Default, Clone)]
pub struct Handler;

const ISSUE: u32 = 3;

#[tonic::async_trait]
impl pb::planner_service_server::PlannerService for Handler {
    async fn put_map(
        &self,
        _: Request<pb::PutMapRequest>,
    ) -> Result<Response<pb::PutMapResponse>, Status> {
        Err(not_yet("PlannerService.PutMap", ISSUE))
    }
    async fn get_map(
        &self,
        _: Request<pb::GetMapRequest>,
    ) -> Result<Response<pb::GetMapResponse>, Status> {
        Err(not_yet("PlannerService.GetMap", ISSUE))
    }
    async fn list_maps(
        &self,
        _: Request<pb::ListMapsRequest>,
    ) -> Result<Response<pb::ListMapsResponse>, Status> {
        Err(not_yet("PlannerService.ListMaps", ISSUE))
    }
    async fn delete_map(
        &self,
        _: Request<pb::DeleteMapRequest>,
    ) -> Result<Response<pb::DeleteMapResponse>, Status> {
        Err(not_yet("PlannerService.DeleteMap", ISSUE))
    }
    async fn plan(
        &self,
        _: Request<pb::PlanRequest>,
    ) -> Result<Response<pb::PlanResponse>, Status> {
        Err(not_yet("PlannerService.Plan", ISSUE))
    }
    type NavigateStream = BoxStream<pb::NavigateResponse>;
    async fn navigate(
        &self,
        _: Request<pb::NavigateRequest>,
    ) -> Result<Response<Self::NavigateStream>, Status> {
        Err(not_yet("PlannerService.Navigate", 8))
    }
}
