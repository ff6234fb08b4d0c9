//! One Follow's task, from its admission to its end: the loop of [`Tracker`] against the
//! gateway, then the ending every Follow has — a stop, the robot's control ended, the
//! lease released, the recording finished and the result sent.
//!
//! * lock-step robots ([`FollowTask::lockstep`]): a Control stream of their own, clocked
//!   by its replies (each the state after the command's hold), feedback sent with
//!   back-pressure;
//! * real-time robots ([`FollowTask::realtime`]): the shared fleet stream and the pacer's
//!   beat ([`crate::realtime_loop`]); the task waits for the loop's end, the caller's
//!   cancel, the stream's failure or shutdown.

use std::sync::Arc;
use std::time::Duration;

use rumbo_kit::Shutdown;
use rumbo_math::Real;
use rumbo_pilot::follow::{Cycle, Feedback, FollowPlan, Observation, Outcome, Tracker};
use rumbo_proto::controller::v1 as pb;
use rumbo_proto::gateway::v1 as gw;
use rumbo_record::Recorder;
use rumbo_robot::Actuation;
use tokio::sync::{OwnedSemaphorePermit, mpsc, oneshot};
use tonic::{Status, Streaming};

use crate::convert;
use crate::fleet_link::Attached;
use crate::gateway_client::{CALL_TIMEOUT, GatewayClient, failure_reason};
use crate::pacer::Pacer;
use crate::realtime_loop::{LoopEnd, RealtimeLoop};
use crate::recording::record_step;

/// Hold of the first, state-fetching stop in lock-step (s).
pub const SYNC_HOLD: Real = 1e-3;

/// The pilot's side of one robot at the gateway.
pub(crate) struct RobotLink {
    pub(crate) gateway: GatewayClient,
    pub(crate) robot_id: String,
    pub(crate) lease: String,
    /// Who the Follow is for: the gateway calls carry their credentials.
    pub(crate) caller: rumbo_kit::auth::Caller,
    /// The Control request stream (lock-step); `None` on the fleet stream or once ended.
    pub(crate) commands: Option<mpsc::Sender<gw::ControlRequest>>,
}

impl RobotLink {
    fn control(&self, command: &Actuation, hold: Real) -> gw::ControlRequest {
        gw::ControlRequest {
            robot_id: self.robot_id.clone(),
            lease: self.lease.clone(),
            command: Some(convert::pb_command(command, hold)),
        }
    }

    /// Ends the Control stream and gives the lease back (the gateway stops the robot on
    /// both). Best effort, bounded in time.
    pub(crate) async fn release(mut self) {
        self.commands = None;
        self.gateway
            .release_lease(&self.robot_id, &self.lease, &self.caller)
            .await;
    }
}

/// How a loop ended.
struct End {
    outcome: Outcome,
    feedback: Option<Feedback>,
    tracker: Option<Tracker>,
}

impl End {
    fn new(outcome: Outcome, tracker: Option<Tracker>) -> Self {
        Self {
            outcome,
            feedback: None,
            tracker,
        }
    }
}

pub(crate) struct FollowTask {
    pub(crate) link: RobotLink,
    /// Lock-step: the Control replies.
    pub(crate) replies: Option<Streaming<gw::ControlResponse>>,
    /// Real time: the robot on the shared fleet stream.
    pub(crate) attached: Option<Attached>,
    pub(crate) plan: FollowPlan,
    pub(crate) lockstep: bool,
    pub(crate) tx: mpsc::Sender<Result<pb::FollowResponse, Status>>,
    pub(crate) shutdown: Shutdown,
    /// The run's recording, if asked for; finished when the loop ends.
    pub(crate) recorder: Option<Recorder>,
    pub(crate) pacer: Arc<Pacer<RealtimeLoop>>,
    pub(crate) _permit: OwnedSemaphorePermit,
}

