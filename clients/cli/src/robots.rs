//! `rumbo robots`: the robots a gateway serves.

use std::process::ExitCode;

use clap::Args;
use rumbo_proto::common::v1 as common;
use rumbo_proto::gateway::v1 as pb;
use rumbo_proto::gateway::v1::robot_gateway_service_client::RobotGatewayServiceClient;
use serde_json::json;

use crate::connect;
use crate::output::outln;

/// The default gateway address.
pub(crate) const DEFAULT_GATEWAY: &str = "127.0.0.1:50054";

const ROBOTS_EXAMPLES: &str = "\
Examples:
  rumbo robots                                   # the local gateway (`rumbo up` starts one)
  rumbo robots --gateway 10.0.0.5:50054 --token \"$RUMBO_TOKEN\"
  rumbo robots --json
  rumbo robots set-pose amigo 1.2,-0.5,1.5708     # the ARCOS robot stands there now

Columns: ID; BACKEND (simulator or arcos, a real robot); LINK (connected, connecting,
unavailable); CLOCK (realtime, or lockstep: time advances only with commands); LEASE (the
pilot that holds the robot, `-` when free); WATCHDOG (s without commands before the
gateway stops a real-time robot); COLLIDED; LIMITS (speed, turn rate, wheel speed);
COMMANDS (the modes it takes). Under a robot whose link ever failed, the last error and its
age. A gateway with tokens configured needs --token (role observer; pilot for set-pose).";

#[derive(Debug, Args)]
#[command(after_help = ROBOTS_EXAMPLES)]
pub(crate) struct RobotsArgs {
    /// Something to do to a robot (without one: list the robots).
    #[command(subcommand)]
    action: Option<RobotsAction>,
    /// Address of the robot gateway.
    #[arg(long, value_name = "ADDR", default_value = DEFAULT_GATEWAY, env = "RUMBO_GATEWAY", global = true)]
    gateway: String,
    /// Bearer token for the gateway (sent as `authorization: Bearer <token>`).
    #[arg(long, env = "RUMBO_TOKEN", hide_env_values = true, global = true)]
    token: Option<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// How long to try to reach the gateway (s).
    #[arg(long, default_value_t = 2.0, global = true)]
    timeout: f64,
}

#[derive(Debug, clap::Subcommand)]
enum RobotsAction {
    /// Places a robot in the map: it stands at X,Y (m) heading THETA (rad) now, and its
    /// odometry continues from there (an ARCOS robot; the gateway's SetPose, role pilot).
    SetPose {
        /// The robot's id.
        robot: String,
        /// Where it stands: X,Y,THETA (m, m, rad).
        #[arg(value_name = "X,Y,THETA", allow_hyphen_values = true, value_parser = parse_pose)]
        pose: [f64; 3],
    },
}

fn parse_pose(text: &str) -> Result<[f64; 3], String> {
    crate::map_file::parse_numbers::<3>(text, "X,Y,THETA", "1.2,-0.5,1.5708")
}

fn backend(b: i32) -> &'static str {
    match pb::Backend::try_from(b) {
        Ok(pb::Backend::Simulator) => "simulator",
        Ok(pb::Backend::Arcos) => "arcos",
        _ => "unspecified",
    }
}

fn link(l: i32) -> &'static str {
    match pb::LinkStatus::try_from(l) {
        Ok(pb::LinkStatus::Connecting) => "connecting",
        Ok(pb::LinkStatus::Connected) => "connected",
        Ok(pb::LinkStatus::Unavailable) => "unavailable",
        _ => "unspecified",
    }
}

fn clock(c: i32) -> &'static str {
    match pb::ClockMode::try_from(c) {
        Ok(pb::ClockMode::Realtime) => "realtime",
        Ok(pb::ClockMode::Lockstep) => "lockstep",
        _ => "unspecified",
    }
}

fn mode(m: i32) -> &'static str {
    match common::CommandMode::try_from(m) {
        Ok(common::CommandMode::WheelTorques) => "wheel-torques",
        Ok(common::CommandMode::WheelSpeeds) => "wheel-speeds",
        Ok(common::CommandMode::Twist) => "twist",
        _ => "unspecified",
    }
}

