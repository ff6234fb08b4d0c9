//! The gRPC adapter of the navigator: convert, call, map the error.

use rumbo_kit::rpc::blocking;
use rumbo_proto::trajectory::v1 as pb;
use tonic::{Request, Response, Status};

use crate::convert;
use crate::error::NavigatorError;
use crate::navigator;
use crate::settings::TrajectorySettings;
use rumbo_kit::auth::{Authenticator, Role};

/// The handler of `rumbo.trajectory.v1.TrajectoryService`.
#[derive(Debug, Clone)]
pub struct Handler {
    settings: TrajectorySettings,
    /// Who may call (role observer: the navigator computes, it drives nothing).
    auth: std::sync::Arc<Authenticator>,
}

impl Handler {
    /// A handler generating with `settings` (the sample limit and the clearance tolerance),
    /// checking callers with `auth`.
    pub fn new(settings: TrajectorySettings, auth: Authenticator) -> Self {
        Self {
            settings,
            auth: std::sync::Arc::new(auth),
        }
    }
}

/// The service's name in a failed task's INTERNAL status ([`rumbo_kit::rpc::blocking`]).
const SERVICE: &str = "navigator";

/// A `Generate` call: the request checked, the trajectory generated with the configured
/// `settings`, the response built. What the handler runs (and the fuzz target drives).
pub fn generate(
    req: &pb::GenerateRequest,
    settings: &TrajectorySettings,
) -> Result<pb::GenerateResponse, NavigatorError> {
    let query = convert::generate_query(req)?;
    let generated =
        navigator::generate(&query, settings.max_samples, settings.clearance_tolerance)?;
    Ok(convert::generate_response(&generated))
}

/// A `Reference` call: the request checked, the analytic curve sampled (at most
/// `max_samples`), the response built. What the handler runs (and the fuzz target drives).
pub fn reference(
    req: pb::ReferenceRequest,
    max_samples: usize,
) -> Result<pb::ReferenceResponse, NavigatorError> {
    let pb::ReferenceRequest {
        curve,
        duration,
        sample_period,
    } = req;
    let duration =
        rumbo_edge::check::positive_at_most("duration", duration, convert::MAX_DURATION, "s")?;
    let period = convert::sample_period(sample_period)?;
    let analytic = rumbo_edge::trajectory::reference_curve(curve.as_ref(), duration, "curve")?;
    let (samples, summary) = navigator::reference(analytic.as_ref(), period, max_samples)?;
    Ok(pb::ReferenceResponse {
        trajectory: Some(rumbo_proto::common::v1::Trajectory {
            samples: samples
                .iter()
                .map(rumbo_edge::trajectory::sample_pb)
                .collect(),
            segments: Vec::new(),
            pieces: Vec::new(),
            summary: Some(convert::summary_pb(&summary)),
            curve,
        }),
    })
}

#[tonic::async_trait]
impl pb::trajectory_service_server::TrajectoryService for Handler {
    async fn generate(
        &self,
        req: Request<pb::GenerateRequest>,
    ) -> Result<Response<pb::GenerateResponse>, Status> {
        self.auth.check(&req, Role::Observer)?;
        let req = req.into_inner();
        let settings = self.settings.clone();
        let response = blocking(SERVICE, move || generate(&req, &settings)).await?;
        Ok(Response::new(response))
    }

    async fn reference(
        &self,
        req: Request<pb::ReferenceRequest>,
    ) -> Result<Response<pb::ReferenceResponse>, Status> {
        self.auth.check(&req, Role::Observer)?;
        let req = req.into_inner();
        let max_samples = self.settings.max_samples;
        let response = blocking(SERVICE, move || reference(req, max_samples)).await?;
        Ok(Response::new(response))
    }
}
