//! The simulated world: many independent robots, each a [`RobotSim`] (the dynamic model
//! (2.13)/(2.15) or the kinematic model (2.17), integrated by Dormand–Prince 5(4) like the
//! thesis's `ode45`), with a motion-capture sensor, wheel odometry, an optional map to
//! collide with, and a lock-step or real-time clock ([`World::tick`] advances the real-time
//! ones). A lock-step robot is deterministic: same spawn and actuations, same bits.
//!
//! When MOCAP, ODOMETRY and TRUTH observations are taken and in what order, latency, the
//! collision check against the [`ConfigSpace`], and real-time actuation: docs/simulator.md.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use rumbo_geometry::{ConfigSpace, Footprint, FreeSpace, Polygon, WorkspaceMap};
use rumbo_math::{Point2, Pose2, Real};
use rumbo_robot::{
    Actuation, InputMode, Mocap, MocapConfig, Model, Observation, Odometry, OdometryConfig, Ranger,
    RangingConfig, Reading, RobotParams, RobotSim, RobotState, Scene, SimConfig, Source, Twist,
    WheelSpeeds, WheelTorques,
};
use tokio::sync::mpsc;
use tokio::time::Instant;

use crate::error::Error;

/// Longest hold of one actuation, s.
pub const MAX_HOLD: Real = 10.0;

/// Collisions are checked at least this often (robot time), s.
const MAX_CHECK_PERIOD: Real = 0.01;

/// How a robot's time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// Time advances only by the hold of each actuation.
    Lockstep,
    /// Time follows the wall clock.
    Realtime,
}

/// Everything a robot is spawned with, validated.
#[derive(Debug, Clone)]
pub struct RobotSpec {
    /// Model, input mode, parameters, slope, initial pose.
    pub sim: SimConfig,
    /// Motion-capture model (seed included).
    pub mocap: MocapConfig,
    /// Odometry error model.
    pub odometry: OdometryConfig,
    /// How the robot's time advances.
    pub clock: ClockMode,
    /// The free configuration space of the robot's footprint in its map, if it has one.
    pub space: Option<Arc<ConfigSpace>>,
    /// Its range sensors and the walls they see, if it carries any.
    pub ranging: Option<(RangingConfig, Arc<Scene>)>,
    /// The footprint it collides with (obstacles put into its world at run time are grown
    /// by it).
    pub footprint: Footprint,
}

/// One observation as it leaves the world.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// What the sensor measured, and when it took and delivers it (s).
    pub obs: Observation,
    /// Torques the motors apply (ODOMETRY and TRUTH), N·m.
    pub torques: Option<WheelTorques>,
    /// Whether the robot had collided when the observation was taken.
    pub collided: bool,
    /// The range sensors' latest readings (on ODOMETRY, when the robot carries any).
    pub ranges: Option<Arc<[Reading]>>,
}

/// Observations published together (one step of one robot).
pub type Batch = Arc<Vec<Report>>;

/// A Connect stream's hold on one robot. Its receiver (returned beside it by
/// [`World::subscribe`]) gets the batches of the robot's steps that the stream did not
/// cause itself, and closes when the robot is deleted.
#[derive(Debug)]
pub struct Subscription {
    /// The subscriber's number, unique in the world (its own steps are not sent back to it).
    pub id: u64,
    /// The robot subscribed to.
    pub robot: Arc<Mutex<Robot>>,
    /// The robot's clock mode, read once at subscription (it never changes).
    pub clock: ClockMode,
}

#[derive(Debug)]
struct Subscriber {
    id: u64,
    tx: mpsc::Sender<Batch>,
}

/// What ListRobots shows of a robot.
#[derive(Debug, Clone)]
pub struct RobotInfo {
    /// The robot's id in the simulator.
    pub id: String,
    /// Its physical parameters.
    pub params: RobotParams,
    /// The vehicle model it is integrated with.
    pub model: Model,
    /// Whether its commands are wheel speeds or wheel torques.
    pub input_mode: InputMode,
    /// How its time advances.
    pub clock: ClockMode,
    /// Its exact state now (pose in the map frame, m and rad).
    pub truth: RobotState,
    /// Whether it has touched an obstacle of its map (and stopped there until a reset).
    pub collided: bool,
}

/// One simulated robot.
#[derive(Debug)]
pub struct Robot {
    id: String,
    spec: RobotSpec,
    sim: RobotSim,
    mocap: Mocap,
    /// Frames waiting for their delivery time, with the collided flag at capture.
    delay: VecDeque<(Observation, bool)>,
    odometry: Odometry,
    /// The range sensors, and their latest reading per sensor.
    ranger: Option<Ranger>,
    ranges: BTreeMap<u32, Reading>,
    /// Obstacles put into its world at run time ([`World::put_obstacle`]), by id, and
    /// their free space for its footprint.
    placed: BTreeMap<String, Polygon>,
    placed_space: Option<FreeSpace>,
    /// The state the robot froze in when it collided.
    frozen: Option<RobotState>,
    /// The robot clock, s (the simulation's, or the frozen robot's).
    t: Real,
    /// Sample period for collision checks and frames, s; every `frame_every`-th sample is
    /// a motion-capture frame.
    sample_period: Real,
    frame_every: u64,
    samples: Vec<RobotState>,
    deleted: bool,
    subscribers: Vec<Subscriber>,
    // Real time only.
    epoch: Instant,
    command: Actuation,
    expires_at: Real,
    odometry_period: Real,
    next_odometry: Real,
}

/// Stops a robot's wheels (a wheel-speed command of zero, accepted in every mode).
const STOP: Actuation = Actuation::STOP;

