//! Sensors of a simulated robot: a motion-capture pose stream (the thesis's OptiTrack,
//! chapter 3.3 and annex B: up to 120 Hz, millimetre resolution) and wheel odometry
//! (dead reckoning from the wheel encoders). Each observation says where it came from.
//!
//! Noise is drawn from a seeded ChaCha8 stream (Box–Muller for the Gaussians), so a given
//! seed and the same inputs give the same observations, bit for bit.

use crate::kinematics::{self, Twist, WheelAngles, WheelSpeeds};
use crate::params::RobotParams;
use crate::sim::RobotState;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rumbo_math::{Pose2, Real, wrap_angle};
use std::collections::VecDeque;
use thiserror::Error;

/// Where an observation comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Source {
    /// Motion capture: pose only, noisy, late, sometimes missing.
    Mocap,
    /// Wheel odometry: dead reckoning, drifts.
    Odometry,
    /// The simulator's ground truth.
    Truth,
}

/// One measurement of the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Which sensor took it.
    pub source: Source,
    /// When the measurement was taken (robot clock), s.
    pub t: Real,
    /// When it reaches its reader: `t` plus the sensor's latency, s.
    pub delivered_at: Real,
    /// Measured pose of the axle centre (heading wrapped to (−π, π]).
    pub pose: Pose2,
    /// Measured twist, where the sensor gives one (odometry, truth).
    pub twist: Option<Twist>,
    /// Measured wheel speeds, where the sensor gives them (odometry, truth), rad/s.
    pub wheel_speeds: Option<WheelSpeeds>,
}

impl Observation {
    /// The ground truth as an observation (no noise, no latency).
    pub fn truth(s: &RobotState) -> Self {
        Self {
            source: Source::Truth,
            t: s.t,
            delivered_at: s.t,
            pose: s.pose,
            twist: Some(Twist::new(s.v, s.omega)),
            wheel_speeds: Some(s.wheel_speeds),
        }
    }
}

/// A sensor parameter out of its domain.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SensorError {
    /// A parameter is not finite or outside its range.
    #[error("sensor parameter `{field}` = {value} must be {requirement}")]
    Invalid {
        /// The parameter's name.
        field: &'static str,
        /// Its value (SI).
        value: Real,
        /// What it must be, in words.
        requirement: &'static str,
    },
}

fn require(
    ok: bool,
    field: &'static str,
    value: Real,
    requirement: &'static str,
) -> Result<(), SensorError> {
    if ok {
        Ok(())
    } else {
        Err(SensorError::Invalid {
            field,
            value,
            requirement,
        })
    }
}

/// Motion-capture model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapConfig {
    /// Frame rate, Hz (0 < rate ≤ 1000; the thesis's system ran at up to 120 Hz).
    pub rate_hz: Real,
    /// Standard deviation of the position noise on each axis, m.
    pub position_sigma: Real,
    /// Standard deviation of the heading noise, rad.
    pub heading_sigma: Real,
    /// Delay from measurement to delivery, s.
    pub latency: Real,
    /// Probability that a frame is lost, in [0, 1).
    pub dropout: Real,
    /// Quantisation step of the reported position, m (0: none; the thesis's system
    /// reports millimetres).
    pub resolution: Real,
    /// Seed of the noise stream.
    pub seed: u64,
}

impl MocapConfig {
    /// No noise, no latency, no dropouts, no quantisation, at `rate_hz`: what a robot
    /// spawned without `noise` observes.
    pub fn exact(rate_hz: Real) -> Self {
        Self {
            rate_hz,
            position_sigma: 0.0,
            heading_sigma: 0.0,
            latency: 0.0,
            dropout: 0.0,
            resolution: 0.0,
            seed: 0,
        }
    }

    /// Checks every parameter is finite and in its range.
    pub fn validate(&self) -> Result<(), SensorError> {
        require(
            self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0,
            "rate_hz",
            self.rate_hz,
            "in (0, 1000]",
        )?;
        for (field, value) in [
            ("position_sigma", self.position_sigma),
            ("heading_sigma", self.heading_sigma),
            ("latency", self.latency),
            ("resolution", self.resolution),
        ] {
            require(
                value.is_finite() && value >= 0.0,
                field,
                value,
                "finite and non-negative",
            )?;
        }
        require(
            (0.0..1.0).contains(&self.dropout),
            "dropout",
            self.dropout,
            "in [0, 1)",
        )
    }
}

