//! Admission of Follows: the controller's [`Fleet`] takes a Follow in — a place under
//! `controller.max_follows`, the robot as the gateway lists it, the plan for that robot,
//! the recording file, the lease, the robot's control — and spawns its task
//! ([`crate::follow_task`]). Every refusal comes before the first message.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use rumbo_kit::Shutdown;
use rumbo_kit::config::ConfigError;
use rumbo_math::Real;
use rumbo_pilot::follow::FollowPlan;
use rumbo_pilot::vocabulary::Output;
use rumbo_proto::controller::v1 as pb;
use rumbo_proto::gateway::v1 as gw;
use rumbo_record::Recordings;
use tokio::sync::{Semaphore, mpsc};
use tokio_stream::wrappers::ReceiverStream;
use tonic::Status;

use crate::convert::FollowQuery;
use crate::error::ControllerError;
use crate::fleet_link::FleetLink;
use crate::follow_task::{FollowTask, RobotLink};
use crate::gateway_client::GatewayClient;
use crate::gateway_robot::GatewayRobot;
use crate::pacer::Pacer;
use crate::realtime_loop::RealtimeLoop;
use crate::settings::ControllerSettings;

/// How an operator turns the controller's recordings on (named when a request asks for one
/// while they are off).
pub const RECORDING_SETTING: &str = "controller.recording_dir (env RUMBO_CONTROLLER_RECORDING_DIR)";

/// Feedback messages buffered per Follow.
pub const FEEDBACK_BUFFER: usize = 16;

/// The response stream of one Follow.
pub type Responses = mpsc::Receiver<Result<pb::FollowResponse, Status>>;

/// The controller's Follows.
#[derive(Debug)]
pub struct Fleet {
    gateway: GatewayClient,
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
    /// Where requests' recordings go (`controller.recording_dir`), or off.
    recordings: Recordings,
}

impl Fleet {
    /// A fleet over one lazily connected gateway channel. Needs a tokio runtime.
    /// Opens (creates) `controller.recording_dir` when set.
    pub fn new(settings: &ControllerSettings, shutdown: Shutdown) -> Result<Self, ConfigError> {
        let gateway = GatewayClient::new(settings)?;
        let recordings = Recordings::open(&settings.recording_dir, RECORDING_SETTING)
            .map_err(|e| ConfigError::new("controller.recording_dir", e.to_string()))?;
        Ok(Self {
            recordings,
            link: FleetLink::new(gateway.clone()),
            gateway,
            permits: Arc::new(Semaphore::new(settings.max_follows)),
            max_follows: settings.max_follows,
            holder: settings.holder.clone(),
            lease_ttl: settings.lease_ttl,
            shutdown,
            serial: AtomicU64::new(0),
            pacer: Arc::new(Pacer::new()),
        })
    }

    /// Where requests' recordings go, or off.
    pub fn recordings(&self) -> &Recordings {
        &self.recordings
    }

    /// Follows running now.
    pub fn running(&self) -> usize {
        self.max_follows - self.permits.available_permits()
    }