impl Robot {
    fn new(id: String, spec: RobotSpec, now: Instant, odometry_hz: Real) -> Result<Self, Error> {
        let sim = RobotSim::new(spec.sim).map_err(Error::from_sim)?;
        let mocap = Mocap::new(spec.mocap).map_err(|e| Error::invalid("noise", e.to_string()))?;
        let odometry = Odometry::new(spec.odometry, spec.sim.params, &sim.state())
            .map_err(|e| Error::invalid("odometry", e.to_string()))?;
        let ranger = match &spec.ranging {
            Some((config, _)) => Some(
                Ranger::new(config.clone())
                    .map_err(|e| Error::invalid("range_sensors", e.to_string()))?,
            ),
            None => None,
        };
        let rate = spec.mocap.rate_hz;
        let frame_every = (1.0 / (rate * MAX_CHECK_PERIOD)).ceil().max(1.0) as u64;
        let mut robot = Self {
            id,
            sample_period: 1.0 / (rate * frame_every as Real),
            frame_every,
            spec,
            sim,
            mocap,
            delay: VecDeque::new(),
            odometry,
            ranger,
            ranges: BTreeMap::new(),
            placed: BTreeMap::new(),
            placed_space: None,
            frozen: None,
            t: 0.0,
            samples: Vec::new(),
            deleted: false,
            subscribers: Vec::new(),
            epoch: now,
            command: STOP,
            expires_at: 0.0,
            odometry_period: 1.0 / odometry_hz,
            next_odometry: 0.0,
        };
        robot.check_free(robot.spec.sim.initial_pose, "initial_pose")?;
        robot.next_odometry = robot.odometry_period;
        Ok(robot)
    }

    fn check_free(&self, pose: Pose2, field: &str) -> Result<(), Error> {
        let p = Point2::new(pose.x, pose.y);
        if self.placed_space.as_ref().is_some_and(|s| !s.is_free(p)) {
            return Err(Error::invalid(
                field,
                format!(
                    "({}, {}) puts the footprint on an obstacle put into the robot's world",
                    pose.x, pose.y
                ),
            ));
        }
        match &self.spec.space {
            Some(space) if !space.is_free(Point2::new(pose.x, pose.y)) => Err(Error::invalid(
                field,
                format!(
                    "({}, {}) puts the footprint outside the map's bounds or on an obstacle",
                    pose.x, pose.y
                ),
            )),
            _ => Ok(()),
        }
    }

    fn collides(&self, s: &RobotState) -> bool {
        let p = Point2::new(s.pose.x, s.pose.y);
        self.spec
            .space
            .as_ref()
            .is_some_and(|space| !space.is_free(p))
            || self
                .placed_space
                .as_ref()
                .is_some_and(|space| !space.is_free(p))
    }

    /// Puts `polygon` into the robot's world under `obstacle` (replacing one of that id):
    /// it collides with it and senses it from now on. Refused, naming the robot, when it
    /// would touch the robot where it stands.
    fn put_obstacle(&mut self, obstacle: &str, polygon: Polygon) -> Result<(), Error> {
        let mut placed = self.placed.clone();
        placed.insert(obstacle.to_owned(), polygon.clone());
        let space = placed_space(&placed, &self.spec.footprint)?;
        let pose = self.truth().pose;
        if !space.is_free(Point2::new(pose.x, pose.y)) {
            return Err(Error::invalid(
                "obstacle",
                format!(
                    "{obstacle:?} would touch robot {:?} where it stands, at ({:.3}, {:.3})",
                    self.id, pose.x, pose.y
                ),
            ));
        }
        if let Some((_, scene)) = self.spec.ranging.as_mut() {
            Arc::make_mut(scene)
                .add_polygon(&placed_key(obstacle), polygon.vertices())
                .map_err(|e| Error::invalid("obstacle.polygon", e.to_string()))?;
        }
        self.placed = placed;
        self.placed_space = Some(space);
        Ok(())
    }

    /// Takes the obstacle put under `obstacle` out of the robot's world.
    fn delete_obstacle(&mut self, obstacle: &str) -> Result<(), Error> {
        if self.placed.remove(obstacle).is_none() {
            return Err(Error::invalid(
                "obstacle_id",
                format!(
                    "robot {:?} has no obstacle {obstacle:?} put into its world",
                    self.id
                ),
            ));
        }
        if let Some((_, scene)) = self.spec.ranging.as_mut() {
            Arc::make_mut(scene).remove(&placed_key(obstacle));
        }
        self.placed_space = if self.placed.is_empty() {
            None
        } else {
            Some(placed_space(&self.placed, &self.spec.footprint)?)
        };
        Ok(())
    }

    /// The robot clock now, s.
    pub fn time(&self) -> Real {
        self.t
    }

    /// Whether the robot has touched an obstacle of its map; it stays where it stopped until
    /// a reset.
    pub fn collided(&self) -> bool {
        self.frozen.is_some()
    }

    /// The exact state now.
    pub fn truth(&self) -> RobotState {
        match self.frozen {
            Some(f) => RobotState { t: self.t, ..f },
            None => self.sim.state(),
        }
    }

    /// Checks that this robot takes `act`.
    fn check_actuation(&self, act: &Actuation) -> Result<(), Error> {
        act.validate().map_err(|(field, value)| {
            Error::invalid(format!("command.{field}"), format!("{value} is not finite"))
        })?;
        let torque = matches!(act, Actuation::WheelTorques { .. });
        if torque
            && (self.spec.sim.input_mode != InputMode::Torque
                || self.spec.sim.model == Model::Kinematic)
        {
            return Err(Error::invalid(
                "command.wheel_torques",
                format!(
                    "robot {:?} takes wheel speeds or twists (input mode WHEEL_SPEED), not torques",
                    self.id
                ),
            ));
        }
        Ok(())
    }

    fn push_frame(&mut self, s: &RobotState, collided: bool) {
        if let Some(obs) = self.mocap.measure(s) {
            self.delay.push_back((obs, collided));
        }
    }

    /// Applies `act` for `hold` s (or only lets the clock run if collided): collision
    /// checks and frames at the sample grid, then the frames delivered by the end.
    fn run(&mut self, act: Actuation, hold: Real, out: &mut Vec<Report>) -> Result<(), Error> {
        let t0 = self.t;
        let t1 = t0 + hold;
        let p = self.sample_period;
        let mut samples = std::mem::take(&mut self.samples);
        samples.clear();
        if let Some(frozen) = self.frozen {
            // The grid of `advance_observed`: k·p in (t0, t1], within its slack.
            let slack = 1e-9 * p;
            let mut k = ((t0 / p).floor() - 1.0).max(0.0);
            loop {
                let tk = k * p;
                if tk > t1 + slack {
                    break;
                }
                if tk > t0 + slack {
                    samples.push(RobotState { t: tk, ..frozen });
                }
                k += 1.0;
            }
        } else {
            self.sim
                .advance_observed(act, hold, p, &mut samples)
                .map_err(|e| Error::Internal(format!("robot {:?}: {e}", self.id)))?;
        }
        for s in &samples {
            let s = match self.frozen {
                Some(f) => RobotState { t: s.t, ..f },
                None if self.collides(s) => {
                    self.freeze(s);
                    RobotState {
                        t: s.t,
                        ..self.frozen.expect("frozen")
                    }
                }
                None => *s,
            };
            let k = (s.t / p).round() as u64;
            if k.is_multiple_of(self.frame_every) {
                self.push_frame(&s, self.frozen.is_some());
            }
        }
        self.sense(&samples, t0, t1);
        self.samples = samples;
        self.t = t1;
        if self.frozen.is_none() {
            let end = self.sim.state();
            if self.collides(&end) {
                self.freeze(&end);
            }
        }
        while let Some((obs, _)) = self.delay.front() {
            if obs.delivered_at > t1 {
                break;
            }
            let (obs, collided) = self.delay.pop_front().expect("front");
            out.push(Report {
                obs,
                torques: None,
                collided,
                ranges: None,
            });
        }
        Ok(())
    }

