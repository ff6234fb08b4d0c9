//! A mission's run: locate the robot, plan (in the compute stage), have the navigator make
//! a trajectory, have the pilot follow it, and plan again after a deviation, a bounded
//! number of times. Each step is a method of [`Run`]; [`run`] records the mission's MCAP
//! when asked and finishes it however the mission ends. See docs/planner.md, "The mission".

use std::sync::Arc;
use std::time::Duration;

use rumbo_geometry::PlanOutcome;
use rumbo_math::Point2;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::gateway::v1 as gw;
use rumbo_proto::planner::v1 as pb;
use rumbo_proto::trajectory::v1 as traj;
use rumbo_record::Recorder;
use tokio_stream::StreamExt;

use super::events::{CallerGone, Events, Sender};
use super::local::{self, LocalLayer};
use super::{Mission, MissionClients};
use crate::compute::ComputeStage;
use crate::convert;
use crate::error::{MissionError, PlannerError, PoseError};
use crate::planner::{self, MapSource, PlanQuery, Planner};

/// How long the gateway has to give the robot's pose.
const POSE_TIMEOUT: Duration = Duration::from_secs(5);

/// Why the pilot's abort allows a re-plan: the robot deviated, the collision guard
/// stopped it before a contact, or the reactive layer stopped it for an obstacle the map
/// lacks (not a lost link).
pub fn is_deviation(result: &ctl::FollowResult) -> bool {
    result.status() == ctl::FollowStatus::Aborted
        && (result.reason.starts_with("tracking error")
            || result.reason.starts_with("collision guard")
            || result.reason.starts_with("obstacle sensed"))
}

/// Runs a mission to its end, sending events as they happen, and finishes its recording.
pub async fn run(
    planner: Arc<Planner>,
    compute: ComputeStage,
    clients: MissionClients,
    mut mission: Mission,
    sender: Sender,
) {
    let recorder = mission.recorder.take();
    let map_version = match &mission.map {
        MapSource::Stored(id) => planner.get_map(id).ok().map(|r| r.version),
        MapSource::Inline(..) | MapSource::Cached(..) => None,
    };
    let maps = map_version.map(|_| planner.watch_maps());
    let footprint_pb = mission.footprint_pb.clone();
    let mut run = Run {
        footprint_pb,
        local: LocalLayer::default(),
        planner,
        compute,
        clients,
        mission,
        events: Events::new(sender),
        recorder,
        map_version,
        maps,
    };
    match run.attempts().await {
        Ok(()) | Err(Stop::CallerGone) => {}
        Err(Stop::Failed(err)) => run.events.failed(err).await,
    }
    if let Some(recorder) = run.recorder {
        match recorder.finish() {
            Ok(summary) => {
                tracing::info!(path = %summary.path.display(), messages = summary.messages(), "recording finished")
            }
            Err(e) => tracing::warn!(error = %e, "recording failed"),
        }
    }
}

/// Why a run stops before the robot arrives.
enum Stop {
    /// The mission failed; the caller is told why.
    Failed(MissionError),
    /// The caller has gone; nobody is told.
    CallerGone,
}

impl From<MissionError> for Stop {
    fn from(err: MissionError) -> Self {
        Self::Failed(err)
    }
}

impl From<CallerGone> for Stop {
    fn from(_: CallerGone) -> Self {
        Self::CallerGone
    }
}

/// How a follow ended.
enum Followed {
    /// The pilot's result.
    Result(ctl::FollowResult),
    /// A new version of the mission's map blocks the path ahead: the follow was dropped
    /// (which stops the robot) and the mission plans again; the reason names the version.
    MapChanged { reason: String },
}

/// What the pilot's result leads to.
enum Next {
    /// The robot arrived: the mission succeeds with this result.
    Arrived(ctl::FollowResult),
    /// The robot deviated and a re-plan is left: plan again from where it is (around the
    /// echoes that stopped it, if any).
    Replan {
        reason: String,
        sensed: Vec<common::Vec2>,
    },
    /// The pilot ended without arrival and no re-plan is allowed: the mission fails with
    /// this result.
    Ended(ctl::FollowResult),
}

