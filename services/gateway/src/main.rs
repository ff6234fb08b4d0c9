//! `rumbo-gateway`: serves `rumbo.gateway.v1.RobotGatewayService`.

use std::process::ExitCode;
use std::sync::Arc;

use rumbo_gateway::grpc::Handler;
use rumbo_gateway::hub::Gateway;
use rumbo_gateway::settings::GatewaySettings;
use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_proto::gateway::v1::robot_gateway_service_server::RobotGatewayServiceServer;

rumbo_kit::global_allocator!();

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
    rumbo_kit::run::<GatewaySettings, _, _>(descriptor, |ctx| async move {
        let settings = &ctx.config.service;
        let auth = settings.authenticator(&ctx.config.auth)?;
        if ctx.config.auth.is_set() {
            ctx.config.auth.announce("rumbo-gateway");
        } else {
            settings.legacy_auth().announce("rumbo-gateway");
        }
        rumbo_gateway::lease::init_metrics();
        rumbo_gateway::watchdog::init_metrics();
        let gateway = Arc::new(Gateway::start(&settings.robots, &ctx.shutdown));
        tracing::info!(
            robots = settings.robots.len(),
            auth_off = auth.is_off(),
            "gateway ready"
        );
        let server =
            RobotGatewayServiceServer::new(Handler::new(gateway, auth, ctx.shutdown.clone()))
                .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new().add(server))
    })
}
