//! In-place turns (`docs/pilot.md`, "In-place turns"): references that turn on the spot
//! with a trapezoid turn-rate profile and then drive straight from rest, run through the
//! closed loop against the simulator (AmigoBot, dynamic model) for every law and output.
//! Each test prints what it measures; the bounds are those measurements with a margin.

use std::f64::consts::FRAC_PI_2;

use rumbo_curve::{Curve, Sample};
use rumbo_math::{Point2, Pose2, Real, wrap_angle};
use rumbo_pilot::closed_loop::{LoopConfig, Record, Run, simulate};
use rumbo_pilot::de_luca::DeLucaParams;
use rumbo_pilot::kanayama::KanayamaParams;
use rumbo_pilot::law::{self, ControllerSpec, Law};
use rumbo_pilot::potential::PotentialParams;
use rumbo_pilot::turn::is_turn;
use rumbo_pilot::vocabulary::{ControllerState, Measurement, Output};
use rumbo_robot::{Actuation, RobotParams, kinematics};

/// The turn profile's peak turn rate, rad/s (the AmigoBot's `max_turn_rate`).
const W_MAX: Real = 0.87;
/// The turn profile's angular acceleration, rad/s².
const ALPHA: Real = 2.0;
/// The straight part's acceleration from rest, m/s² (the AmigoBot's `max_accel`).
const ACCEL: Real = 0.3;
/// The straight part's cruise speed, m/s.
const SPEED: Real = 0.3;

/// A trapezoid (or, for a short turn, triangle) turn-rate profile turning by `angle`.
#[derive(Clone, Copy)]
struct TurnProfile {
    /// Signed angle turned, rad.
    angle: Real,
}

impl TurnProfile {
    /// (peak |ω|, ramp time, cruise time).
    fn shape(&self) -> (Real, Real, Real) {
        let a = self.angle.abs();
        if a * ALPHA >= W_MAX * W_MAX {
            (W_MAX, W_MAX / ALPHA, (a - W_MAX * W_MAX / ALPHA) / W_MAX)
        } else {
            let peak = (a * ALPHA).sqrt();
            (peak, peak / ALPHA, 0.0)
        }
    }

    fn duration(&self) -> Real {
        let (_, ramp, cruise) = self.shape();
        2.0 * ramp + cruise
    }

    /// (angle turned, ω, ω̇) at `t` s after the turn's start (clamped to the turn).
    fn at(&self, t: Real) -> (Real, Real, Real) {
        let (peak, ramp, cruise) = self.shape();
        let sign = self.angle.signum();
        let end = self.duration();
        let (a, w, dw) = if t <= 0.0 {
            (0.0, 0.0, ALPHA)
        } else if t < ramp {
            (0.5 * ALPHA * t * t, ALPHA * t, ALPHA)
        } else if t < ramp + cruise {
            (0.5 * ALPHA * ramp * ramp + peak * (t - ramp), peak, 0.0)
        } else if t < end {
            let u = end - t;
            (self.angle.abs() - 0.5 * ALPHA * u * u, ALPHA * u, -ALPHA)
        } else {
            (self.angle.abs(), 0.0, 0.0)
        };
        (sign * a, sign * w, sign * dw)
    }
}

/// A test trajectory: from rest at `start` facing `theta0`, turn in place by `first`, then
/// drive straight along the new heading from rest (ACCEL up to SPEED, then cruise); with
/// `stop`, cruise `cruise` s, brake at ACCEL to rest and turn in place by `last`. θ is
/// unwrapped (continuous through ±π).
#[derive(Clone, Copy)]
struct TurnThenStraight {
    start: Point2,
    theta0: Real,
    first: TurnProfile,
    cruise: Real,
    stop: bool,
    last: TurnProfile,
    duration: Real,
}

impl TurnThenStraight {
    /// Turn by `first`, then straight on for `straight` s.
    fn new(theta0: Real, first: Real, straight: Real) -> Self {
        let first = TurnProfile { angle: first };
        Self {
            start: Point2::new(0.4, -0.3),
            theta0,
            first,
            cruise: Real::INFINITY,
            stop: false,
            last: TurnProfile { angle: 0.0 },
            duration: first.duration() + straight,
        }
    }