impl FollowTask {
    /// Runs the Follow to its end (spawned by the admission).
    pub(crate) async fn run(mut self) {
        let end = if self.lockstep {
            self.lockstep().await
        } else {
            self.realtime().await
        };
        let End {
            outcome,
            feedback,
            tracker,
        } = end;
        // Finish the recording first, before any wait on the gateway: a shutting-down
        // server may not wait for the rest.
        if let Some(recorder) = self.recorder.take() {
            match recorder.finish() {
                Ok(summary) => {
                    tracing::info!(robot = %self.link.robot_id, path = %summary.path.display(), messages = summary.messages(), "recording finished")
                }
                Err(e) => {
                    tracing::warn!(robot = %self.link.robot_id, error = %e, "recording failed")
                }
            }
        }
        let gateway_lost = matches!(&outcome, Outcome::Aborted(r) if r.starts_with("gateway lost"));
        if !gateway_lost {
            self.stop().await;
        }
        let metrics = tracker.as_ref().map(Tracker::metrics).unwrap_or_default();
        let sensed_obstacle: Vec<rumbo_proto::common::v1::Vec2> = tracker
            .as_ref()
            .map(|t| {
                t.sensed_obstacle()
                    .iter()
                    .map(|p| rumbo_proto::common::v1::Vec2 { x: p.x, y: p.y })
                    .collect()
            })
            .unwrap_or_default();
        tracing::info!(robot = %self.link.robot_id, ?outcome, steps = metrics.steps, max_error = metrics.max_position_error, "follow over");
        // Ends the robot's control on the fleet stream before the lease goes back.
        drop(self.attached.take());
        let Self { link, tx, plan, .. } = self;
        link.release().await;
        if outcome == Outcome::Cancelled {
            return;
        }
        let (status, reason) = match outcome {
            Outcome::Arrived => (pb::FollowStatus::Arrived, "arrived".to_owned()),
            Outcome::Aborted(reason) => (pb::FollowStatus::Aborted, reason),
            Outcome::Cancelled => (pb::FollowStatus::Cancelled, "cancelled".to_owned()),
        };
        let last = pb::FollowResponse {
            feedback: feedback.map(|f| convert::pb_feedback(&f, plan.period())),
            result: Some(pb::FollowResult {
                status: status as i32,
                reason,
                metrics: Some(convert::pb_metrics(&metrics)),
                sensed_obstacle,
            }),
        };
        let _ = tokio::time::timeout(CALL_TIMEOUT, tx.send(Ok(last))).await;
    }

    /// Commands a stop for one period (lock-step: and waits for its reply).
    async fn stop(&mut self) {
        let hold = self.plan.period();
        if let Some(attached) = &self.attached {
            attached.command(&Actuation::STOP, hold);
            return;
        }
        let request = self.link.control(&Actuation::STOP, hold);
        let Some(commands) = &self.link.commands else {
            return;
        };
        if self.lockstep {
            if commands.send(request).await.is_ok()
                && let Some(replies) = self.replies.as_mut()
            {
                let _ = tokio::time::timeout(CALL_TIMEOUT, replies.message()).await;
            }
        } else {
            let _ = commands.try_send(request);
        }
    }

    /// Sends a feedback message, waiting for room (lock-step). `false`: the caller left.
    async fn feedback_blocking(&self, feedback: &Feedback) -> bool {
        let message = pb::FollowResponse {
            feedback: Some(convert::pb_feedback(feedback, self.plan.period())),
            result: None,
        };
        tokio::select! {
            sent = self.tx.send(Ok(message)) => sent.is_ok(),
            () = self.shutdown.wait() => true,
        }
    }

    /// One lock-step exchange: the command, then the state after its hold.
    async fn exchange(
        &mut self,
        command: &Actuation,
        hold: Real,
    ) -> Result<(Observation, convert::Ranges), String> {
        let request = self.link.control(command, hold);
        let (Some(commands), Some(replies)) = (&self.link.commands, self.replies.as_mut()) else {
            return Err("gateway lost: the Control stream is closed".into());
        };
        if commands.send(request).await.is_err() {
            return Err("gateway lost: the Control stream closed".into());
        }
        let wait = CALL_TIMEOUT + Duration::from_secs_f64(hold);
        let reply = tokio::select! {
            reply = tokio::time::timeout(wait, replies.message()) => reply,
            () = self.tx.closed() => return Err(String::new()),
        };
        match reply {
            Err(_) => Err(format!("gateway lost: no Control reply within {wait:?}")),
            Ok(Err(status)) => Err(failure_reason(&status)),
            Ok(Ok(None)) => Err("gateway lost: the Control stream ended".into()),
            Ok(Ok(Some(reply))) => reply_observation(&reply),
        }
    }

