//! The `main` of every rumbo server: flags, configuration, logging, bind, serve, signals.

use std::future::Future;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

use crate::config::{
    self, Config, ConfigError, FlagOverrides, LogFormat, ServerConfig, ServiceConfig,
};
use crate::serve::{ServeError, ServiceSet, serve};
use crate::shutdown::{Shutdown, TerminationSignal};
use crate::{metrics, realtime, telemetry, trace};

/// Exit code of a bad flag or configuration (EX_USAGE).
pub const EXIT_CONFIG: u8 = 64;
/// Exit code when the address cannot be bound (EX_UNAVAILABLE).
pub const EXIT_UNAVAILABLE: u8 = 69;
/// Exit code of a failure while serving (EX_SOFTWARE).
pub const EXIT_SOFTWARE: u8 = 70;

/// What distinguishes one service's binary from another's.
#[derive(Debug, Clone)]
pub struct ServiceDescriptor {
    /// Binary name, e.g. `rumbo-planner`.
    pub binary: &'static str,
    /// One line saying what it serves (for `--help`).
    pub about: &'static str,
    /// The configuration table of the service, e.g. `planner`.
    pub section: &'static str,
    /// Prefix of its environment variables, e.g. `RUMBO_PLANNER_`.
    pub env_prefix: &'static str,
    /// Its server defaults (default port, deadline cap).
    pub server_defaults: ServerConfig,
}

/// What a service's builder gets.
pub struct ServiceContext<S> {
    /// The validated configuration.
    pub config: Config<S>,
    /// Fires when the server starts draining.
    pub shutdown: Shutdown,
}

#[derive(Debug, Parser)]
struct Flags {
    /// A TOML configuration file ([server], [log] and the service's own table).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Address to listen on, host:port (port 0 picks a free one); overrides server.listen.
    #[arg(long, value_name = "ADDR")]
    listen: Option<String>,
    /// Log format; overrides log.format.
    #[arg(long, value_enum, value_name = "FORMAT")]
    log_format: Option<LogFormat>,
    /// Log filter (e.g. info, debug); overrides log.level. RUST_LOG wins over both.
    #[arg(long, value_name = "FILTER")]
    log_level: Option<String>,
}

