//! The gRPC adapter of the pilot: convert, call, map the error.

use std::sync::Arc;

use rumbo_kit::rpc::BoxStream;
use rumbo_proto::controller::v1 as pb;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status};

use rumbo_kit::auth::{Authenticator, Role, audit};

use crate::admission::Fleet;
use crate::convert::{self, FollowQuery, StepQuery};
use crate::error::ControllerError;
use rumbo_pilot::law;

/// The handler of `rumbo.controller.v1.ControllerService`.
#[derive(Debug, Clone)]
pub struct Handler {
    fleet: Arc<Fleet>,
    auth: Arc<Authenticator>,
}

impl Handler {
    /// A handler serving the Follows of `fleet` (and Steps, which need no fleet), checking
    /// callers with `auth`: Follow needs role pilot, Step observer.
    pub fn new(fleet: Arc<Fleet>, auth: Authenticator) -> Self {
        Self {
            fleet,
            auth: Arc::new(auth),
        }
    }
}

#[tonic::async_trait]
impl pb::controller_service_server::ControllerService for Handler {
    type FollowStream = BoxStream<pb::FollowResponse>;
    async fn follow(
        &self,
        req: Request<pb::FollowRequest>,
    ) -> Result<Response<Self::FollowStream>, Status> {
        let caller = self.auth.check(&req, Role::Pilot)?;
        let query = FollowQuery::check(req.get_ref(), self.fleet.recordings())?;
        let robot = query.robot_id.clone();
        let principal = caller.principal.clone();
        if let Err(e) = principal.may_drive(&robot) {
            audit(&principal, "follow", &robot, Some(&e.to_string()));
            return Err(e.into());
        }
        let responses = self.fleet.follow(query, caller).await;
        let refused = responses.as_ref().err().map(ToString::to_string);
        audit(&principal, "follow", &robot, refused.as_deref());
        Ok(Response::new(Box::pin(ReceiverStream::new(responses?))))
    }

    async fn step(
        &self,
        req: Request<pb::StepRequest>,
    ) -> Result<Response<pb::StepResponse>, Status> {
        self.auth.check(&req, Role::Observer)?;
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

    fn handler() -> Handler {
        let settings = crate::settings::ControllerSettings::default();
        let fleet = Fleet::new(&settings, rumbo_kit::Shutdown::new()).unwrap();
        Handler::new(Arc::new(fleet), rumbo_kit::auth::Authenticator::off())
    }

    #[tokio::test]
    async fn step_answers_and_names_bad_fields() {
        let h = handler();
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

    #[tokio::test]
    async fn follow_names_bad_fields_before_calling_the_gateway() {
        let h = handler();
        let line = rumbo_proto::common::v1::Trajectory {
            summary: Some(rumbo_proto::common::v1::TrajectorySummary {
                duration: 2.0,
                ..Default::default()
            }),
            curve: Some(rumbo_proto::common::v1::ReferenceCurve {
                curve: Some(rumbo_proto::common::v1::reference_curve::Curve::Line(
                    rumbo_proto::common::v1::Line {
                        start: None,
                        heading: 0.0,
                        speed: 0.2,
                    },
                )),
            }),
            ..Default::default()
        };
        let good = pb::FollowRequest {
            robot_id: "r".into(),
            trajectory: Some(line.clone()),
            ..Default::default()
        };
        let cases = [
            (
                pb::FollowRequest {
                    robot_id: String::new(),
                    ..good.clone()
                },
                "robot_id",
            ),
            (
                pb::FollowRequest {
                    trajectory: None,
                    ..good.clone()
                },
                "trajectory",
            ),
            (
                pb::FollowRequest {
                    trajectory: Some(rumbo_proto::common::v1::Trajectory::default()),
                    ..good.clone()
                },
                "trajectory",
            ),
            (
                pb::FollowRequest {
                    rate_hz: -1.0,
                    ..good.clone()
                },
                "rate_hz",
            ),
            (
                pb::FollowRequest {
                    rate_hz: 2000.0,
                    ..good.clone()
                },
                "rate_hz",
            ),
            (
                pb::FollowRequest {
                    goal_tolerance: f64::NAN,
                    ..good.clone()
                },
                "goal_tolerance",
            ),
            (
                pb::FollowRequest {
                    settle_time: -1.0,
                    ..good.clone()
                },
                "settle_time",
            ),
        ];
        for (req, field) in cases {
            let st = h.follow(Request::new(req)).await.err().expect("refused");
            assert_eq!(
                st.code(),
                Code::InvalidArgument,
                "{field}: {}",
                st.message()
            );
            assert!(st.message().starts_with(field), "{field}: {}", st.message());
        }
    }

    fn line_follow(recording_path: &str) -> pb::FollowRequest {
        pb::FollowRequest {
            robot_id: "r".into(),
            trajectory: Some(common::Trajectory {
                summary: Some(common::TrajectorySummary {
                    duration: 2.0,
                    ..Default::default()
                }),
                curve: Some(common::ReferenceCurve {
                    curve: Some(common::reference_curve::Curve::Line(common::Line {
                        start: None,
                        heading: 0.0,
                        speed: 0.2,
                    })),
                }),
                ..Default::default()
            }),
            recording_path: recording_path.into(),
            ..Default::default()
        }
    }

    #[tokio::test]
    async fn recordings_are_off_unless_a_directory_is_configured() {
        let st = handler()
            .follow(Request::new(line_follow("run.mcap")))
            .await
            .err()
            .expect("refused");
        assert_eq!(st.code(), Code::FailedPrecondition, "{}", st.message());
        assert!(
            st.message().starts_with("recording_path"),
            "{}",
            st.message()
        );
        assert!(
            st.message().contains("RUMBO_CONTROLLER_RECORDING_DIR"),
            "{}",
            st.message()
        );
    }

    #[tokio::test]
    async fn recording_names_outside_the_directory_are_refused_naming_the_value() {
        let dir = tempfile::tempdir().unwrap();
        let settings = crate::settings::ControllerSettings {
            recording_dir: dir.path().join("rec").display().to_string(),
            ..Default::default()
        };
        let fleet = Fleet::new(&settings, rumbo_kit::Shutdown::new()).unwrap();
        assert!(dir.path().join("rec").is_dir(), "created at start");
        let h = Handler::new(Arc::new(fleet), rumbo_kit::auth::Authenticator::off());
        for name in [
            "/etc/passwd",
            "../../../x.mcap",
            "a/../../x.mcap",
            "missing/x.mcap",
        ] {
            let st = h
                .follow(Request::new(line_follow(name)))
                .await
                .err()
                .expect("refused");
            assert_eq!(st.code(), Code::InvalidArgument, "{name}: {}", st.message());
            assert!(
                st.message().starts_with("recording_path"),
                "{}",
                st.message()
            );
            assert!(
                st.message().contains(&format!("{name:?}")),
                "{}",
                st.message()
            );
        }
    }
}