    /// Starts a Follow: checks the robot, takes its lease, opens its control and spawns
    /// the loop. Errors before the first message: NOT_FOUND, FAILED_PRECONDITION,
    /// UNAVAILABLE, RESOURCE_EXHAUSTED, INVALID_ARGUMENT (an output the robot does not
    /// take).
    pub async fn follow(
        &self,
        q: FollowQuery,
        caller: rumbo_kit::auth::Caller,
    ) -> Result<Responses, ControllerError> {
        let permit = self.permits.clone().try_acquire_owned().map_err(|_| {
            ControllerError::ResourceExhausted(format!(
                "{} Follows are running, the most this controller takes (controller.max_follows)",
                self.max_follows
            ))
        })?;
        let robot = self.gateway.robot(&q.robot_id, &caller).await?;
        if !robot.connected {
            return Err(ControllerError::Unavailable(format!(
                "robot {:?}: its link is {} at the gateway",
                q.robot_id, robot.link
            )));
        }
        // A lock-step robot's state is only as new as its last command (a Reset since is
        // not seen until the next one), so its first reply decides instead.
        if robot.collided && !robot.lockstep {
            return Err(ControllerError::Precondition(format!(
                "robot {:?} {}",
                q.robot_id,
                crate::follow_task::COLLIDED
            )));
        }
        let plan = plan(&q, &robot)?;
        let recorder = q
            .recording
            .as_ref()
            .map(rumbo_record::Target::create)
            .transpose()
            .map_err(ControllerError::recording)?;
        let lockstep = robot.lockstep;

        let n = self.serial.fetch_add(1, Ordering::Relaxed);
        let holder = format!("{}#{n}", self.holder);
        let lease = self
            .gateway
            .acquire_lease(&q.robot_id, &holder, self.lease_ttl, &caller)
            .await?;

        let mut link = RobotLink {
            gateway: self.gateway.clone(),
            robot_id: q.robot_id.clone(),
            lease,
            caller,
            commands: None,
        };
        // Lock-step robots: one Control stream (each command answered); real-time robots:
        // the shared fleet stream.
        let (replies, attached) = if lockstep {
            let (commands, outbound) = mpsc::channel::<gw::ControlRequest>(8);
            match self
                .gateway
                .control(ReceiverStream::new(outbound), &link.caller)
                .await
            {
                Ok(replies) => {
                    link.commands = Some(commands);
                    (Some(replies), None)
                }
                Err(s) => {
                    link.release().await;
                    return Err(self.gateway.error("Control", &s));
                }
            }
        } else {
            match self.link.attach(&q.robot_id, &link.lease).await {
                Ok(attached) => (None, Some(attached)),
                Err(s) => {
                    link.release().await;
                    return Err(self.gateway.error("ControlFleet", &s));
                }
            }
        };
        tracing::info!(robot = %q.robot_id, %holder, lockstep, rate_hz = plan.rate_hz, law = plan.spec.law.name(), "follow started");
        let (tx, rx) = mpsc::channel(FEEDBACK_BUFFER);
        let task = FollowTask {
            link,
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
///
/// Nothing is validated twice: the spec was checked at the edge (the law's parameters,
/// an explicit output against the law), the robot's parameters when it was converted
/// ([`GatewayRobot`]), and a chosen output is one of the law's own.
fn plan(q: &FollowQuery, robot: &GatewayRobot) -> Result<FollowPlan, ControllerError> {
    let mut spec = q.spec;
    if !q.robot_given {
        spec.robot = robot.params.clone().map_err(|e| {
            ControllerError::Unavailable(format!(
                "robot {:?}: the gateway lists unusable parameters: {e}",
                q.robot_id
            ))
        })?;
    }
    let takes = &robot.takes;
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
    debug_assert!(spec.validate().is_ok(), "{spec:?}");
    Ok(FollowPlan {
        spec,
        curve: q.curve.clone(),
        rate_hz: q.rate_hz,
        goal_tolerance: q.goal_tolerance,
        heading_tolerance: q.heading_tolerance,
        max_position_error: q.max_position_error,
        settle_time: q.settle_time,
        metrics_from: q.metrics_from,
        latency_compensation: q.latency_compensation,
        // The guard keeps the robot's body out of the obstacles: the footprint's margin is
        // the planner's room for error, so the guard lets the robot that far into it (at
        // least GUARD_TOLERANCE: a path without one runs along the grown boundary).
        guard: q
            .free_space
            .clone()
            .map(|(space, margin)| rumbo_pilot::follow::Guard {
                clearance: std::sync::Arc::new(move |p| {
                    space.signed_distance(p) + margin.max(rumbo_pilot::follow::GUARD_TOLERANCE)
                }),
                braking: spec.robot.max_accel,
                bounds_deviation: q.deviation_from_clearance,
            }),
        reactive: q.reactive.clone().map(|r| rumbo_pilot::follow::Reactive {
            params: r.params,
            mapped: r.map.map(|space| {
                std::sync::Arc::new(move |p| space.signed_distance(p))
                    as std::sync::Arc<dyn Fn(rumbo_math::Point2) -> Real + Send + Sync>
            }),
            map_tolerance: r.map_tolerance,
        }),
    })
}