/// One mission being run.
struct Run {
    planner: Arc<Planner>,
    compute: ComputeStage,
    clients: MissionClients,
    mission: Mission,
    events: Events,
    recorder: Option<Recorder>,
    /// The version of the stored map the current plan was made on (none: inline map).
    map_version: Option<u64>,
    /// Wakes when any map is stored (none: inline map, nothing to watch).
    maps: Option<tokio::sync::watch::Receiver<u64>>,
    /// The footprint the current plan kept clear (the mission's, its margin grown by the
    /// clearance the plan kept), as the navigator and the pilot's guard receive it.
    footprint_pb: common::Footprint,
    /// What the robot sensed that the map lacks, over the mission's map from then on.
    local: LocalLayer,
}

/// Waits for the next stored map; forever without a receiver (or once the planner is
/// gone).
async fn map_stored(maps: &mut Option<tokio::sync::watch::Receiver<u64>>) {
    if let Some(rx) = maps
        && rx.changed().await.is_ok()
    {
        return;
    }
    std::future::pending().await
}

impl Run {
    /// A call of the mission for its caller: the caller's credentials passed on (or the
    /// planner's own gateway token naming the caller, for a caller known by certificate;
    /// docs/security.md) and the trace context.
    fn for_caller<T>(&self, message: T) -> tonic::Request<T> {
        let mut request = rumbo_kit::client::authorized(message, None, None);
        self.mission
            .caller
            .authorize(&mut request, self.clients.gateway_token.as_ref());
        request
    }

    /// Plan, generate, follow; again after each deviation, until arrival or failure.
    async fn attempts(&mut self) -> Result<(), Stop> {
        let mut attempt = 0;
        let mut deviations = 0;
        loop {
            let (path, heading) = self.plan(attempt).await?;
            let trajectory = self.trajectory(&path, heading).await?;
            let result = match self.follow(trajectory).await? {
                Followed::Result(result) => result,
                Followed::MapChanged { reason } => {
                    attempt += 1;
                    let replan = pb::MissionReplanning {
                        reason,
                        pose: None,
                        attempt,
                        sensed_obstacle: None,
                    };
                    self.events
                        .send(pb::mission_event::Event::Replanning(replan))
                        .await?;
                    continue;
                }
            };
            match self.next(result, deviations) {
                Next::Arrived(result) => {
                    self.events
                        .send(pb::mission_event::Event::Arrived(pb::MissionArrived {
                            result: Some(result),
                        }))
                        .await?;
                    return Ok(());
                }
                Next::Replan { reason, sensed } => {
                    attempt += 1;
                    let sensed_obstacle = if sensed.is_empty() {
                        None
                    } else {
                        self.add_sensed(&sensed).await?
                    };
                    // A re-plan around a newly sensed obstacle is progress, not a deviation:
                    // those are bounded by the local layer's size (local::MAX_OBSTACLES).
                    if sensed_obstacle.is_none() {
                        deviations += 1;
                    }
                    let replan = pb::MissionReplanning {
                        reason,
                        pose: None,
                        attempt,
                        sensed_obstacle,
                    };
                    self.events
                        .send(pb::mission_event::Event::Replanning(replan))
                        .await?;
                }
                Next::Ended(result) => return Err(MissionError::PilotEnded(result).into()),
            }
        }
    }

    /// Adds the obstacle behind `echoes` (seen from where the robot is now) to the local
    /// layer: its polygon, for the event.
    async fn add_sensed(
        &mut self,
        echoes: &[common::Vec2],
    ) -> Result<Option<common::Polygon>, Stop> {
        let (pose, _) = self.locate().await?;
        let echoes: Vec<Point2> = echoes.iter().map(|p| Point2::new(p.x, p.y)).collect();
        let hull = self.local.add(&echoes, Point2::new(pose.x, pose.y));
        if let Some(hull) = &hull {
            tracing::info!(robot = %self.mission.robot_id, vertices = hull.len(), at = ?(hull[0].x, hull[0].y), "sensed obstacle added to the mission's local layer");
        }
        Ok(hull.map(|hull| common::Polygon {
            points: hull
                .iter()
                .map(|p| common::Vec2 { x: p.x, y: p.y })
                .collect(),
        }))
    }

