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
use super::{Mission, MissionClients};
use crate::compute::ComputeStage;
use crate::convert;
use crate::error::{MissionError, PoseError};
use crate::planner::{PlanQuery, Planner};

/// How long the gateway has to give the robot's pose.
const POSE_TIMEOUT: Duration = Duration::from_secs(5);

/// Why the pilot's abort allows a re-plan: the robot deviated (not a lost link).
pub fn is_deviation(result: &ctl::FollowResult) -> bool {
    result.status() == ctl::FollowStatus::Aborted && result.reason.starts_with("tracking error")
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
    let mut run = Run {
        planner,
        compute,
        clients,
        mission,
        events: Events::new(sender),
        recorder,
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

/// What the pilot's result leads to.
enum Next {
    /// The robot arrived: the mission succeeds with this result.
    Arrived(ctl::FollowResult),
    /// The robot deviated and a re-plan is left: plan again from where it is.
    Replan { reason: String },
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
}

impl Run {
    /// Plan, generate, follow; again after each deviation, until arrival or failure.
    async fn attempts(&mut self) -> Result<(), Stop> {
        let mut attempt = 0;
        loop {
            let path = self.plan(attempt).await?;
            let trajectory = self.trajectory(&path).await?;
            let result = self.follow(trajectory).await?;
            match self.next(result, attempt) {
                Next::Arrived(result) => {
                    self.events
                        .send(pb::mission_event::Event::Arrived(pb::MissionArrived {
                            result: Some(result),
                        }))
                        .await?;
                    return Ok(());
                }
                Next::Replan { reason } => {
                    attempt += 1;
                    let replan = pb::MissionReplanning {
                        reason,
                        pose: None,
                        attempt,
                    };
                    self.events
                        .send(pb::mission_event::Event::Replanning(replan))
                        .await?;
                }
                Next::Ended(result) => return Err(MissionError::PilotEnded(result).into()),
            }
        }
    }

    /// Step 1: a path from where the robot is, recorded and announced.
    async fn plan(&mut self, attempt: u32) -> Result<pb::Path, Stop> {
        let (pose, t_pose) = self.locate().await?;
        let query = PlanQuery {
            map: self.mission.map.clone(),
            start: Point2::new(pose.x, pose.y),
            goal: self.mission.goal,
            footprint: self.mission.footprint.clone(),
            algorithm: self.mission.algorithm,
        };
        let planner = self.planner.clone();
        let (response, outcome) = self
            .compute
            .run(move || {
                planner.plan(&query).map(|r| {
                    (
                        convert::plan_response(&r, &query, convert::Output::default()),
                        r.outcome,
                    )
                })
            })
            .await
            .map_err(MissionError::PlanningTask)?
            .map_err(MissionError::Planning)?;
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
        if let Some(recorder) = self.recorder.as_mut() {
            rumbo_record::proto::path(recorder, t_pose, &path.waypoints);
        }
        self.events
            .send(pb::mission_event::Event::Planned(pb::MissionPlanned {
                path: Some(path.clone()),
                stats: response.stats,
                attempt,
            }))
            .await?;
        Ok(path)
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
        let token = self.clients.gateway_token.as_ref();
        let id = &self.mission.robot_id;
        let robots = gateway
            .list_robots(rumbo_kit::client::authorized(
                gw::ListRobotsRequest {
                    robot_ids: vec![id.clone()],
                },
                token,
                None,
            ))
            .await?
            .into_inner()
            .robots;
        let lockstep = robots
            .iter()
            .any(|r| &r.robot_id == id && r.clock() == gw::ClockMode::Lockstep);
        // A Stop makes a lock-step robot report a fresh state (its clock advances by the
        // stop's hold); a real-time robot is asked only if no state comes by itself.
        let stop = || {
            rumbo_kit::client::authorized(
                gw::StopRequest {
                    robot_id: id.clone(),
                },
                token,
                None,
            )
        };
        if lockstep {
            gateway.stop(stop()).await?;
        }
        let mut states = gateway
            .stream_state(rumbo_kit::client::authorized(
                gw::StreamStateRequest {
                    robot_id: id.clone(),
                },
                token,
                None,
            ))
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
    /// announced.
    async fn trajectory(&self, path: &pb::Path) -> Result<common::Trajectory, Stop> {
        let generate = traj::GenerateRequest {
            waypoints: path.waypoints.clone(),
            timing: Some(traj::generate_request::Timing::Limits(self.mission.limits)),
            spline: traj::SplineType::Clamped as i32,
            knot_spacing: traj::KnotSpacing::ChordLength as i32,
            sample_period: self.mission.sample_period,
            map: Some(self.mission.map_pb.clone()),
            footprint: Some(self.mission.footprint_pb.clone()),
            clearance_policy: traj::ClearancePolicy::Repair as i32,
            merge_repeated_waypoints: true,
        };
        let generated = self
            .clients
            .trajectory
            .clone()
            .generate(generate)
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
    async fn follow(&mut self, trajectory: common::Trajectory) -> Result<ctl::FollowResult, Stop> {
        let follow = ctl::FollowRequest {
            robot_id: self.mission.robot_id.clone(),
            trajectory: Some(trajectory),
            controller: self.mission.controller,
            rate_hz: self.mission.rate_hz,
            goal_tolerance: self.mission.goal_tolerance,
            max_position_error: self.mission.max_position_error,
            ..Default::default()
        };
        let mut feedback = self
            .clients
            .controller
            .clone()
            .follow(follow)
            .await
            .map_err(MissionError::PilotRefused)?
            .into_inner();
        loop {
            let msg = tokio::select! {
                _ = self.events.gone() => return Err(Stop::CallerGone),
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
                let following = pb::MissionFollowing { feedback: Some(fb) };
                self.events
                    .send(pb::mission_event::Event::Following(following))
                    .await?;
            }
            if let Some(result) = msg.result {
                return Ok(result);
            }
        }
    }

    /// Step 4: arrival, a re-plan (a deviation, with re-plans left), or failure.
    fn next(&self, result: ctl::FollowResult, attempt: u32) -> Next {
        match result.status() {
            ctl::FollowStatus::Arrived => Next::Arrived(result),
            _ if is_deviation(&result) && attempt < self.mission.max_replans => Next::Replan {
                reason: result.reason,
            },
            _ => Next::Ended(result),
        }
    }
}