    /// The range scans due in (t0, t1], each from the sampled pose nearest its time (the
    /// samples are at most 10 ms apart; a collided robot's is where it stopped).
    fn sense(&mut self, samples: &[RobotState], t0: Real, t1: Real) {
        let (Some(ranger), Some((_, scene))) = (self.ranger.as_mut(), self.spec.ranging.as_ref())
        else {
            return;
        };
        let frozen = self.frozen;
        let start = self.sim.state();
        let pose_at = |t: Real| {
            if let Some(f) = frozen {
                return f.pose;
            }
            let k = samples.partition_point(|s| s.t < t);
            let near = [k.checked_sub(1), Some(k)]
                .into_iter()
                .flatten()
                .filter_map(|k| samples.get(k))
                .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()));
            near.map_or(start.pose, |s| s.pose)
        };
        for reading in ranger.scan_due(scene, pose_at, t0, t1) {
            self.ranges.insert(reading.sensor, reading);
        }
    }

    fn freeze(&mut self, s: &RobotState) {
        tracing::info!(robot = %self.id, t = s.t, x = s.pose.x, y = s.pose.y, "robot collided");
        self.frozen = Some(RobotState {
            v: 0.0,
            omega: 0.0,
            wheel_speeds: WheelSpeeds::default(),
            torques: WheelTorques::default(),
            ..*s
        });
    }

    /// ODOMETRY and TRUTH now.
    fn report_state(&mut self, out: &mut Vec<Report>) {
        let truth = self.truth();
        let collided = self.collided();
        let odo = self.odometry.update(&truth);
        let ranges = (!self.ranges.is_empty()).then(|| self.ranges.values().copied().collect());
        out.push(Report {
            obs: odo,
            torques: Some(truth.torques),
            collided,
            ranges,
        });
        out.push(Report {
            obs: Observation::truth(&truth),
            torques: Some(truth.torques),
            collided,
            ranges: None,
        });
    }

    /// One lock-step actuation (validated by the caller).
    fn lockstep(&mut self, act: Actuation, hold: Real) -> Result<Vec<Report>, Error> {
        let mut out = Vec::new();
        self.run(act, hold, &mut out)?;
        self.report_state(&mut out);
        Ok(out)
    }

    /// Brings a real-time robot to robot time `now`.
    fn catch_up(&mut self, now: Real, out: &mut Vec<Report>) -> Result<(), Error> {
        // Rounding may leave the clock an ulp short of a target: a nanosecond is "there".
        const EPS: Real = 1e-9;
        while now - self.t > EPS {
            let (act, until) = if self.expires_at - self.t > EPS {
                (self.command, self.expires_at.min(now))
            } else {
                (STOP, now)
            };
            self.run(act, until - self.t, out)?;
        }
        if self.t + 1e-9 >= self.next_odometry {
            self.report_state(out);
            let k = (self.t / self.odometry_period + 1e-6).floor();
            self.next_odometry = (k + 1.0) * self.odometry_period;
        }
        Ok(())
    }

    fn clock_at(&self, now: Instant) -> Real {
        now.saturating_duration_since(self.epoch).as_secs_f64()
    }

    /// Sends `batch` to every subscriber but `except`; drops it for lagging ones and
    /// forgets those whose stream has ended.
    fn publish(&mut self, batch: Vec<Report>, except: Option<u64>) {
        if batch.is_empty() || self.subscribers.is_empty() {
            return;
        }
        let batch: Batch = Arc::new(batch);
        self.subscribers.retain(|s| {
            if Some(s.id) == except {
                return true;
            }
            match s.tx.try_send(batch.clone()) {
                Ok(()) => true,
                Err(mpsc::error::TrySendError::Full(_)) => {
                    tracing::debug!(subscriber = s.id, "subscriber lags: observations dropped");
                    true
                }
                Err(mpsc::error::TrySendError::Closed(_)) => false,
            }
        });
    }

    fn reset(&mut self, pose: Pose2, now: Instant) -> Result<(), Error> {
        self.check_free(pose, "pose")?;
        self.sim.reset(pose);
        self.mocap = Mocap::new(self.spec.mocap).map_err(|e| Error::Internal(e.to_string()))?;
        self.odometry = Odometry::new(self.spec.odometry, self.spec.sim.params, &self.sim.state())
            .map_err(|e| Error::Internal(e.to_string()))?;
        self.delay.clear();
        if let Some(ranger) = &mut self.ranger {
            ranger.reset();
        }
        self.ranges.clear();
        self.frozen = None;
        self.t = 0.0;
        self.epoch = now;
        self.command = STOP;
        self.expires_at = 0.0;
        self.next_odometry = self.odometry_period;
        Ok(())
    }

    fn info(&self) -> RobotInfo {
        RobotInfo {
            id: self.id.clone(),
            params: self.spec.sim.params,
            model: self.spec.sim.model,
            input_mode: self.spec.sim.input_mode,
            clock: self.spec.clock,
            truth: self.truth(),
            collided: self.collided(),
        }
    }
}

/// The scene's key of an obstacle put at run time (apart from the map's own ids).
fn placed_key(obstacle: &str) -> String {
    format!("placed/{obstacle}")
}

/// The free space of the obstacles put into a robot's world, for its footprint (bounds far
/// beyond any map: the map's own space holds the robot in).
fn placed_space(
    placed: &BTreeMap<String, Polygon>,
    footprint: &Footprint,
) -> Result<FreeSpace, Error> {
    const FAR: Real = 1e6;
    let map = WorkspaceMap {
        bounds: Polygon::rectangle(-FAR, -FAR, FAR, FAR).expect("a rectangle"),
        obstacles: placed
            .iter()
            .map(|(id, p)| (id.clone(), p.clone()))
            .collect(),
    };
    FreeSpace::build(&map, footprint).map_err(|e| Error::invalid("obstacle", e.to_string()))
}

