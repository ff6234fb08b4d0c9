//! The closed loop against the robot gateway: many concurrent `Follow`s, one task each,
//! bounded by a semaphore (`controller.max_follows`), all over one shared gateway
//! channel (HTTP/2 multiplexes their streams).
//!
//! A Follow: ListRobots (NOT_FOUND for an unknown robot; its parameters are the law's
//! model unless the spec gives one; its capabilities pick the output), AcquireLease
//! (FAILED_PRECONDITION naming the holder), open `Control`, then the loop of
//! [`crate::follow::Tracker`]:
//! - lock-step robots (RobotInfo.clock = LOCKSTEP): no timer; a first stop held 1 ms gives
//!   the initial state, then each cycle sends its command held 1/rate_hz and the Control
//!   reply — the state after the hold — clocks the next cycle. Feedback is sent with
//!   back-pressure, so a slow caller slows the (virtual-time) loop instead of losing
//!   messages.
//! - real-time robots: the first command at once, then one step per period on the
//!   [`crate::pacer`]'s beat of rate_hz, which steps every real-time Follow of that rate
//!   in one pass on one thread (late beats delayed, never bursting); the latest state and
//!   the commands travel on the controller's one shared `ControlFleet` stream
//!   ([`crate::fleet_link`]), which also reports a refused command, a collision or the
//!   stream's loss; the loop-period error |actual − nominal period| is measured into the
//!   metrics; feedback a slow caller cannot take is dropped rather than delaying the loop.
//!   The Follow's task waits meanwhile for the loop's end, the caller's cancel, the
//!   stream's failure or shutdown, and takes the loop back off the beat at the first.
//!
//! In every ending the pilot sends a stop, ends its control (the Control stream, or the
//! robot's control on the fleet stream) and releases the lease; if this process dies,
//! the gateway's watchdog (and the broken stream) stops the robot.
//!
//! Recording (`recording_path`): the file is created before the lease is taken (an
//! unwritable path is INVALID_ARGUMENT), every step's observed pose, reference, command
//! and state go to it (robot time), and it is finished — summary and footer written —
//! as soon as the loop ends, whatever the ending (arrived, aborted, cancelled, shutdown);
//! a task dropped at runtime shutdown finishes it on drop.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use gw::robot_gateway_service_client::RobotGatewayServiceClient;
use rumbo_kit::Shutdown;
use rumbo_kit::config::ConfigError;
use rumbo_math::Real;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as pb;
use rumbo_proto::gateway::v1 as gw;
use rumbo_record::Recorder;
use rumbo_robot::Actuation;
use std::time::Instant;

use tokio::sync::{OwnedSemaphorePermit, Semaphore, mpsc, oneshot, watch};
use tokio_stream::wrappers::ReceiverStream;
use tonic::metadata::AsciiMetadataValue;
use tonic::transport::Channel;
use tonic::{Code, Request, Status, Streaming};

use crate::convert::{self, FollowQuery};
use crate::error::ControllerError;
use crate::fleet_link::{Attached, Commander, FleetLink, Latest};
use crate::follow::{Cycle, Feedback, FollowPlan, Observation, Outcome, Tracker};
use crate::law::Output;
use crate::pacer::{Paced, Pacer};
use crate::settings::ControllerSettings;

/// Deadline of each unary gateway call, and the slack beyond the hold for a Control reply.
pub const CALL_TIMEOUT: Duration = Duration::from_secs(5);
/// Hold of the first, state-fetching stop in lock-step (s).
pub const SYNC_HOLD: Real = 1e-3;
/// Feedback messages buffered per Follow.
pub const FEEDBACK_BUFFER: usize = 16;

/// The response stream of one Follow.
pub type Responses = mpsc::Receiver<Result<pb::FollowResponse, Status>>;

/// The controller's Follows.
#[derive(Debug)]
pub struct Fleet {
    gateway: RobotGatewayServiceClient<Channel>,
    address: String,
    token: Option<AsciiMetadataValue>,
    permits: Arc<Semaphore>,
    max_follows: usize,
    holder: String,
    lease_ttl: Real,
    shutdown: Shutdown,
    serial: AtomicU64,
    /// The shared ControlFleet stream of the real-time Follows.
    link: FleetLink,
    /// The beat that steps the real-time Follows.
    pacer: Arc<Pacer<RealtimeLoop>>,
}