    async fn lockstep(&mut self) -> End {
        let dt = self.plan.period();
        let (first, ranges) = match self.exchange(&Actuation::STOP, SYNC_HOLD).await {
            Ok(o) => o,
            Err(reason) => return self.failed(reason, None),
        };
        let mut tracker = Tracker::new(self.plan.clone(), first.measurement.t);
        tracker.sense(&ranges);
        let mut obs = first;
        let mut k: u64 = 0;
        loop {
            if self.tx.is_closed() {
                return End::new(Outcome::Cancelled, Some(tracker));
            }
            if self.shutdown.is_triggered() {
                return self.failed("controller shutting down".into(), Some(tracker));
            }
            let tau = k as Real * dt;
            let cycle = tracker.cycle(tau, &obs);
            if let (Some(recorder), Ok(Cycle::Command(_, feedback) | Cycle::Done(_, feedback))) =
                (self.recorder.as_mut(), &cycle)
            {
                record_step(recorder, &obs, feedback, dt, tracker.reactive_view());
            }
            match cycle {
                Err(e) => return self.failed(format!("bad robot state: {e}"), Some(tracker)),
                Ok(Cycle::Done(outcome, feedback)) => {
                    return End {
                        outcome,
                        feedback: Some(feedback),
                        tracker: Some(tracker),
                    };
                }
                Ok(Cycle::Command(command, feedback)) => {
                    if !self.feedback_blocking(&feedback).await {
                        return End::new(Outcome::Cancelled, Some(tracker));
                    }
                    match self.exchange(&command, dt).await {
                        Ok((o, ranges)) => {
                            obs = o;
                            tracker.sense(&ranges);
                        }
                        Err(reason) => return self.failed(reason, Some(tracker)),
                    }
                    k += 1;
                }
            }
        }
    }

    /// An ending by `reason` (empty: the caller left while we waited).
    fn failed(&self, reason: String, tracker: Option<Tracker>) -> End {
        if reason.is_empty() || self.tx.is_closed() {
            End::new(Outcome::Cancelled, tracker)
        } else {
            End::new(Outcome::Aborted(reason), tracker)
        }
    }

    async fn realtime(&mut self) -> End {
        let dt = self.plan.period();
        let Some(attached) = self.attached.as_mut() else {
            return self.failed(
                "gateway lost: the robot is not on the fleet stream".into(),
                None,
            );
        };
        let mut latest = attached.latest.clone();
        let mut failure = std::mem::replace(&mut attached.failure, oneshot::channel().1);
        let commander = attached.commander();
        let first = tokio::time::timeout(CALL_TIMEOUT, async {
            loop {
                if let Some(v) = latest.borrow_and_update().clone() {
                    return Some(v);
                }
                if latest.changed().await.is_err() {
                    return None;
                }
            }
        })
        .await;
        let Ok(Some((first, _, _))) = first else {
            return self.failed("gateway lost: no robot state arrived".into(), None);
        };
        let mut run = RealtimeLoop::new(
            Tracker::new(self.plan.clone(), first.measurement.t),
            latest,
            commander,
            self.tx.clone(),
            self.recorder.take(),
            dt,
        );
        // The first command at once; the rest on the beat of this rate.
        let (run, ending) = match run.first_step() {
            Some(ending) => (run, ending),
            None => {
                let membership = match self.pacer.join(run.period(), run) {
                    Ok(m) => m,
                    Err(e) => {
                        return self.failed(
                            format!("controller cannot start its control thread: {e}"),
                            None,
                        );
                    }
                };
                let interrupted = tokio::select! {
                    () = membership.ended() => None,
                    () = self.tx.closed() => Some(LoopEnd::Cancelled),
                    () = self.shutdown.wait() => Some(LoopEnd::Failed("controller shutting down".into())),
                    reason = &mut failure => Some(LoopEnd::Failed(reason.unwrap_or_else(|_| "gateway lost: the ControlFleet stream ended".into()))),
                };
                let Some((run, ended)) = membership.take() else {
                    unreachable!("only this task takes the loop off the beat");
                };
                // A loop that ended by itself keeps its own ending.
                match ended.or(interrupted) {
                    Some(ending) => (run, ending),
                    None => unreachable!("the loop ended or was interrupted"),
                }
            }
        };
        let (tracker, recorder) = run.into_parts();
        self.recorder = recorder;
        match ending {
            LoopEnd::Done(outcome, feedback) => End {
                outcome,
                feedback: Some(feedback),
                tracker: Some(tracker),
            },
            LoopEnd::Failed(reason) => self.failed(reason, Some(tracker)),
            LoopEnd::Cancelled => End::new(Outcome::Cancelled, Some(tracker)),
        }
    }
}

/// The observation in a Control reply; an abort reason when there is none or the robot
/// collided.
fn reply_observation(
    reply: &gw::ControlResponse,
) -> Result<(Observation, convert::Ranges), String> {
    if reply.health.as_ref().is_some_and(|h| h.collided) {
        return Err(COLLIDED.into());
    }
    let state = reply.state.as_ref();
    state
        .and_then(convert::observation)
        .map(|obs| (obs, state.map(convert::ranges).unwrap_or_default()))
        .ok_or_else(|| "gateway lost: a Control reply without a usable robot state".into())
}

/// Why a collided robot is not driven, and how to clear it.
pub(crate) const COLLIDED: &str = "collided: the robot touched an obstacle and stopped; \
     put it back clear of the obstacles (the simulator's Reset: `rumbo reset --robot ID`) \
     before a new mission";