/// World-wide settings.
#[derive(Debug, Clone, Copy)]
pub struct WorldConfig {
    /// Odometry (and truth) rate of real-time robots, Hz.
    pub odometry_hz: Real,
    /// Batches buffered per subscriber before its observations are dropped.
    pub subscriber_buffer: usize,
    /// Most robots in the world.
    pub max_robots: usize,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            odometry_hz: 10.0,
            subscriber_buffer: 64,
            max_robots: 100_000,
        }
    }
}

#[derive(Debug, Default)]
struct Inner {
    robots: BTreeMap<String, Arc<Mutex<Robot>>>,
    realtime: Vec<Arc<Mutex<Robot>>>,
    next_id: u64,
}

/// Timing of one [`World::tick`].
#[derive(Debug, Clone, Copy, Default)]
pub struct TickStats {
    /// Real-time robots stepped.
    pub robots: usize,
    /// Observations produced.
    pub observations: usize,
}

/// All robots of one simulator.
#[derive(Debug, Default)]
pub struct World {
    config: WorldConfig,
    inner: Mutex<Inner>,
    next_subscriber: AtomicU64,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding a robot leaves it usable (its state is updated atomically).
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl World {
    /// An empty world with `config`'s rates and limits.
    pub fn new(config: WorldConfig) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }

    fn robot(&self, id: &str) -> Result<Arc<Mutex<Robot>>, Error> {
        lock(&self.inner)
            .robots
            .get(id)
            .cloned()
            .ok_or_else(|| Error::RobotNotFound(id.to_owned()))
    }

    /// Creates a robot; an empty `id` picks `robot-<n>`.
    pub fn spawn(&self, id: &str, spec: RobotSpec) -> Result<String, Error> {
        if !id.is_empty() {
            rumbo_edge::check::id("robot_id", id)?;
        }
        let clock = spec.clock;
        let now = Instant::now();
        let mut inner = lock(&self.inner);
        if inner.robots.len() >= self.config.max_robots {
            return Err(Error::TooManyRobots(self.config.max_robots));
        }
        let id = if id.is_empty() {
            loop {
                inner.next_id += 1;
                let candidate = format!("robot-{}", inner.next_id);
                if !inner.robots.contains_key(&candidate) {
                    break candidate;
                }
            }
        } else if inner.robots.contains_key(id) {
            return Err(Error::AlreadyExists(id.to_owned()));
        } else {
            id.to_owned()
        };
        let robot = Arc::new(Mutex::new(Robot::new(
            id.clone(),
            spec,
            now,
            self.config.odometry_hz,
        )?));
        if clock == ClockMode::Realtime {
            inner.realtime.push(robot.clone());
        }
        inner.robots.insert(id.clone(), robot);
        Ok(id)
    }

    /// Removes a robot; its Connect streams end with NOT_FOUND.
    pub fn delete(&self, id: &str) -> Result<(), Error> {
        let robot = {
            let mut inner = lock(&self.inner);
            let robot = inner
                .robots
                .remove(id)
                .ok_or_else(|| Error::RobotNotFound(id.to_owned()))?;
            inner.realtime.retain(|r| !Arc::ptr_eq(r, &robot));
            robot
        };
        let mut robot = lock(&robot);
        robot.deleted = true;
        robot.subscribers.clear();
        Ok(())
    }

    /// The robots, ordered by id.
    pub fn list(&self) -> Vec<RobotInfo> {
        let robots: Vec<_> = lock(&self.inner).robots.values().cloned().collect();
        robots.iter().map(|r| lock(r).info()).collect()
    }

    /// The robots of `ids` that exist, ordered by id (each once).
    pub fn list_some(&self, ids: &[String]) -> Vec<RobotInfo> {
        let robots: Vec<_> = {
            let inner = lock(&self.inner);
            let mut ids: Vec<&String> = ids.iter().collect();
            ids.sort_unstable();
            ids.dedup();
            ids.into_iter()
                .filter_map(|id| inner.robots.get(id).cloned())
                .collect()
        };
        robots.iter().map(|r| lock(r).info()).collect()
    }

    /// Puts a robot at rest at `pose` (its initial pose if `None`), clock at 0, not
    /// collided, sensors restarted from their seed.
    pub fn reset(&self, id: &str, pose: Option<Pose2>) -> Result<(), Error> {
        let robot = self.robot(id)?;
        let mut robot = lock(&robot);
        let pose = pose.unwrap_or(robot.spec.sim.initial_pose);
        robot.reset(pose, Instant::now())
    }

    /// Puts an obstacle into robot `id`'s world, or moves it (the same `obstacle` id):
    /// the robot collides with it and its sensors see it from now on.
    pub fn put_obstacle(&self, id: &str, obstacle: &str, polygon: Polygon) -> Result<(), Error> {
        let robot = self.robot(id)?;
        lock(&robot).put_obstacle(obstacle, polygon)
    }

    /// Takes an obstacle put at run time out of robot `id`'s world.
    pub fn delete_obstacle(&self, id: &str, obstacle: &str) -> Result<(), Error> {
        let robot = self.robot(id)?;
        lock(&robot).delete_obstacle(obstacle)
    }

    /// Subscribes to a robot's observations.
    pub fn subscribe(&self, id: &str) -> Result<(Subscription, mpsc::Receiver<Batch>), Error> {
        let arc = self.robot(id)?;
        let (tx, rx) = mpsc::channel(self.config.subscriber_buffer.max(1));
        let sub_id = self.next_subscriber.fetch_add(1, Ordering::Relaxed);
        let clock = {
            let mut robot = lock(&arc);
            if robot.deleted {
                return Err(Error::RobotNotFound(id.to_owned()));
            }
            robot.subscribers.push(Subscriber { id: sub_id, tx });
            robot.spec.clock
        };
        Ok((
            Subscription {
                id: sub_id,
                robot: arc,
                clock,
            },
            rx,
        ))
    }