    /// Turn by `first`, go straight cruising `cruise` s, stop, turn by `last`, rest
    /// `rest` s.
    fn with_final_turn(theta0: Real, first: Real, cruise: Real, last: Real, rest: Real) -> Self {
        let (first, last) = (TurnProfile { angle: first }, TurnProfile { angle: last });
        let ramp = SPEED / ACCEL;
        Self {
            start: Point2::new(0.4, -0.3),
            theta0,
            first,
            cruise,
            stop: true,
            last,
            duration: first.duration() + 2.0 * ramp + cruise + last.duration() + rest,
        }
    }

    /// When the first turn ends, s.
    fn first_end(&self) -> Real {
        self.first.duration()
    }

    /// When the straight part ends (the robot at rest again), s (+∞ without a stop).
    fn straight_end(&self) -> Real {
        if self.stop {
            self.first_end() + 2.0 * SPEED / ACCEL + self.cruise
        } else {
            Real::INFINITY
        }
    }

    /// When the last turn ends, s.
    fn last_end(&self) -> Real {
        self.straight_end() + self.last.duration()
    }

    /// The heading after the first turn.
    fn heading(&self) -> Real {
        self.theta0 + self.first.angle
    }

    /// (distance, speed, acceleration) along the straight part, `tau` s after its start.
    fn straight(&self, tau: Real) -> (Real, Real, Real) {
        let ramp = SPEED / ACCEL;
        let ramp_len = 0.5 * ACCEL * ramp * ramp;
        if tau < ramp {
            (0.5 * ACCEL * tau * tau, ACCEL * tau, ACCEL)
        } else if tau < ramp + self.cruise || !self.stop {
            (ramp_len + SPEED * (tau - ramp), SPEED, 0.0)
        } else {
            let braking = (tau - ramp - self.cruise).min(ramp);
            let s =
                ramp_len + SPEED * self.cruise + SPEED * braking - 0.5 * ACCEL * braking * braking;
            let v = SPEED - ACCEL * braking;
            (s, v, if braking < ramp { -ACCEL } else { 0.0 })
        }
    }

    /// The sample of the straight part, `tau` s after its start.
    fn straight_sample(&self, t: Real, tau: Real) -> Sample {
        let theta = self.heading();
        let (s, v, a) = self.straight(tau);
        let (sn, cs) = theta.sin_cos();
        Sample {
            t,
            x: self.start.x + s * cs,
            y: self.start.y + s * sn,
            theta,
            v,
            omega: 0.0,
            dx: v * cs,
            dy: v * sn,
            ddx: a * cs,
            ddy: a * sn,
            dv: a,
            domega: 0.0,
        }
    }

    /// A sample turning in place at `at` from `theta` by `profile`, `tau` s into the turn.
    fn turn_sample(t: Real, at: Point2, theta: Real, profile: &TurnProfile, tau: Real) -> Sample {
        let (a, w, dw) = profile.at(tau);
        Sample {
            t,
            x: at.x,
            y: at.y,
            theta: theta + a,
            omega: w,
            domega: dw,
            ..Sample::default()
        }
    }
}

impl Curve for TurnThenStraight {
    fn t_range(&self) -> (Real, Real) {
        (0.0, self.duration)
    }

    fn eval(&self, t: Real) -> Sample {
        let t = t.clamp(0.0, self.duration);
        if t < self.first_end() {
            return Self::turn_sample(t, self.start, self.theta0, &self.first, t);
        }
        if t < self.straight_end() {
            return self.straight_sample(t, t - self.first_end());
        }
        let end = self.straight_sample(t, self.straight_end() - self.first_end());
        let mut s = Self::turn_sample(
            t,
            Point2::new(end.x, end.y),
            self.heading(),
            &self.last,
            t - self.straight_end(),
        );
        if self.last.angle == 0.0 {
            s.domega = 0.0;
        }
        s
    }
}

