//! One `Follow` as pure logic: the pilot's cycle (thesis figure 2.5's pilot level, chapter
//! 3.3's 10 Hz loop) without the transport. [`Tracker::cycle`] answers the command for one
//! period, or how the run ended, and accumulates the run's metrics; the controller service
//! clocks it and talks to the gateway. Times and endings: `docs/pilot.md`.

use std::sync::Arc;

use rumbo_curve::{Curve, Sample};
use rumbo_math::{Pose2, Real};
use rumbo_robot::Actuation;

use crate::law::{self, ControllerSpec, Law};
use crate::reactive::{self, Range, ReactiveParams};
use crate::vocabulary::{ControllerState, LawError, Measurement, TrackingError};

/// Below this speed (m/s) the robot counts as slow for arrival.
pub const SLOW_SPEED: Real = 0.1;
/// Below this turn rate (rad/s) the robot counts as slow for arrival.
pub const SLOW_TURN_RATE: Real = 0.5;

/// What a Follow tracks and how.
#[derive(Clone)]
pub struct FollowPlan {
    /// The law, its output and robot model (already resolved against the robot).
    pub spec: ControllerSpec,
    /// The reference, evaluated exactly (spline segments or an analytic curve).
    pub curve: Arc<dyn Curve + Send + Sync>,
    /// Loop rate (Hz, in (0, 1000]).
    pub rate_hz: Real,
    /// Arrival distance to the end point (m, > 0).
    pub goal_tolerance: Real,
    /// Arrival heading tolerance (rad, > 0): when given, the robot arrives only with its
    /// heading this close to the trajectory's final heading.
    pub heading_tolerance: Option<Real>,
    /// Abort beyond this position error (m, > 0).
    pub max_position_error: Real,
    /// How long after the end to wait for arrival (s, >= 0).
    pub settle_time: Real,
    /// Start of the metrics window (s of trajectory time, >= 0).
    pub metrics_from: Real,
    /// Predict the observed pose forward to the control time (see [`predict`]).
    pub latency_compensation: bool,
    /// The collision guard, when the Follow was given the map (see [`Guard`]).
    pub guard: Option<Guard>,
    /// The reactive layer, when the Follow asked for it (see [`Reactive`]).
    pub reactive: Option<Reactive>,
}

/// The reactive layer of a Follow ([`crate::reactive`]): the echoes the map does not
/// explain push the robot away from them, and one on its braking path stops it ("obstacle
/// sensed"), the echoes kept for the mission ([`Tracker::sensed_obstacle`]).
#[derive(Clone)]
pub struct Reactive {
    /// The gains.
    pub params: ReactiveParams,
    /// Signed distance (m) from a point to the map's own obstacles and bounds (negative
    /// inside), when the Follow was given the map: echoes within `map_tolerance` of it are
    /// the map's.
    pub mapped: Option<Arc<dyn Fn(rumbo_math::Point2) -> Real + Send + Sync>>,
    /// How close to the map an echo is the map's (m).
    pub map_tolerance: Real,
}

/// The collision guard (the model is Nav2's collision monitor, in its "approach" mode):
/// each cycle the command about to be sent is run forward from the robot's pose, along the
/// unicycle arc of its twist, for one period and then braking to a stop; if the
/// robot's reference point would leave the free space (the map's obstacles grown by the
/// footprint, the bounds shrunk by it) anywhere on that arc, the robot is stopped and the
/// Follow ends "collision guard: …", which a mission takes as a deviation and re-plans.
#[derive(Clone)]
pub struct Guard {
    /// Signed distance (m) from a position of the robot's reference point to the grown
    /// obstacles (negative inside one).
    pub clearance: Arc<dyn Fn(rumbo_math::Point2) -> Real + Send + Sync>,
    /// The deceleration the robot brakes with (m/s², > 0).
    pub braking: Real,
    /// Whether the deviation bound is what the clearance allows (the Follow left
    /// `max_position_error` unset): the pilot aborts once the position error exceeds the
    /// reference point's clearance (at least [`GUARD_TOLERANCE`], at most the bound).
    pub bounds_deviation: bool,
}

/// How long (s) the reactive layer keeps readings to narrow an obstacle's echoes down.
pub const HISTORY: Real = 3.0;

/// The least room (m) into the grown obstacles a guard lets the robot: the footprint's
/// margin, but at least this much, because a path planned without a margin runs along
/// their boundary and the pilot's tracking error on it is a few centimetres (E3: 2.5 cm at
/// most). A mission's plan keeps 5 cm by default, and then the guard stops the robot before
/// the footprint itself would touch (docs/pilot.md, "The collision guard").
pub const GUARD_TOLERANCE: Real = 0.03;

/// Spacing of the guard's checks along the predicted arc (m).
const GUARD_STEP: Real = 0.01;

impl Guard {
    /// The first position on the predicted path that is not free, with the distance along
    /// it (m), for a robot at `pose` commanded (v, Ω) for `period` s and then braking to a
    /// stop at `braking` on the same curvature: an arc of length |v|·period + v²/(2·braking)
    /// and curvature Ω/v (none when v = 0: turning in place moves nothing). A robot that is
    /// already not free may move as long as it goes no deeper (1 mm). O(length / 1 cm)
    /// clearance queries.
    pub fn contact(
        &self,
        pose: &Pose2,
        v: Real,
        omega: Real,
        period: Real,
    ) -> Option<(Pose2, Real)> {
        // A robot already inside (pushed in, or parked against a wall) may move as long as
        // it does not go deeper: it is moving out.
        let floor = (self.clearance)(rumbo_math::Point2::new(pose.x, pose.y)).min(0.0) - 1e-3;
        braking_arc(pose, v, omega, period, self.braking)
            .skip(1)
            .find(|(p, _)| (self.clearance)(rumbo_math::Point2::new(p.x, p.y)) < floor)
    }
}