    /// Applies an actuation for `hold` s. Lock-step: advances the clock by `hold` and
    /// returns the answer (also published to the robot's other subscribers). Real time:
    /// brings the robot to now, applies from now, and returns nothing (the observations
    /// reach every subscriber, `sub` included).
    pub fn actuate(
        &self,
        sub: &Subscription,
        act: Actuation,
        hold: Real,
    ) -> Result<Vec<Report>, Error> {
        rumbo_edge::check::positive_at_most("command.hold", hold, MAX_HOLD, "s")?;
        let mut robot = lock(&sub.robot);
        if robot.deleted {
            return Err(Error::RobotNotFound(robot.id.clone()));
        }
        robot.check_actuation(&act)?;
        match robot.spec.clock {
            ClockMode::Lockstep => {
                let answer = robot.lockstep(act, hold)?;
                robot.publish(answer.clone(), Some(sub.id));
                Ok(answer)
            }
            ClockMode::Realtime => {
                let now = robot.clock_at(Instant::now());
                let mut out = Vec::new();
                robot.catch_up(now, &mut out)?;
                robot.publish(out, None);
                if robot.frozen.is_none() {
                    robot.command = act;
                    robot.expires_at = now + hold;
                }
                Ok(Vec::new())
            }
        }
    }

    /// Ends a subscription.
    pub fn unsubscribe(&self, sub: &Subscription) {
        lock(&sub.robot).subscribers.retain(|s| s.id != sub.id);
    }

    /// Brings every real-time robot to `now` and publishes what it observed. One call
    /// serves all robots (the ticker's body).
    pub fn tick(&self, now: Instant) -> TickStats {
        let robots = lock(&self.inner).realtime.clone();
        let mut stats = TickStats::default();
        for robot in &robots {
            let mut robot = lock(robot);
            let t = robot.clock_at(now);
            let mut out = Vec::new();
            if let Err(err) = robot.catch_up(t, &mut out) {
                tracing::error!(robot = %robot.id, error = %err, "real-time step failed");
                continue;
            }
            stats.robots += 1;
            stats.observations += out.len();
            robot.publish(out, None);
        }
        stats
    }

    /// Runs [`World::tick`] every `period` until `shutdown` resolves.
    pub async fn run_ticker(
        self: Arc<Self>,
        period: std::time::Duration,
        shutdown: impl Future<Output = ()>,
    ) {
        let mut interval = tokio::time::interval(period);
        interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        tokio::pin!(shutdown);
        loop {
            tokio::select! {
                _ = &mut shutdown => break,
                now = interval.tick() => { self.tick(now); }
            }
        }
        tracing::debug!("real-time ticker stopped");
    }
}

/// The twist an observation reports (zero where the sensor gives none).
pub fn twist_of(obs: &Observation) -> Twist {
    obs.twist.unwrap_or_default()
}

/// Whether a report is ground truth.
pub fn is_truth(r: &Report) -> bool {
    r.obs.source == Source::Truth
}

#[cfg(test)]
mod tests {
    use super::*;
    use rumbo_geometry::{Footprint, Polygon, WorkspaceMap};
    use std::time::Duration;

    fn spec(clock: ClockMode) -> RobotSpec {
        RobotSpec {
            sim: SimConfig::default(),
            mocap: MocapConfig::exact(120.0),
            odometry: OdometryConfig::exact(),
            clock,
            space: None,
            ranging: None,
            footprint: Footprint::disc(0.18),
        }
    }

    fn noisy(seed: u64) -> RobotSpec {
        RobotSpec {
            mocap: MocapConfig {
                seed,
                ..MocapConfig::default()
            },
            odometry: OdometryConfig::default(),
            ..spec(ClockMode::Lockstep)
        }
    }

    fn connect(world: &World, spec: RobotSpec) -> (Subscription, mpsc::Receiver<Batch>) {
        let id = world.spawn("", spec).unwrap();
        world.subscribe(&id).unwrap()
    }

    const FORWARD: Actuation = Actuation::WheelSpeeds {
        left: 6.0,
        right: 6.0,
    };

