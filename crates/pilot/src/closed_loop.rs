//! The closed loop in process: a law run at `rate_hz` against rumbo-robot's simulator
//! ([`RobotSim`]), measured by an optional motion-capture model, tracking a [`Curve`]; and
//! the thesis's experiments E1 and E2 on the epicycle (4.1)-(4.2) ([`scenario`]). For
//! tests and experiments; the loop's timing is described in `docs/pilot.md`.

use rumbo_curve::{Curve, Epicycle, Sample};
use rumbo_math::{Point2, Pose2, Real, check};
use rumbo_robot::{
    Actuation, DelayLine, InputMode, Mocap, MocapConfig, Model, RobotParams, RobotSim, SensorError,
    SimConfig, SimError, Twist,
};
use thiserror::Error;

use crate::follow::predict;
use crate::law::{self, ControllerSpec, Law};
use crate::vocabulary::{ControllerState, LawError, Measurement, TrackingError};

/// How to run one closed loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopConfig {
    /// The law, its output and the model it believes in.
    pub spec: ControllerSpec,
    /// The simulated robot's true parameters (may differ from `spec.robot`).
    pub robot: RobotParams,
    /// The simulator's model of the robot (dynamic (2.28) or kinematic (2.17)).
    pub model: Model,
    /// What the simulated robot takes: wheel torques or wheel speeds.
    pub input_mode: InputMode,
    /// Loop rate, Hz (the thesis: 10).
    pub rate_hz: Real,
    /// Motion capture; `None` measures the true pose.
    pub mocap: Option<MocapConfig>,
    /// Predict each motion-capture pose forward to the control time with the measured
    /// twist ([`crate::follow::predict`]), as the controller's Follow does by default;
    /// `false` (the default here) uses each pose as it came, as the thesis's loop did.
    pub latency_compensation: bool,
    /// The robot's true pose at t = 0 (m, m, rad in the map frame).
    pub initial_pose: Pose2,
    /// The robot's true twist at t = 0 (m/s, rad/s).
    pub initial_twist: Twist,
    /// Robot time to simulate, s.
    pub duration: Real,
    /// Start of the steady-state window of [`Run::steady`], s.
    pub steady_after: Real,
}

impl LoopConfig {
    /// A loop for `spec` on the AmigoBot (dynamic model; torque input when the law
    /// commands torques, the AmigoBot's wheel-speed input otherwise), at 10 Hz, exact
    /// measurements, starting at rest at `initial_pose`.
    pub fn new(spec: ControllerSpec, initial_pose: Pose2, duration: Real) -> Self {
        let input_mode = match spec.resolved_output() {
            crate::vocabulary::Output::WheelTorques => InputMode::Torque,
            _ => InputMode::WheelSpeed,
        };
        Self {
            spec,
            robot: spec.robot,
            model: Model::Dynamic,
            input_mode,
            rate_hz: 10.0,
            mocap: None,
            latency_compensation: false,
            initial_pose,
            initial_twist: Twist::default(),
            duration,
            steady_after: 0.0,
        }
    }
}

/// One control period of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    /// Robot time at the step, s.
    pub t: Real,
    /// The true pose at t.
    pub pose: Pose2,
    /// The true twist at t.
    pub twist: Twist,
    /// The pose the pilot was given.
    pub measured: Pose2,
    /// The reference at t.
    pub reference: Sample,
    /// Tracking error of the true pose against the reference at t.
    pub error: TrackingError,
    /// The command held over [t, t + 1/rate].
    pub command: Actuation,
    /// The largest |wheel torque| during that hold, N·m.
    pub peak_torque: Real,
}

/// Figures of a run over a time window (the contract's `FollowMetrics`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    /// Largest position error, m.
    pub max_position_error: Real,
    /// Root-mean-square position error, m.
    pub rms_position_error: Real,
    /// Largest |heading error|, rad.
    pub max_heading_error: Real,
    /// Mean distance to the moving reference, m.
    pub mean_distance: Real,
    /// Largest |wheel torque| applied, N·m.
    pub max_wheel_torque: Real,
    /// Largest |along-track error|, m.
    pub max_along_track: Real,
    /// Largest |cross-track error|, m.
    pub max_cross_track: Real,
    /// Number of control steps in the window.
    pub steps: usize,
}