/// The positions, every [`GUARD_STEP`] from the pose itself, of a robot at `pose`
/// commanded (v, Ω) for `period` s and then braking at `braking` m/s² on the same
/// curvature (an arc of length |v|·period + v²/(2·braking)), each with the distance along
/// it (m); none when v = 0 (turning in place moves nothing). What the guard and the
/// reactive layer look ahead along.
pub(crate) fn braking_arc(
    pose: &Pose2,
    v: Real,
    omega: Real,
    period: Real,
    braking: Real,
) -> impl Iterator<Item = (Pose2, Real)> + '_ {
    let moving = v.abs() >= 1e-9;
    let length = v.abs() * period + v * v / (2.0 * braking);
    let steps = if moving {
        (length / GUARD_STEP).ceil().clamp(1.0, 10_000.0) as usize
    } else {
        0
    };
    (0..=steps).filter(move |_| moving).map(move |k| {
        let s = length * k as Real / steps as Real;
        // Travelling s along the arc takes s/|v| at the commanded twist.
        (predict_arc(pose, v, omega, s / v.abs()), s)
    })
}

/// The pose `t` s after `pose` on the arc of constant (v, Ω) (2.17), any `t`: the chord
/// v·t·sinc(dθ/2) taken at the mid heading. O(1).
fn predict_arc(pose: &Pose2, v: Real, omega: Real, t: Real) -> Pose2 {
    let dtheta = omega * t;
    let half = 0.5 * dtheta;
    let sinc = if half.abs() < 1e-6 {
        1.0 - half * half / 6.0
    } else {
        half.sin() / half
    };
    let chord = v * t * sinc;
    let mid = pose.theta + half;
    Pose2::new(
        pose.x + chord * mid.cos(),
        pose.y + chord * mid.sin(),
        rumbo_math::wrap_angle(pose.theta + dtheta),
    )
}

/// The longest observation age (s) [`predict`] bridges; older poses are used as they are.
pub const MAX_PREDICTION: Real = 0.5;

/// The pose `age` seconds after `pose`, moving at the measured (v, Ω): the exact
/// unicycle arc (2.17) for constant twist, with the chord taken at the mid heading.
/// O(1). Bridges the motion-capture latency (the thesis's OptiTrack delivers each frame
/// some 10 ms after taking it), which otherwise shows as a lag of v · latency.
pub fn predict(pose: &Pose2, v: Real, omega: Real, age: Real) -> Pose2 {
    if !(age > 0.0 && age <= MAX_PREDICTION) {
        return *pose;
    }
    predict_arc(pose, v, omega, age)
}

impl std::fmt::Debug for Guard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Guard")
            .field("braking", &self.braking)
            .finish_non_exhaustive()
    }
}

impl std::fmt::Debug for FollowPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FollowPlan")
            .field("spec", &self.spec)
            .field("t_range", &self.curve.t_range())
            .field("rate_hz", &self.rate_hz)
            .field("goal_tolerance", &self.goal_tolerance)
            .field("max_position_error", &self.max_position_error)
            .field("settle_time", &self.settle_time)
            .field("metrics_from", &self.metrics_from)
            .finish()
    }
}

impl FollowPlan {
    /// The control period 1/rate_hz (s): every command's hold.
    pub fn period(&self) -> Real {
        1.0 / self.rate_hz
    }

    /// The trajectory's duration (s).
    pub fn duration(&self) -> Real {
        self.curve.duration()
    }

    /// The reference at trajectory time `tau`: the curve's sample before its end, its end
    /// point at rest after it. O(1) for analytic curves, O(log segments) for splines.
    pub fn reference(&self, tau: Real) -> Sample {
        let (t_start, _) = self.curve.t_range();
        reference_at(self.curve.as_ref(), t_start + tau.max(0.0))
    }
}

/// The reference at curve time `t`: the curve's sample before its end, its end point at
/// rest after it (every rate zero: the robot is to stand there). O(1) for analytic curves,
/// O(log pieces) for splines.
pub fn reference_at(curve: &dyn Curve, t: Real) -> Sample {
    let (_, t_end) = curve.t_range();
    if t < t_end {
        return curve.eval(t);
    }
    let end = curve.eval(t_end);
    Sample {
        t,
        v: 0.0,
        omega: 0.0,
        dx: 0.0,
        dy: 0.0,
        ddx: 0.0,
        ddy: 0.0,
        dv: 0.0,
        domega: 0.0,
        ..end
    }
}

/// The robot as one state of the gateway reports it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observation {
    /// Robot time of the pose (s), the pose, and the measured twist.
    pub measurement: Measurement,
    /// Largest |wheel torque| the robot reports (N·m; 0 when it reports none).
    pub wheel_torque: Real,
    /// The wheels as reported, for recordings.
    pub wheels: WheelReport,
}

/// Wheel speeds (rad/s) and applied torques (N·m) as `[left, right]`, where the robot
/// reports them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelReport {
    /// Wheel speeds `[left, right]`, rad/s; `None` when not reported.
    pub speeds: Option<[Real; 2]>,
    /// Applied wheel torques `[left, right]`, N·m; `None` when not reported.
    pub torques: Option<[Real; 2]>,
}

/// What one step reports (the contract's `FollowFeedback`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// Robot time of the observed pose (s).
    pub t: Real,
    /// The observed pose (m, m, rad in the map frame), as measured, not predicted.
    pub pose: Pose2,
    /// The reference at the pose's time.
    pub reference: Sample,
    /// The observed pose's tracking error against that reference.
    pub error: TrackingError,
    /// The command sent for the next period (a stop at the end).
    pub command: Actuation,
    /// Fraction of the trajectory's duration elapsed, 0 to 1.
    pub progress: Real,
}