impl Default for MocapConfig {
    /// 120 Hz, 1 mm and 0.005 rad noise, 10 ms latency, 1 % dropouts, 1 mm resolution,
    /// seed 0.
    fn default() -> Self {
        Self {
            rate_hz: 120.0,
            position_sigma: 1e-3,
            heading_sigma: 5e-3,
            latency: 0.01,
            dropout: 0.01,
            resolution: 1e-3,
            seed: 0,
        }
    }
}

/// A seeded motion-capture sensor. Feed it true states at its period (for instance from
/// [`RobotSim::advance_observed`](crate::sim::RobotSim::advance_observed) with
/// `period()`); it returns noisy poses stamped with their delivery time.
#[derive(Debug, Clone)]
pub struct Mocap {
    cfg: MocapConfig,
    rng: ChaCha8Rng,
}

impl Mocap {
    /// A motion-capture model of `cfg`, its noise seeded by `cfg.seed`.
    pub fn new(cfg: MocapConfig) -> Result<Self, SensorError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &MocapConfig {
        &self.cfg
    }

    /// Frame period, s.
    pub fn period(&self) -> Real {
        1.0 / self.cfg.rate_hz
    }

    /// A uniform number in (0, 1].
    fn uniform(&mut self) -> Real {
        ((self.rng.next_u64() >> 11) + 1) as Real / (1u64 << 53) as Real
    }

    /// A standard normal number (Box–Muller, one of the pair).
    fn normal(&mut self) -> Real {
        let u1 = self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn quantise(&self, x: Real) -> Real {
        if self.cfg.resolution > 0.0 {
            (x / self.cfg.resolution).round() * self.cfg.resolution
        } else {
            x
        }
    }

    /// Measures the true state: `None` when the frame drops out. The noise stream
    /// advances by the same amount whether or not the frame is kept, so dropouts do not
    /// change the noise of later frames.
    pub fn measure(&mut self, truth: &RobotState) -> Option<Observation> {
        let drop = self.uniform();
        let nx = self.normal();
        let ny = self.normal();
        let nth = self.normal();
        if drop <= self.cfg.dropout {
            return None;
        }
        let p = truth.pose;
        Some(Observation {
            source: Source::Mocap,
            t: truth.t,
            delivered_at: truth.t + self.cfg.latency,
            pose: Pose2::new(
                self.quantise(p.x + self.cfg.position_sigma * nx),
                self.quantise(p.y + self.cfg.position_sigma * ny),
                wrap_angle(p.theta + self.cfg.heading_sigma * nth),
            ),
            twist: None,
            wheel_speeds: None,
        })
    }
}

/// Holds observations until their delivery time (first in, first out; observations must
/// be pushed in order of delivery time, which a fixed latency guarantees).
#[derive(Debug, Clone, Default)]
pub struct DelayLine {
    queue: VecDeque<Observation>,
}

impl DelayLine {
    /// Queues an observation (after those already queued).
    pub fn push(&mut self, obs: Observation) {
        self.queue.push_back(obs);
    }

    /// Removes and returns, oldest first, the observations delivered at or before `now`.
    pub fn pop_ready(&mut self, now: Real) -> Vec<Observation> {
        let mut out = Vec::new();
        while let Some(front) = self.queue.front() {
            if front.delivered_at > now {
                break;
            }
            out.extend(self.queue.pop_front());
        }
        out
    }

    /// How many observations are waiting.
    pub fn len(&self) -> usize {
        self.queue.len()
    }

    /// Whether none is waiting.
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
}

/// Odometry model: systematic errors of the encoders and of the robot's own idea of its
/// geometry, which make dead reckoning drift (Borenstein's UMBmark error sources).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryConfig {
    /// Relative scale error of the left and right encoder (wheel radius error), e.g.
    /// 0.01 for 1 %.
    pub scale_left: Real,
    /// Relative scale error of the right encoder.
    pub scale_right: Real,
    /// Relative error of the half track the odometry assumes.
    pub track_scale: Real,
    /// Encoder resolution, rad per tick (0: continuous).
    pub tick: Real,
}

impl Default for OdometryConfig {
    /// 0.5 % and −0.3 % wheel scale errors, 1 % track error, 1024 ticks per revolution.
    fn default() -> Self {
        Self {
            scale_left: 0.005,
            scale_right: -0.003,
            track_scale: 0.01,
            tick: std::f64::consts::TAU / 1024.0,
        }
    }
}

impl OdometryConfig {
    /// Perfect encoders and geometry: dead reckoning that only integrates.
    pub fn exact() -> Self {
        Self {
            scale_left: 0.0,
            scale_right: 0.0,
            track_scale: 0.0,
            tick: 0.0,
        }
    }

