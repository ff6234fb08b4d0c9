//! `rumbo-planner`: serves `rumbo.planner.v1.PlannerService`.

use std::path::Path;
use std::process::ExitCode;

use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::config::ConfigError;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_planner::grpc::Handler;
use rumbo_planner::mission::MissionClients;
use rumbo_planner::planner::Planner;
use rumbo_planner::settings::PlannerSettings;
use rumbo_planner::store::MapStore;
use rumbo_planner::wire::server::planner_service_server::PlannerServiceServer;
use rumbo_proto::controller::v1::controller_service_client::ControllerServiceClient;
use rumbo_proto::gateway::v1::robot_gateway_service_client::RobotGatewayServiceClient;
use rumbo_proto::trajectory::v1::trajectory_service_client::TrajectoryServiceClient;

rumbo_kit::global_allocator!();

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
    rumbo_kit::run::<PlannerSettings, _, _>(descriptor, |ctx| async move {
        let settings = &ctx.config.service;
        let store = if settings.data_dir.is_empty() {
            tracing::warn!("planner.data_dir is empty: maps are kept in memory only");
            MapStore::in_memory()
        } else {
            let store = MapStore::open(Path::new(&settings.data_dir))
                .map_err(|e| ConfigError::new("planner.data_dir", e.to_string()))?;
            tracing::info!(data_dir = %settings.data_dir, maps = store.list().len(), "map store opened");
            store
        };
        // Every call of a mission carries its trace context (a no-op while traces are off).
        let lazy = |field: &str, address: &str, tls| {
            rumbo_kit::client::connect_lazy(address, tls)
                .map(rumbo_kit::trace::traced)
                .map_err(|e| ConfigError::new(format!("planner.{field}"), e.to_string()))
        };
        let gateway_token = rumbo_kit::client::bearer(&settings.gateway_token)
            .map_err(|m| ConfigError::new("planner.gateway_token", m))?;
        let clients = MissionClients {
            trajectory: TrajectoryServiceClient::new(lazy(
                "trajectory_address",
                &settings.trajectory_address,
                &settings.trajectory_tls,
            )?),
            controller: ControllerServiceClient::new(lazy(
                "controller_address",
                &settings.controller_address,
                &settings.controller_tls,
            )?),
            gateway: RobotGatewayServiceClient::new(lazy(
                "gateway_address",
                &settings.gateway_address,
                &settings.gateway_tls,
            )?),
            gateway_token,
        };
        rumbo_planner::cache::init_metrics();
        let handler = Handler::new(
            Planner::new(store, settings.cache_capacity),
            clients,
            settings.max_replans,
        );
        let server = PlannerServiceServer::new(handler)
            .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new().add(server))
    })
}