impl Fleet {
    /// A fleet over one lazily connected gateway channel. Needs a tokio runtime.
    pub fn new(settings: &ControllerSettings, shutdown: Shutdown) -> Result<Self, ConfigError> {
        let channel =
            rumbo_kit::client::endpoint_with(&settings.gateway_address, &settings.gateway_tls)
                .map_err(|e| ConfigError::new("controller.gateway_address", e.to_string()))?
                .connect_timeout(Duration::from_secs(1))
                .tcp_nodelay(true)
                .http2_keep_alive_interval(Duration::from_secs(1))
                .keep_alive_timeout(Duration::from_secs(2))
                .keep_alive_while_idle(true)
                .connect_lazy();
        let token = rumbo_kit::client::bearer(&settings.gateway_token)
            .map_err(|m| ConfigError::new("controller.gateway_token", m))?;
        let gateway = RobotGatewayServiceClient::new(channel);
        Ok(Self {
            link: FleetLink::new(gateway.clone(), token.clone()),
            gateway,
            address: settings.gateway_address.clone(),
            token,
            permits: Arc::new(Semaphore::new(settings.max_follows)),
            max_follows: settings.max_follows,
            holder: settings.holder.clone(),
            lease_ttl: settings.lease_ttl,
            shutdown,
            serial: AtomicU64::new(0),
            pacer: Arc::new(Pacer::new()),
        })
    }

    /// Follows running now.
    pub fn running(&self) -> usize {
        self.max_follows - self.permits.available_permits()
    }

    fn request<T>(&self, message: T, timeout: Option<Duration>) -> Request<T> {
        rumbo_kit::client::authorized(message, self.token.as_ref(), timeout)
    }

    fn gateway_error(&self, call: &str, status: &Status) -> ControllerError {
        match status.code() {
            Code::NotFound => ControllerError::NotFound(status.message().to_owned()),
            Code::FailedPrecondition => {
                ControllerError::Precondition(format!("the gateway: {}", status.message()))
            }
            Code::InvalidArgument => ControllerError::invalid("robot_id", status.message()),
            Code::Unauthenticated | Code::PermissionDenied => {
                ControllerError::Precondition(format!(
                    "the gateway at {} refused the controller's credentials on {call} \
                     (controller.gateway_token): {}",
                    self.address,
                    status.message()
                ))
            }
            _ => ControllerError::Unavailable(format!(
                "the gateway at {} is unreachable ({call}): {} ({:?})",
                self.address,
                status.message(),
                status.code()
            )),
        }
    }

    /// Starts a Follow: checks the robot, takes its lease, opens Control and spawns the
    /// loop. Errors before the first message: NOT_FOUND, FAILED_PRECONDITION,
    /// UNAVAILABLE, RESOURCE_EXHAUSTED, INVALID_ARGUMENT (an output the robot does not
    /// take).
    pub async fn follow(&self, q: FollowQuery) -> Result<Responses, ControllerError> {
        let permit = self.permits.clone().try_acquire_owned().map_err(|_| {
            ControllerError::ResourceExhausted(format!(
                "{} Follows are running, the most this controller takes (controller.max_follows)",
                self.max_follows
            ))
        })?;
        let mut gateway = self.gateway.clone();
        let robots = gateway
            .list_robots(self.request(
                gw::ListRobotsRequest {
                    robot_ids: vec![q.robot_id.clone()],
                },
                Some(CALL_TIMEOUT),
            ))
            .await
            .map_err(|s| self.gateway_error("ListRobots", &s))?
            .into_inner()
            .robots;
        let Some(info) = robots.into_iter().find(|r| r.robot_id == q.robot_id) else {
            return Err(ControllerError::NotFound(format!(
                "robot_id: the gateway at {} has no robot {:?}",
                self.address, q.robot_id
            )));
        };
        let link = gw::LinkStatus::try_from(info.link).unwrap_or(gw::LinkStatus::Unspecified);
        if link != gw::LinkStatus::Connected {
            return Err(ControllerError::Unavailable(format!(
                "robot {:?}: its link is {} at the gateway",
                q.robot_id,
                link.as_str_name()
            )));
        }
        let plan = resolve(&q, &info)?;
        let recorder = match &q.recording {
            None => None,
            Some(path) => Some(
                Recorder::create(path)
                    .map_err(|e| ControllerError::invalid("recording_path", e.to_string()))?,
            ),
        };
        let clock = gw::ClockMode::try_from(info.clock).unwrap_or(gw::ClockMode::Unspecified);
        let lockstep = clock == gw::ClockMode::Lockstep;

        let n = self.serial.fetch_add(1, Ordering::Relaxed);
        let holder = format!("{}#{n}", self.holder);
        let lease = gateway
            .acquire_lease(self.request(
                gw::AcquireLeaseRequest {
                    robot_id: q.robot_id.clone(),
                    holder: holder.clone(),
                    ttl: self.lease_ttl,
                },
                Some(CALL_TIMEOUT),
            ))
            .await
            .map_err(|s| self.gateway_error("AcquireLease", &s))?
            .into_inner()
            .lease
            .map(|l| l.token)
            .unwrap_or_default();

        let unlink = |gateway| Link {
            gateway,
            token: self.token.clone(),
            robot_id: q.robot_id.clone(),
            lease: lease.clone(),
            commands: None,
        };
        // Lock-step robots: one Control stream (each command answered); real-time robots:
        // the shared fleet stream.
        let (commands, replies, attached) = if lockstep {
            let (commands, outbound) = mpsc::channel::<gw::ControlRequest>(8);
            match gateway
                .control(self.request(ReceiverStream::new(outbound), None))
                .await
            {
                Ok(r) => (Some(commands), Some(r.into_inner()), None),
                Err(s) => {
                    unlink(gateway).release().await;
                    return Err(self.gateway_error("Control", &s));
                }
            }
        } else {
            match self.link.attach(&q.robot_id, &lease).await {
                Ok(attached) => (None, None, Some(attached)),
                Err(s) => {
                    unlink(gateway).release().await;
                    return Err(self.gateway_error("ControlFleet", &s));
                }
            }
        };
        tracing::info!(robot = %q.robot_id, %holder, lockstep, rate_hz = plan.rate_hz, law = plan.spec.law.name(), "follow started");
        let (tx, rx) = mpsc::channel(FEEDBACK_BUFFER);
        let task = FollowTask {
            link: Link {
                gateway,
                token: self.token.clone(),
                robot_id: q.robot_id,
                lease,
                commands,
            },
            replies,
            attached,
            plan,
            lockstep,
            tx,
            shutdown: self.shutdown.clone(),
            recorder,
            pacer: self.pacer.clone(),
            _permit: permit,
        };
        // The loop's later calls (StreamState, ReleaseLease) stay in the Follow's trace.
        tokio::spawn(tracing::Instrument::instrument(
            task.run(),
            tracing::Span::current(),
        ));
        Ok(rx)
    }
}

