//! `rumbo navigate`: "robot, go to (x, y)" — the mission planner's Navigate, with a live
//! progress bar (progress, tracking error, speed) and a final summary; with `--foxglove`,
//! a live Foxglove view of the mission too (src/live.rs); with `--record FILE`, its MCAP
//! recording written here from the events (src/record.rs).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use futures::StreamExt;
use indicatif::{ProgressBar, ProgressStyle};
use rumbo_proto::planner::v1 as pb;

use crate::connect;
// src/live.rs, a module of this command's.
#[path = "live.rs"]
mod live;
// src/record.rs, likewise.
#[path = "record.rs"]
mod record;
use crate::map_file::{GridArgs, MapFile, Shape, Xy, parse_footprint, parse_point};
use crate::output::outln;

const EXAMPLES: &str = "Examples:
  rumbo up &                     # a local lab with the simulated robot amigo-1
  rumbo navigate --robot amigo-1 --map scenarios/maps/thesis.json --to -1,0
  rumbo navigate --robot amigo-1 --map scenarios/maps/thesis.json --to -1,0,1.57
                                 # and arrive facing +y (an in-place turn at the end)
  rumbo navigate --robot amigo-1 --map-id lab --to 1.5,0.5 --footprint square:0.18
  rumbo navigate --robot amigo-1 --map scenarios/maps/thesis.json --to -1,0 --foxglove
                                 # and open ws://127.0.0.1:8765 in Foxglove
  rumbo navigate --robot amigo-1 --map-id lab --to -1,0 --record mission.mcap
                                 # and write the mission's MCAP here (open it in Foxglove)

Exit status: 0 when the robot arrived, 1 when the mission failed or on an error.";

#[derive(Debug, Args)]
#[command(after_help = EXAMPLES)]
pub(crate) struct NavigateArgs {
    /// The robot, as the gateway names it (`rumbo robots` lists them).
    #[arg(long)]
    robot: String,
    /// Map file (benchmark or rumbo JSON, or a ROS map_server .yaml, as for `rumbo plan`).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "map_id",
        conflicts_with = "map_id"
    )]
    map: Option<PathBuf>,
    /// A map stored in the planner instead of a file.
    #[arg(long, value_name = "ID")]
    map_id: Option<String>,
    /// Where to go, X,Y (m, map frame), or the pose X,Y,THETA (THETA in rad: the robot
    /// arrives facing it, after an in-place turn). Default: the file's "goal".
    #[arg(long, value_name = "X,Y[,THETA]", value_parser = parse_pose, allow_hyphen_values = true)]
    to: Option<(Xy, Option<f64>)>,
    /// How close to THETA the robot must arrive (rad). Default 0.05.
    #[arg(long, value_name = "RAD", requires = "to")]
    heading_tolerance: Option<f64>,
    /// The robot's shape for planning: radius:R, square:H or polygon:x1,y1;... Default:
    /// the AmigoBot's square of half-side 0.18 m.
    #[arg(long, value_name = "SHAPE", value_parser = parse_footprint)]
    footprint: Option<Shape>,
    /// Extra safety distance around the footprint (m).
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    margin: f64,
    /// Room the path keeps from the grown obstacles where it can, for the pilot's tracking
    /// error (m). Default: the planner's (0.05).
    #[arg(long, value_name = "M")]
    clearance: Option<f64>,
    /// How far a goal inside a grown obstacle may move to the nearest free point (m).
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    goal_escape: f64,
    /// The pilot's reactive layer with its defaults: echoes of the robot's range sensors
    /// that the map lacks stop the robot, and the mission plans around them.
    #[arg(long)]
    reactive: bool,
    /// Address of the planner.
    #[arg(
        long,
        value_name = "ADDR",
        default_value = "127.0.0.1:50051",
        env = "RUMBO_PLANNER"
    )]
    planner: String,
    /// Bearer token (role pilot) for a stack with `[auth]` on: the planner passes it on to
    /// the gateway, the navigator and the pilot (docs/security.md).
    #[arg(long, env = "RUMBO_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// How long to try to reach the planner (s).
    #[arg(long, default_value_t = 2.0)]
    timeout: f64,
    /// Serve a live Foxglove view of the mission (Foxglove WebSocket protocol) on ADDR
    /// (without one, 127.0.0.1:8765):
    /// the robot's pose, the reference, the commands, the path and the map's obstacles, on
    /// the topics of the MCAP recordings. Port 0 picks a free one.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = live::DEFAULT_ADDR)]
    foxglove: Option<String>,
    /// Write the mission's MCAP recording to FILE on this machine (replaced if it exists),
    /// from the events the planner streams: the map's obstacles, each planned path, and
    /// the pose, reference and command of every step, on the topics of the planner's own
    /// recordings (no grown obstacles: the events do not carry them).
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    #[command(flatten)]
    grid: GridArgs,
}