    #[test]
    fn a_lockstep_answer_has_the_frames_of_the_hold_then_odometry_and_truth_at_its_end() {
        let world = World::default();
        let (sub, _rx) = connect(&world, spec(ClockMode::Lockstep));
        for k in 0..3 {
            let answer = world.actuate(&sub, FORWARD, 0.1).unwrap();
            assert_eq!(answer.len(), 14, "12 frames at 120 Hz, odometry, truth");
            let t0 = 0.1 * k as f64;
            for (i, r) in answer[..12].iter().enumerate() {
                assert_eq!(r.obs.source, Source::Mocap);
                let want = t0 + (i + 1) as f64 / 120.0;
                assert!((r.obs.t - want).abs() < 1e-9, "{} vs {want}", r.obs.t);
            }
            assert_eq!(answer[12].obs.source, Source::Odometry);
            assert_eq!(answer[13].obs.source, Source::Truth);
            let end = t0 + 0.1;
            assert!((answer[13].obs.t - end).abs() < 1e-12);
            // Exact observation: the last frame is the truth at the end.
            let (a, b) = (answer[11].obs.pose, answer[13].obs.pose);
            assert!(
                (a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12,
                "{a:?} vs {b:?}"
            );
            assert!(
                (answer[12].obs.pose.x - answer[13].obs.pose.x).abs() < 1e-9,
                "exact odometry"
            );
        }
        let truth = lock(&sub.robot).truth();
        assert!(truth.pose.x > 0.05 && truth.v > 0.2, "{truth:?}");
    }

    #[test]
    fn the_same_seed_gives_the_same_bits_and_another_seed_does_not() {
        let run = |seed| {
            let world = World::default();
            let (sub, _rx) = connect(&world, noisy(seed));
            let mut all = Vec::new();
            for k in 0..30 {
                let act = Actuation::Twist {
                    v: 0.3,
                    omega: (k as f64 * 0.3).sin(),
                };
                all.extend(world.actuate(&sub, act, 0.1).unwrap());
            }
            all.iter()
                .flat_map(|r| [r.obs.t, r.obs.pose.x, r.obs.pose.y, r.obs.pose.theta])
                .map(f64::to_bits)
                .collect::<Vec<_>>()
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
        // 1 % dropouts at 120 Hz over 3 s: a few frames are missing.
        assert!(
            a.len() / 4 < 30 * 14 && a.len() / 4 > 30 * 13,
            "{}",
            a.len() / 4
        );
    }

    #[test]
    fn latency_is_robot_time_in_lockstep() {
        let world = World::default();
        let mocap = MocapConfig {
            latency: 0.05,
            ..MocapConfig::exact(120.0)
        };
        let (sub, _rx) = connect(
            &world,
            RobotSpec {
                mocap,
                ..spec(ClockMode::Lockstep)
            },
        );
        let first = world.actuate(&sub, FORWARD, 0.1).unwrap();
        let frames: Vec<_> = first
            .iter()
            .filter(|r| r.obs.source == Source::Mocap)
            .collect();
        // Frames taken at 1/120 .. 6/120 s are delivered by 0.1 s.
        assert_eq!(frames.len(), 6);
        assert!(frames.iter().all(|r| r.obs.delivered_at <= 0.1 + 1e-12));
        let second = world.actuate(&sub, FORWARD, 0.1).unwrap();
        assert_eq!(
            second
                .iter()
                .filter(|r| r.obs.source == Source::Mocap)
                .count(),
            12
        );
    }

    fn walled_space() -> Arc<ConfigSpace> {
        let map = WorkspaceMap {
            bounds: Polygon::rectangle(-2.0, -2.0, 2.0, 2.0).unwrap(),
            obstacles: vec![(
                "wall".into(),
                Polygon::rectangle(1.0, -1.0, 1.2, 1.0).unwrap(),
            )],
        };
        Arc::new(ConfigSpace::build(&map, &Footprint::disc(0.18)).unwrap())
    }

    /// A spawn request of a robot at (x, y, heading 0) in the 4 m × 4 m room [0, 4]²
    /// with `sensors` (unset: the default for a robot with a map).
    fn room_request(
        x: f64,
        y: f64,
        sensors: Option<rumbo_proto::simulator::v1::RangeSensors>,
    ) -> rumbo_proto::simulator::v1::SpawnRobotRequest {
        use rumbo_proto::common::v1 as common;
        let v = |x: f64, y: f64| common::Vec2 { x, y };
        rumbo_proto::simulator::v1::SpawnRobotRequest {
            initial_pose: Some(common::Pose2 { x, y, theta: 0.0 }),
            map: Some(common::Map {
                bounds: Some(common::Polygon {
                    points: vec![v(0.0, 0.0), v(4.0, 0.0), v(4.0, 4.0), v(0.0, 4.0)],
                }),
                ..Default::default()
            }),
            range_sensors: sensors,
            ..Default::default()
        }
    }

    /// Issue #24: a robot spawned with a map carries the AmigoBot's sonar, ray-cast against
    /// the map: its ODOMETRY observations carry each sonar's latest reading, taken at
    /// k / 10 s (the default rate), which equals the distance worked out by hand.
    #[test]
    fn a_robot_with_a_map_senses_its_walls_with_the_amigobot_sonar() {
        let (_, spec) = crate::convert::spawn(room_request(1.0, 2.0, None)).unwrap();
        let world = World::default();
        let (sub, _rx) = connect(&world, spec);
        let stop = Actuation::STOP;
        let answer = world.actuate(&sub, stop, 0.05).unwrap();
        assert!(
            answer.iter().all(|r| r.ranges.is_none()),
            "no scan before 0.1 s"
        );
        let answer = world.actuate(&sub, stop, 0.2).unwrap();
        let odometry = answer
            .iter()
            .find(|r| r.obs.source == Source::Odometry)
            .unwrap();
        let ranges = odometry.ranges.as_ref().expect("the sonar's readings");
        assert_eq!(ranges.len(), 8);
        assert!(
            ranges.iter().all(|r| r.t == 0.2 && r.max_range == 5.0),
            "{ranges:?}"
        );
        assert!(
            answer
                .iter()
                .filter(|r| r.obs.source != Source::Odometry)
                .all(|r| r.ranges.is_none())
        );
        let range = |k: u32| ranges.iter().find(|r| r.sensor == k).unwrap().range;
        // Sonar 2 sits at (0.150, 0.030), points 15° left, its cone 0°..30°: the nearest
        // echo is straight ahead from x = 1.15 to the wall x = 4.
        assert!((range(2) - 2.85).abs() < 1e-12, "{}", range(2));
        // Sonar 0 at (0.076, 0.100) points left (90°): from y = 2.1 to the wall y = 4.
        assert!((range(0) - 1.9).abs() < 1e-12, "{}", range(0));
        // Sonars 6 and 7 at x = −0.140 point ±145°, cones 130°..160°: the wall x = 0 is
        // nearest along the 160° ray, (1 − 0.14) / cos 20°.
        let rear = (1.0 - 0.14) / 20f64.to_radians().cos();
        assert!((range(7) - rear).abs() < 1e-12, "{} vs {rear}", range(7));
        // A reset restarts the sensors' clock.
        let id = lock(&sub.robot).id.clone();
        world.reset(&id, None).unwrap();
        let answer = world.actuate(&sub, stop, 0.05).unwrap();
        assert!(answer.iter().all(|r| r.ranges.is_none()));
    }

    /// Issue #24 item 1: an obstacle put into a robot's world at run time is sensed and
    /// collided with; one on the robot is refused naming it; deleted, it is gone.
    #[test]
    fn obstacles_put_at_run_time_are_sensed_and_collided_with() {
        let (_, spec) = crate::convert::spawn(room_request(1.0, 2.0, None)).unwrap();
        let world = World::default();
        let (sub, _rx) = connect(&world, spec);
        let id = lock(&sub.robot).id.clone();
        let sonar2 = |answer: &[Report]| {
            let odometry = answer
                .iter()
                .find(|r| r.obs.source == Source::Odometry)
                .unwrap();
            odometry
                .ranges
                .as_ref()
                .unwrap()
                .iter()
                .find(|r| r.sensor == 2)
                .unwrap()
                .range
        };
        let answer = world.actuate(&sub, Actuation::STOP, 0.1).unwrap();
        assert!((sonar2(&answer) - 2.85).abs() < 1e-12, "the wall x = 4");
        let square =
            |x0: f64, y0: f64, x1: f64, y1: f64| Polygon::rectangle(x0, y0, x1, y1).unwrap();
        world
            .put_obstacle(&id, "box", square(2.0, 1.8, 2.3, 2.2))
            .unwrap();
        let answer = world.actuate(&sub, Actuation::STOP, 0.1).unwrap();
        assert!(
            (sonar2(&answer) - 0.85).abs() < 1e-12,
            "{}: the box's face x = 2",
            sonar2(&answer)
        );
        // Moved nearer under the same id.
        world
            .put_obstacle(&id, "box", square(1.6, 1.8, 1.9, 2.2))
            .unwrap();
        let answer = world.actuate(&sub, Actuation::STOP, 0.1).unwrap();
        assert!(
            (sonar2(&answer) - 0.45).abs() < 1e-12,
            "{}",
            sonar2(&answer)
        );
        // One on the robot is refused, naming it; nothing changes.
        let err = world
            .put_obstacle(&id, "rug", square(0.9, 1.9, 1.1, 2.1))
            .unwrap_err();
        assert!(err.to_string().contains(&format!("{id:?}")), "{err}");
        // Driving into the box collides (the footprint, a 0.18 m disc, reaches x = 1.6).
        let mut collided = false;
        for _ in 0..40 {
            let answer = world.actuate(&sub, FORWARD, 0.1).unwrap();
            if answer.iter().any(|r| r.collided) {
                collided = true;
                break;
            }
        }
        assert!(collided);
        let stopped = lock(&sub.robot).truth().pose.x;
        assert!((stopped + 0.18 - 1.6).abs() < 0.02, "stopped at {stopped}");
        // Taken away: the reset robot senses the wall again.
        world.delete_obstacle(&id, "box").unwrap();
        assert!(world.delete_obstacle(&id, "box").is_err());
        world.reset(&id, None).unwrap();
        let answer = world.actuate(&sub, Actuation::STOP, 0.1).unwrap();
        assert!((sonar2(&answer) - 2.85).abs() < 1e-12);
    }

    /// PutObstacle's obstacle is checked at the edge, each bad value named.
    #[test]
    fn put_obstacles_are_checked_by_field() {
        use rumbo_proto::common::v1 as common;
        let v = |x: f64, y: f64| common::Vec2 { x, y };
        let obstacle = |id: &str, points: Vec<common::Vec2>| common::Obstacle {
            id: id.into(),
            polygon: Some(common::Polygon { points }),
        };
        let square = vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)];
        let bowtie = vec![v(0.0, 0.0), v(1.0, 1.0), v(1.0, 0.0), v(0.0, 1.0)];
        let nan = vec![v(0.0, 0.0), v(f64::NAN, 0.0), v(1.0, 1.0)];
        let (id, polygon) =
            crate::convert::obstacle(Some(&obstacle("box", square.clone()))).unwrap();
        assert_eq!((id.as_str(), polygon.vertices().len()), ("box", 4));
        for (o, field) in [
            (None, "obstacle"),
            (Some(obstacle("", square)), "obstacle.id"),
            (Some(obstacle("b", nan)), "obstacle.polygon.points[1]"),
            (Some(obstacle("b", bowtie)), "obstacle.polygon"),
        ] {
            let err = crate::convert::obstacle(o.as_ref()).unwrap_err();
            assert!(
                matches!(&err, Error::InvalidArgument { field: f, .. } if f == field),
                "{err:?} should name {field}"
            );
        }
    }

