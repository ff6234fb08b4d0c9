//! The mission (figure 2.5's top level, DESIGN.md section 2): plan from where the robot is,
//! have the navigator turn the path into a clamped, limit-respecting, clearance-checked
//! trajectory, have the pilot follow it, and tell the caller what happens. When the pilot
//! aborts because the robot deviated, plan again from where it is (a bounded number of
//! times). Dropping the caller's stream drops the pilot's stream, which makes the pilot
//! stop the robot.
//!
//! Recording (`recording_path`): the planner writes the mission's MCAP itself — the map's
//! obstacles and bounds, the grown obstacles and the path of each (re-)plan at the robot
//! time of the pose it planned from, then the pose, reference and command of every
//! Follow feedback it streams — and finishes the file whenever the mission ends (arrived,
//! failed, cancelled by the caller; a dropped mission task finishes it on drop).

use std::sync::Arc;
use std::time::{Duration, Instant};

use rumbo_geometry::{Algorithm, Footprint, PlanOutcome, Polygon};
use rumbo_kit::trace::TracedChannel;
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::gateway::v1 as gw;
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::trajectory::v1 as traj;
use rumbo_record::Recorder;
use tokio::sync::mpsc;
use tokio_stream::StreamExt;
use tonic::{Code, Status};

use crate::convert;
use crate::error::PlannerError;
use crate::planner::{MapSource, PlanQuery, Planner};

/// The services a mission drives, over channels that carry the mission's trace context
/// ([`rumbo_kit::trace::traced`]).
#[derive(Clone)]
pub struct MissionClients {
    pub trajectory: traj::trajectory_service_client::TrajectoryServiceClient<TracedChannel>,
    pub controller: ctl::controller_service_client::ControllerServiceClient<TracedChannel>,
    pub gateway: gw::robot_gateway_service_client::RobotGatewayServiceClient<TracedChannel>,
    /// `authorization` metadata for the gateway, if configured.
    pub gateway_token: Option<tonic::metadata::MetadataValue<tonic::metadata::Ascii>>,
}

/// The default planning footprint: the square of half-side 0.18 m that bounds the
/// AmigoBot at every heading (thesis section 2.7, figure 2.7; DESIGN.md section 5).
pub fn amigobot_footprint() -> Footprint {
    Footprint::polygon(Polygon::rectangle(-0.18, -0.18, 0.18, 0.18).expect("a square"))
}

/// The default motion limits of a mission (DESIGN.md section 5, MobileSim's AmigoBot
/// profile, with a gentler top speed).
pub fn default_limits() -> traj::Limits {
    traj::Limits {
        max_speed: 0.3,
        max_acceleration: 0.3,
        max_turn_rate: 0.87,
        max_wheel_speed: 10.0,
        wheel_radius: 0.05,
        half_track: 0.09,
    }
}

/// A validated Navigate request.
pub struct Mission {
    pub robot_id: String,
    pub map: MapSource,
    /// The map as the navigator receives it (inline), for its clearance check.
    pub map_pb: common::Map,
    pub goal: Point2,
    pub footprint: Footprint,
    pub footprint_pb: common::Footprint,
    pub algorithm: Algorithm,
    pub limits: traj::Limits,
    pub sample_period: f64,
    pub controller: Option<ctl::ControllerSpec>,
    pub rate_hz: f64,
    pub goal_tolerance: f64,
    pub max_replans: u32,
    /// The pilot's deviation bound (m); 0 = the pilot's default.
    pub max_position_error: f64,
    /// The mission's recording, created at validation (so an unwritable path is refused).
    pub recorder: Option<Recorder>,
}

fn square_pb() -> common::Footprint {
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
        margin: 0.0,
    }
}