    /// Checks every parameter is finite and in its range.
    pub fn validate(&self) -> Result<(), SensorError> {
        for (field, value) in [
            ("scale_left", self.scale_left),
            ("scale_right", self.scale_right),
            ("track_scale", self.track_scale),
        ] {
            require(
                value.is_finite() && value.abs() < 0.5,
                field,
                value,
                "finite with magnitude below 0.5",
            )?;
        }
        require(
            self.tick.is_finite() && self.tick >= 0.0,
            "tick",
            self.tick,
            "finite and non-negative",
        )
    }
}

/// Wheel odometry: reads the (erroneous, quantised) encoders at each update and
/// integrates the pose with the exact-arc solution of (2.17) per interval.
#[derive(Debug, Clone)]
pub struct Odometry {
    cfg: OdometryConfig,
    params: RobotParams,
    pose: Pose2,
    last: (Real, WheelAngles),
}

impl Odometry {
    /// Starts dead reckoning from the state `start` (usually the robot at its spawn or
    /// reset): its pose is taken as known, its encoder readings are latched.
    pub fn new(
        cfg: OdometryConfig,
        params: RobotParams,
        start: &RobotState,
    ) -> Result<Self, SensorError> {
        cfg.validate()?;
        let mut odo = Self {
            cfg,
            params,
            pose: start.pose,
            last: (start.t, WheelAngles::default()),
        };
        odo.last = (start.t, odo.read(start.wheel_angles));
        Ok(odo)
    }

    fn read(&self, true_angles: WheelAngles) -> WheelAngles {
        let q = |x: Real| {
            if self.cfg.tick > 0.0 {
                (x / self.cfg.tick).floor() * self.cfg.tick
            } else {
                x
            }
        };
        WheelAngles {
            left: q(true_angles.left * (1.0 + self.cfg.scale_left)),
            right: q(true_angles.right * (1.0 + self.cfg.scale_right)),
        }
    }

    /// Takes the encoder readings of `truth` and returns the dead-reckoned estimate.
    /// Speeds are the encoder increments over the interval since the last reading, by
    /// (2.4)-(2.5) with the parameters the odometry believes in.
    pub fn update(&mut self, truth: &RobotState) -> Observation {
        let reading = self.read(truth.wheel_angles);
        let mut twist = Twist::default();
        let mut wheels = WheelSpeeds::default();
        {
            let (t0, prev) = self.last;
            let dt = truth.t - t0;
            let dl = reading.left - prev.left;
            let dr = reading.right - prev.right;
            let believed = RobotParams {
                half_track: self.params.half_track * (1.0 + self.cfg.track_scale),
                ..self.params
            };
            // Increments as a "twist over one second", then the exact arc.
            let step = kinematics::twist_from_wheels(&believed, WheelSpeeds::new(dl, dr));
            self.pose = kinematics::exact_arc(&self.pose, step, 1.0);
            self.pose.theta = wrap_angle(self.pose.theta);
            if dt > 0.0 {
                twist = Twist::new(step.v / dt, step.omega / dt);
                wheels = WheelSpeeds::new(dl / dt, dr / dt);
            }
        }
        self.last = (truth.t, reading);
        Observation {
            source: Source::Odometry,
            t: truth.t,
            delivered_at: truth.t,
            pose: self.pose,
            twist: Some(twist),
            wheel_speeds: Some(wheels),
        }
    }

    /// The current dead-reckoned pose.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::Actuation;
    use crate::sim::{Model, RobotSim, SimConfig};
    use approx::assert_relative_eq;

    fn circle_states(n_holds: usize) -> Vec<RobotState> {
        circle(n_holds).1
    }

    /// The start state and the 120 Hz states of a kinematic robot on a circle.
    fn circle(n_holds: usize) -> (RobotState, Vec<RobotState>) {
        let mut sim = RobotSim::new(SimConfig {
            model: Model::Kinematic,
            ..SimConfig::default()
        })
        .unwrap();
        let start = sim.state();
        let mut out = Vec::new();
        for _ in 0..n_holds {
            sim.advance_observed(
                Actuation::Twist { v: 0.3, omega: 0.5 },
                0.1,
                1.0 / 120.0,
                &mut out,
            )
            .unwrap();
        }
        (start, out)
    }

