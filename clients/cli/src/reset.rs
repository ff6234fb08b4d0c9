//! `rumbo reset`: put a simulated robot back at a pose (the simulator's Reset), at rest and
//! no longer collided — how a robot that touched an obstacle is cleared.

use std::process::ExitCode;

use clap::Args;
use rumbo_proto::common::v1 as common;
use rumbo_proto::simulator::v1 as sim;
use rumbo_proto::simulator::v1::simulator_service_client::SimulatorServiceClient;

use crate::connect;
use crate::map_file::parse_point;
use crate::output::outln;

const EXAMPLES: &str = "\
Examples:
  rumbo reset --robot amigo-1                    # back to where it was spawned
  rumbo reset --robot amigo-1 --to 1.2,0,3.1416  # at (1.2, 0) facing -x

A pose that collides is refused (INVALID_ARGUMENT).";

#[derive(Debug, Args)]
#[command(after_help = EXAMPLES)]
pub(crate) struct ResetArgs {
    /// The simulated robot's id.
    #[arg(long)]
    robot: String,
    /// The pose X,Y,THETA (m, m, rad, map frame). Default: the robot's initial pose.
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true)]
    to: Option<(f64, f64, f64)>,
    /// Address of the simulator.
    #[arg(
        long,
        value_name = "ADDR",
        default_value = "127.0.0.1:50055",
        env = "RUMBO_SIMULATOR"
    )]
    simulator: String,
    /// How long to try to reach the simulator (s).
    #[arg(long, default_value_t = 2.0)]
    timeout: f64,
}

/// Parses `X,Y,THETA`.
fn parse_pose(text: &str) -> Result<(f64, f64, f64), String> {
    let (xy, theta) = text
        .rsplit_once(',')
        .ok_or_else(|| format!("expected X,Y,THETA, found {text:?}"))?;
    let (x, y) = parse_point(xy)?;
    let theta: f64 = theta
        .trim()
        .parse()
        .map_err(|_| format!("{theta:?} is not a number (expected X,Y,THETA)"))?;
    if !theta.is_finite() {
        return Err(format!("THETA {theta} is not finite"));
    }
    Ok((x, y, theta))
}

pub(crate) async fn run(args: ResetArgs) -> anyhow::Result<ExitCode> {
    let channel =
        connect::channel("simulator", "--simulator", &args.simulator, args.timeout).await?;
    let request = sim::ResetRequest {
        robot_id: args.robot.clone(),
        pose: args.to.map(|(x, y, theta)| common::Pose2 { x, y, theta }),
    };
    SimulatorServiceClient::new(channel)
        .reset(request)
        .await
        .map_err(|s| connect::status("simulator", s))?;
    match args.to {
        Some((x, y, theta)) => outln!("{} reset at ({x}, {y}) facing {theta} rad", args.robot)?,
        None => outln!("{} reset at its initial pose", args.robot)?,
    }
    Ok(ExitCode::SUCCESS)
}