/// Checks a Navigate request at the edge.
pub fn mission(
    req: pb::NavigateRequest,
    planner: &Planner,
    default_replans: u32,
) -> Result<Mission, PlannerError> {
    let pb::NavigateRequest {
        robot_id,
        map_source,
        goal,
        footprint,
        algorithm,
        limits,
        sample_period,
        controller,
        rate_hz,
        goal_tolerance,
        max_replans,
        recording_path,
        max_position_error,
    } = req;
    if robot_id.is_empty() {
        return Err(PlannerError::invalid("robot_id", "is required"));
    }
    let recording = if recording_path.is_empty() {
        None
    } else {
        Some(
            rumbo_record::check_path(&recording_path)
                .map_err(|e| PlannerError::invalid("recording_path", e.to_string()))?,
        )
    };
    let (map, map_pb) = match map_source {
        None => {
            return Err(PlannerError::invalid(
                "map_source",
                "one of map_id or map is required",
            ));
        }
        Some(pb::navigate_request::MapSource::MapId(id)) => {
            let record = planner.get_map(&id)?;
            (MapSource::Stored(id), convert::map(&record))
        }
        Some(pb::navigate_request::MapSource::Map(m)) => {
            (MapSource::Inline(rumbo_edge::map(&m, "map")?), m)
        }
    };
    let footprint_pb = footprint.unwrap_or_else(square_pb);
    let positive_or = |v: f64, default: f64, field: &str, max: f64| -> Result<f64, PlannerError> {
        if v == 0.0 {
            Ok(default)
        } else if v.is_finite() && v > 0.0 && v <= max {
            Ok(v)
        } else {
            Err(PlannerError::invalid(
                field,
                format!("{v} must be > 0 and at most {max} (0 = default {default})"),
            ))
        }
    };
    let mut mission = Mission {
        robot_id,
        map,
        map_pb,
        goal: rumbo_edge::point(goal.as_ref(), "goal")?,
        footprint: rumbo_edge::footprint(Some(&footprint_pb), "footprint")?,
        footprint_pb,
        algorithm: convert::algorithm(algorithm)?,
        limits: limits.unwrap_or_else(default_limits),
        sample_period: positive_or(sample_period, 0.1, "sample_period", 10.0)?,
        controller,
        rate_hz: positive_or(rate_hz, 10.0, "rate_hz", 1000.0)?,
        goal_tolerance: positive_or(goal_tolerance, 0.05, "goal_tolerance", 10.0)?,
        max_replans: max_replans.unwrap_or(default_replans).min(100),
        max_position_error: if max_position_error == 0.0 {
            0.0
        } else {
            positive_or(max_position_error, 1.0, "max_position_error", 100.0)?
        },
        recorder: None,
    };
    // Created last, so that a request refused for another field leaves no file.
    if let Some(path) = recording {
        mission.recorder = Some(
            Recorder::create(&path)
                .map_err(|e| PlannerError::invalid("recording_path", e.to_string()))?,
        );
    }
    Ok(mission)
}

/// Why a pilot's abort allows a re-plan: the robot deviated (not a lost link).
pub fn is_deviation(result: &ctl::FollowResult) -> bool {
    result.status() == ctl::FollowStatus::Aborted && result.reason.starts_with("tracking error")
}

type Events = mpsc::Sender<Result<pb::NavigateResponse, Status>>;

struct Run {
    started: Instant,
    events: Events,
}

impl Run {
    /// Sends an event; `false` when the caller has gone (the mission then ends, which drops
    /// the pilot's stream and so stops the robot).
    async fn send(&self, event: pb::mission_event::Event) -> bool {
        let event = pb::MissionEvent {
            elapsed: self.started.elapsed().as_secs_f64(),
            event: Some(event),
        };
        self.events
            .send(Ok(pb::NavigateResponse { event: Some(event) }))
            .await
            .is_ok()
    }

    async fn fail(&self, reason: String, result: Option<ctl::FollowResult>) {
        tracing::warn!(%reason, "mission failed");
        self.send(pb::mission_event::Event::Failed(pb::MissionFailed {
            reason,
            result,
        }))
        .await;
    }
}