/// The plan of a query on this robot: its parameters as the model unless the spec gave
/// one, and the output the robot takes (the first of the law's outputs it supports).
fn resolve(q: &FollowQuery, info: &gw::RobotInfo) -> Result<FollowPlan, ControllerError> {
    let mut spec = q.spec;
    if !q.robot_given {
        spec.robot = convert::robot_params(info.params.as_ref(), "params").map_err(|e| {
            ControllerError::Unavailable(format!(
                "robot {:?}: the gateway lists unusable parameters: {e}",
                q.robot_id
            ))
        })?;
    }
    let takes: Vec<Output> = info
        .capabilities
        .iter()
        .filter_map(|c| match common::CommandMode::try_from(*c) {
            Ok(common::CommandMode::WheelTorques) => Some(Output::WheelTorques),
            Ok(common::CommandMode::WheelSpeeds) => Some(Output::WheelSpeeds),
            Ok(common::CommandMode::Twist) => Some(Output::Twist),
            _ => None,
        })
        .collect();
    let names = || {
        takes
            .iter()
            .map(Output::name)
            .collect::<Vec<_>>()
            .join(", ")
    };
    match spec.output {
        Some(out) if !takes.contains(&out) => {
            return Err(ControllerError::invalid(
                "controller.output",
                format!(
                    "robot {:?} does not take {} (it takes {})",
                    q.robot_id,
                    out.name(),
                    names()
                ),
            ));
        }
        Some(_) => {}
        None => {
            let out = spec
                .law
                .supported_outputs()
                .iter()
                .find(|o| takes.contains(o))
                .ok_or_else(|| {
                    ControllerError::invalid(
                        "controller.output",
                        format!(
                            "the {} law commands none of the modes robot {:?} takes ({})",
                            spec.law.name(),
                            q.robot_id,
                            names()
                        ),
                    )
                })?;
            spec.output = Some(*out);
        }
    }
    spec.validate().map_err(ControllerError::from_law)?;
    Ok(FollowPlan {
        spec,
        curve: q.curve.clone(),
        rate_hz: q.rate_hz,
        goal_tolerance: q.goal_tolerance,
        max_position_error: q.max_position_error,
        settle_time: q.settle_time,
        metrics_from: q.metrics_from,
        latency_compensation: q.latency_compensation,
    })
}

/// The pilot's side of one robot at the gateway.
struct Link {
    gateway: RobotGatewayServiceClient<Channel>,
    token: Option<AsciiMetadataValue>,
    robot_id: String,
    lease: String,
    /// The Control request stream; `None` once ended.
    commands: Option<mpsc::Sender<gw::ControlRequest>>,
}

