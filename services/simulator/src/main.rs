//! `rumbo-simulator`: serves `rumbo.simulator.v1.SimulatorService`.

use std::process::ExitCode;

use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::config::NoSettings;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_proto::simulator::v1::simulator_service_server::SimulatorServiceServer;
use rumbo_simulator::grpc::Handler;

fn main() -> ExitCode {
    let descriptor = ServiceDescriptor {
        binary: "rumbo-simulator",
        about: "The rumbo simulator: the thesis's vehicle model, many robots, lock-step or real time (gRPC).",
        section: "simulator",
        env_prefix: "RUMBO_SIMULATOR_",
        server_defaults: ServerConfig {
            max_deadline: 0.0,
            ..ServerConfig::with_port(rumbo_simulator::DEFAULT_PORT)
        },
    };
    rumbo_kit::run::<NoSettings, _, _>(descriptor, |ctx| async move {
        let server = SimulatorServiceServer::new(Handler)
            .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new().add(server))
    })
}