    #[test]
    fn mocap_noise_has_the_configured_spread_and_is_seeded() {
        let states = circle_states(100);
        let cfg = MocapConfig {
            position_sigma: 0.01,
            heading_sigma: 0.02,
            resolution: 0.0,
            dropout: 0.1,
            latency: 0.02,
            ..MocapConfig::default()
        };
        let run = |seed| {
            let mut m = Mocap::new(MocapConfig { seed, ..cfg }).unwrap();
            states
                .iter()
                .map(|s| m.measure(s).map(|o| (s, o)))
                .collect::<Vec<_>>()
        };
        let a = run(1);
        let kept: Vec<_> = a.iter().flatten().collect();
        let n = kept.len() as Real;
        let frac = n / states.len() as Real;
        assert!((0.85..0.95).contains(&frac), "kept {frac}");
        let var_x = kept
            .iter()
            .map(|(s, o)| (o.pose.x - s.pose.x).powi(2))
            .sum::<Real>()
            / n;
        assert_relative_eq!(var_x.sqrt(), 0.01, max_relative = 0.1);
        let var_th = kept
            .iter()
            .map(|(s, o)| wrap_angle(o.pose.theta - s.pose.theta).powi(2))
            .sum::<Real>()
            / n;
        assert_relative_eq!(var_th.sqrt(), 0.02, max_relative = 0.1);
        for (s, o) in &kept {
            assert_eq!(o.source, Source::Mocap);
            assert_relative_eq!(o.delivered_at - s.t, 0.02, epsilon = 1e-12);
        }
        // Same seed, same bits; another seed, other noise.
        let bits = |v: &Vec<Option<(&RobotState, Observation)>>| {
            v.iter()
                .map(|o| o.map(|(_, o)| o.pose.x.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&run(1)));
        assert_ne!(bits(&a), bits(&run(2)));
    }

    #[test]
    fn exact_mocap_reports_the_truth_and_quantises_when_asked() {
        let states = circle_states(5);
        let mut m = Mocap::new(MocapConfig::exact(120.0)).unwrap();
        for s in &states {
            let o = m.measure(s).unwrap();
            assert_relative_eq!(o.pose.x, s.pose.x);
            assert_relative_eq!(o.delivered_at, s.t);
        }
        let mut q = Mocap::new(MocapConfig {
            resolution: 1e-3,
            ..MocapConfig::exact(120.0)
        })
        .unwrap();
        let o = q.measure(&states[7]).unwrap();
        assert_relative_eq!((o.pose.x * 1e3).round(), o.pose.x * 1e3, epsilon = 1e-9);
        assert!((o.pose.x - states[7].pose.x).abs() <= 0.5e-3 + 1e-12);
        assert!(
            Mocap::new(MocapConfig {
                dropout: 1.0,
                ..MocapConfig::default()
            })
            .is_err()
        );
    }

    #[test]
    fn delay_line_releases_in_order_at_delivery_time() {
        let states = circle_states(1);
        let mut m = Mocap::new(MocapConfig {
            dropout: 0.0,
            latency: 0.05,
            ..MocapConfig::default()
        })
        .unwrap();
        let mut line = DelayLine::default();
        for s in &states {
            line.push(m.measure(s).unwrap());
        }
        assert_eq!(line.len(), 12);
        let ready = line.pop_ready(0.1);
        // Measured at k/120 ≤ 0.05 s: 6 frames.
        assert_eq!(ready.len(), 6);
        assert!(ready.windows(2).all(|w| w[0].t < w[1].t));
        assert_eq!(line.pop_ready(1.0).len(), 6);
        assert!(line.is_empty());
    }

    #[test]
    fn exact_odometry_follows_and_biased_odometry_drifts() {
        let (start, states) = circle(60);
        let p = RobotParams::amigobot();
        let mut exact = Odometry::new(OdometryConfig::exact(), p, &start).unwrap();
        let mut biased = Odometry::new(OdometryConfig::default(), p, &start).unwrap();
        for s in &states {
            exact.update(s);
            biased.update(s);
        }
        let last = states.last().unwrap();
        let e = exact.pose();
        assert_relative_eq!(e.x, last.pose.x, epsilon = 1e-8);
        assert_relative_eq!(e.y, last.pose.y, epsilon = 1e-8);
        let o = biased.update(last);
        assert_eq!(o.source, Source::Odometry);
        let drift = (o.pose.x - last.pose.x).hypot(o.pose.y - last.pose.y);
        assert!(drift > 0.01 && drift < 0.5, "drift {drift} m after 6 s");
        // Speeds from encoder increments are close to the truth.
        let mut fresh = Odometry::new(OdometryConfig::exact(), p, &states[10]).unwrap();
        let tw = fresh.update(&states[11]).twist.unwrap();
        assert_relative_eq!(tw.v, 0.3, epsilon = 1e-9);
        assert_relative_eq!(tw.omega, 0.5, epsilon = 1e-9);
    }
}
