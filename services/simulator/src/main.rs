//! `rumbo-simulator`: serves `rumbo.simulator.v1.SimulatorService`.

use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_proto::simulator::v1::simulator_service_server::SimulatorServiceServer;
use rumbo_simulator::grpc::Handler;
use rumbo_simulator::settings::SimulatorSettings;
use rumbo_simulator::world::World;

rumbo_kit::global_allocator!();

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
    rumbo_kit::run::<SimulatorSettings, _, _>(descriptor, |ctx| async move {
        let settings = &ctx.config.service;
        let world = Arc::new(World::new(settings.world()));
        // One ticker task advances every real-time robot.
        let period = Duration::from_secs_f64(1.0 / settings.tick_hz);
        let shutdown = ctx.shutdown.clone();
        tokio::spawn(
            world
                .clone()
                .run_ticker(period, async move { shutdown.wait().await }),
        );
        tracing::info!(
            tick_hz = settings.tick_hz,
            odometry_hz = settings.odometry_hz,
            "simulator ready"
        );
        let server = SimulatorServiceServer::new(Handler::new(world))
            .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new().add(server))
    })
}
