//! `rumbo status`: which services are up.

use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use rumbo_kit::client::{ConnectOptions, wait_serving};

use crate::lab::{DEFAULT_BASE_PORT, SERVICES, address};
use crate::output::outln;

#[derive(Debug, Args)]
pub(crate) struct StatusArgs {
    /// Host the services run on.
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Port of the planner; the others follow (trajectory +1, controller +2, gateway +3,
    /// simulator +4).
    #[arg(long, default_value_t = DEFAULT_BASE_PORT)]
    base_port: u16,
    /// How long to wait for each answer (s).
    #[arg(long, default_value_t = 1.0)]
    timeout: f64,
}

/// Prints one line per service; exits 0 when all five are SERVING, 1 otherwise.
pub(crate) async fn run(args: StatusArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.timeout.is_finite() && args.timeout > 0.0,
        "--timeout {}: must be > 0",
        args.timeout
    );
    let options = ConnectOptions {
        deadline: Duration::from_secs_f64(args.timeout),
        connect_timeout: Duration::from_secs_f64(args.timeout),
        ..Default::default()
    };
    let checks = SERVICES.iter().map(|service| {
        let options = options.clone();
        let addr = address(&args.host, args.base_port, service);
        async move {
            let addr = addr?;
            let state = match wait_serving(&addr, service.grpc, &options).await {
                Ok(_) => "SERVING".to_owned(),
                Err(err) => format!("down ({err})"),
            };
            anyhow::Ok((service.name, addr, state))
        }
    });
    let mut all_up = true;
    for result in futures::future::join_all(checks).await {
        let (name, addr, state) = result?;
        all_up &= state == "SERVING";
        outln!("{name:<11} {addr:<22} {state}")?;
    }
    Ok(if all_up {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
