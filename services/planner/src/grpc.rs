//! The gRPC adapter of the planner: convert, call, map the error.

use std::sync::Arc;

use rumbo_kit::rpc::{BoxStream, joined};
use rumbo_proto::planner::v1 as pb;
use tonic::{Request, Response, Status};
use tracing::Instrument;

use crate::compute::ComputeStage;
use crate::convert;
use crate::error::{MissionError, PlannerError};
use crate::mission::{self, MissionClients};
use crate::planner::Planner;
use crate::wire::{self, EncodedObstacles, server};

/// The handler of `rumbo.planner.v1.PlannerService`.
#[derive(Clone)]
pub struct Handler {
    planner: Arc<Planner>,
    clients: MissionClients,
    max_replans: u32,
    compute: ComputeStage,
    /// The encoded grown obstacles of the cached spaces.
    obstacles: Arc<EncodedObstacles>,
}

impl Handler {
    /// `clients` reach the services a mission drives; `max_replans` is the default number
    /// of re-plans after an abort for deviation. Plans run one per core at most
    /// ([`ComputeStage::per_core`]).
    pub fn new(planner: Planner, clients: MissionClients, max_replans: u32) -> Self {
        Self {
            obstacles: Arc::new(EncodedObstacles::new(planner.cache_capacity())),
            planner: Arc::new(planner),
            clients,
            max_replans,
            compute: ComputeStage::per_core(),
        }
    }
}

/// The service's name in a failed task's INTERNAL status ([`rumbo_kit::rpc::joined`]).
const SERVICE: &str = "planner";

#[tonic::async_trait]
impl server::planner_service_server::PlannerService for Handler {
    async fn put_map(
        &self,
        req: Request<pb::PutMapRequest>,
    ) -> Result<Response<pb::PutMapResponse>, Status> {
        let pb::PutMapRequest { map } = req.into_inner();
        let map = map.ok_or_else(|| Status::from(PlannerError::invalid("map", "is required")))?;
        let raw = rumbo_edge::RawMap::from(&map);
        let planner = self.planner.clone();
        let stored = joined(SERVICE, self.compute.run(move || planner.put_map(&raw))).await?;
        Ok(Response::new(pb::PutMapResponse {
            info: Some(convert::map_info(&stored)),
        }))
    }

    async fn get_map(
        &self,
        req: Request<pb::GetMapRequest>,
    ) -> Result<Response<pb::GetMapResponse>, Status> {
        let pb::GetMapRequest { map_id } = req.into_inner();
        let record = self.planner.get_map(&map_id)?;
        Ok(Response::new(pb::GetMapResponse {
            map: Some(convert::map(&record)),
            info: Some(convert::map_info(&record)),
        }))
    }

    async fn list_maps(
        &self,
        req: Request<pb::ListMapsRequest>,
    ) -> Result<Response<pb::ListMapsResponse>, Status> {
        let pb::ListMapsRequest {} = req.into_inner();
        let maps = self
            .planner
            .list_maps()
            .iter()
            .map(convert::map_info)
            .collect();
        Ok(Response::new(pb::ListMapsResponse { maps }))
    }

    async fn delete_map(
        &self,
        req: Request<pb::DeleteMapRequest>,
    ) -> Result<Response<pb::DeleteMapResponse>, Status> {
        let pb::DeleteMapRequest { map_id } = req.into_inner();
        let planner = self.planner.clone();
        joined(
            SERVICE,
            self.compute.run(move || planner.delete_map(&map_id)),
        )
        .await?;
        Ok(Response::new(pb::DeleteMapResponse {}))
    }

    async fn plan(
        &self,
        req: Request<pb::PlanRequest>,
    ) -> Result<Response<wire::PlanResponse>, Status> {
        let req = req.into_inner();
        let (planner, obstacles) = (self.planner.clone(), self.obstacles.clone());
        // The global layer's deadline still answers the caller on time, whether the work is
        // queued (it is then dropped) or running (it then finishes in the background).
        let work = self.compute.run(move || {
            let (query, output) = convert::plan_query(&req)?;
            let report = planner.plan(&query)?;
            Ok::<_, PlannerError>(wire::plan_response(&report, &query, output, &obstacles))
        });
        let response = joined(SERVICE, work).await?;
        Ok(Response::new(response))
    }

    type NavigateStream = BoxStream<pb::NavigateResponse>;
    async fn navigate(
        &self,
        req: Request<pb::NavigateRequest>,
    ) -> Result<Response<Self::NavigateStream>, Status> {
        let mission = mission::request::check(req.into_inner(), &self.planner, self.max_replans)
            .map_err(MissionError::Refused)?;
        let (events, stream) = tokio::sync::mpsc::channel(64);
        tracing::info!(robot = %mission.robot_id, goal = ?(mission.goal.x, mission.goal.y), "mission started");
        // The mission runs in the Navigate call's span: its calls to the navigator, the
        // pilot and the gateway are that span's children in a trace.
        tokio::spawn(
            mission::run(
                self.planner.clone(),
                self.compute.clone(),
                self.clients.clone(),
                mission,
                events,
            )
            .instrument(tracing::Span::current()),
        );
        Ok(Response::new(Box::pin(
            tokio_stream::wrappers::ReceiverStream::new(stream),
        )))
    }
}