pub(crate) async fn run(args: RobotsArgs) -> anyhow::Result<ExitCode> {
    let channel = connect::channel("gateway", "--gateway", &args.gateway, args.timeout).await?;
    let mut client = RobotGatewayServiceClient::new(channel);
    if let Some(RobotsAction::SetPose { robot, pose }) = &args.action {
        let [x, y, theta] = *pose;
        let request = connect::with_token(
            tonic::Request::new(pb::SetPoseRequest {
                robot_id: robot.clone(),
                pose: Some(common::Pose2 { x, y, theta }),
            }),
            args.token.as_deref(),
        )?;
        client
            .set_pose(request)
            .await
            .map_err(|s| connect::status("gateway", s))?;
        outln!("{robot} placed at ({x}, {y}) heading {theta} rad")?;
        return Ok(ExitCode::SUCCESS);
    }
    let request = connect::with_token(
        tonic::Request::new(pb::ListRobotsRequest::default()),
        args.token.as_deref(),
    )?;
    let robots = client
        .list_robots(request)
        .await
        .map_err(|s| connect::status("gateway", s))?
        .into_inner()
        .robots;
    if args.json {
        let list: Vec<_> = robots
            .iter()
            .map(|r| {
                json!({
                    "robot_id": r.robot_id,
                    "backend": backend(r.backend),
                    "link": link(r.link),
                    "clock": clock(r.clock),
                    "lease_holder": r.lease_holder,
                    "watchdog": r.watchdog,
                    "collided": r.collided,
                    "capabilities": r.capabilities.iter().map(|&m| mode(m)).collect::<Vec<_>>(),
                    "limits": r.params.as_ref().map(|p| json!({
                        "max_speed": p.max_speed,
                        "max_turn_rate": p.max_turn_rate,
                        "max_wheel_speed": p.max_wheel_speed,
                        "max_wheel_torque": p.max_wheel_torque,
                    })),
                    "resolution": r.resolution.as_ref().map(|q| json!({
                        "wheel_speed": q.wheel_speed,
                        "speed": q.speed,
                        "turn_rate": q.turn_rate,
                    })),
                    "last_error": (!r.last_error.is_empty()).then(|| json!({
                        "message": r.last_error,
                        "age": r.last_error_age,
                    })),
                })
            })
            .collect();
        outln!("{:#}", json!({ "robots": list }))?;
        return Ok(ExitCode::SUCCESS);
    }
    if robots.is_empty() {
        outln!("the gateway at {} serves no robots", args.gateway)?;
        return Ok(ExitCode::SUCCESS);
    }
    outln!(
        "{:<20} {:<10} {:<12} {:<11} {:<16} {:>8}  {:<9} {:<26} COMMANDS",
        "ID",
        "BACKEND",
        "LINK",
        "CLOCK",
        "LEASE",
        "WATCHDOG",
        "COLLIDED",
        "LIMITS (m/s, rad/s, wheel)"
    )?;
    for r in &robots {
        let holder = if r.lease_holder.is_empty() {
            "-"
        } else {
            &r.lease_holder
        };
        let modes: Vec<&str> = r.capabilities.iter().map(|&m| mode(m)).collect();
        let limits = r.params.as_ref().map_or("-".to_owned(), |p| {
            format!("{} {} {}", p.max_speed, p.max_turn_rate, p.max_wheel_speed)
        });
        outln!(
            "{:<20} {:<10} {:<12} {:<11} {:<16} {:>7}s  {:<9} {:<26} {}",
            r.robot_id,
            backend(r.backend),
            link(r.link),
            clock(r.clock),
            holder,
            r.watchdog,
            if r.collided { "yes" } else { "no" },
            limits,
            modes.join(",")
        )?;
        if !r.last_error.is_empty() {
            outln!(
                "{:<20} last error {:.0} s ago: {}",
                "",
                r.last_error_age,
                r.last_error
            )?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