    /// Sensors chosen in the request: none at all, or a lidar; bad values named.
    #[test]
    fn range_sensors_are_chosen_and_checked_at_spawn() {
        use rumbo_proto::simulator::v1 as pb;
        let kind = |k| {
            Some(pb::RangeSensors {
                kind: Some(k),
                ..Default::default()
            })
        };
        let (_, spec) = crate::convert::spawn(room_request(
            1.0,
            2.0,
            kind(pb::range_sensors::Kind::None(pb::NoRangeSensors {})),
        ))
        .unwrap();
        assert!(spec.ranging.is_none());
        let lidar = pb::Lidar {
            beams: 4,
            ..Default::default()
        };
        let (_, spec) = crate::convert::spawn(room_request(
            1.0,
            2.0,
            kind(pb::range_sensors::Kind::Lidar(lidar)),
        ))
        .unwrap();
        let world = World::default();
        let (sub, _rx) = connect(&world, spec);
        let answer = world.actuate(&sub, Actuation::STOP, 0.1).unwrap();
        let odometry = answer
            .iter()
            .find(|r| r.obs.source == Source::Odometry)
            .unwrap();
        let ranges: Vec<f64> = odometry
            .ranges
            .as_ref()
            .unwrap()
            .iter()
            .map(|r| r.range)
            .collect();
        // Four beams over the full turn from the axle centre (1, 2), from −π: behind,
        // right, ahead, left.
        let want = [1.0, 2.0, 3.0, 2.0];
        assert_eq!(ranges.len(), 4);
        for (got, want) in ranges.iter().zip(want) {
            assert!((got - want).abs() < 1e-12, "{ranges:?}");
        }
        for (sensors, field) in [
            (pb::RangeSensors::default(), "range_sensors.kind"),
            (
                pb::RangeSensors {
                    kind: Some(pb::range_sensors::Kind::Lidar(pb::Lidar::default())),
                    ..Default::default()
                },
                "range_sensors.beams",
            ),
            (
                pb::RangeSensors {
                    kind: Some(pb::range_sensors::Kind::Sonar(pb::SonarRing::default())),
                    max_range: -1.0,
                    ..Default::default()
                },
                "range_sensors.max_range",
            ),
            (
                pb::RangeSensors {
                    kind: Some(pb::range_sensors::Kind::Sonar(pb::SonarRing {
                        mounts: vec![pb::SensorMount {
                            position: None,
                            angle: f64::NAN,
                        }],
                        ..Default::default()
                    })),
                    ..Default::default()
                },
                "range_sensors.mounts[0].angle",
            ),
        ] {
            let err = crate::convert::spawn(room_request(1.0, 2.0, Some(sensors))).unwrap_err();
            assert!(
                matches!(&err, Error::InvalidArgument { field: f, .. } if f == field),
                "{err:?} should name {field}"
            );
        }
    }

