//! The gRPC adapter of the planner: convert, call, map the error.

use std::sync::Arc;

use rumbo_geometry::Cancel;
use rumbo_kit::rpc::{BoxStream, joined};
use rumbo_proto::planner::v1 as pb;
use rumbo_record::Recordings;
use tonic::{Request, Response, Status};
use tracing::Instrument;

use rumbo_kit::auth::{Authenticator, Role, audit};

use crate::compute::ComputeStage;
use crate::convert;
use crate::error::{MissionError, PlannerError};
use crate::mission::{self, MissionClients};
use crate::planner::{self, Planner};
use crate::wire::{self, EncodedObstacles, server};

/// The handler of `rumbo.planner.v1.PlannerService`.
#[derive(Clone)]
pub struct Handler {
    /// Who may call: Plan and map reads need role observer, Navigate pilot, map edits admin.
    auth: Arc<Authenticator>,
    planner: Arc<Planner>,
    clients: MissionClients,
    max_replans: u32,
    /// Where a Navigate's `recording_path` goes (`planner.recording_dir`), or off.
    recordings: Recordings,
    compute: ComputeStage,
    /// The encoded grown obstacles of the cached spaces.
    obstacles: Arc<EncodedObstacles>,
}

impl Handler {
    /// `clients` reach the services a mission drives; `max_replans` is the default number
    /// of re-plans after an abort for deviation; `recordings` where missions' recordings
    /// go. Plans run one per core at most ([`ComputeStage::per_core`]).
    pub fn new(
        planner: Planner,
        clients: MissionClients,
        max_replans: u32,
        auth: Authenticator,
        recordings: Recordings,
    ) -> Self {
        Self {
            auth: Arc::new(auth),
            obstacles: Arc::new(EncodedObstacles::new(planner.cache_capacity())),
            planner: Arc::new(planner),
            clients,
            max_replans,
            recordings,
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
        let caller = self.auth.check(&req, Role::Admin)?.principal;
        let pb::PutMapRequest { map } = req.into_inner();
        let map = map.ok_or_else(|| Status::from(PlannerError::invalid("map", "is required")))?;
        let raw = rumbo_edge::RawMap::from(&map);
        let planner = self.planner.clone();
        let id = raw.id.clone();
        // A caller who leaves while a large map is validated stops the validation.
        let check = self
            .compute
            .run_cancellable(move |cancel| planner.check_map_until(&raw, cancel));
        let stored = match joined(SERVICE, check).await {
            Ok(record) => self.planner.store_map(record).await.map_err(Status::from),
            Err(refused) => Err(refused),
        };
        let refused = stored.as_ref().err().map(|s| s.message().to_owned());
        audit(&caller, "put_map", &id, refused.as_deref());
        let stored = stored?;
        Ok(Response::new(pb::PutMapResponse {
            info: Some(convert::map_info(&stored)),
        }))
    }

    async fn get_map(
        &self,
        req: Request<pb::GetMapRequest>,
    ) -> Result<Response<pb::GetMapResponse>, Status> {
        self.auth.check(&req, Role::Observer)?;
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
        self.auth.check(&req, Role::Observer)?;
        let pb::ListMapsRequest {} = req.into_inner();
        let maps = self
            .planner
            .list_maps()
            .iter()
            .map(|record| convert::map_info(record))
            .collect();
        Ok(Response::new(pb::ListMapsResponse { maps }))
    }

    async fn delete_map(
        &self,
        req: Request<pb::DeleteMapRequest>,
    ) -> Result<Response<pb::DeleteMapResponse>, Status> {
        let caller = self.auth.check(&req, Role::Admin)?.principal;
        let pb::DeleteMapRequest { map_id } = req.into_inner();
        let deleted = self.planner.delete_map(&map_id).await.map_err(Status::from);
        let refused = deleted.as_ref().err().map(|s| s.message().to_owned());
        audit(&caller, "delete_map", &map_id, refused.as_deref());
        deleted?;
        Ok(Response::new(pb::DeleteMapResponse {}))
    }

    async fn plan(
        &self,
        req: Request<wire::PlanRequest>,
    ) -> Result<Response<wire::PlanResponse>, Status> {
        self.auth.check(&req, Role::Observer)?;
        let req = req.into_inner();
        let obstacles = self.obstacles.clone();
        let respond = move |report: &_, query: &_, output| {
            wire::plan_response(report, query, output, &obstacles)
        };
        // Dropped by the global layer at the deadline, or when the caller cancels or
        // disconnects: queued work is then dropped and a build stops once no caller of it
        // is left (docs/planner.md, "Callers who leave").
        let response = if req.on_stored_map() {
            // Converted here, and searched here too when its space is cached and the search
            // is short (docs/planner.md, "Quick plans").
            let (query, output) = convert::plan_query(&req, &self.planner, &Cancel::never())?;
            let work = planner::plan_prepared(&self.planner, &self.compute, query, output, respond);
            joined(SERVICE, work).await?
        } else {
            let work = planner::plan_in(
                &self.planner,
                &self.compute,
                move |planner, cancel| convert::plan_query(&req, planner, cancel),
                respond,
            );
            joined(SERVICE, work).await?
        };
        Ok(Response::new(response))
    }

    type NavigateStream = BoxStream<pb::NavigateResponse>;
    async fn navigate(
        &self,
        req: Request<pb::NavigateRequest>,
    ) -> Result<Response<Self::NavigateStream>, Status> {
        let caller = self.auth.check(&req, Role::Pilot)?;
        let principal = caller.principal.clone();
        let robot = req.get_ref().robot_id.clone();
        if let Err(e) = principal.may_drive(&robot) {
            audit(&principal, "navigate", &robot, Some(&e.to_string()));
            return Err(e.into());
        }
        let mission = mission::request::check(
            req.into_inner(),
            &self.planner,
            self.max_replans,
            &self.recordings,
            caller,
        )
        .map_err(MissionError::Refused);
        let refused = mission.as_ref().err().map(ToString::to_string);
        audit(&principal, "navigate", &robot, refused.as_deref());
        let mission = mission?;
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