    /// The mission's map as its plans and the pilot's guard take it: the map with the
    /// local layer over it; without one, the map as it is.
    fn planning_map(&self) -> (MapSource, common::Map) {
        if self.local.is_empty() {
            return (self.mission.map.clone(), self.mission.map_pb.clone());
        }
        let over = self.local.over(&self.mission.map_pb);
        match rumbo_edge::map(&over, "map") {
            Ok(map) => (MapSource::Inline(map, None), over),
            Err(e) => {
                tracing::warn!(error = %e, "the local layer does not fit the map: planning without it");
                (self.mission.map.clone(), self.mission.map_pb.clone())
            }
        }
    }

    /// The plan's passes (with, then without the clearance) from `pose` on the planning
    /// map.
    async fn plan_passes(
        &self,
        pose: common::Pose2,
    ) -> Result<Result<(pb::PlanResponse, planner::PlanReport), PlannerError>, Stop> {
        let (map, _) = self.planning_map();
        let query = PlanQuery {
            map,
            start: Point2::new(pose.x, pose.y),
            goal: self.mission.goal,
            footprint: self.mission.footprint.clone(),
            method: self.mission.method,
            graph: false,
            // A robot parked against a wall or pushed into a grown obstacle first moves out,
            // by up to one footprint.
            escape: self.mission.footprint.reach(),
            goal_escape: self.mission.goal_escape,
            clearance: self.mission.clearance,
            goal_join: 0.0,
        };
        // Each pass shared with concurrent plans of the same stored map and footprint;
        // dropping the mission stops a build once no other caller waits for it.
        let passes = query.passes();
        let mut planned: Option<Result<(pb::PlanResponse, planner::PlanReport), _>> = None;
        for pass in passes {
            if let Some(result) = &planned
                && !planner::next_pass(result.as_ref().map(|(_, report)| report))
            {
                break;
            }
            planned = Some(
                planner::plan_in(
                    &self.planner,
                    &self.compute,
                    move |_, _| Ok((pass, ())),
                    |r, query, ()| {
                        (
                            convert::plan_response(r, query, convert::Output::default()),
                            r.clone(),
                        )
                    },
                )
                .await
                .map_err(MissionError::PlanningTask)?,
            );
        }
        Ok(planned.expect("at least one pass"))
    }

    /// Step 1: a path from where the robot is, recorded and announced, and the robot's
    /// heading (rad) there.
    async fn plan(&mut self, attempt: u32) -> Result<(pb::Path, f64), Stop> {
        let (pose, t_pose) = self.locate().await?;
        let planned = loop {
            let planned = self.plan_passes(pose).await?;
            // Sensed obstacles are estimates from a few echoes: when together they leave
            // no way, the mission keeps only the latest and tries again (the reactive layer
            // stops the robot again if the older ones were really there).
            let closed = match &planned {
                Ok((_, report)) => matches!(report.outcome, PlanOutcome::NoPath { .. }),
                Err(e) => matches!(
                    e.unshared(),
                    PlannerError::Query(_) | PlannerError::NotFree { .. }
                ),
            };
            if closed && self.local.obstacles().len() > 1 {
                tracing::info!(robot = %self.mission.robot_id, sensed = self.local.obstacles().len(), "the sensed obstacles leave no way: keeping only the latest");
                self.local.keep_latest();
                continue;
            }
            break planned;
        };
        let (response, report) = planned.map_err(MissionError::Planning)?;
        let (outcome, clearance) = (report.outcome, report.clearance);
        if let Some(recorder) = self.recorder.as_mut() {
            if attempt == 0 {
                rumbo_record::proto::map(recorder, t_pose, &self.mission.map_pb);
            }
            rumbo_record::proto::grown(recorder, t_pose, &response.inflated_obstacles);
        }
        let path = match outcome {
            PlanOutcome::Found { .. } => response.path.expect("a found plan has a path"),
            PlanOutcome::NoPath { reason } => return Err(MissionError::NoPath(reason).into()),
        };
        // The navigator and the guard keep the trajectory out of what the plan kept clear.
        self.footprint_pb = common::Footprint {
            margin: self.mission.footprint_pb.margin + clearance,
            ..self.mission.footprint_pb.clone()
        };
        if let Some(recorder) = self.recorder.as_mut() {
            rumbo_record::proto::path(recorder, t_pose, &path.waypoints);
        }
        self.events
            .send(pb::mission_event::Event::Planned(pb::MissionPlanned {
                path: Some(path.clone()),
                stats: response.stats,
                attempt,
                clearance,
            }))
            .await?;
        Ok((path, pose.theta))
    }

