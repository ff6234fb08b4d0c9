//! `rumbo-bench missions` (issue #18): `Navigate` missions in rooms no repository map
//! fixes (`rumbo_geometry::rooms`: a wall with a doorway of 0.6–0.9 m and obstacles of
//! several shapes), each room's simulated AmigoBot spawned with the room's map (so touching
//! an obstacle stops it) at a random pose, some near a wall, lock-step; each mission to a
//! random goal pose (random heading) from where the last one ended. Prints arrivals,
//! collisions, the worst and mean deviation from the reference, the largest commanded v and
//! ω, and the mean time to goal beside the straight-line lower bound.
//!
//! With `--unmapped-boxes N` (issue #24) each mission's planned path gets N boxes of
//! 0.3 m put into the robot's simulated world (the simulator's PutObstacle) that the
//! planner's map lacks, and `--reactive` runs the missions with the pilot's reactive layer:
//! the table then also gives the driven length over the true shortest path around the
//! boxes.

use std::time::Instant;

use anyhow::{Context, Result};
use rumbo_geometry::rooms::{Rng, RoomSpec, room};
use rumbo_geometry::{ConfigSpace, Footprint, Polygon, WorkspaceMap};
use rumbo_lab::stack::{Lab, LabRobot, bin_dir};
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::simulator::v1 as sim;
use tokio_stream::StreamExt;

/// Arguments of `rumbo-bench missions`.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct MissionsArgs {
    /// Rooms (one robot each).
    #[arg(long, default_value_t = 10)]
    rooms: usize,
    /// Missions per room.
    #[arg(long, default_value_t = 20)]
    missions: usize,
    /// Seed of the rooms, poses and goals.
    #[arg(long, default_value_t = 18)]
    seed: u64,
    /// Safety margin around the planning footprint (m).
    #[arg(long, default_value_t = 0.0)]
    margin: f64,
    /// The missions' clearance (m); unset, the planner's default (0.05 m): the square's
    /// half-side equals the AmigoBot's radius along the axes, so a path along a wall
    /// without one runs at the wall.
    #[arg(long)]
    clearance: Option<f64>,
    /// Boxes (0.3 m) put on each mission's planned path into the simulated world only.
    #[arg(long, default_value_t = 0)]
    unmapped_boxes: usize,
    /// Run the missions with the pilot's reactive layer (its defaults).
    #[arg(long)]
    reactive: bool,
    /// Print every obstacle the missions sense, with the pilot's reason.
    #[arg(long)]
    verbose: bool,
}

/// The side of an unmapped box (m).
const BOX: f64 = 0.3;

/// Boxes at even fractions of `path` (its waypoints), each at least 0.8 m along the path
/// from both ends; fewer when the path is too short.
fn boxes_on(path: &[Point2], n: usize) -> Vec<Point2> {
    let length: f64 = path.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    (1..=n)
        .map(|k| length * k as f64 / (n + 1) as f64)
        .filter(|&s| s >= 0.8 && length - s >= 0.8)
        .filter_map(|s| {
            let mut left = s;
            path.windows(2).find_map(|w| {
                let d = (w[1] - w[0]).norm();
                if left <= d && d > 0.0 {
                    Some(w[0] + (w[1] - w[0]) * (left / d))
                } else {
                    left -= d;
                    None
                }
            })
        })
        .collect()
}

/// A box of side [`BOX`] about `c`, as the contract's polygon.
fn box_pb(c: Point2) -> common::Polygon {
    let h = BOX / 2.0;
    let v = |x, y| common::Vec2 { x, y };
    common::Polygon {
        points: vec![
            v(c.x - h, c.y - h),
            v(c.x + h, c.y - h),
            v(c.x + h, c.y + h),
            v(c.x - h, c.y + h),
        ],
    }
}

/// The AmigoBot's planning footprint (the square that bounds it at every heading) with a
/// margin (m).
fn square(margin: f64) -> Footprint {
    Footprint::polygon(Polygon::rectangle(-0.18, -0.18, 0.18, 0.18).expect("a square"))
        .with_margin(margin)
}

