//! `rumbo-planner`: serves `rumbo.planner.v1.PlannerService`.

use std::path::Path;
use std::process::ExitCode;

use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::config::ConfigError;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_planner::grpc::Handler;
use rumbo_planner::mission::MissionClients;
use rumbo_planner::planner::Planner;
use rumbo_planner::settings::{PlannerSettings, StoreKind};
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
        let store = match settings.store.kind {
            StoreKind::Etcd => MapStore::open_etcd(&settings.store)
                .await
                .map_err(|e| ConfigError::new("planner.store.endpoints", e.to_string()))?,
            StoreKind::Files if settings.data_dir.is_empty() => {
                tracing::warn!("planner.data_dir is empty: maps are kept in memory only");
                MapStore::in_memory()
            }
            StoreKind::Files => MapStore::open_files(Path::new(&settings.data_dir))
                .map_err(|e| ConfigError::new("planner.data_dir", e.to_string()))?,
        };
        tracing::info!(store = %store.describe(), maps = store.len(), "map store opened");
        let store_up = store.up();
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
        let recordings = rumbo_record::Recordings::open(
            &settings.recording_dir,
            rumbo_planner::settings::RECORDING_SETTING,
        )
        .map_err(|e| ConfigError::new("planner.recording_dir", e.to_string()))?;
        match recordings.dir() {
            Some(dir) => tracing::info!(recording_dir = %dir.display(), "missions may record"),
            None => tracing::info!(
                "planner.recording_dir is empty: missions are not recorded on the server"
            ),
        }
        rumbo_planner::cache::init_metrics();
        let auth = ctx.config.auth.authenticator("auth")?;
        ctx.config.auth.announce("rumbo-planner");
        rumbo_planner::planner::init_metrics();
        let handler = Handler::new(
            Planner::new(store, settings.cache_capacity)
                .with_max_map_vertices(settings.max_map_vertices),
            clients,
            settings.max_replans,
            auth,
            recordings,
        );
        let server = PlannerServiceServer::new(handler)
            .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new()
            .add(server)
            .component(rumbo_planner::STORE_HEALTH, store_up))
    })
}
