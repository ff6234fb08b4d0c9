//! `rumbo-controller`: serves `rumbo.controller.v1.ControllerService`.

use std::process::ExitCode;

use std::sync::Arc;

use rumbo_controller::admission::Fleet;
use rumbo_controller::grpc::Handler;
use rumbo_controller::settings::ControllerSettings;
use rumbo_kit::app::ServiceDescriptor;
use rumbo_kit::{ServerConfig, ServiceSet};
use rumbo_proto::controller::v1::controller_service_server::ControllerServiceServer;

rumbo_kit::global_allocator!();

fn main() -> ExitCode {
    let descriptor = ServiceDescriptor {
        binary: "rumbo-controller",
        about: "The rumbo pilot: the thesis's trajectory-tracking laws in a closed loop (gRPC).",
        section: "controller",
        env_prefix: "RUMBO_CONTROLLER_",
        server_defaults: ServerConfig {
            max_deadline: 0.0,
            ..ServerConfig::with_port(rumbo_controller::DEFAULT_PORT)
        },
    };
    rumbo_kit::run::<ControllerSettings, _, _>(descriptor, |ctx| async move {
        let settings = &ctx.config.service;
        let auth = ctx.config.auth.authenticator("auth")?;
        ctx.config.auth.announce("rumbo-controller");
        let fleet = Fleet::new(settings, ctx.shutdown.clone())?;
        // The real-time loop's period and jitter (rumbo_kit::metrics::control_loop_tick).
        rumbo_kit::metrics::init_control_loop();
        tracing::info!(
            gateway = %settings.gateway_address,
            max_follows = settings.max_follows,
            recording_dir = %fleet.recordings().dir().map(|d| d.display().to_string()).unwrap_or_else(|| "off".into()),
            "controller ready"
        );
        let server = ControllerServiceServer::new(Handler::new(Arc::new(fleet), auth))
            .max_decoding_message_size(ctx.config.server.max_request_bytes);
        Ok(ServiceSet::new().add(server))
    })
}