/// How a Follow ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The trajectory is over and the robot is within the goal tolerance and slow.
    Arrived,
    /// Given up; the reason starts with "tracking error", "gateway lost", "not arrived"
    /// or says what else happened.
    Aborted(String),
    /// The caller went away.
    Cancelled,
}

/// The result of one cycle.
#[derive(Debug, Clone, PartialEq)]
pub enum Cycle {
    /// Hold this command for one period.
    Command(Actuation, Feedback),
    /// The run is over (the caller stops the robot).
    Done(Outcome, Feedback),
}

/// The metrics of a run (the contract's `FollowMetrics`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FollowMetrics {
    /// Largest position error of an observation in the window, m.
    pub max_position_error: Real,
    /// Root-mean-square position error over the window's observations, m.
    pub rms_position_error: Real,
    /// Largest |heading error| in the window, rad.
    pub max_heading_error: Real,
    /// Mean position error (distance to the moving reference) over the window, m.
    pub mean_distance: Real,
    /// Largest |wheel torque| reported or commanded in the window, N·m.
    pub max_wheel_torque: Real,
    /// Largest |along-track error| in the window, m.
    pub max_along_track: Real,
    /// Largest |cross-track error| in the window, m.
    pub max_cross_track: Real,
    /// Robot time from the first observation to the last (s).
    pub duration: Real,
    /// Commands sent.
    pub steps: u32,
    /// 99th percentile loop-period error (s, to 50 µs bins); 0 when not measured.
    pub p99_period_error: Real,
    /// Largest loop-period error (s); 0 when not measured.
    pub max_period_error: Real,
    /// Distance from the last observed position to the trajectory's end point (m).
    pub final_position_error: Real,
    /// The trajectory's final heading minus the last observed heading, wrapped (rad).
    pub final_heading_error: Real,
}

/// Loop-period errors in 50 µs bins up to 100 ms (the last bin holds everything above).
#[derive(Debug, Clone)]
pub struct PeriodHistogram {
    bins: Vec<u32>,
    count: u64,
    max: Real,
}

const BIN: Real = 50e-6;
const BINS: usize = 2001;

impl Default for PeriodHistogram {
    fn default() -> Self {
        Self {
            bins: vec![0; BINS],
            count: 0,
            max: 0.0,
        }
    }
}

impl PeriodHistogram {
    /// Records one |actual − nominal| period error (s).
    pub fn record(&mut self, error: Real) {
        let e = error.abs();
        let i = ((e / BIN) as usize).min(BINS - 1);
        self.bins[i] += 1;
        self.count += 1;
        self.max = self.max.max(e);
    }

    /// Merges another histogram into this one.
    pub fn merge(&mut self, other: &PeriodHistogram) {
        for (a, b) in self.bins.iter_mut().zip(&other.bins) {
            *a += b;
        }
        self.count += other.count;
        self.max = self.max.max(other.max);
    }

    /// The `q` quantile (upper edge of its bin), 0 when empty.
    pub fn quantile(&self, q: Real) -> Real {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q * self.count as Real).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, n) in self.bins.iter().enumerate() {
            seen += u64::from(*n);
            if seen >= rank {
                return ((i + 1) as Real * BIN).min(self.max);
            }
        }
        self.max
    }

    /// The largest error recorded (s); 0 before any.
    pub fn max(&self) -> Real {
        self.max
    }

    /// How many errors were recorded.
    pub fn count(&self) -> u64 {
        self.count
    }
}

/// The pilot's state across the cycles of one Follow.
#[derive(Debug, Clone)]
pub struct Tracker {
    plan: FollowPlan,
    t0: Real,
    state: ControllerState,
    lookahead: Real,
    steps: u32,
    last_t: Real,
    // Metric accumulators over the window.
    n: u64,
    sum: Real,
    sum_sq: Real,
    metrics: FollowMetrics,
    periods: PeriodHistogram,
    /// The range sensors' latest readings ([`Tracker::sense`]).
    ranges: Vec<Range>,
    /// The echoes that stopped the robot, once they have.
    sensed_obstacle: Vec<rumbo_math::Point2>,
    /// The readings of the last [`HISTORY`] s with the poses they were taken from: what
    /// they show free narrows an obstacle's echoes down ([`reactive::consistent`]).
    history: Vec<(Range, Pose2)>,
    /// Since when (robot time, s) the reactive layer has held the robot nearly still.
    held_since: Option<Real>,
    /// The last cycle's unmapped echoes and the repulsive force on the robot (m/s², map
    /// frame), for recordings.
    last_reactive: Option<(Vec<rumbo_math::Point2>, (Real, Real))>,
}

impl Tracker {
    /// A tracker whose trajectory starts at robot time `t0` (the first observation's).
    pub fn new(plan: FollowPlan, t0: Real) -> Self {
        let first = plan.reference(0.0);
        let lookahead = match &plan.spec.law {
            Law::Potential(p) => p.lookahead_time(&first),
            _ => 0.0,
        };
        Self {
            plan,
            t0,
            state: ControllerState::default(),
            lookahead,
            steps: 0,
            last_t: t0,
            n: 0,
            sum: 0.0,
            sum_sq: 0.0,
            metrics: FollowMetrics::default(),
            periods: PeriodHistogram::default(),
            ranges: Vec::new(),
            sensed_obstacle: Vec::new(),
            history: Vec::new(),
            held_since: None,
            last_reactive: None,
        }
    }

    /// The range sensors' latest readings, for the next cycles' reactive layer (they stand
    /// until the next call).
    pub fn sense(&mut self, ranges: &[Range]) {
        self.ranges.clear();
        self.ranges.extend_from_slice(ranges);
    }

    /// What the reactive layer saw in the last cycle: the echoes the map does not explain
    /// and the repulsive force on the robot (m/s², map frame); none without the layer or
    /// readings.
    pub fn reactive_view(&self) -> Option<(&[rumbo_math::Point2], (Real, Real))> {
        self.last_reactive.as_ref().map(|(p, f)| (&p[..], *f))
    }