/// Parses `X,Y` or `X,Y,THETA` (m, m, rad).
fn parse_pose(text: &str) -> Result<(Xy, Option<f64>), String> {
    match text.rsplit_once(',') {
        Some((xy, theta)) if xy.contains(',') => {
            let theta: f64 = theta.trim().parse().map_err(|_| {
                format!("{theta:?} is not a number (expected X,Y,THETA, e.g. 1.2,0,1.57)")
            })?;
            if !theta.is_finite() {
                return Err(format!("THETA {theta} is not finite"));
            }
            Ok((parse_point(xy)?, Some(theta)))
        }
        _ => Ok((parse_point(text)?, None)),
    }
}

pub(crate) async fn run(args: NavigateArgs) -> anyhow::Result<ExitCode> {
    let (map_source, file_goal) = match (&args.map, &args.map_id) {
        (Some(path), _) => {
            let file = MapFile::load(path, &args.grid)?;
            (
                pb::navigate_request::MapSource::Map(file.to_proto("navigate")),
                file.goal,
            )
        }
        (None, Some(id)) => (pb::navigate_request::MapSource::MapId(id.clone()), None),
        (None, None) => anyhow::bail!("give --map FILE or --map-id ID"),
    };
    let (goal, goal_heading) = args
        .to
        .or(file_goal.map(|g| (g, None)))
        .ok_or_else(|| anyhow::anyhow!("give --to X,Y (the map file has no goal)"))?;
    if args.heading_tolerance.is_some() && goal_heading.is_none() {
        anyhow::bail!("--heading-tolerance needs a heading: --to X,Y,THETA");
    }
    let channel = connect::channel("planner", "--planner", &args.planner, args.timeout).await?;
    let mut planner = pb::planner_service_client::PlannerServiceClient::new(channel);
    // The map for the views: the file, or the stored map (if the planner has none by that
    // id, Navigate says so).
    let view_map = match &map_source {
        pb::navigate_request::MapSource::Map(m) => Some(m.clone()),
        pb::navigate_request::MapSource::MapId(id)
            if args.foxglove.is_some() || args.record.is_some() =>
        {
            planner
                .get_map(connect::with_token(
                    tonic::Request::new(pb::GetMapRequest { map_id: id.clone() }),
                    args.token.as_deref(),
                )?)
                .await
                .ok()
                .and_then(|r| r.into_inner().map)
        }
        pb::navigate_request::MapSource::MapId(_) => None,
    };
    // Created before the robot moves, so that an unusable path fails first.
    let mut recording = match &args.record {
        Some(path) => Some(record::FileRecording::create(path, view_map.clone())?),
        None => None,
    };
    let mut view = match &args.foxglove {
        Some(addr) => {
            let view = live::LiveView::start(addr, view_map.as_ref()).await?;
            outln!("{}", view.banner())?;
            Some(view)
        }
        None => None,
    };
    let request = pb::NavigateRequest {
        robot_id: args.robot.clone(),
        map_source: Some(map_source),
        goal: Some(rumbo_proto::common::v1::Vec2 {
            x: goal.0,
            y: goal.1,
        }),
        footprint: args.footprint.as_ref().map(|f| f.to_proto(args.margin)),
        goal_heading,
        heading_tolerance: args.heading_tolerance,
        clearance: args.clearance,
        goal_escape: args.goal_escape,
        reactive: args
            .reactive
            .then(rumbo_proto::controller::v1::ReactiveLayer::default),
        ..Default::default()
    };
    let mut events = planner
        .navigate(connect::with_token(
            tonic::Request::new(request),
            args.token.as_deref(),
        )?)
        .await
        .map_err(|s| connect::status("planner", s))?
        .into_inner();

    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{bar:30}] {percent:>3}%  {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let mut outcome = ExitCode::FAILURE;
    while let Some(event) = events.next().await {
        let event = event.map_err(|s| connect::status("planner", s))?;
        use pb::mission_event::Event;
        match event.event.and_then(|e| e.event) {
            Some(Event::Planned(p)) => {
                let path = p.path.unwrap_or_default();
                if let Some(view) = &mut view {
                    view.planned(&path.waypoints);
                }
                if let Some(recording) = &mut recording {
                    recording.planned(&path.waypoints);
                }
                bar.println(format!(
                    "planned{}: {} waypoints, {:.3} m, {:.3} m clear of the grown obstacles",
                    if p.attempt > 0 {
                        format!(" (re-plan {})", p.attempt)
                    } else {
                        String::new()
                    },
                    path.waypoints.len(),
                    path.length,
                    p.clearance
                ));
            }
            Some(Event::TrajectoryReady(t)) => {
                let s = t.summary.unwrap_or_default();
                bar.println(format!(
                    "trajectory: {:.1} s, {:.3} m, top speed {:.2} m/s, min clearance {}",
                    s.duration,
                    s.length,
                    s.max_speed,
                    s.min_clearance
                        .map(|c| format!("{c:.3} m"))
                        .unwrap_or_else(|| "-".into())
                ));
            }
            Some(Event::Following(f)) => {
                if let Some(f) = f.feedback {
                    if let Some(view) = &mut view {
                        view.feedback(&f);
                    }
                    if let Some(recording) = &mut recording {
                        recording.feedback(&f);
                    }
                    let e = f.error.unwrap_or_default();
                    let v = f.reference.map(|r| r.v).unwrap_or_default();
                    bar.set_position((f.progress.clamp(0.0, 1.0) * 1000.0) as u64);
                    bar.set_message(format!(
                        "t {:6.2} s  error {:.3} m  speed {:.2} m/s",
                        f.t, e.position, v
                    ));
                }
            }
            Some(Event::Replanning(r)) => {
                let sensed = r.sensed_obstacle.as_ref().map_or(String::new(), |p| {
                    let n = p.points.len().max(1) as f64;
                    let (x, y) = p
                        .points
                        .iter()
                        .fold((0.0, 0.0), |(x, y), q| (x + q.x, y + q.y));
                    format!(
                        " (sensed obstacle added around ({:.2}, {:.2}))",
                        x / n,
                        y / n
                    )
                });
                bar.println(format!("re-planning: {}{sensed}", r.reason))
            }
            Some(Event::Arrived(a)) => {
                bar.finish_and_clear();
                let m = a.result.and_then(|r| r.metrics).unwrap_or_default();
                outln!(
                    "arrived in {:.1} s: max error {:.3} m, mean distance to the reference {:.3} m, max heading error {:.3} rad; at the end {:.3} m and {:.3} rad off",
                    m.duration,
                    m.max_position_error,
                    m.mean_distance,
                    m.max_heading_error,
                    m.final_position_error,
                    m.final_heading_error
                )?;
                outcome = ExitCode::SUCCESS;
            }
            Some(Event::Failed(f)) => {
                bar.finish_and_clear();
                outln!("mission failed: {}", f.reason)?;
            }
            None => {}
        }
    }
    if let Some(recording) = recording {
        let summary = recording.finish()?;
        outln!(
            "recorded {} messages to {}",
            summary.messages(),
            summary.path.display()
        )?;
    }
    Ok(outcome)
}