    /// The robot's current pose and its time, from the gateway, within [`POSE_TIMEOUT`].
    async fn locate(&self) -> Result<(common::Pose2, f64), MissionError> {
        let robot = &self.mission.robot_id;
        let cause = match tokio::time::timeout(POSE_TIMEOUT, self.gateway_pose()).await {
            Ok(Ok(pose)) => return Ok(pose),
            Ok(Err(cause)) => cause,
            Err(_) => PoseError::Timeout {
                robot: robot.clone(),
                seconds: POSE_TIMEOUT.as_secs(),
            },
        };
        Err(MissionError::Pose {
            robot: robot.clone(),
            cause,
        })
    }

    /// The robot's pose from the gateway's state stream. A lock-step robot's state at the
    /// gateway is that of its last command (its clock only advances with commands): none
    /// after a spawn, and a stale one after the simulator has reset (moved) it. So for a
    /// lock-step robot, and for any robot without a state yet, the mission asks the gateway
    /// to stop it first — always safe, and the robot is about to be driven anyway — which
    /// produces the state after a short stop.
    async fn gateway_pose(&self) -> Result<(common::Pose2, f64), PoseError> {
        let mut gateway = self.clients.gateway.clone();
        let id = &self.mission.robot_id;
        let robots = gateway
            .list_robots(self.for_caller(gw::ListRobotsRequest {
                robot_ids: vec![id.clone()],
            }))
            .await?
            .into_inner()
            .robots;
        let lockstep = robots
            .iter()
            .any(|r| &r.robot_id == id && r.clock() == gw::ClockMode::Lockstep);
        // A Stop makes a lock-step robot report a fresh state (its clock advances by the
        // stop's hold); a real-time robot is asked only if no state comes by itself.
        let stop = || {
            self.for_caller(gw::StopRequest {
                robot_id: id.clone(),
            })
        };
        if lockstep {
            gateway.stop(stop()).await?;
        }
        let mut states = gateway
            .stream_state(self.for_caller(gw::StreamStateRequest {
                robot_id: id.clone(),
            }))
            .await?
            .into_inner();
        let mut asked = lockstep;
        loop {
            let msg = states.next().await.ok_or(PoseError::StreamEnded)??;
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
    }

    /// Step 2: a clamped, limit-respecting, clearance-checked trajectory along `path`,
    /// announced; it first turns in place from the robot's `heading` (rad) to the path.
    async fn trajectory(&self, path: &pb::Path, heading: f64) -> Result<common::Trajectory, Stop> {
        let generate = traj::GenerateRequest {
            waypoints: path.waypoints.clone(),
            timing: Some(traj::generate_request::Timing::Limits(self.mission.limits)),
            spline: traj::SplineType::Clamped as i32,
            knot_spacing: traj::KnotSpacing::ChordLength as i32,
            sample_period: self.mission.sample_period,
            map: Some(self.mission.map_pb.clone()),
            footprint: Some(self.footprint_pb.clone()),
            clearance_policy: traj::ClearancePolicy::Repair as i32,
            merge_repeated_waypoints: true,
            start_heading: Some(heading),
            end_heading: self.mission.goal_heading.map(|(h, _)| h),
        };
        let generated = self
            .clients
            .trajectory
            .clone()
            .generate(self.for_caller(generate))
            .await
            .map_err(MissionError::Navigator)?
            .into_inner();
        let trajectory = generated.trajectory.ok_or(MissionError::NoTrajectory)?;
        let ready = pb::MissionTrajectoryReady {
            summary: trajectory.summary,
            repair_knots: generated.repair_knots,
        };
        self.events
            .send(pb::mission_event::Event::TrajectoryReady(ready))
            .await?;
        Ok(trajectory)
    }

    /// Step 3: the pilot follows `trajectory`; its feedback is recorded and passed on, and
    /// its result returned. If the caller goes away, returning drops the pilot's stream,
    /// cancelling its Follow, which stops the robot and releases its lease.
    async fn follow(&mut self, trajectory: common::Trajectory) -> Result<Followed, Stop> {
        let samples = trajectory.samples.clone();
        let duration = trajectory.summary.as_ref().map_or(0.0, |s| s.duration);
        let mut progress = 0.0;
        let follow = ctl::FollowRequest {
            robot_id: self.mission.robot_id.clone(),
            trajectory: Some(trajectory),
            controller: self.mission.controller,
            rate_hz: self.mission.rate_hz,
            goal_tolerance: self.mission.goal_tolerance,
            max_position_error: self.mission.max_position_error,
            heading_tolerance: self.mission.goal_heading.map(|(_, t)| t),
            map: Some(self.planning_map().1),
            footprint: Some(self.footprint_pb.clone()),
            reactive: self.mission.reactive,
            ..Default::default()
        };
        let mut feedback = self
            .clients
            .controller
            .clone()
            .follow(self.for_caller(follow))
            .await
            .map_err(MissionError::PilotRefused)?
            .into_inner();
        loop {
            let msg = tokio::select! {
                _ = self.events.gone() => return Err(Stop::CallerGone),
                () = map_stored(&mut self.maps) => {
                    if let Some(reason) = self.blocked_by_new_map(&samples, progress * duration) {
                        // Dropping the pilot's stream cancels its Follow: the robot stops.
                        return Ok(Followed::MapChanged { reason });
                    }
                    continue;
                }
                item = feedback.next() => match item {
                    None => return Err(MissionError::NoResult.into()),
                    Some(Err(status)) => return Err(MissionError::PilotStream(status).into()),
                    Some(Ok(msg)) => msg,
                },
            };
            if let (Some(recorder), Some(fb)) = (self.recorder.as_mut(), msg.feedback.as_ref()) {
                rumbo_record::proto::feedback(recorder, fb);
            }
            if let Some(fb) = msg.feedback {
                progress = fb.progress;
                let following = pb::MissionFollowing { feedback: Some(fb) };
                self.events
                    .send(pb::mission_event::Event::Following(following))
                    .await?;
            }
            if let Some(result) = msg.result {
                return Ok(Followed::Result(result));
            }
        }
    }

    /// After a map was stored: if it is a new version of the mission's map, adopt it (the
    /// navigator's clearance check uses it from now on) and say whether it blocks the rest
    /// of the trajectory (from trajectory time `t`): its positions, every centimetre, against
    /// the new map's obstacles grown by the footprint. O(remaining length / 1 cm) plus
    /// growing the map.
    fn blocked_by_new_map(
        &mut self,
        samples: &[common::TrajectorySample],
        t: f64,
    ) -> Option<String> {
        let MapSource::Stored(id) = &self.mission.map else {
            return None;
        };
        let record = self.planner.get_map(id).ok()?;
        if Some(record.version) == self.map_version {
            return None;
        }
        self.map_version = Some(record.version);
        let map_pb = convert::map(&record);
        let map = rumbo_edge::map(&map_pb, "map").ok()?;
        self.mission.map_pb = map_pb;
        let space = rumbo_geometry::FreeSpace::build(&map, &self.mission.footprint).ok()?;
        let ahead: Vec<Point2> = samples
            .iter()
            .filter(|s| s.t >= t)
            .map(|s| Point2::new(s.x, s.y))
            .collect();
        let blocked = ahead.windows(2).find_map(|w| {
            let steps = ((w[1] - w[0]).norm() / 0.01).ceil().max(1.0) as usize;
            (0..=steps)
                .map(|k| w[0] + (w[1] - w[0]) * (k as f64 / steps as f64))
                .find(|&p| space.signed_distance(p) < -1e-6)
        })?;
        tracing::info!(map = %id, version = record.version, "the new map blocks the path: re-planning");
        Some(format!(
            "map {id:?} changed to version {}: the path ahead is blocked at ({:.3}, {:.3})",
            record.version, blocked.x, blocked.y
        ))
    }

    /// Step 4: arrival, a re-plan (a deviation, with re-plans left after `deviations`),
    /// or failure.
    fn next(&self, result: ctl::FollowResult, deviations: u32) -> Next {
        let sensed = result.reason.starts_with("obstacle sensed")
            && !result.sensed_obstacle.is_empty()
            && self.local.obstacles().len() < local::MAX_OBSTACLES;
        match result.status() {
            ctl::FollowStatus::Arrived => Next::Arrived(result),
            _ if is_deviation(&result) && (sensed || deviations < self.mission.max_replans) => {
                Next::Replan {
                    sensed: if sensed {
                        result.sensed_obstacle
                    } else {
                        Vec::new()
                    },
                    reason: result.reason,
                }
            }
            _ => Next::Ended(result),
        }
    }
}
