//! One real-time Follow's loop as the [`crate::pacer`] steps it: on each beat of its rate
//! it reads the robot's latest state from the fleet stream ([`crate::fleet_link`]), runs
//! the tracker at the beat's time and measures the loop-period error; once every loop of
//! the beat has stepped, it queues its command on the fleet stream and offers the
//! feedback, dropped if the caller is slow (the loop never waits for a caller).

use std::time::{Duration, Instant};

use rumbo_math::Real;
use rumbo_pilot::follow::{Cycle, Feedback, Outcome, Tracker};
use rumbo_proto::controller::v1 as pb;
use rumbo_record::Recorder;
use rumbo_robot::Actuation;
use tokio::sync::{mpsc, watch};
use tonic::Status;

use crate::convert;
use crate::fleet_link::{Commander, Latest};
use crate::pacer::Paced;
use crate::recording::record_step;

/// How a real-time loop ended by itself.
pub(crate) enum LoopEnd {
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
pub(crate) struct RealtimeLoop {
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

impl RealtimeLoop {
    /// The loop of `tracker` at period `dt` (s), τ = 0 now: it reads `latest`, commands
    /// through `commander`, offers feedback on `tx` and records to `recorder`.
    pub(crate) fn new(
        tracker: Tracker,
        latest: watch::Receiver<Latest>,
        commander: Commander,
        tx: mpsc::Sender<Result<pb::FollowResponse, Status>>,
        recorder: Option<Recorder>,
        dt: Real,
    ) -> Self {
        Self {
            tracker,
            latest,
            commander,
            tx,
            recorder,
            dt,
            period: Duration::from_secs_f64(dt),
            stale: Duration::from_secs_f64((5.0 * dt).max(0.5)),
            start: Instant::now(),
            last_step: None,
            outbox: None,
        }
    }

    /// The loop's period, the beat it joins.
    pub(crate) fn period(&self) -> Duration {
        self.period
    }

    /// The first step and its publish at once, off the beat; `Some` ends the loop. The
    /// beat's first period after the join is not a loop period, so it is not measured.
    pub(crate) fn first_step(&mut self) -> Option<LoopEnd> {
        let ending = self.step(Instant::now()).or_else(|| self.publish());
        self.last_step = None;
        ending
    }

    /// The tracker and the recording back, when the loop is over.
    pub(crate) fn into_parts(self) -> (Tracker, Option<Recorder>) {
        (self.tracker, self.recorder)
    }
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
        let Some((obs, at, ranges)) = self.latest.borrow().clone() else {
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
        self.tracker.sense(&ranges);
        let cycle = self.tracker.cycle(tau, &obs);
        if let (Some(recorder), Ok(Cycle::Command(_, feedback) | Cycle::Done(_, feedback))) =
            (self.recorder.as_mut(), &cycle)
        {
            record_step(recorder, &obs, feedback, dt, self.tracker.reactive_view());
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