/// The same footprint as the planner receives it.
fn square_pb(margin: f64) -> common::Footprint {
    let v = |x, y| common::Vec2 { x, y };
    common::Footprint {
        shape: Some(common::footprint::Shape::Polygon(common::Polygon {
            points: vec![
                v(-0.18, -0.18),
                v(0.18, -0.18),
                v(0.18, 0.18),
                v(-0.18, 0.18),
            ],
        })),
        margin,
    }
}

fn map_pb(id: &str, m: &WorkspaceMap) -> common::Map {
    let polygon = |p: &Polygon| common::Polygon {
        points: p
            .vertices()
            .iter()
            .map(|v| common::Vec2 { x: v.x, y: v.y })
            .collect(),
    };
    common::Map {
        id: id.into(),
        bounds: Some(polygon(&m.bounds)),
        obstacles: m
            .obstacles
            .iter()
            .map(|(id, p)| common::Obstacle {
                id: id.clone(),
                polygon: Some(polygon(p)),
            })
            .collect(),
    }
}

/// A random pose in the room's free space (for the planning footprint), a third of them
/// within 0.25 m of a wall of the room.
fn free_pose(rng: &mut Rng, cs: &ConfigSpace, spec: &RoomSpec) -> (Point2, f64) {
    loop {
        let near_wall = rng.next_u64().is_multiple_of(3);
        let p = if near_wall {
            let t = rng.uniform(0.25, 0.45);
            match rng.next_u64() % 4 {
                0 => Point2::new(t, rng.uniform(0.3, spec.depth - 0.3)),
                1 => Point2::new(spec.width - t, rng.uniform(0.3, spec.depth - 0.3)),
                2 => Point2::new(rng.uniform(0.3, spec.width - 0.3), t),
                _ => Point2::new(rng.uniform(0.3, spec.width - 0.3), spec.depth - t),
            }
        } else {
            Point2::new(
                rng.uniform(0.2, spec.width - 0.2),
                rng.uniform(0.2, spec.depth - 0.2),
            )
        };
        if cs.is_free(p) && cs.signed_distance(p) > 0.02 {
            return (p, rng.uniform(-std::f64::consts::PI, std::f64::consts::PI));
        }
    }
}

#[derive(Default)]
struct Tally {
    missions: usize,
    arrived: usize,
    collided: usize,
    other: Vec<String>,
    worst: f64,
    mean_sum: f64,
    max_v: f64,
    max_omega: f64,
    time: f64,
    bound: f64,
    /// Missions with boxes that arrived: the driven length and the true shortest path
    /// around the boxes (m).
    driven: f64,
    shortest: f64,
    boxed: usize,
    boxes: usize,
    sensed: usize,
    /// Missions whose boxes left no way to the goal (taken away again).
    closed: usize,
}