fn spec(law: Law, output: Output) -> ControllerSpec {
    ControllerSpec {
        law,
        output: Some(output),
        robot: RobotParams::amigobot(),
    }
}

/// Every law with every output it supports, and the thesis's potential (its 1 s
/// lookahead reaches into the straight part while the reference still turns).
fn all_laws() -> Vec<(String, ControllerSpec)> {
    let laws = [
        Law::Potential(PotentialParams::rumbo()),
        Law::DeLuca(DeLucaParams::thesis()),
        Law::OpenLoop,
        Law::Kanayama(KanayamaParams::default()),
        Law::Potential(PotentialParams::thesis()),
    ];
    let mut out = Vec::new();
    for (i, law) in laws.into_iter().enumerate() {
        let preset = if i == 4 { " thesis" } else { "" };
        for &o in law.supported_outputs() {
            out.push((format!("{}{preset} {}", law.name(), o.name()), spec(law, o)));
        }
    }
    out
}

/// Whether a spec is the thesis's lagging potential (it trails a moving reference by
/// ≈ 0.49 m at 0.3 m/s by design, `laws.rs`), for which only the turn is checked.
fn lags(spec: &ControllerSpec) -> bool {
    matches!(spec.law, Law::Potential(p) if !p.damp_speed_error)
}

/// The turn rate a record commands, rad/s: the twist's, the wheel speeds' by (2.4)-(2.5),
/// and for torques (which command no rate) the robot's measured one.
fn commanded_omega(r: &Record) -> Real {
    let robot = RobotParams::amigobot();
    match r.command {
        Actuation::Twist { omega, .. } => omega,
        Actuation::WheelSpeeds { left, right } => {
            kinematics::twist_from_wheels(&robot, rumbo_robot::WheelSpeeds { left, right }).omega
        }
        _ => r.twist.omega,
    }
}

/// What one run measures around a turn that ends at `end` at the point `at`.
#[derive(Debug, Clone, Copy)]
struct TurnFigures {
    /// |heading error| at the first control step at or after the turn's end, rad.
    heading_at_end: Real,
    /// Largest distance of the robot from the turn's point up to that step, m.
    drift: Real,
    /// Largest commanded |ω| from `from` to that step, rad/s.
    max_omega: Real,
}

fn turn_figures(run: &Run, from: Real, end: Real, at: Point2) -> TurnFigures {
    let upto: Vec<&Record> = run
        .records
        .iter()
        .filter(|r| r.t <= end + 0.1 - 1e-9)
        .collect();
    let window = upto.iter().filter(|r| r.t >= from - 1e-9);
    let last = upto[upto.len() - 1];
    let drift = window
        .clone()
        .map(|r| (r.pose.x - at.x).hypot(r.pose.y - at.y))
        .fold(0.0, Real::max);
    TurnFigures {
        heading_at_end: wrap_angle(last.reference.theta - last.pose.theta).abs(),
        drift,
        max_omega: window
            .map(|r| commanded_omega(r).abs())
            .fold(0.0, Real::max),
    }
}

/// The position error at the run's end and its largest value over the last `tail` s, m.
fn tail_error(run: &Run, tail: Real) -> (Real, Real) {
    let end = run.records[run.records.len() - 1].t;
    let max = run
        .records
        .iter()
        .filter(|r| r.t >= end - tail)
        .map(|r| r.error.position)
        .fold(0.0, Real::max);
    (run.records[run.records.len() - 1].error.position, max)
}

/// Runs `curve` for every law from `start` (the robot at rest) and reports the figures.
fn run_all(curve: &TurnThenStraight, start: Pose2) -> Vec<(String, ControllerSpec, Run)> {
    all_laws()
        .into_iter()
        .map(|(name, spec)| {
            let cfg = LoopConfig::new(spec, start, curve.duration);
            let run = simulate(curve, &cfg).expect("the loop runs");
            (name, spec, run)
        })
        .collect()
}

