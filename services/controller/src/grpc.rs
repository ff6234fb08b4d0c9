//! The gRPC adapter of the pilot: convert, call, map the error.

use rumbo_kit::rpc::{BoxStream, not_yet};
use rumbo_proto::controller::v1 as pb;
use tonic::{Request, Response, Status};

use crate::convert::{self, StepQuery};
use crate::error::ControllerError;
use crate::law;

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
        req: Request<pb::StepRequest>,
    ) -> Result<Response<pb::StepResponse>, Status> {
        let q = StepQuery::try_from(&req.into_inner())?;
        let out = law::step(
            &q.spec,
            &q.state,
            &q.robot,
            &q.reference,
            &q.lookahead,
            q.dt,
        )
        .map_err(ControllerError::from_law)?;
        Ok(Response::new(convert::step_response(&out, q.dt)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pb::controller_service_server::ControllerService;
    use rumbo_proto::common::v1 as common;
    use tonic::Code;

    fn request() -> pb::StepRequest {
        pb::StepRequest {
            controller: None,
            state: None,
            robot: Some(common::RobotState {
                pose: Some(common::Pose2 {
                    x: 0.0,
                    y: -0.1,
                    theta: 0.0,
                }),
                ..Default::default()
            }),
            reference: Some(common::TrajectorySample {
                v: 0.3,
                dx: 0.3,
                ..Default::default()
            }),
            lookahead_reference: None,
            dt: 0.1,
        }
    }

    #[tokio::test]
    async fn step_answers_and_names_bad_fields() {
        let h = Handler;
        let ok = h.step(Request::new(request())).await.unwrap().into_inner();
        assert!(ok.state.unwrap().initialized);
        assert!(ok.command.unwrap().command.is_some());
        let bad = pb::StepRequest {
            dt: -1.0,
            ..request()
        };
        let st = h.step(Request::new(bad)).await.unwrap_err();
        assert_eq!(st.code(), Code::InvalidArgument);
        assert!(st.message().contains("dt"), "{}", st.message());
    }
}