/// The robot's current pose, from the gateway's state stream. A lock-step robot's state at
/// the gateway is that of its last command (its clock only advances with commands): none
/// after a spawn, and a stale one after the simulator has reset (moved) it. So for a
/// lock-step robot, and for any robot without a state yet, the mission asks the gateway to
/// stop it first — always safe, and the robot is about to be driven anyway — which
/// produces the state after a short stop.
async fn robot_pose(
    clients: &MissionClients,
    robot_id: &str,
) -> Result<(common::Pose2, f64), Status> {
    let mut gateway = clients.gateway.clone();
    let token = clients.gateway_token.clone();
    let id = robot_id.to_owned();
    tokio::time::timeout(Duration::from_secs(5), async move {
        let request = rumbo_kit::client::authorized(
            gw::StreamStateRequest {
                robot_id: id.clone(),
            },
            token.as_ref(),
            None,
        );
        let robots = gateway
            .list_robots(rumbo_kit::client::authorized(
                gw::ListRobotsRequest {
                    robot_ids: vec![id.clone()],
                },
                token.as_ref(),
                None,
            ))
            .await?
            .into_inner()
            .robots;
        let lockstep = robots
            .iter()
            .any(|r| r.robot_id == id && r.clock() == gw::ClockMode::Lockstep);
        // A Stop makes a lock-step robot report a fresh state (its clock advances by the
        // stop's hold); a real-time robot is asked only if no state comes by itself.
        let stop = || {
            rumbo_kit::client::authorized(
                gw::StopRequest {
                    robot_id: id.clone(),
                },
                token.as_ref(),
                None,
            )
        };
        if lockstep {
            gateway.stop(stop()).await?;
        }
        let mut states = gateway.stream_state(request).await?.into_inner();
        let mut asked = lockstep;
        loop {
            let msg = states
                .next()
                .await
                .unwrap_or_else(|| Err(Status::unavailable("the gateway's state stream ended")))?;
            if let Some(state) = msg.state
                && let Some(pose) = state.pose
            {
                return Ok((pose, state.t));
            }
            if !asked {
                asked = true;
                gateway.stop(stop()).await?;
            }
        }
    })
    .await
    .map_err(|_| {
        Status::unavailable(format!(
            "no pose of robot {robot_id:?} from the gateway within 5 s"
        ))
    })?
}

/// Runs a mission to its end, sending events as they happen, and finishes its recording.
pub async fn run(
    planner: Arc<Planner>,
    clients: MissionClients,
    mut mission: Mission,
    events: Events,
) {
    let mut recorder = mission.recorder.take();
    drive(planner, clients, mission, events, &mut recorder).await;
    if let Some(recorder) = recorder {
        match recorder.finish() {
            Ok(summary) => {
                tracing::info!(path = %summary.path.display(), messages = summary.messages(), "recording finished")
            }
            Err(e) => tracing::warn!(error = %e, "recording failed"),
        }
    }
}

