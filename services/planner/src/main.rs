//! `rumbo-planner`: serves `rumbo.planner.v1.PlannerService`.

use std::process::ExitCode;

use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::config::NoSettings;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_planner::grpc::Handler;
use rumbo_proto::planner::v1::planner_service_server::PlannerServiceServer;

fn main() -> ExitCode {
    let descriptor = ServiceDescriptor {
        binary: "rumbo-planner",
        about: "The rumbo mission planner: shortest collision-free paths among grown polygons (gRPC).",
        section: "planner",
        env_prefix: "RUMBO_PLANNER_",
        server_defaults: ServerConfig {
            max_deadline: 300.0,
            ..ServerConfig::with_port(rumbo_planner::DEFAULT_PORT)
        },
    };
    rumbo_kit::run::<NoSettings, _, _>(descriptor, |ctx| async move {
        let server = PlannerServiceServer::new(Handler)
            .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new().add(server))
    })
}