    /// The echoes that stopped the robot ("obstacle sensed"), map frame; empty otherwise.
    pub fn sensed_obstacle(&self) -> &[rumbo_math::Point2] {
        &self.sensed_obstacle
    }

    /// What this Follow tracks and how.
    pub fn plan(&self) -> &FollowPlan {
        &self.plan
    }

    /// Records a loop-period error (s) of the real-time clock.
    pub fn record_period_error(&mut self, error: Real) {
        self.periods.record(error);
    }

    /// The loop-period errors recorded so far.
    pub fn periods(&self) -> &PeriodHistogram {
        &self.periods
    }

    /// One cycle at control time `tau` (s since the start) with the latest observation.
    /// O(1) plus one or two reference evaluations.
    ///
    /// Errors: only a law's refusal of a non-finite input (a broken observation).
    pub fn cycle(&mut self, tau: Real, obs: &Observation) -> Result<Cycle, LawError> {
        let plan = &self.plan;
        let m = &obs.measurement;
        let duration = plan.duration();
        let tau_pose = m.t - self.t0;
        let at_pose = plan.reference(tau_pose);
        let error = TrackingError::of(&m.pose, &at_pose);
        let progress = (tau / duration).clamp(0.0, 1.0);
        self.last_t = self.last_t.max(m.t);
        if tau_pose >= plan.metrics_from - 1e-9 && tau_pose <= duration + 1e-9 {
            self.n += 1;
            self.sum += error.position;
            self.sum_sq += error.position * error.position;
            let mm = &mut self.metrics;
            mm.max_position_error = mm.max_position_error.max(error.position);
            mm.max_heading_error = mm.max_heading_error.max(error.heading.abs());
            mm.max_wheel_torque = mm.max_wheel_torque.max(obs.wheel_torque);
            mm.max_along_track = mm.max_along_track.max(error.along_track.abs());
            mm.max_cross_track = mm.max_cross_track.max(error.cross_track.abs());
        }
        let end = plan.reference(duration);
        self.metrics.final_position_error = (end.x - m.pose.x).hypot(end.y - m.pose.y);
        self.metrics.final_heading_error = rumbo_math::wrap_angle(end.theta - m.pose.theta);
        let feedback = |command| Feedback {
            t: m.t,
            pose: m.pose,
            reference: at_pose,
            error,
            command,
            progress,
        };
        let room = match &plan.guard {
            Some(g) if g.bounds_deviation => {
                (g.clearance)(rumbo_math::Point2::new(at_pose.x, at_pose.y))
                    .clamp(GUARD_TOLERANCE, plan.max_position_error)
            }
            _ => plan.max_position_error,
        };
        if error.position > room {
            let bound = if room < plan.max_position_error {
                format!("the {room:.3} m the clearance allows here (max_position_error unset)")
            } else {
                format!("max_position_error {} m", plan.max_position_error)
            };
            return Ok(Cycle::Done(
                Outcome::Aborted(format!(
                    "tracking error {:.3} m exceeds {bound} at t = {:.2} s",
                    error.position, tau_pose
                )),
                feedback(Actuation::STOP),
            ));
        }
        if tau >= duration - 1e-9 {
            let distance = self.metrics.final_position_error;
            let heading = self.metrics.final_heading_error;
            if distance <= plan.goal_tolerance
                && plan
                    .heading_tolerance
                    .is_none_or(|tol| heading.abs() <= tol)
                && m.v.abs() <= SLOW_SPEED
                && m.omega.abs() <= SLOW_TURN_RATE
            {
                return Ok(Cycle::Done(Outcome::Arrived, feedback(Actuation::STOP)));
            }
            if tau > duration + plan.settle_time + 1e-9 {
                let tol = plan
                    .heading_tolerance
                    .map_or(String::new(), |t| format!(", heading_tolerance {t} rad"));
                return Ok(Cycle::Done(
                    Outcome::Aborted(format!(
                        "not arrived: {distance:.3} m from the end point (goal_tolerance {} m), \
                         heading {heading:.3} rad off{tol}, at v = {:.3} m/s, omega = {:.3} rad/s, \
                         settle_time {} s after the end",
                        plan.goal_tolerance, m.v, m.omega, plan.settle_time
                    )),
                    feedback(Actuation::STOP),
                ));
            }
        }
        let now = plan.reference(tau);
        let ahead = if self.lookahead > 0.0 {
            plan.reference(tau + self.lookahead)
        } else {
            now
        };
        let pose = if plan.latency_compensation {
            predict(&m.pose, m.v, m.omega, tau - tau_pose)
        } else {
            m.pose
        };
        let robot = Measurement { t: tau, pose, ..*m };
        let mut out = law::step(&plan.spec, &self.state, &robot, &now, &ahead, plan.period())?;
        let twist = |command: &Actuation| match *command {
            Actuation::Twist { v, omega } => (v, omega),
            Actuation::WheelSpeeds { left, right } => {
                let t = rumbo_robot::kinematics::twist_from_wheels(
                    &plan.spec.robot,
                    rumbo_robot::WheelSpeeds::new(left, right),
                );
                (t.v, t.omega)
            }
            Actuation::WheelTorques { .. } => (m.v, m.omega),
        };
        if let Some(layer) = &plan.reactive
            && !self.ranges.is_empty()
        {
            // Each echo from where the robot was when it was taken (the sonar's 10 Hz lags the
            // pose: a turn would swing far echoes off the walls they came from).
            let pose_at = |t: Real| predict_arc(&m.pose, m.v, m.omega, t - m.t);
            // Readings newer than the newest kept (a reading that stands over several
            // cycles is kept once; O(readings) a cycle).
            let newest = self.history.last().map_or(Real::NEG_INFINITY, |(h, _)| h.t);
            let mut fresh: Vec<_> = self
                .ranges
                .iter()
                .filter(|r| r.t > newest)
                .copied()
                .collect();
            fresh.sort_by(|a, b| a.t.total_cmp(&b.t));
            self.history
                .extend(fresh.into_iter().map(|r| (r, pose_at(r.t))));
            let old = self.history.partition_point(|(h, _)| h.t < m.t - HISTORY);
            self.history.drain(..old);
            let points = reactive::unmapped_points(
                pose_at,
                &self.ranges,
                layer.mapped.as_deref().map(|f| f as &dyn Fn(_) -> Real),
                layer.map_tolerance,
            );
            let mut commanded = twist(&out.command);
            let mut held = false;
            let mut force = rumbo_math::Vec2::zeros();
            // The layer acts on the speeds a law commands; a torque command is left as
            // the law made it (its stop check still runs on the measured twist).
            if !matches!(out.command, Actuation::WheelTorques { .. }) && !points.is_empty() {
                let e = reactive::evade(&layer.params, &pose, m.v, commanded, &points);
                force = e.force;
                held = commanded.0.abs() > 0.5 * SLOW_SPEED
                    && e.v.abs() < reactive::HELD_FRACTION * commanded.0.abs();
                let command = crate::vocabulary::speed_command(
                    &plan.spec.robot,
                    plan.spec.resolved_output(),
                    e.v,
                    e.omega,
                );
                out.command = rumbo_robot::limits::saturate(&plan.spec.robot, command).0;
                commanded = twist(&out.command);
            }
            self.last_reactive = Some((points.clone(), (force.x, force.y)));
            self.held_since = if held {
                self.held_since.or(Some(m.t))
            } else {
                None
            };
            // The reference's path over the look-ahead, every 5 cm at its speed (at most
            // 200 positions; a reference at rest is one).
            let ahead_t = layer.params.look_ahead.min((duration - tau).max(0.0));
            let steps = ((ahead_t * now.v.abs().max(0.05)) / 0.05)
                .ceil()
                .clamp(1.0, 200.0) as usize;
            let path = (0..=steps).map(|k| {
                let r = plan.reference(tau + ahead_t * k as Real / steps as Real);
                rumbo_math::Point2::new(r.x, r.y)
            });
            let blocked = reactive::on_path(&layer.params, path, &points)
                .map(|(at, on)| {
                    (format!(
                        "an echo the map does not explain at ({:.3}, {:.3}) lies on the path ahead, at ({:.3}, {:.3})",
                        at.x, at.y, on.x, on.y
                    ), at)
                })
                .or_else(|| {
                    reactive::blocking(
                        &layer.params,
                        &pose,
                        commanded,
                        plan.period(),
                        plan.spec.robot.max_accel,
                        &points,
                    )
                    .map(|(at, ahead)| {
                        (format!(
                            "an echo the map does not explain at ({:.3}, {:.3}) is in the way {ahead:.3} m ahead",
                            at.x, at.y
                        ), at)
                    })
                })
            .or_else(|| {
                let since = self.held_since?;
                let centre = rumbo_math::Point2::new(pose.x, pose.y);
                let nearest = points
                    .iter()
                    .min_by(|a, b| (**a - centre).norm().total_cmp(&(**b - centre).norm()))?;
                (m.t - since >= layer.params.stuck_time - 1e-9).then(|| {
                    (format!(
                        "the echoes the map does not explain have held the robot for {:.1} s",
                        m.t - since
                    ), *nearest)
                })
            });
            if let Some((why, at)) = blocked {
                // The echoes of the obstacle in the way: those near the one that blocked,
                // less what the other readings show free.
                let near: Vec<_> = points
                    .into_iter()
                    .filter(|q| (q - at).norm() <= reactive::CLUSTER)
                    .collect();
                let kept = reactive::consistent(&near, &self.history, layer.map_tolerance);
                self.sensed_obstacle = if kept.is_empty() { near } else { kept };
                return Ok(Cycle::Done(
                    Outcome::Aborted(format!("obstacle sensed: {why}; stopped")),
                    feedback(Actuation::STOP),
                ));
            }
        }
        if let Some(guard) = &plan.guard {
            let (v, omega) = twist(&out.command);
            if let Some((at, ahead)) = guard.contact(&pose, v, omega, plan.period()) {
                return Ok(Cycle::Done(
                    Outcome::Aborted(format!(
                        "collision guard: at v = {v:.3} m/s, omega = {omega:.3} rad/s the robot would leave the free space at ({:.3}, {:.3}), {ahead:.3} m ahead; stopped",
                        at.x, at.y
                    )),
                    feedback(Actuation::STOP),
                ));
            }
        }
        self.state = out.state;
        self.lookahead = out.next_lookahead;
        self.steps += 1;
        if let Actuation::WheelTorques { left, right } = out.command
            && tau_pose >= plan.metrics_from - 1e-9
            && tau_pose <= duration + 1e-9
        {
            let mm = &mut self.metrics;
            mm.max_wheel_torque = mm.max_wheel_torque.max(left.abs()).max(right.abs());
        }
        Ok(Cycle::Command(out.command, feedback(out.command)))
    }

