//! `rumbo`: the command line of the rumbo navigation stack.

mod lab;
mod status;
mod up;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// rumbo — a navigation stack for differential-drive robots, as gRPC services.
///
/// The thesis's three levels (mission planner, navigator, pilot) and the robot side run as
/// five separate services: planner (50051), trajectory (50052), controller (50053),
/// gateway (50054) and simulator (50055).
#[derive(Debug, Parser)]
#[command(name = "rumbo", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Start all five services on this machine, wait until each is SERVING, print where
    /// they listen and stream their logs; Ctrl-C stops them all.
    Up(up::UpArgs),
    /// Show which of the five services are up (health check).
    Status(status::StatusArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(err) => {
            eprintln!("rumbo: cannot start the async runtime: {err}");
            return ExitCode::from(70);
        }
    };
    let result = runtime.block_on(async {
        match cli.command {
            Command::Up(args) => up::run(args).await,
            Command::Status(args) => status::run(args).await,
        }
    });
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("rumbo: {err:#}");
            ExitCode::FAILURE
        }
    }
}
