//! `rumbo-gateway`: serves `rumbo.gateway.v1.RobotGatewayService`.

use std::process::ExitCode;

use rumbo_gateway::grpc::Handler;
use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::config::NoSettings;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_proto::gateway::v1::robot_gateway_service_server::RobotGatewayServiceServer;

fn main() -> ExitCode {
    let descriptor = ServiceDescriptor {
        binary: "rumbo-gateway",
        about: "The rumbo robot gateway: the one door to every robot (gRPC).",
        section: "gateway",
        env_prefix: "RUMBO_GATEWAY_",
        server_defaults: ServerConfig {
            max_deadline: 0.0,
            ..ServerConfig::with_port(rumbo_gateway::DEFAULT_PORT)
        },
    };
    rumbo_kit::run::<NoSettings, _, _>(descriptor, |ctx| async move {
        let server = RobotGatewayServiceServer::new(Handler)
            .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new().add(server))
    })
}