impl Metrics {
    /// The figures of `records`. O(n).
    pub fn of<'a>(records: impl IntoIterator<Item = &'a Record>) -> Self {
        let mut m = Metrics::default();
        let mut sq = 0.0;
        let mut sum = 0.0;
        for r in records {
            let e = &r.error;
            m.max_position_error = m.max_position_error.max(e.position);
            m.max_heading_error = m.max_heading_error.max(e.heading.abs());
            m.max_wheel_torque = m.max_wheel_torque.max(r.peak_torque);
            m.max_along_track = m.max_along_track.max(e.along_track.abs());
            m.max_cross_track = m.max_cross_track.max(e.cross_track.abs());
            sq += e.position * e.position;
            sum += e.position;
            m.steps += 1;
        }
        if m.steps > 0 {
            let n = m.steps as Real;
            m.rms_position_error = (sq / n).sqrt();
            m.mean_distance = sum / n;
        }
        m
    }
}

/// A finished run.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// One record per control period, in time order.
    pub records: Vec<Record>,
    /// Metrics from `steady_after` on.
    pub steady: Metrics,
    /// Metrics of the whole run.
    pub overall: Metrics,
}

impl Run {
    /// The earliest time after which the position error stays below `threshold` (m) to
    /// the end of the run; `None` if it ends above it.
    pub fn settling_time(&self, threshold: Real) -> Option<Real> {
        let last_above = self
            .records
            .iter()
            .rposition(|r| r.error.position >= threshold);
        match last_above {
            None => self.records.first().map(|r| r.t),
            Some(i) => self.records.get(i + 1).map(|r| r.t),
        }
    }
}