#[test]
fn the_test_curve_is_consistent() {
    // The profile turns by exactly its angle, the derivatives match finite differences,
    // and every sample of the turns (and none of the straight part or the rest) is a turn.
    let c = TurnThenStraight::with_final_turn(1.0, 2.5, 1.0, -FRAC_PI_2, 0.5);
    let h = 1e-6;
    let mut t = 0.0;
    while t < c.duration - h {
        let (a, b) = (c.eval(t), c.eval(t + h));
        // First-order differences over h = 1 µs: the second-order terms are ≤ ½·2·h².
        for (d, rate) in [
            (b.theta - a.theta, a.omega),
            (b.omega - a.omega, a.domega),
            (b.x - a.x, a.dx),
            (b.y - a.y, a.dy),
            (b.v - a.v, a.dv),
            (b.dx - a.dx, a.ddx),
        ] {
            assert!((d - h * rate).abs() < 1e-11, "t = {t}: {a:?}");
        }
        let turning = t < c.first_end() || (t >= c.straight_end() && t < c.last_end());
        assert_eq!(is_turn(&a), turning, "t = {t}: {a:?}");
        t += 0.01;
    }
    assert!((c.eval(c.first_end()).theta - 3.5).abs() < 1e-12);
    assert!((c.eval(c.duration).theta - (3.5 - FRAC_PI_2)).abs() < 1e-12);
    let (_, ramp, cruise) = c.first.shape();
    assert!((ramp - 0.435).abs() < 1e-12 && cruise > 0.0);
}

/// Whether a spec is open loop commanding torques: it replays θ̈_r sampled at each step,
/// so each step of the trapezoid's ω̇ between two samples leaves a turn-rate error (up to
/// α/rate = 0.2 rad/s) that nothing removes; only its position hold is checked.
fn replays_torques(spec: &ControllerSpec) -> bool {
    matches!(spec.law, Law::OpenLoop) && spec.resolved_output() == Output::WheelTorques
}

