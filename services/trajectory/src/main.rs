//! `rumbo-trajectory`: serves `rumbo.trajectory.v1.TrajectoryService`.

use std::process::ExitCode;

use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_proto::trajectory::v1::trajectory_service_server::TrajectoryServiceServer;
use rumbo_trajectory::grpc::Handler;
use rumbo_trajectory::settings::TrajectorySettings;

rumbo_kit::global_allocator!();

fn main() -> ExitCode {
    let descriptor = ServiceDescriptor {
        binary: "rumbo-trajectory",
        about: "The rumbo navigator: time-parametrised cubic-spline references with exact derivatives (gRPC).",
        section: "trajectory",
        env_prefix: "RUMBO_TRAJECTORY_",
        server_defaults: ServerConfig {
            max_deadline: 300.0,
            ..ServerConfig::with_port(rumbo_trajectory::DEFAULT_PORT)
        },
    };
    rumbo_kit::run::<TrajectorySettings, _, _>(descriptor, |ctx| async move {
        let auth = ctx.config.auth.authenticator("auth")?;
        ctx.config.auth.announce("rumbo-trajectory");
        let handler = Handler::new(ctx.config.service.clone(), auth);
        let server = TrajectoryServiceServer::new(handler)
            .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new().add(server))
    })
}