/// Runs a server: parses flags, loads and validates the configuration (a bad one prints
/// what is wrong and exits 64), sets up logging (and trace export when `[telemetry]` or
/// `OTEL_EXPORTER_OTLP_ENDPOINT` names a collector), lets `build` make the services, binds,
/// serves Prometheus metrics when `server.metrics_address` is set (printing
/// `metrics on ADDR` on stderr), prints `listening on ADDR` on stdout, and serves until
/// SIGTERM or SIGINT, after which it drains, flushes the spans and exits 0.
pub fn run<S, F, Fut>(descriptor: ServiceDescriptor, build: F) -> ExitCode
where
    S: ServiceConfig,
    F: FnOnce(ServiceContext<S>) -> Fut,
    Fut: Future<Output = Result<ServiceSet, ConfigError>>,
{
    let command = <Flags as clap::CommandFactory>::command()
        .name(descriptor.binary)
        .about(descriptor.about)
        .after_help(format!(
            "Configuration: defaults < --config FILE < environment ({}<KEY>, '__' between nested keys) < flags.",
            descriptor.env_prefix
        ));
    let flags = match command
        .try_get_matches()
        .and_then(|m| <Flags as clap::FromArgMatches>::from_arg_matches(&m))
    {
        Ok(flags) => flags,
        Err(err) => {
            let code = if err.use_stderr() { EXIT_CONFIG } else { 0 };
            let _ = err.print();
            return ExitCode::from(code);
        }
    };
    let overrides = FlagOverrides {
        listen: flags.listen,
        log_format: flags.log_format,
        log_level: flags.log_level,
    };
    let config: Config<S> = match config::load(
        descriptor.section,
        descriptor.env_prefix,
        descriptor.server_defaults.clone(),
        flags.config.as_deref(),
        config::process_env(),
        &overrides,
    ) {
        Ok(config) => config,
        Err(err) => return config_failure(descriptor.binary, &err),
    };

    // Before the runtime exists, so that its threads inherit the policy.
    if config.server.realtime_priority > 0
        && let Err(err) = realtime::set_current_thread_fifo(config.server.realtime_priority)
    {
        let err = ConfigError::new(
            "server.realtime_priority",
            format!(
                "{}: cannot run under SCHED_FIFO ({err}); it needs root, CAP_SYS_NICE or an \
                 RLIMIT_RTPRIO of at least the priority",
                config.server.realtime_priority
            ),
        );
        return config_failure(descriptor.binary, &err);
    }
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(err) => {
            eprintln!(
                "{}: cannot start the async runtime: {err}",
                descriptor.binary
            );
            return ExitCode::from(EXIT_SOFTWARE);
        }
    };
    runtime.block_on(async move {
        // The OTLP exporter's channel lives on this runtime, so traces start here.
        let tracing_guard = match trace::start(descriptor.binary, &config.telemetry) {
            Ok(Some((guard, tracer))) => {
                telemetry::init_with(descriptor.binary, &config.log, Some(tracer));
                guard
            }
            Ok(None) => {
                telemetry::init(descriptor.binary, &config.log);
                trace::Tracing::off()
            }
            Err(message) => {
                return config_failure(
                    descriptor.binary,
                    &ConfigError::new("telemetry.otlp_endpoint", message),
                );
            }
        };
        if config.server.realtime_priority > 0 {
            tracing::info!(
                priority = config.server.realtime_priority,
                "real-time scheduling: every thread under SCHED_FIFO"
            );
        }
        // Watch for SIGTERM/SIGINT before anything can report SERVING.
        let mut signal = match TerminationSignal::install() {
            Ok(signal) => signal,
            Err(err) => {
                eprintln!("{}: cannot watch SIGTERM/SIGINT: {err}", descriptor.binary);
                return ExitCode::from(EXIT_SOFTWARE);
            }
        };
        let addr = match config.server.listen_addr() {
            Ok(addr) => addr,
            Err(err) => return config_failure(descriptor.binary, &err),
        };
        let metrics_addr = match config.server.metrics_addr() {
            Ok(addr) => addr,
            Err(err) => return config_failure(descriptor.binary, &err),
        };
        let server = config.server.clone();
        let shutdown = Shutdown::new();
        let services = match build(ServiceContext {
            config,
            shutdown: shutdown.clone(),
        })
        .await
        {
            Ok(services) => services,
            Err(err) => return config_failure(descriptor.binary, &err),
        };
        let listener = match tokio::net::TcpListener::bind(addr).await {
            Ok(listener) => listener,
            Err(err) => {
                eprintln!("{}: cannot listen on {addr}: {err}", descriptor.binary);
                return ExitCode::from(EXIT_UNAVAILABLE);
            }
        };
        if let Some(metrics_addr) = metrics_addr {
            let metrics_listener = match tokio::net::TcpListener::bind(metrics_addr).await {
                Ok(listener) => listener,
                Err(err) => {
                    eprintln!(
                        "{}: cannot serve metrics on {metrics_addr}: {err}",
                        descriptor.binary
                    );
                    return ExitCode::from(EXIT_UNAVAILABLE);
                }
            };
            let metrics_bound = metrics_listener
                .local_addr()
                .map(|a| a.to_string())
                .unwrap_or_else(|_| metrics_addr.to_string());
            tracing::info!(address = %metrics_bound, "serving metrics");
            // stderr, not stdout: stdout holds only the `listening on` line.
            eprintln!("metrics on {metrics_bound}");
            tokio::spawn(metrics::serve(metrics_listener));
        }
        let bound = listener
            .local_addr()
            .map(|a| a.to_string())
            .unwrap_or_else(|_| addr.to_string());
        tracing::info!(
            address = %bound,
            services = ?services.names(),
            tls = server.tls_mode(),
            "serving"
        );
        {
            let mut stdout = std::io::stdout().lock();
            let _ = writeln!(stdout, "listening on {bound}");
            let _ = stdout.flush();
        }
        let served = serve(
            listener,
            async move { signal.wait().await },
            shutdown,
            &server,
            services,
        )
        .await;
        tracing_guard.shutdown().await;
        match served {
            Ok(()) => ExitCode::SUCCESS,
            Err(ServeError::Config(err)) => config_failure(descriptor.binary, &err),
            Err(err) => {
                tracing::error!(error = %err, "server failed");
                ExitCode::from(EXIT_SOFTWARE)
            }
        }
    })
}

fn config_failure(binary: &str, err: &ConfigError) -> ExitCode {
    eprintln!("{binary}: invalid configuration: {err}");
    ExitCode::from(EXIT_CONFIG)
}
