//! `rumbo-planner`: serves `rumbo.planner.v1.PlannerService`.

use std::path::Path;
use std::process::ExitCode;

use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::config::ConfigError;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_planner::grpc::Handler;
use rumbo_planner::planner::Planner;
use rumbo_planner::settings::PlannerSettings;
use rumbo_planner::store::MapStore;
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
        let handler = Handler::new(Planner::new(store, settings.cache_capacity));
        let server = PlannerServiceServer::new(handler)
            .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new().add(server))
    })
}