/// Why a closed loop could not run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LoopError {
    /// The simulator refused its configuration (robot parameters, initial state).
    #[error("simulator: {0}")]
    Sim(#[from] SimError),
    /// The motion-capture model refused its configuration.
    #[error("motion capture: {0}")]
    Sensor(#[from] SensorError),
    /// The law refused its spec or an input.
    #[error("law: {0}")]
    Law(#[from] LawError),
    /// The loop rate (Hz) is not finite and > 0.
    #[error("rate_hz = {0} must be finite and > 0")]
    Rate(Real),
}

/// How far ahead the law wants its attracting point at this reference, s.
fn lookahead_of(spec: &ControllerSpec, reference: &Sample) -> Real {
    match &spec.law {
        Law::Potential(p) => p.lookahead_time(reference),
        _ => 0.0,
    }
}

/// Runs the loop of `cfg` against `curve` (the reference time is the robot time).
/// Cost O(duration · rate) steps, each one simulator hold. Deterministic for a given
/// mocap seed.
pub fn simulate(curve: &dyn Curve, cfg: &LoopConfig) -> Result<Run, LoopError> {
    check::positive("rate_hz", cfg.rate_hz).map_err(|e| LoopError::Rate(e.value))?;
    cfg.spec.validate()?;
    let dt = 1.0 / cfg.rate_hz;
    let mut sim = RobotSim::new(SimConfig {
        params: cfg.robot,
        model: cfg.model,
        input_mode: cfg.input_mode,
        initial_pose: cfg.initial_pose,
        ..SimConfig::default()
    })?;
    sim.set_twist(cfg.initial_twist)?;
    let mut mocap = cfg.mocap.map(Mocap::new).transpose()?;
    let mut line = DelayLine::default();
    // The pose the pilot was last given and the robot time it was taken.
    let (mut measured, mut measured_t) = match mocap.as_mut() {
        Some(m) => m
            .measure(&sim.state())
            .map_or((cfg.initial_pose, 0.0), |o| (o.pose, o.t)),
        None => (cfg.initial_pose, 0.0),
    };
    let mut state = ControllerState::default();
    let steps = (cfg.duration * cfg.rate_hz).round() as usize;
    let mut records = Vec::with_capacity(steps);
    let mut frames = Vec::new();
    for k in 0..steps {
        let t = k as Real * dt;
        let truth = sim.state();
        if mocap.is_some() {
            if let Some(o) = line.pop_ready(t + 1e-9).last() {
                measured = o.pose;
                measured_t = o.t;
            }
        } else {
            measured = truth.pose;
            measured_t = t;
        }
        let pose = if cfg.latency_compensation {
            predict(&measured, truth.v, truth.omega, t - measured_t)
        } else {
            measured
        };
        let robot = Measurement {
            t,
            pose,
            v: truth.v,
            omega: truth.omega,
        };
        let reference = crate::follow::reference_at(curve, t);
        let ahead = crate::follow::reference_at(curve, t + lookahead_of(&cfg.spec, &reference));
        let out = law::step(&cfg.spec, &state, &robot, &reference, &ahead, dt)?;
        state = out.state;
        match mocap.as_mut() {
            Some(m) => {
                frames.clear();
                sim.advance_observed(out.command, dt, m.period(), &mut frames)?;
                for f in &frames {
                    if let Some(o) = m.measure(f) {
                        line.push(o);
                    }
                }
            }
            None => {
                sim.advance(out.command, dt)?;
            }
        }
        records.push(Record {
            t,
            pose: truth.pose,
            twist: Twist::new(truth.v, truth.omega),
            measured: pose,
            reference,
            error: TrackingError::of(&truth.pose, &reference),
            command: out.command,
            peak_torque: sim.peak_torque_last_hold(),
        });
    }
    let steady = Metrics::of(records.iter().filter(|r| r.t >= cfg.steady_after - 1e-9));
    let overall = Metrics::of(&records);
    Ok(Run {
        records,
        steady,
        overall,
    })
}

/// The thesis's experiments (chapter 4) as rumbo fixes them (`docs/pilot.md`).
pub mod scenario {
    use super::*;

    /// E1/E2's curve: the epicycle (4.1)-(4.2) with A1 = 1.0 m, A2 = 0.25 m,
    /// ω1 = 0.2 rad/s, ω2 = 0.6 rad/s, φ1 = φ2 = 0, about the origin, on [0, 60] s.
    pub fn epicycle() -> Epicycle {
        Epicycle {
            a1: 1.0,
            a2: 0.25,
            w1: 0.2,
            w2: 0.6,
            phi1: 0.0,
            phi2: 0.0,
            center: Point2::origin(),
            duration: 60.0,
        }
    }

    /// Steady state is taken after this time, s.
    pub const STEADY_AFTER: Real = 10.0;
    /// E2's initial offset from the curve, m (to the right of its start).
    pub const E2_OFFSET: Real = 0.3;

    /// 1 mm, 0.005 rad motion-capture noise at 120 Hz, 10 ms latency, 1 % dropouts, 1 mm
    /// resolution, seeded.
    pub fn mocap(seed: u64) -> MocapConfig {
        MocapConfig {
            seed,
            ..MocapConfig::default()
        }
    }

    /// The turn-rate cap of E1's and E2's robot (rad/s): the epicycle asks up to 1.0 rad/s,
    /// above the AmigoBot's default 0.87 (scenarios/e1.toml says the same).
    pub const EPICYCLE_TURN_RATE: Real = 1.2;

    /// The spec with its robot model's turn-rate cap at [`EPICYCLE_TURN_RATE`].
    fn epicycle_robot(spec: ControllerSpec) -> ControllerSpec {
        ControllerSpec {
            robot: rumbo_robot::RobotParams {
                max_turn_rate: EPICYCLE_TURN_RATE,
                ..spec.robot
            },
            ..spec
        }
    }

    /// E1: the robot starts on the curve with its reference twist; 10 Hz, mocap noise.
    pub fn e1(spec: ControllerSpec, duration: Real) -> LoopConfig {
        let spec = epicycle_robot(spec);
        let s0 = epicycle().eval(0.0);
        LoopConfig {
            mocap: Some(mocap(1)),
            initial_twist: Twist::new(s0.v, s0.omega),
            steady_after: STEADY_AFTER,
            ..LoopConfig::new(spec, s0.pose(), duration)
        }
    }

    /// E2: the robot starts at rest 0.3 m to the right of the curve's start, with the
    /// curve's heading; 10 Hz, mocap noise.
    pub fn e2(spec: ControllerSpec, duration: Real) -> LoopConfig {
        let spec = epicycle_robot(spec);
        let s0 = epicycle().eval(0.0);
        let (s, c) = s0.theta.sin_cos();
        let start = Pose2::new(s0.x + E2_OFFSET * s, s0.y - E2_OFFSET * c, s0.theta);
        LoopConfig {
            mocap: Some(mocap(2)),
            steady_after: STEADY_AFTER,
            ..LoopConfig::new(spec, start, duration)
        }
    }
}