async fn drive(
    planner: Arc<Planner>,
    clients: MissionClients,
    mission: Mission,
    events: Events,
    recorder: &mut Option<Recorder>,
) {
    let run = Run {
        started: Instant::now(),
        events,
    };
    let mut attempt = 0;
    loop {
        // 1. Plan from where the robot is.
        let (pose, t_pose) = match robot_pose(&clients, &mission.robot_id).await {
            Ok(p) => p,
            Err(status) => {
                return run
                    .fail(
                        format!(
                            "cannot read the pose of robot {:?}: {}",
                            mission.robot_id,
                            status.message()
                        ),
                        None,
                    )
                    .await;
            }
        };
        let query = PlanQuery {
            map: mission.map.clone(),
            start: Point2::new(pose.x, pose.y),
            goal: mission.goal,
            footprint: mission.footprint.clone(),
            algorithm: mission.algorithm,
        };
        let plan = {
            let planner = planner.clone();
            tokio::task::spawn_blocking(move || {
                planner.plan(&query).map(|r| {
                    (
                        convert::plan_response(&r, &query, convert::Output::default()),
                        r.outcome,
                    )
                })
            })
            .await
        };
        let (response, outcome) = match plan {
            Ok(Ok(r)) => r,
            Ok(Err(err)) => return run.fail(format!("planning failed: {err}"), None).await,
            Err(err) => return run.fail(format!("planning task failed: {err}"), None).await,
        };
        if let Some(recorder) = recorder.as_mut() {
            if attempt == 0 {
                rumbo_record::proto::map(recorder, t_pose, &mission.map_pb);
            }
            rumbo_record::proto::grown(recorder, t_pose, &response.inflated_obstacles);
        }
        let path = match outcome {
            PlanOutcome::Found { .. } => response.path.clone().expect("a found plan has a path"),
            PlanOutcome::NoPath { reason } => {
                return run
                    .fail(format!("no path to the goal: {reason}"), None)
                    .await;
            }
        };
        if let Some(recorder) = recorder.as_mut() {
            rumbo_record::proto::path(recorder, t_pose, &path.waypoints);
        }
        if !run
            .send(pb::mission_event::Event::Planned(pb::MissionPlanned {
                path: Some(path.clone()),
                stats: response.stats,
                attempt,
            }))
            .await
        {
            return;
        }

        // 2. A clamped, limit-respecting, clearance-checked trajectory.
        let generate = traj::GenerateRequest {
            waypoints: path.waypoints.clone(),
            timing: Some(traj::generate_request::Timing::Limits(mission.limits)),
            spline: traj::SplineType::Clamped as i32,
            knot_spacing: traj::KnotSpacing::ChordLength as i32,
            sample_period: mission.sample_period,
            map: Some(mission.map_pb.clone()),
            footprint: Some(mission.footprint_pb.clone()),
            clearance_policy: traj::ClearancePolicy::Repair as i32,
            merge_repeated_waypoints: true,
        };
        let generated = match clients.trajectory.clone().generate(generate).await {
            Ok(r) => r.into_inner(),
            Err(status) => {
                return run
                    .fail(
                        format!(
                            "the navigator could not make a trajectory: {}",
                            status.message()
                        ),
                        None,
                    )
                    .await;
            }
        };
        let Some(trajectory) = generated.trajectory else {
            return run
                .fail("the navigator answered without a trajectory".into(), None)
                .await;
        };
        let ready = pb::MissionTrajectoryReady {
            summary: trajectory.summary,
            repair_knots: generated.repair_knots,
        };
        if !run
            .send(pb::mission_event::Event::TrajectoryReady(ready))
            .await
        {
            return;
        }

        // 3. Follow it.
        let follow = ctl::FollowRequest {
            robot_id: mission.robot_id.clone(),
            trajectory: Some(trajectory),
            controller: mission.controller,
            rate_hz: mission.rate_hz,
            goal_tolerance: mission.goal_tolerance,
            max_position_error: mission.max_position_error,
            ..Default::default()
        };
        let mut feedback = match clients.controller.clone().follow(follow).await {
            Ok(r) => r.into_inner(),
            Err(status) => {
                return run
                    .fail(
                        format!(
                            "the pilot refused: {} ({:?})",
                            status.message(),
                            status.code()
                        ),
                        None,
                    )
                    .await;
            }
        };
        let mut result = None;
        loop {
            tokio::select! {
                // The caller went away: ending here drops `feedback`, cancelling the
                // pilot's Follow, which stops the robot and releases its lease.
                _ = run.events.closed() => return,
                item = feedback.next() => match item {
                    None => break,
                    Some(Ok(msg)) => {
                        if let (Some(recorder), Some(fb)) = (recorder.as_mut(), msg.feedback.as_ref()) {
                            rumbo_record::proto::feedback(recorder, fb);
                        }
                        if let Some(fb) = msg.feedback
                            && !run.send(pb::mission_event::Event::Following(pb::MissionFollowing { feedback: Some(fb) })).await
                        {
                            return;
                        }
                        if msg.result.is_some() {
                            result = msg.result;
                            break;
                        }
                    }
                    Some(Err(status)) => {
                        let code = status.code();
                        return run.fail(format!("the pilot's stream failed: {} ({code:?})", status.message()), None).await;
                    }
                }
            }
        }
        let Some(result) = result else {
            return run
                .fail("the pilot's stream ended without a result".into(), None)
                .await;
        };
        match result.status() {
            ctl::FollowStatus::Arrived => {
                run.send(pb::mission_event::Event::Arrived(pb::MissionArrived {
                    result: Some(result),
                }))
                .await;
                return;
            }
            _ if is_deviation(&result) && attempt < mission.max_replans => {
                attempt += 1;
                let replan = pb::MissionReplanning {
                    reason: result.reason.clone(),
                    pose: None,
                    attempt,
                };
                if !run.send(pb::mission_event::Event::Replanning(replan)).await {
                    return;
                }
            }
            _ => {
                let reason = format!(
                    "the pilot ended with {:?}: {}",
                    result.status(),
                    result.reason
                );
                return run.fail(reason, Some(result)).await;
            }
        }
    }
}

/// A gRPC status for errors found before the mission starts.
pub fn refuse(err: PlannerError) -> Status {
    let status = Status::from(err);
    debug_assert!(status.code() != Code::Ok);
    status
}