    #[test]
    fn a_robot_that_touches_an_obstacle_collides_and_stops() {
        let world = World::default();
        let (sub, _rx) = connect(
            &world,
            RobotSpec {
                space: Some(walled_space()),
                ..spec(ClockMode::Lockstep)
            },
        );
        let mut collided_at = None;
        for k in 0..100 {
            let answer = world.actuate(&sub, FORWARD, 0.1).unwrap();
            if answer.last().unwrap().collided {
                collided_at = Some(k);
                break;
            }
        }
        let k = collided_at.expect("the robot reaches the wall");
        assert!((20..40).contains(&k), "{k}");
        let frozen = lock(&sub.robot).truth();
        // The footprint's edge is within one 10 ms sample of the wall at x = 1.0.
        assert!(
            frozen.pose.x + 0.18 > 1.0 - 1e-9 && frozen.pose.x + 0.18 < 1.01,
            "{:?}",
            frozen.pose
        );
        assert_eq!(frozen.v, 0.0);
        let later = world
            .actuate(
                &sub,
                Actuation::WheelSpeeds {
                    left: -6.0,
                    right: 6.0,
                },
                0.5,
            )
            .unwrap();
        let last = later.last().unwrap();
        assert!(last.collided);
        assert_eq!(last.obs.pose, frozen.pose);
        assert!(
            (last.obs.t - frozen.t - 0.5).abs() < 1e-9,
            "the clock still runs"
        );
        let id = lock(&sub.robot).id.clone();
        world.reset(&id, None).unwrap();
        assert!(!lock(&sub.robot).collided());
    }

    #[test]
    fn spawning_on_an_obstacle_is_refused() {
        let world = World::default();
        let sim = SimConfig {
            initial_pose: Pose2::new(1.1, 0.0, 0.0),
            ..SimConfig::default()
        };
        let err = world
            .spawn(
                "a",
                RobotSpec {
                    sim,
                    space: Some(walled_space()),
                    ..spec(ClockMode::Lockstep)
                },
            )
            .unwrap_err();
        assert!(
            matches!(&err, Error::InvalidArgument { field, .. } if field == "initial_pose"),
            "{err}"
        );
    }

    #[test]
    fn errors_name_what_is_wrong() {
        let world = World::default();
        world.spawn("a", spec(ClockMode::Lockstep)).unwrap();
        assert_eq!(
            world.spawn("a", spec(ClockMode::Lockstep)).unwrap_err(),
            Error::AlreadyExists("a".into())
        );
        assert_eq!(
            world.delete("b").unwrap_err(),
            Error::RobotNotFound("b".into())
        );
        assert!(world.subscribe("b").is_err());
        let (sub, _rx) = world.subscribe("a").unwrap();
        for hold in [0.0, -1.0, 10.5, f64::NAN] {
            let err = world.actuate(&sub, FORWARD, hold).unwrap_err();
            assert!(
                matches!(&err, Error::InvalidArgument { field, .. } if field == "command.hold"),
                "{err}"
            );
        }
        let err = world
            .actuate(
                &sub,
                Actuation::WheelTorques {
                    left: 0.1,
                    right: 0.1,
                },
                0.1,
            )
            .unwrap_err();
        assert!(
            matches!(&err, Error::InvalidArgument { field, .. } if field == "command.wheel_torques"),
            "{err}"
        );
        let err = world
            .actuate(
                &sub,
                Actuation::Twist {
                    v: f64::NAN,
                    omega: 0.0,
                },
                0.1,
            )
            .unwrap_err();
        assert!(err.to_string().contains("command.twist.v"), "{err}");
        assert!(world.actuate(&sub, FORWARD, 10.0).is_ok());
    }

    #[test]
    fn other_streams_see_a_lockstep_robot_and_deletion_closes_them() {
        let world = World::default();
        world.spawn("a", spec(ClockMode::Lockstep)).unwrap();
        let (actor, mut own) = world.subscribe("a").unwrap();
        let (_watcher, mut rx) = world.subscribe("a").unwrap();
        let answer = world.actuate(&actor, FORWARD, 0.1).unwrap();
        assert_eq!(*rx.try_recv().unwrap(), answer);
        assert!(
            own.try_recv().is_err(),
            "the actor gets its answer directly"
        );
        world.delete("a").unwrap();
        assert!(matches!(
            rx.try_recv(),
            Err(mpsc::error::TryRecvError::Disconnected)
        ));
        assert_eq!(
            world.actuate(&actor, FORWARD, 0.1).unwrap_err(),
            Error::RobotNotFound("a".into())
        );
    }

    /// Steps the ticker over `secs` of (paused) time at 100 Hz.
    async fn run_for(world: &World, secs: f64) -> usize {
        let mut obs = 0;
        for _ in 0..(secs * 100.0).round() as usize {
            tokio::time::advance(Duration::from_millis(10)).await;
            obs += world.tick(Instant::now()).observations;
        }
        obs
    }

    #[tokio::test(start_paused = true)]
    async fn a_realtime_command_lapses_after_its_hold() {
        let world = World::new(WorldConfig {
            subscriber_buffer: 1000,
            ..WorldConfig::default()
        });
        let (sub, mut rx) = connect(&world, spec(ClockMode::Realtime));
        run_for(&world, 0.5).await;
        assert!((lock(&sub.robot).time() - 0.5).abs() < 1e-9);
        assert_eq!(world.actuate(&sub, FORWARD, 1.0).unwrap(), vec![]);
        run_for(&world, 0.9).await;
        let moving = lock(&sub.robot).truth();
        assert!(moving.v > 0.25, "{moving:?}");
        run_for(&world, 1.1).await;
        let stopped = lock(&sub.robot).truth();
        assert!(
            stopped.v.abs() < 1e-3,
            "stopped after the hold: {stopped:?}"
        );
        assert!((stopped.t - 2.5).abs() < 1e-9);
        // Frames at 120 Hz and odometry + truth at 10 Hz reached the subscriber.
        let mut counts = [0usize; 3];
        while let Ok(batch) = rx.try_recv() {
            for r in batch.iter() {
                counts[r.obs.source as usize] += 1;
            }
        }
        assert_eq!(counts, [300, 25, 25], "mocap, odometry, truth over 2.5 s");
    }

    #[tokio::test(start_paused = true)]
    async fn one_tick_steps_every_realtime_robot_and_skips_lockstep_ones() {
        let world = World::default();
        for _ in 0..50 {
            world.spawn("", spec(ClockMode::Realtime)).unwrap();
        }
        world.spawn("ls", spec(ClockMode::Lockstep)).unwrap();
        tokio::time::advance(Duration::from_millis(10)).await;
        assert_eq!(world.tick(Instant::now()).robots, 50);
        let infos = world.list();
        assert_eq!(infos.len(), 51);
        let ls = infos.iter().find(|i| i.id == "ls").unwrap();
        assert_eq!(ls.truth.t, 0.0);
        assert!(
            infos
                .iter()
                .filter(|i| i.clock == ClockMode::Realtime)
                .all(|i| (i.truth.t - 0.01).abs() < 1e-9)
        );
    }
}