#[test]
fn every_law_turns_in_place_then_drives_on() {
    // Thresholds: the brief's 0.05 rad and 0.02 m at the turn's end; after the straight
    // part, 1 cm for the feedback laws (measured at most 5.8 mm over the last 2 s), and
    // for open loop its steady lag v (dt/2 + 2/λ) = 0.3 × 0.15 = 0.045 m (the held
    // command and the wheel-speed loop), measured 0.0450-0.0452 m.
    let mut failures = Vec::new();
    for (theta0, angle) in [(1.0, 2.5), (-2.0, -FRAC_PI_2)] {
        let curve = TurnThenStraight::new(theta0, angle, 5.0);
        let start = Pose2::new(curve.start.x, curve.start.y, theta0);
        for (name, spec, run) in run_all(&curve, start) {
            let f = turn_figures(&run, 0.0, curve.first_end(), curve.start);
            let (end, tail) = tail_error(&run, 2.0);
            println!(
                "turn {angle:+.3} rad, {name}: at the turn's end heading {:.4} rad, drift {:.4} m, \
                 max |ω| {:.3} rad/s; after the straight part error {end:.4} m (last 2 s max {tail:.4} m)",
                f.heading_at_end, f.drift, f.max_omega
            );
            let tail_ok = if lags(&spec) || replays_torques(&spec) {
                true
            } else if matches!(spec.law, Law::OpenLoop) {
                (tail - 0.045).abs() < 0.005
            } else {
                tail < 0.01
            };
            let heading_ok = replays_torques(&spec) || f.heading_at_end < 0.05;
            if !heading_ok || f.drift >= 0.02 || !tail_ok {
                failures.push(format!("{angle} {name}: {f:?}, {end} m, {tail} m"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn the_commanded_turn_rate_stays_near_the_profile() {
    // |ω| commanded during the turn (the robot's own for torques, which command no rate)
    // against 1.2 ω_max = 1.044 rad/s. Measured: 0.886 rad/s for every speed output of a
    // feedback law (the lead of the feedforward), 0.870 open loop, 1.000 for torques (the
    // torque held over the period in which the ramp up ends overshoots by α·0.065 s).
    for (theta0, angle) in [(1.0, 2.5), (-2.0, -FRAC_PI_2)] {
        let curve = TurnThenStraight::new(theta0, angle, 1.0);
        let start = Pose2::new(curve.start.x, curve.start.y, theta0);
        for (name, spec, run) in run_all(&curve, start) {
            if replays_torques(&spec) {
                continue;
            }
            let f = turn_figures(&run, 0.0, curve.first_end(), curve.start);
            println!(
                "turn {angle:+.3} rad, {name}: max |ω| {:.3} rad/s",
                f.max_omega
            );
            assert!(f.max_omega < 1.2 * W_MAX, "{name}: {f:?}");
        }
    }
}

#[test]
fn a_robot_off_the_turns_start_heading_turns_onto_it() {
    // The robot starts 0.3 rad off the turn's start heading, on either side. Feedback
    // must remove it during the turn: the feedback laws meet the same bounds at the turn's
    // end (measured 0.0085 rad for speeds, 0.0010-0.0018 rad for torques, no drift), and
    // their commanded |ω| stays below 1.2 ω_max + k_θ·0.3 = 1.944 rad/s, what the
    // kinematic sub-law's heading term may add for the initial error (measured 1.333
    // rad/s: the error is mostly gone before ω_r peaks). 1 s into the cruise the position
    // error is below 2.5 cm (measured at most 1.45 cm, De Luca, over the last second).
    let curve = TurnThenStraight::new(1.0, 2.5, 3.0);
    let bound = 1.2 * W_MAX + rumbo_pilot::turn::HEADING_GAIN * 0.3;
    let mut failures = Vec::new();
    for off in [0.3, -0.3] {
        let start = Pose2::new(curve.start.x, curve.start.y, curve.theta0 + off);
        for (name, spec, run) in run_all(&curve, start) {
            if matches!(spec.law, Law::OpenLoop) {
                continue;
            }
            let f = turn_figures(&run, 0.0, curve.first_end(), curve.start);
            let (end, tail) = tail_error(&run, 1.0);
            println!(
                "off {off:+.1} rad, {name}: at the turn's end heading {:.4} rad, drift {:.4} m, \
                 max |ω| {:.3} rad/s; at the end {end:.4} m (last 1 s max {tail:.4} m)",
                f.heading_at_end, f.drift, f.max_omega
            );
            let tail_ok = lags(&spec) || tail < 0.025;
            if f.heading_at_end >= 0.05 || f.drift >= 0.02 || f.max_omega >= bound || !tail_ok {
                failures.push(format!("{off} {name}: {f:?}"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The robot's distance from `at` at the first control step at or after `t`, m.
fn distance_at(run: &Run, t: Real, at: Point2) -> Real {
    run.records
        .iter()
        .find(|r| r.t >= t - 1e-9)
        .map_or(Real::NAN, |r| (r.pose.x - at.x).hypot(r.pose.y - at.y))
}

#[test]
fn a_final_turn_ends_on_the_goal_heading() {
    // Turn +2.5 rad, straight on (1 s cruise at 0.3 m/s), brake to rest, turn −π/2 in place
    // to the final heading, rest 1 s. The robot reaches the stop with the law's own
    // braking error (up to 4 cm for De Luca, whose ξ stays ≥ min_speed while v_r → 0);
    // turning in place must not add to it (measured: at most +3.6 mm, De Luca, still
    // rolling as the turn starts) and must end on the final heading (measured 0.0135-0.0267
    // rad). The rest after the turn is no turn (ω_r = ω̇_r = 0) and keeps each law's
    // behaviour at rest: De Luca's guard then drives on at min_speed and turns about the
    // goal (measured 0.75 rad off 1 s later), the others hold.
    let curve = TurnThenStraight::with_final_turn(1.0, 2.5, 1.0, -FRAC_PI_2, 1.0);
    let end = curve.eval(curve.duration);
    let goal = Point2::new(end.x, end.y);
    let start = Pose2::new(curve.start.x, curve.start.y, curve.theta0);
    let mut failures = Vec::new();
    for (name, spec, run) in run_all(&curve, start) {
        let f = turn_figures(&run, curve.straight_end(), curve.last_end(), goal);
        let arrived = distance_at(&run, curve.straight_end(), goal);
        let last = &run.records[run.records.len() - 1];
        println!(
            "final turn, {name}: starts {arrived:.4} m from the goal, at most {:.4} m during it; \
             at its end heading {:.4} rad, max |ω| {:.3} rad/s; 1 s later heading {:.4} rad, \
             {:.4} m from the goal",
            f.drift,
            f.heading_at_end,
            f.max_omega,
            last.error.heading.abs(),
            last.error.position,
        );
        if replays_torques(&spec) {
            continue;
        }
        if f.heading_at_end >= 0.05 || f.drift >= arrived + 0.01 {
            failures.push(format!("{name}: {f:?}, arrived {arrived} m"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// A reference turning in place at (0.4, −0.3), heading 1.2 rad, and the robot on it at
/// rest facing 1.1 rad.
fn turning_now() -> (Sample, Measurement) {
    let reference = Sample {
        t: 1.0,
        x: 0.4,
        y: -0.3,
        theta: 1.2,
        omega: 0.4,
        domega: 2.0,
        ..Sample::default()
    };
    let robot = Measurement {
        t: 1.0,
        pose: Pose2::new(0.4, -0.3, 1.1),
        ..Measurement::default()
    };
    (reference, robot)
}

#[test]
fn a_turning_reference_ignores_the_lookahead_point() {
    // The potential's lookahead point may already lie on the path ahead while the
    // reference still turns: it must not pull the robot off the spot.
    let (reference, robot) = turning_now();
    let ahead = Sample {
        x: 0.9,
        v: 0.3,
        dx: 0.3,
        dv: 0.3,
        ddx: 0.3,
        ..reference
    };
    let state = ControllerState {
        initialized: true,
        t: 0.9,
        ..ControllerState::default()
    };
    for p in [PotentialParams::rumbo(), PotentialParams::thesis()] {
        for &o in Law::Potential(p).supported_outputs() {
            let s = spec(Law::Potential(p), o);
            let with = law::step(&s, &state, &robot, &reference, &ahead, 0.1).unwrap();
            let without = law::step(&s, &state, &robot, &reference, &reference, 0.1).unwrap();
            assert_eq!(with.command, without.command, "{}", o.name());
            assert_eq!(with.state, without.state, "{}", o.name());
        }
    }
}

#[test]
fn de_luca_holds_xi_at_the_guard_while_turning() {
    // Whatever ξ comes in, a turn step leaves it at guard(v_r = 0) = +min_speed, the ξ a
    // fresh state takes at a reference at rest, and drives no speed on the spot.
    let (reference, robot) = turning_now();
    let p = DeLucaParams::thesis();
    let s = spec(Law::DeLuca(p), Output::Twist);
    for xi in [-0.3, 0.0, 0.02, 0.4] {
        let state = ControllerState {
            initialized: true,
            xi,
            t: 0.9,
            ..ControllerState::default()
        };
        let out = law::step(&s, &state, &robot, &reference, &reference, 0.1).unwrap();
        assert_eq!(out.state.xi, p.min_speed);
        let Actuation::Twist { v, omega } = out.command else {
            panic!("a twist expected");
        };
        assert_eq!(v, 0.0);
        // ω_ff = 0.4 + 0.15·2 (the lead), plus 3 × 0.1 rad of heading error: 1.0 rad/s,
        // cut to the AmigoBot's turn-rate limit 0.87 (rumbo_robot::limits).
        assert!((omega - 0.87).abs() < 1e-12, "{omega}");
        assert_eq!((out.state.v, out.state.omega), (v, omega));
    }
}
