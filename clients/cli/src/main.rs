//! `rumbo`: the command line of the rumbo navigation stack.

mod connect;
mod experiment;
mod experiment_figures;
mod lab;
mod map_file;
mod maps;
mod navigate;
mod output;
mod plan;
mod reset;
mod robots;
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
    /// Plan the shortest collision-free path on a map (visibility graph + Dijkstra or A*),
    /// print it and optionally draw it as SVG. Needs a running planner (`rumbo up`).
    Plan(plan::PlanArgs),
    /// Store, list, show and delete the planner's maps.
    Maps(maps::MapsArgs),
    /// List the robots a gateway serves: backend, link, clock, lease holder.
    Robots(robots::RobotsArgs),
    /// Send a robot to a goal: plan, smooth and follow (the mission planner's Navigate),
    /// with a live progress bar. Needs a running stack (`rumbo up`).
    Navigate(navigate::NavigateArgs),
    /// Put a simulated robot back at a pose, at rest and no longer collided.
    Reset(reset::ResetArgs),
    /// Run the thesis's experiments (E1 De Luca tracking, E2 potential tracking, E3 the
    /// full mission) through the five services, started here in lock-step mode; print the
    /// metrics beside the thesis's and write the figures.
    Experiment(experiment::ExperimentArgs),
}

rumbo_kit::global_allocator!();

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
            Command::Plan(args) => plan::run(args).await,
            Command::Maps(args) => maps::run(args).await,
            Command::Robots(args) => robots::run(args).await,
            Command::Experiment(args) => experiment::run(args).await,
            Command::Navigate(args) => navigate::run(args).await,
            Command::Reset(args) => reset::run(args).await,
        }
    });
    match result {
        Ok(code) => code,
        // The reader of our output has gone (`rumbo plan --json | head -1`): not a failure.
        Err(err) if output::is_closed(&err) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("rumbo: {err:#}");
            ExitCode::FAILURE
        }
    }
}