impl Link {
    fn control(&self, command: &Actuation, hold: Real) -> gw::ControlRequest {
        gw::ControlRequest {
            robot_id: self.robot_id.clone(),
            lease: self.lease.clone(),
            command: Some(convert::pb_command(command, hold)),
        }
    }

    /// Ends the Control stream and gives the lease back (the gateway stops the robot on
    /// both). Best effort, bounded in time.
    async fn release(mut self) {
        self.commands = None;
        let request = rumbo_kit::client::authorized(
            gw::ReleaseLeaseRequest {
                robot_id: self.robot_id.clone(),
                token: self.lease.clone(),
            },
            self.token.as_ref(),
            Some(Duration::from_secs(2)),
        );
        if let Err(status) = self.gateway.release_lease(request).await {
            tracing::debug!(robot = %self.robot_id, error = %status.message(), "release lease failed");
        }
    }
}

/// Why a gateway exchange failed, as an abort reason.
fn control_failure(status: &Status) -> String {
    crate::fleet_link::failure_reason(status)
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

struct FollowTask {
    link: Link,
    /// Lock-step: the Control replies.
    replies: Option<Streaming<gw::ControlResponse>>,
    /// Real time: the robot on the shared fleet stream.
    attached: Option<Attached>,
    plan: FollowPlan,
    lockstep: bool,
    tx: mpsc::Sender<Result<pb::FollowResponse, Status>>,
    shutdown: Shutdown,
    /// The run's recording, if asked for; finished when the loop ends.
    recorder: Option<Recorder>,
    pacer: Arc<Pacer<RealtimeLoop>>,
    _permit: OwnedSemaphorePermit,
}

/// A step as recorded: pose, reference, command and state at the pose's robot time.
fn record_step(recorder: &mut Recorder, obs: &Observation, feedback: &Feedback, hold: Real) {
    let t = feedback.t;
    recorder.record_pose(t, &feedback.pose);
    let r = &feedback.reference;
    recorder.record_reference(t, &rumbo_math::Pose2::new(r.x, r.y, r.theta));
    let wheels = |[left, right]: [Real; 2]| rumbo_record::Wheels { left, right };
    let mode = match feedback.command {
        Actuation::WheelTorques { left, right } => {
            rumbo_record::CommandMode::WheelTorques(rumbo_record::Wheels { left, right })
        }
        Actuation::WheelSpeeds { left, right } => {
            rumbo_record::CommandMode::WheelSpeeds(rumbo_record::Wheels { left, right })
        }
        Actuation::Twist { v, omega } => rumbo_record::CommandMode::Twist { v, omega },
    };
    recorder.record_command(t, &rumbo_record::Command { mode, hold });
    let m = &obs.measurement;
    recorder.record_state(
        m.t,
        &rumbo_record::RobotState {
            v: m.v,
            omega: m.omega,
            wheel_speeds: obs.wheels.speeds.map(wheels),
            wheel_torques: obs.wheels.torques.map(wheels),
        },
    );
}

impl FollowTask {
    async fn run(mut self) {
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
    async fn exchange(&mut self, command: &Actuation, hold: Real) -> Result<Observation, String> {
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
            Ok(Err(status)) => Err(control_failure(&status)),
            Ok(Ok(None)) => Err("gateway lost: the Control stream ended".into()),
            Ok(Ok(Some(reply))) => reply_observation(&reply),
        }
    }

    async fn lockstep(&mut self) -> End {
        let dt = self.plan.period();
        let first = match self.exchange(&Actuation::STOP, SYNC_HOLD).await {
            Ok(o) => o,
            Err(reason) => return self.failed(reason, None),
        };
        let mut tracker = Tracker::new(self.plan.clone(), first.measurement.t);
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
                record_step(recorder, &obs, feedback, dt);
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
                        Ok(o) => obs = o,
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
                if let Some(v) = *latest.borrow_and_update() {
                    return Some(v);
                }
                if latest.changed().await.is_err() {
                    return None;
                }
            }
        })
        .await;
        let Ok(Some((first, _))) = first else {
            return self.failed("gateway lost: no robot state arrived".into(), None);
        };
        let mut run = RealtimeLoop {
            tracker: Tracker::new(self.plan.clone(), first.measurement.t),
            latest,
            commander,
            tx: self.tx.clone(),
            recorder: self.recorder.take(),
            dt,
            period: Duration::from_secs_f64(dt),
            stale: Duration::from_secs_f64((5.0 * dt).max(0.5)),
            start: Instant::now(),
            last_step: None,
            outbox: None,
        };
        // The first command at once; the rest on the beat of this rate, whose first
        // period after the join is not a loop period.
        let first = run.step(Instant::now()).or_else(|| run.publish());
        run.last_step = None;
        let (run, ending) = match first {
            Some(ending) => (run, ending),
            None => {
                let membership = match self.pacer.join(run.period, run) {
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
        let RealtimeLoop {
            tracker, recorder, ..
        } = run;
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

/// How a real-time loop ended by itself.
enum LoopEnd {
    /// The tracker's ending, with the last step's feedback.
    Done(Outcome, Feedback),
    /// An abort reason.
    Failed(String),
    /// The caller went away.
    Cancelled,
}

/// One real-time Follow's loop, stepped on the [`Pacer`]'s beat of its rate: each step
/// reads the robot's latest state and runs the tracker at the step's time; its publish,
/// once every loop of the beat has stepped, queues the command on the fleet stream and
/// offers the feedback (dropped if the caller is slow). The loop-period error is the
/// time between two steps minus the period.
struct RealtimeLoop {
    tracker: Tracker,
    latest: watch::Receiver<Latest>,
    commander: Commander,
    tx: mpsc::Sender<Result<pb::FollowResponse, Status>>,
    recorder: Option<Recorder>,
    dt: Real,
    period: Duration,
    /// Abort when the latest state is older than this.
    stale: Duration,
    /// τ = 0.
    start: Instant,
    last_step: Option<Instant>,
    /// The last step's command and feedback, until published.
    outbox: Option<(Actuation, Feedback)>,
}

impl Paced for RealtimeLoop {
    type Ending = LoopEnd;

    fn panicked(&mut self, message: &str) -> LoopEnd {
        tracing::error!(%message, "a real-time control step panicked");
        LoopEnd::Failed(format!(
            "controller error: the control step failed ({message})"
        ))
    }

    fn step(&mut self, now: Instant) -> Option<LoopEnd> {
        let dt = self.dt;
        if let Some(prev) = self.last_step {
            self.tracker
                .record_period_error((now - prev).as_secs_f64() - dt);
            rumbo_kit::metrics::control_loop_tick(now - prev, self.period);
        }
        self.last_step = Some(now);
        let tau = (now - self.start).as_secs_f64();
        let Some((obs, at)) = *self.latest.borrow() else {
            return Some(LoopEnd::Failed("gateway lost: no robot state".into()));
        };
        if now.saturating_duration_since(at) > self.stale {
            let why = if self.latest.has_changed().is_err() {
                "the state stream ended"
            } else {
                "the robot's states stopped"
            };
            return Some(LoopEnd::Failed(format!(
                "gateway lost: {why} (no state for {:.2} s)",
                (now - at).as_secs_f64()
            )));
        }
        let cycle = self.tracker.cycle(tau, &obs);
        if let (Some(recorder), Ok(Cycle::Command(_, feedback) | Cycle::Done(_, feedback))) =
            (self.recorder.as_mut(), &cycle)
        {
            record_step(recorder, &obs, feedback, dt);
        }
        match cycle {
            Err(e) => Some(LoopEnd::Failed(format!("bad robot state: {e}"))),
            Ok(Cycle::Done(outcome, feedback)) => Some(LoopEnd::Done(outcome, feedback)),
            Ok(Cycle::Command(command, feedback)) => {
                self.outbox = Some((command, feedback));
                None
            }
        }
    }

    fn publish(&mut self) -> Option<LoopEnd> {
        let (command, feedback) = self.outbox.take()?;
        if !self.commander.command(&command, self.dt) {
            return Some(LoopEnd::Failed(
                "gateway lost: the ControlFleet stream closed".into(),
            ));
        }
        let message = pb::FollowResponse {
            feedback: Some(convert::pb_feedback(&feedback, self.dt)),
            result: None,
        };
        match self.tx.try_send(Ok(message)) {
            Err(mpsc::error::TrySendError::Closed(_)) => Some(LoopEnd::Cancelled),
            _ => None,
        }
    }
}

/// The observation in a Control reply; an abort reason when there is none or the robot
/// collided.
fn reply_observation(reply: &gw::ControlResponse) -> Result<Observation, String> {
    if reply.health.as_ref().is_some_and(|h| h.collided) {
        return Err("collided: the robot touched an obstacle and stopped".into());
    }
    reply
        .state
        .as_ref()
        .and_then(convert::observation)
        .ok_or_else(|| "gateway lost: a Control reply without a usable robot state".into())
}