/// Runs the benchmark and prints its table.
pub(crate) async fn run(args: MissionsArgs) -> Result<()> {
    let mut rng = Rng(args.seed);
    let spec = RoomSpec::default();
    let footprint = square(args.margin);
    let mut rooms = Vec::new();
    let mut robots = Vec::new();
    for k in 0..args.rooms {
        let map = room(&mut rng, &spec);
        let cs = ConfigSpace::build(&map, &footprint).context("the room's grown map")?;
        let (p, theta) = free_pose(&mut rng, &cs, &spec);
        let id = format!("room-{k}");
        robots.push(LabRobot {
            spawn: sim::SpawnRobotRequest {
                robot_id: id.clone(),
                initial_pose: Some(common::Pose2 {
                    x: p.x,
                    y: p.y,
                    theta,
                }),
                model: sim::Model::Dynamic as i32,
                input_mode: sim::InputMode::WheelSpeed as i32,
                clock: sim::Clock::Lockstep as i32,
                map: Some(map_pb(&id, &map)),
                ..Default::default()
            },
            pose_source: "truth",
        });
        rooms.push((id, map, cs, p));
    }
    println!(
        "rooms of {} m × {} m: a wall with a doorway of 0.6-0.9 m and {} obstacles; {} rooms × {} missions, seed {}; lock-step AmigoBot (0.3 m/s, 0.87 rad/s), spawned with the room's map; planning footprint the 0.18 m square + {} m, clearance {}",
        spec.width,
        spec.depth,
        spec.obstacles,
        args.rooms,
        args.missions,
        args.seed,
        args.margin,
        args.clearance
            .map_or("the planner's default".to_string(), |c| format!("{c} m"))
    );
    let lab = Lab::start(&bin_dir(), &robots, "warn").await?;
    let mut planner =
        pb::planner_service_client::PlannerServiceClient::new(lab.planner.channel.clone());
    let mut simulator =
        sim::simulator_service_client::SimulatorServiceClient::new(lab.simulator.channel.clone());
    let started = Instant::now();
    let mut tally = Tally::default();
    for (id, map, cs, start) in &rooms {
        planner
            .put_map(pb::PutMapRequest {
                map: Some(map_pb(id, map)),
            })
            .await?;
        let mut at = *start;
        for _ in 0..args.missions {
            let (goal, heading) = free_pose(&mut rng, cs, &spec);
            // The boxes: on the path the planner would take, in the simulated world only.
            let mut placed = Vec::new();
            let mut shortest = None;
            if args.unmapped_boxes > 0 {
                let plan = |map: pb::plan_request::MapSource| pb::PlanRequest {
                    map_source: Some(map),
                    start: Some(common::Vec2 { x: at.x, y: at.y }),
                    goal: Some(common::Vec2 {
                        x: goal.x,
                        y: goal.y,
                    }),
                    footprint: Some(square_pb(args.margin)),
                    omit_inflated_obstacles: true,
                    ..Default::default()
                };
                let path = planner
                    .plan(plan(pb::plan_request::MapSource::MapId(id.clone())))
                    .await?
                    .into_inner()
                    .path
                    .map(|p| p.waypoints)
                    .unwrap_or_default();
                let path: Vec<Point2> = path.iter().map(|p| Point2::new(p.x, p.y)).collect();
                let mut world = map_pb(id, map);
                for (k, c) in boxes_on(&path, args.unmapped_boxes).into_iter().enumerate() {
                    let obstacle = common::Obstacle {
                        id: format!("box-{k}"),
                        polygon: Some(box_pb(c)),
                    };
                    let put = simulator
                        .put_obstacle(sim::PutObstacleRequest {
                            robot_id: id.clone(),
                            obstacle: Some(obstacle.clone()),
                        })
                        .await;
                    if put.is_ok() {
                        placed.push(obstacle.id.clone());
                        world.obstacles.push(obstacle);
                    }
                }
                if !placed.is_empty() {
                    let around = planner
                        .plan(plan(pb::plan_request::MapSource::Map(world)))
                        .await?
                        .into_inner();
                    shortest = around.path.map(|p| p.length);
                    if shortest.is_none() {
                        // The boxes close the way (a doorway): not a mission of this bench.
                        for obstacle in placed.drain(..) {
                            simulator
                                .delete_obstacle(sim::DeleteObstacleRequest {
                                    robot_id: id.clone(),
                                    obstacle_id: obstacle,
                                })
                                .await?;
                        }
                        tally.closed += 1;
                    }
                }
            }
            let request = pb::NavigateRequest {
                robot_id: id.clone(),
                map_source: Some(pb::navigate_request::MapSource::MapId(id.clone())),
                goal: Some(common::Vec2 {
                    x: goal.x,
                    y: goal.y,
                }),
                goal_heading: Some(heading),
                footprint: Some(square_pb(args.margin)),
                clearance: args.clearance,
                reactive: args
                    .reactive
                    .then(rumbo_proto::controller::v1::ReactiveLayer::default),
                ..Default::default()
            };
            let mut events = planner.navigate(request).await?.into_inner();
            let mut last = None;
            let mut driven = 0.0;
            let mut previous: Option<Point2> = None;
            while let Some(e) = events.next().await {
                let e = e?;
                match e.event.as_ref().and_then(|e| e.event.as_ref()) {
                    Some(pb::mission_event::Event::Following(f)) => {
                        if let Some(c) = f.feedback.as_ref().and_then(|f| f.command.as_ref()) {
                            let (v, omega) = twist(c);
                            tally.max_v = tally.max_v.max(v.abs());
                            tally.max_omega = tally.max_omega.max(omega.abs());
                        }
                        if let Some(p) = f.feedback.as_ref().and_then(|f| f.pose.as_ref()) {
                            let p = Point2::new(p.x, p.y);
                            driven += previous.map_or(0.0, |q| (p - q).norm());
                            previous = Some(p);
                        }
                    }
                    Some(pb::mission_event::Event::Replanning(r))
                        if r.sensed_obstacle.is_some() =>
                    {
                        tally.sensed += 1;
                        if args.verbose {
                            eprintln!(
                                "{id}: at {at:?} to {goal:?}: sensed {:?} (reason {})",
                                r.sensed_obstacle, r.reason
                            );
                        }
                    }
                    _ => {}
                }
                last = e.event.and_then(|e| e.event);
            }
            for obstacle in &placed {
                simulator
                    .delete_obstacle(sim::DeleteObstacleRequest {
                        robot_id: id.clone(),
                        obstacle_id: obstacle.clone(),
                    })
                    .await?;
            }
            tally.boxes += placed.len();
            if let (Some(pb::mission_event::Event::Arrived(_)), Some(shortest)) = (&last, shortest)
            {
                tally.boxed += 1;
                tally.driven += driven;
                tally.shortest += shortest;
            }
            tally.missions += 1;
            match last {
                Some(pb::mission_event::Event::Arrived(a)) => {
                    tally.arrived += 1;
                    let m = a.result.and_then(|r| r.metrics).unwrap_or_default();
                    tally.worst = tally.worst.max(m.max_position_error);
                    tally.mean_sum += m.mean_distance;
                    tally.time += m.duration;
                    tally.bound += (goal - at).norm() / 0.3;
                    at = goal;
                }
                Some(pb::mission_event::Event::Failed(f)) => {
                    if f.reason.contains("collided") {
                        tally.collided += 1;
                        tally.other.push(format!("{id} (collided): {}", f.reason));
                    } else {
                        tally.other.push(format!("{id}: {}", f.reason));
                    }
                    // Start the next mission from a fresh free pose.
                    let (p, theta) = free_pose(&mut rng, cs, &spec);
                    simulator
                        .reset(sim::ResetRequest {
                            robot_id: id.clone(),
                            pose: Some(common::Pose2 {
                                x: p.x,
                                y: p.y,
                                theta,
                            }),
                        })
                        .await?;
                    at = p;
                }
                other => tally.other.push(format!("{id}: ended with {other:?}")),
            }
        }
    }
    lab.stop().await;
    let n = tally.arrived.max(1) as f64;
    println!();
    if args.unmapped_boxes > 0 {
        println!(
            "unmapped boxes: {} put on the paths ({} per mission asked; {} missions' boxes left no way and were taken away), reactive layer {}; {} obstacles sensed; arrived missions with boxes: driven {:.2} m over a true shortest path around the boxes of {:.2} m (×{:.3})",
            tally.boxes,
            args.unmapped_boxes,
            tally.closed,
            if args.reactive { "on" } else { "off" },
            tally.sensed,
            tally.driven,
            tally.shortest,
            tally.driven / tally.shortest.max(1e-9)
        );
    }
    println!(
        "| missions | arrived | collided | failed otherwise | worst deviation (m) | mean deviation (m) | max commanded v (m/s) | max commanded ω (rad/s) | mean time to goal (s) | straight-line bound (s) | wall time (s) |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    println!(
        "| {} | {} | {} | {} | {:.4} | {:.4} | {:.3} | {:.3} | {:.2} | {:.2} | {:.1} |",
        tally.missions,
        tally.arrived,
        tally.collided,
        tally.other.len() - tally.collided,
        tally.worst,
        tally.mean_sum / n,
        tally.max_v,
        tally.max_omega,
        tally.time / n,
        tally.bound / n,
        started.elapsed().as_secs_f64()
    );
    for reason in &tally.other {
        println!("- {reason}");
    }
    Ok(())
}

/// A command's twist on the AmigoBot (r = 0.05 m, b = 0.09 m).
fn twist(c: &common::MotionCommand) -> (f64, f64) {
    use common::motion_command::Command;
    match &c.command {
        Some(Command::Twist(t)) => (t.v, t.omega),
        Some(Command::WheelSpeeds(w)) => (
            0.05 * 0.5 * (w.left + w.right),
            0.05 * (w.right - w.left) / (2.0 * 0.09),
        ),
        _ => (0.0, 0.0),
    }
}