    /// The run's metrics so far.
    pub fn metrics(&self) -> FollowMetrics {
        let mut m = self.metrics;
        if self.n > 0 {
            let n = self.n as Real;
            m.rms_position_error = (self.sum_sq / n).sqrt();
            m.mean_distance = self.sum / n;
        }
        m.duration = self.last_t - self.t0;
        m.steps = self.steps;
        m.p99_period_error = self.periods.quantile(0.99);
        m.max_period_error = self.periods.max();
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::de_luca::DeLucaParams;
    use crate::potential::PotentialParams;
    use crate::vocabulary::Output;
    use rumbo_curve::Line;
    use rumbo_math::Point2;
    use rumbo_robot::{InputMode, Model, RobotParams, RobotSim, SimConfig};

    fn plan(law: Law, duration: Real) -> FollowPlan {
        FollowPlan {
            spec: ControllerSpec {
                law,
                output: Some(Output::WheelSpeeds),
                robot: RobotParams::amigobot(),
            },
            curve: Arc::new(Line {
                start: Point2::new(0.0, 0.0),
                heading: 0.0,
                speed: 0.2,
                duration,
            }),
            rate_hz: 10.0,
            goal_tolerance: 0.05,
            heading_tolerance: None,
            max_position_error: 0.5,
            settle_time: 5.0,
            metrics_from: 0.0,
            latency_compensation: true,
            guard: None,
            reactive: None,
        }
    }

    /// The dynamic AmigoBot at `start`, taking wheel speeds.
    fn amigobot_at(start: Pose2) -> RobotSim {
        RobotSim::new(SimConfig {
            params: RobotParams::amigobot(),
            model: Model::Dynamic,
            input_mode: InputMode::WheelSpeed,
            initial_pose: start,
            ..SimConfig::default()
        })
        .unwrap()
    }

    /// Runs a tracker against the in-process simulator, exact observations, lock-step;
    /// answers the ending, the metrics, the steps and every cycle's (t, position error).
    fn run(plan: FollowPlan, start: Pose2) -> (Outcome, FollowMetrics, u32, Vec<(Real, Real)>) {
        let dt = plan.period();
        let mut sim = amigobot_at(start);
        let mut tracker = Tracker::new(plan, 0.0);
        let mut errors = Vec::new();
        for k in 0..10_000u32 {
            let tau = Real::from(k) * dt;
            let s = sim.state();
            let obs = Observation {
                measurement: Measurement {
                    t: tau,
                    pose: s.pose,
                    v: s.v,
                    omega: s.omega,
                },
                wheel_torque: 0.0,
                wheels: WheelReport::default(),
            };
            match tracker.cycle(tau, &obs).unwrap() {
                Cycle::Command(c, fb) => {
                    errors.push((fb.t, fb.error.position));
                    assert!((0.0..=1.0).contains(&fb.progress));
                    sim.advance(c, dt).unwrap();
                }
                Cycle::Done(outcome, fb) => {
                    errors.push((fb.t, fb.error.position));
                    assert_eq!(fb.command, Actuation::STOP);
                    return (outcome, tracker.metrics(), k, errors);
                }
            }
        }
        panic!("never ended");
    }

    #[test]
    fn a_short_line_is_tracked_to_arrival() {
        for law in [
            Law::Potential(PotentialParams::rumbo()),
            Law::DeLuca(DeLucaParams::thesis()),
        ] {
            let (outcome, m, k, errors) = run(plan(law, 5.0), Pose2::new(0.0, 0.0, 0.0));
            assert_eq!(outcome, Outcome::Arrived, "{law:?} {m:?}");
            assert!(k >= 50, "arrived only after the end: {k}");
            assert!(m.max_position_error < 0.05, "{law:?} {m:?}");
            assert_eq!(m.steps, k);
            // RMS and mean over the metrics window [0, 5 s] of the errors fed back.
            let window: Vec<Real> = errors
                .iter()
                .filter(|(t, _)| *t <= 5.0 + 1e-9)
                .map(|(_, e)| *e)
                .collect();
            let n = window.len() as Real;
            let rms = (window.iter().map(|e| e * e).sum::<Real>() / n).sqrt();
            let mean = window.iter().sum::<Real>() / n;
            approx::assert_relative_eq!(m.rms_position_error, rms, max_relative = 1e-12);
            approx::assert_relative_eq!(m.mean_distance, mean, max_relative = 1e-12);
        }
    }

    /// Runs a tracker like [`run`], the robot sensing `scene` with the AmigoBot's sonar
    /// (exact, 10 Hz); answers the ending, the tracker, the final pose and every command.
    fn run_sensing(
        plan: FollowPlan,
        start: Pose2,
        scene: &rumbo_robot::Scene,
    ) -> (Outcome, Tracker, Pose2, Vec<Actuation>) {
        let dt = plan.period();
        let mut sim = amigobot_at(start);
        let mut ranger =
            rumbo_robot::Ranger::new(rumbo_robot::RangingConfig::amigo_sonar()).unwrap();
        let mut tracker = Tracker::new(plan, 0.0);
        let mut commands = Vec::new();
        for k in 0..10_000u32 {
            let tau = Real::from(k) * dt;
            let s = sim.state();
            let readings = ranger.scan(scene, s.pose, tau);
            let ranges: Vec<Range> = readings.iter().map(Range::from).collect();
            tracker.sense(&ranges);
            let obs = Observation {
                measurement: Measurement {
                    t: tau,
                    pose: s.pose,
                    v: s.v,
                    omega: s.omega,
                },
                ..Observation::default()
            };
            match tracker.cycle(tau, &obs).unwrap() {
                Cycle::Command(c, _) => {
                    commands.push(c);
                    sim.advance(c, dt).unwrap();
                }
                Cycle::Done(outcome, _) => return (outcome, tracker, sim.state().pose, commands),
            }
        }
        panic!("never ended");
    }

    /// Issue #24: a 0.3 m box on the path that the map lacks is sensed by the sonar, and
    /// the robot is stopped before its body reaches it ("obstacle sensed"), the echoes
    /// kept for the mission; the same box in the map is the map's and stops nothing.
    #[test]
    fn an_unmapped_box_on_the_path_stops_the_robot_before_contact() {
        let boxed = |scene: &mut rumbo_robot::Scene| {
            let (a, b) = (1.5, 1.8);
            scene
                .add_polygon(
                    "box",
                    &[
                        Point2::new(a, -0.15),
                        Point2::new(b, -0.15),
                        Point2::new(b, 0.15),
                        Point2::new(a, 0.15),
                    ],
                )
                .unwrap();
        };
        let mut scene = rumbo_robot::Scene::new();
        boxed(&mut scene);
        for law in [
            Law::Potential(PotentialParams::rumbo()),
            Law::DeLuca(DeLucaParams::thesis()),
        ] {
            let mut p = plan(law, 15.0);
            p.max_position_error = 10.0;
            p.reactive = Some(Reactive {
                params: ReactiveParams::default(),
                mapped: None,
                map_tolerance: 0.05,
            });
            let (outcome, tracker, end, _) =
                run_sensing(p.clone(), Pose2::new(0.0, 0.0, 0.0), &scene);
            let Outcome::Aborted(reason) = &outcome else {
                panic!("{law:?}: {outcome:?}")
            };
            assert!(reason.starts_with("obstacle sensed"), "{reason}");
            // The body (0.18 m about the axle) stopped clear of the box's face x = 1.5.
            assert!(end.x + 0.18 < 1.5, "{law:?}: stopped at {end:?}");
            // Seen on the path 2 s of reference ahead (0.4 m at 0.2 m/s) plus the room.
            assert!(end.x > 0.6, "{law:?}: stopped far too early, at {end:?}");
            let echoes = tracker.sensed_obstacle();
            assert!(!echoes.is_empty());
            // The front sonars' arcs at their echo's range: the ray that echoed ends on
            // the box's face x = 1.5, the rest of each arc lies in front of it.
            let farthest = echoes
                .iter()
                .map(|q| q.x)
                .fold(Real::NEG_INFINITY, Real::max);
            assert!((farthest - 1.5).abs() < 1e-9, "{law:?}: {echoes:?}");
            assert!(echoes.iter().all(|q| q.x > 1.3), "{law:?}: {echoes:?}");
            // A box beside the path (0.25 m to 0.55 m to its left): unmapped, it pushes the
            // robot; in the map, its echoes are the map's and every command is the law's.
            let mut beside = rumbo_robot::Scene::new();
            let side = [
                Point2::new(1.5, 0.25),
                Point2::new(1.8, 0.25),
                Point2::new(1.8, 0.55),
                Point2::new(1.5, 0.55),
            ];
            beside.add_polygon("box", &side).unwrap();
            let mut off = p.clone();
            off.reactive = None;
            let mut mapped = p.clone();
            mapped.reactive = Some(Reactive {
                mapped: Some(Arc::new(|q: Point2| {
                    let (dx, dy) = ((1.5 - q.x).max(q.x - 1.8), (0.25 - q.y).max(q.y - 0.55));
                    if dx <= 0.0 && dy <= 0.0 {
                        dx.max(dy)
                    } else {
                        dx.max(0.0).hypot(dy.max(0.0))
                    }
                })),
                ..p.reactive.clone().unwrap()
            });
            let start = Pose2::new(0.0, 0.0, 0.0);
            let (_, _, _, law_only) = run_sensing(off, start, &beside);
            let (_, _, _, with_map) = run_sensing(mapped, start, &beside);
            let (_, _, _, unmapped) = run_sensing(p, start, &beside);
            assert_eq!(law_only, with_map, "{law:?}");
            assert_ne!(
                law_only, unmapped,
                "{law:?}: the unmapped box changed nothing"
            );
        }
    }

    /// Issue #24: with nothing the map lacks, the reactive layer changes no command.
    #[test]
    fn with_every_echo_mapped_the_commands_are_the_laws() {
        let mut scene = rumbo_robot::Scene::new();
        let room = [
            Point2::new(-1.0, -1.0),
            Point2::new(5.0, -1.0),
            Point2::new(5.0, 1.0),
            Point2::new(-1.0, 1.0),
        ];
        scene.add_bounds(&room).unwrap();
        let inside = |q: Point2| (q.x + 1.0).min(5.0 - q.x).min(q.y + 1.0).min(1.0 - q.y);
        for law in [
            Law::Potential(PotentialParams::rumbo()),
            Law::DeLuca(DeLucaParams::thesis()),
        ] {
            let off = plan(law, 10.0);
            let mut on = off.clone();
            on.reactive = Some(Reactive {
                params: ReactiveParams::default(),
                mapped: Some(Arc::new(inside)),
                map_tolerance: 0.05,
            });
            let (a, _, _, commands_off) = run_sensing(off, Pose2::new(0.0, 0.0, 0.0), &scene);
            let (b, _, _, commands_on) = run_sensing(on, Pose2::new(0.0, 0.0, 0.0), &scene);
            assert_eq!(a, Outcome::Arrived);
            assert_eq!((a, commands_off.len()), (b, commands_on.len()));
            assert_eq!(commands_off, commands_on, "{law:?}");
        }
    }

    /// Issue #18: the reference runs straight into a wall the guard's map knows (x ≥ 1 m);
    /// every law is stopped before the robot's reference point gets there, ending
    /// "collision guard", and what the guard looks ahead is checked on its own. The
    /// guard's cost per cycle is printed (a measurement, not a bound).
    #[test]
    fn the_collision_guard_stops_the_robot_before_contact() {
        for law in [
            Law::Potential(PotentialParams::rumbo()),
            Law::DeLuca(DeLucaParams::thesis()),
            Law::OpenLoop,
        ] {
            let mut p = plan(law, 10.0);
            p.max_position_error = 10.0;
            p.guard = Some(Guard {
                bounds_deviation: false,
                clearance: Arc::new(|q: Point2| 1.0 - q.x),
                braking: 0.3,
            });
            let (outcome, _, k, errors) = run(p, Pose2::new(0.0, 0.0, 0.0));
            let Outcome::Aborted(reason) = &outcome else {
                panic!("{law:?}: {outcome:?}")
            };
            assert!(reason.starts_with("collision guard"), "{reason}");
            assert!(k > 20, "{law:?}: stopped at once ({k})");
            let last_t = errors.last().unwrap().0;
            assert!(last_t < 10.0, "{law:?}: {last_t}");
        }
        // The robot stops short of the wall, and it brakes within the free space.
        let guard = Guard {
            bounds_deviation: false,
            clearance: Arc::new(|q: Point2| 1.0 - q.x),
            braking: 0.3,
        };
        // At 0.2 m/s it looks 0.2 × 0.1 + 0.2²/(2 × 0.3) = 0.087 m ahead.
        assert!(
            guard
                .contact(&Pose2::new(0.92, 0.0, 0.0), 0.2, 0.0, 0.1)
                .is_some()
        );
        assert!(
            guard
                .contact(&Pose2::new(0.9, 0.0, 0.0), 0.2, 0.0, 0.1)
                .is_none()
        );
        assert!(
            guard
                .contact(&Pose2::new(0.9, 0.0, 0.0), 0.0, 0.8, 0.1)
                .is_none()
        );
        assert!(
            guard
                .contact(&Pose2::new(0.9, 0.0, 0.0), -0.2, 0.0, 0.1)
                .is_none()
        );
        let started = std::time::Instant::now();
        for i in 0..10_000 {
            std::hint::black_box(guard.contact(
                &Pose2::new(0.0, 0.0, 0.0),
                0.3,
                0.5 + 1e-5 * f64::from(i),
                0.1,
            ));
        }
        println!(
            "guard: {:.2} µs per cycle at 0.3 m/s (a half-plane's clearance)",
            started.elapsed().as_secs_f64() * 1e6 / 1e4
        );
    }

    /// Issue #18: with the guard's map and no max_position_error of its own, the pilot
    /// aborts once the position error exceeds the reference point's clearance (here a
    /// corridor 0.1 m to each side of the path), not the general bound; without, it does not.
    #[test]
    fn the_deviation_bound_is_what_the_clearance_allows() {
        let corridor = |bounds_deviation| Guard {
            bounds_deviation,
            clearance: Arc::new(|q: Point2| 0.1 - q.y.abs()),
            braking: 0.3,
        };
        let mut p = plan(Law::Potential(PotentialParams::rumbo()), 5.0);
        p.guard = Some(corridor(true));
        let (outcome, _, k, _) = run(p, Pose2::new(0.0, 0.12, 0.0));
        assert_eq!(k, 0);
        let Outcome::Aborted(reason) = &outcome else {
            panic!("{outcome:?}")
        };
        assert!(
            reason.starts_with("tracking error 0.12")
                && reason.contains("the 0.100 m the clearance allows"),
            "{reason}"
        );
        // Inside the corridor it drives on; so does a robot whose Follow set its own bound.
        for (guard, y) in [(corridor(true), 0.05), (corridor(false), 0.12)] {
            let mut p = plan(Law::Potential(PotentialParams::rumbo()), 5.0);
            p.guard = Some(guard);
            let (outcome, _, k, _) = run(p, Pose2::new(0.0, y, 0.0));
            assert!(k > 10, "{outcome:?} after {k}");
            if let Outcome::Aborted(reason) = &outcome {
                assert!(!reason.starts_with("tracking error"), "{reason}");
            }
        }
    }

    #[test]
    fn a_robot_far_off_aborts_with_the_tracking_error_prefix() {
        let (outcome, _, k, _) = run(
            plan(Law::Potential(PotentialParams::rumbo()), 5.0),
            Pose2::new(0.0, 0.8, 0.0),
        );
        assert_eq!(k, 0);
        match outcome {
            Outcome::Aborted(reason) => assert!(reason.starts_with("tracking error"), "{reason}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn open_loop_from_off_the_curve_does_not_arrive() {
        let mut p = plan(Law::OpenLoop, 3.0);
        p.settle_time = 1.0;
        let (outcome, _, _, _) = run(p, Pose2::new(0.0, 0.3, 0.0));
        match outcome {
            Outcome::Aborted(reason) => assert!(reason.starts_with("not arrived"), "{reason}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_reference_rests_at_the_end() {
        let p = plan(Law::OpenLoop, 2.0);
        let after = p.reference(3.0);
        approx::assert_relative_eq!(after.x, 0.4, epsilon = 1e-12);
        assert_eq!((after.v, after.dx, after.ddx), (0.0, 0.0, 0.0));
        approx::assert_relative_eq!(p.reference(1.0).v, 0.2, epsilon = 1e-12);
    }

    #[test]
    fn prediction_follows_the_arc() {
        let p = Pose2::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
        // A quarter of a circle of radius 1 about the origin at 1 rad/s.
        let q = predict(&p, 1.0, 1.0, std::f64::consts::FRAC_PI_2 * 0.3);
        let angle = std::f64::consts::FRAC_PI_2 * 0.3;
        approx::assert_relative_eq!(q.x, angle.cos(), epsilon = 1e-12);
        approx::assert_relative_eq!(q.y, angle.sin(), epsilon = 1e-12);
        approx::assert_relative_eq!(
            q.theta,
            std::f64::consts::FRAC_PI_2 + angle,
            epsilon = 1e-12
        );
        let straight = predict(&p, 0.5, 0.0, 0.2);
        approx::assert_relative_eq!(straight.y, 0.1, epsilon = 1e-12);
        assert_eq!(predict(&p, 1.0, 1.0, -0.1), p);
        assert_eq!(predict(&p, 1.0, 1.0, 1.0), p);
    }

    #[test]
    fn period_quantiles() {
        let mut h = PeriodHistogram::default();
        for i in 0..100 {
            h.record(if i == 99 { 0.010 } else { 0.0001 });
        }
        assert!(h.quantile(0.99) <= 0.0002, "{}", h.quantile(0.99));
        approx::assert_relative_eq!(h.max(), 0.010);
        assert_eq!(h.count(), 100);
    }
}
