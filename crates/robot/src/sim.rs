//! A simulated robot: the dynamic model (2.13)/(2.15) or the kinematic model (2.17),
//! advanced command by command with Dormand–Prince 5(4), like the thesis's `ode45`
//! simulations (chapters 3-4).
//!
//! State vector (8 components): [x, y, ψ, v, Ω, z_L, z_R, s] — axle-centre position in the
//! floor frame (m), heading (rad, not wrapped), forward speed (m/s), turn rate (rad/s),
//! the wheel-speed loop's integrator states (rad) and the signed distance travelled by the
//! axle centre s = ∫v dt (m), from which the wheel (encoder) angles follow exactly:
//! φ_L = (s − b(ψ − ψ₀))/r, φ_R = (s + b(ψ − ψ₀))/r. Each [`RobotSim::advance`] integrates
//! over exactly [t, t + hold] with the actuation held constant, so inputs switch exactly
//! at command boundaries. Deterministic: the same sequence of calls gives bit-identical
//! states (no randomness, no threads, no hashing).

#[cfg(doc)]
use crate::actuation::WheelSpeedLoop;
use crate::actuation::{Actuation, InputMode};
#[cfg(doc)]
use crate::dynamics;
use crate::dynamics::{Slope, WheelTorques};
use crate::integrate::{Dopri5, IntegrateError, Stats, Tolerances};
use crate::kinematics::{self, Twist, WheelAngles, WheelSpeeds};
use crate::params::{ParamError, RobotParams};
use rumbo_math::{Pose2, Real, Vec2, wrap_angle};
use thiserror::Error;

/// Number of states of the simulation.
pub const STATES: usize = 8;

/// Which equations of motion the robot follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Model {
    /// The dynamic model (2.13) (on a level floor (2.15)): torques drive v, Ω.
    Dynamic,
    /// The kinematic model (2.17): the commanded wheel speeds are the wheel speeds.
    Kinematic,
}

/// How to build a [`RobotSim`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// The robot's physical parameters.
    pub params: RobotParams,
    /// Kinematic or dynamic model.
    pub model: Model,
    /// What the robot takes: wheel speeds or torques.
    pub input_mode: InputMode,
    /// The floor's tilt.
    pub slope: Slope,
    /// Error tolerances of the integrator.
    pub tolerances: Tolerances,
    /// Where the robot starts (m, rad, floor frame).
    pub initial_pose: Pose2,
}

impl Default for SimConfig {
    /// An AmigoBot: dynamic model, wheel-speed input, level floor, default tolerances, at
    /// the origin facing +x.
    fn default() -> Self {
        Self {
            params: RobotParams::amigobot(),
            model: Model::Dynamic,
            input_mode: InputMode::WheelSpeed,
            slope: Slope::LEVEL,
            tolerances: Tolerances::default(),
            initial_pose: Pose2::default(),
        }
    }
}

/// Ground truth of a simulated robot at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Robot clock, s since the start (or the last reset).
    pub t: Real,
    /// Axle-centre pose in the floor frame; heading wrapped to (−π, π].
    pub pose: Pose2,
    /// Forward speed of the axle centre, m/s.
    pub v: Real,
    /// Turn rate, rad/s.
    pub omega: Real,
    /// Wheel speeds, rad/s (inverse kinematics of v, Ω).
    pub wheel_speeds: WheelSpeeds,
    /// Torques the motors apply at this instant, N·m (zero in the kinematic model, which
    /// has none).
    pub torques: WheelTorques,
    /// Wheel angles turned since the start (or the last reset), rad: what ideal encoders
    /// read.
    pub wheel_angles: WheelAngles,
}

/// Why a simulation call was refused or failed. The state is unchanged on error.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// The robot parameters are invalid.
    #[error(transparent)]
    Params(#[from] ParamError),
    #[error("slope `{field}` = {value} is invalid (angle in [0, pi/2), finite heading)")]
    /// The slope is out of range.
    Slope {
        /// `angle` or `downhill_heading`.
        field: &'static str,
        /// Its value (rad).
        value: Real,
    },
    #[error("initial pose `{field}` = {value} is not finite")]
    /// The initial pose is not finite.
    Pose {
        /// `x`, `y` or `theta`.
        field: &'static str,
        /// Its value (m or rad).
        value: Real,
    },
    #[error("tolerance `{field}` = {value} must be finite and positive")]
    /// An integrator tolerance is not finite and positive.
    Tolerance {
        /// `rtol` or `atol`.
        field: &'static str,
        /// Its value.
        value: Real,
    },
    /// The kinematic model has no torques to take.
    #[error("the kinematic model takes wheel speeds, not torques: input mode must be WHEEL_SPEED")]
    KinematicTorque,
    #[error("actuation `{field}` = {value} is not finite")]
    /// A command value is not finite.
    Actuation {
        /// The command's field, e.g. `left`.
        field: &'static str,
        /// Its value (SI).
        value: Real,
    },
    #[error("a robot in {mode:?} input mode does not take `{kind}` commands")]
    /// The command's kind does not suit the robot's input mode.
    NotAccepted {
        /// The command's kind, e.g. `wheel_torques`.
        kind: &'static str,
        /// The robot's input mode.
        mode: InputMode,
    },
    #[error("hold = {value} s must be finite and non-negative")]
    /// The hold time is negative or not finite.
    Hold {
        /// The hold (s).
        value: Real,
    },
    #[error("observation period = {value} s must be finite and positive")]
    /// The observation period is not positive or not finite.
    Period {
        /// The period (s).
        value: Real,
    },
    /// The integrator failed.
    #[error("integration failed: {0}")]
    Integrate(#[from] IntegrateError),
}

/// A simulated differential-drive robot.
#[derive(Debug, Clone)]
pub struct RobotSim {
    params: RobotParams,
    model: Model,
    input_mode: InputMode,
    slope: Slope,
    g_plane: Vec2,
    coeffs: Coeffs,
    solver: Dopri5<STATES>,
    t: Real,
    y: [Real; STATES],
    heading0: Real,
    actuation: Actuation,
    peak_torque: Real,
}

/// The coefficients of (2.13), (2.4)-(2.5) and of the wheel-speed loop, precomputed so
/// that the right-hand side does no division (it runs ~10⁸ times a second of CPU). The
/// readable forms are [`dynamics`], [`kinematics`] and
/// [`WheelSpeedLoop`](crate::actuation::WheelSpeedLoop); a test checks that both agree.
#[derive(Debug, Clone, Copy)]
struct Coeffs {
    /// a, m.
    a: Real,
    /// b, m.
    b: Real,
    /// r, m.
    r: Real,
    /// 1/r.
    inv_r: Real,
    /// 1/(m r): v̇ per N·m of τ_L + τ_R.
    inv_mr: Real,
    /// b/(r I_T): Ω̇ per N·m of τ_R − τ_L.
    k_om: Real,
    /// m a / I_T.
    ma_it: Real,
    /// m r: τ_L + τ_R per m/s² of v̇.
    mr: Real,
    /// r I_T / b: τ_R − τ_L per rad/s² of Ω̇.
    rit_b: Real,
    /// r/(2b).
    r_2b: Real,
    /// Torque limit, N·m.
    tau_max: Real,
    /// Loop bandwidth λ, 2λ, λ², 1/λ.
    lam2: Real,
    lam_sq: Real,
    inv_lam: Real,
}

impl Coeffs {
    fn new(p: &RobotParams) -> Self {
        let i_t = p.inertia_about_axle();
        let lam = p.wheel_loop_bandwidth;
        Self {
            a: p.com_offset,
            b: p.half_track,
            r: p.wheel_radius,
            inv_r: 1.0 / p.wheel_radius,
            inv_mr: 1.0 / (p.mass * p.wheel_radius),
            k_om: p.half_track / (p.wheel_radius * i_t),
            ma_it: p.mass * p.com_offset / i_t,
            mr: p.mass * p.wheel_radius,
            rit_b: p.wheel_radius * i_t / p.half_track,
            r_2b: p.wheel_radius / (2.0 * p.half_track),
            tau_max: p.max_wheel_torque,
            lam2: 2.0 * lam,
            lam_sq: lam * lam,
            inv_lam: 1.0 / lam,
        }
    }

    /// The wheel-speed loop of [`WheelSpeedLoop::control`]: torques and integrator rates.
    #[inline]
    fn speed_loop(&self, y: &[Real; STATES], target: WheelSpeeds) -> (WheelTorques, [Real; 2]) {
        let (v, om) = (y[3], y[4]);
        let bo = self.b * om;
        let wl = (v - bo) * self.inv_r;
        let wr = (v + bo) * self.inv_r;
        let el = target.left - wl;
        let er = target.right - wr;
        let al = self.lam_sq * y[5] - self.lam2 * wl;
        let ar = self.lam_sq * y[6] - self.lam2 * wr;
        // Wanted twist rate, level-floor drift, torques (2.21).
        let dv = 0.5 * self.r * (al + ar);
        let dom = self.r_2b * (ar - al);
        let ddv = -self.a * om * om;
        let ddom = self.ma_it * v * om;
        let sum = self.mr * (dv - ddv);
        let diff = self.rit_b * (dom - ddom);
        let tl = (0.5 * (sum - diff)).clamp(-self.tau_max, self.tau_max);
        let tr = (0.5 * (sum + diff)).clamp(-self.tau_max, self.tau_max);
        // What the saturated torques give on a level floor, as wheel accelerations.
        let dv_s = ddv + (tl + tr) * self.inv_mr;
        let dom_s = ddom + self.k_om * (tr - tl);
        let bd = self.b * dom_s;
        let al_s = (dv_s - bd) * self.inv_r;
        let ar_s = (dv_s + bd) * self.inv_r;
        (
            WheelTorques::new(tl, tr),
            [
                el + (al_s - al) * self.inv_lam,
                er + (ar_s - ar) * self.inv_lam,
            ],
        )
    }
}

/// The right-hand side of the simulation for one held actuation.
#[derive(Clone, Copy)]
struct Rhs<'a> {
    k: &'a Coeffs,
    model: Model,
    g_plane: Vec2,
    /// Set point for speed commands; `None` for torque commands.
    target: Option<WheelSpeeds>,
    /// Saturated torques of a torque command.
    torques: WheelTorques,
}

impl Rhs<'_> {
    /// Torques at state `y` and the derivatives of the loop integrators.
    #[inline]
    fn torques(&self, y: &[Real; STATES]) -> (WheelTorques, [Real; 2]) {
        match (self.model, self.target) {
            (Model::Kinematic, _) => (WheelTorques::default(), [0.0; 2]),
            (Model::Dynamic, None) => (self.torques, [0.0; 2]),
            (Model::Dynamic, Some(target)) => self.k.speed_loop(y, target),
        }
    }

    /// (2.13) rows 1-5 plus the loop integrators; (2.17) in the kinematic model.
    #[inline]
    fn eval(&self, y: &[Real; STATES], dy: &mut [Real; STATES]) {
        let (s, c) = y[2].sin_cos();
        dy[0] = y[3] * c;
        dy[1] = y[3] * s;
        dy[2] = y[4];
        dy[7] = y[3];
        match self.model {
            Model::Kinematic => {
                dy[3] = 0.0;
                dy[4] = 0.0;
                dy[5] = 0.0;
                dy[6] = 0.0;
            }
            Model::Dynamic => {
                let (tau, dz) = self.torques(y);
                let k = self.k;
                // Body components of in-plane gravity (see `dynamics`).
                let gx = self.g_plane.x * c + self.g_plane.y * s;
                let gy = -self.g_plane.x * s + self.g_plane.y * c;
                let (v, om) = (y[3], y[4]);
                dy[3] = gx - k.a * om * om + (tau.left + tau.right) * k.inv_mr;
                dy[4] = k.ma_it * (v * om - gy) + k.k_om * (tau.right - tau.left);
                dy[5] = dz[0];
                dy[6] = dz[1];
            }
        }
    }
}

fn check_positive(field: &'static str, value: Real) -> Result<(), SimError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SimError::Tolerance { field, value })
    }
}

impl RobotSim {
    /// A robot at rest at `config.initial_pose`, clock at 0. Validates every field.
    pub fn new(config: SimConfig) -> Result<Self, SimError> {
        config.params.validate()?;
        config
            .slope
            .validate()
            .map_err(|(field, value)| SimError::Slope { field, value })?;
        for (field, value) in [
            ("x", config.initial_pose.x),
            ("y", config.initial_pose.y),
            ("theta", config.initial_pose.theta),
        ] {
            if !value.is_finite() {
                return Err(SimError::Pose { field, value });
            }
        }
        check_positive("rtol", config.tolerances.rtol)?;
        check_positive("atol", config.tolerances.atol)?;
        if config.model == Model::Kinematic && config.input_mode == InputMode::Torque {
            return Err(SimError::KinematicTorque);
        }
        let mut sim = Self {
            params: config.params,
            model: config.model,
            input_mode: config.input_mode,
            slope: config.slope,
            g_plane: config.slope.gravity_in_plane(),
            coeffs: Coeffs::new(&config.params),
            solver: Dopri5::new(config.tolerances),
            t: 0.0,
            y: [0.0; STATES],
            heading0: 0.0,
            actuation: Actuation::STOP,
            peak_torque: 0.0,
        };
        sim.reset(config.initial_pose);
        Ok(sim)
    }

    /// Puts the robot at rest at `pose` (heading not wrapped), clears the speed loop,
    /// the integrator's step-size memory and the clock.
    pub fn reset(&mut self, pose: Pose2) {
        self.t = 0.0;
        self.y = [pose.x, pose.y, pose.theta, 0.0, 0.0, 0.0, 0.0, 0.0];
        self.heading0 = pose.theta;
        self.actuation = match self.input_mode {
            InputMode::Torque if self.model == Model::Dynamic => Actuation::WheelTorques {
                left: 0.0,
                right: 0.0,
            },
            _ => Actuation::STOP,
        };
        self.peak_torque = 0.0;
        self.solver.reset();
    }

    /// Sets the robot's forward speed and turn rate (for spawning a moving robot and for
    /// tests); in the kinematic model the next command overrides it.
    pub fn set_twist(&mut self, twist: Twist) -> Result<(), SimError> {
        for (field, value) in [("v", twist.v), ("omega", twist.omega)] {
            if !value.is_finite() {
                return Err(SimError::Actuation { field, value });
            }
        }
        self.y[3] = twist.v;
        self.y[4] = twist.omega;
        Ok(())
    }

    fn rhs(&self, act: &Actuation) -> Rhs<'_> {
        let (target, torques) = match *act {
            Actuation::WheelTorques { left, right } => (
                None,
                WheelTorques::new(left, right).saturated(self.params.max_wheel_torque),
            ),
            _ => (
                act.wheel_speed_target(&self.params),
                WheelTorques::default(),
            ),
        };
        Rhs {
            k: &self.coeffs,
            model: self.model,
            g_plane: self.g_plane,
            target,
            torques,
        }
    }

    fn state_of(&self, t: Real, y: &[Real; STATES], rhs: &Rhs<'_>) -> RobotState {
        let twist = Twist::new(y[3], y[4]);
        RobotState {
            t,
            pose: Pose2::new(y[0], y[1], wrap_angle(y[2])),
            v: y[3],
            omega: y[4],
            wheel_speeds: kinematics::wheels_from_twist(&self.params, twist),
            torques: rhs.torques(y).0,
            wheel_angles: self.wheel_angles_of(y),
        }
    }

    fn wheel_angles_of(&self, y: &[Real; STATES]) -> WheelAngles {
        let turn = self.params.half_track * (y[2] - self.heading0);
        WheelAngles {
            left: (y[7] - turn) / self.params.wheel_radius,
            right: (y[7] + turn) / self.params.wheel_radius,
        }
    }

    /// Wheel angles turned since the start or the last reset, rad.
    pub fn wheel_angles(&self) -> WheelAngles {
        self.wheel_angles_of(&self.y)
    }

    /// Applies `act` for `hold` seconds: integrates over exactly [t, t + hold] and returns
    /// the state at its end. See [`RobotSim::advance_observed`].
    pub fn advance(&mut self, act: Actuation, hold: Real) -> Result<RobotState, SimError> {
        self.advance_with(act, hold, None, &mut |_| {})
    }

    /// Like [`RobotSim::advance`], and also pushes onto `out` the states at every multiple
    /// k·`period` of the robot clock in (t, t + hold], from the integrator's dense output
    /// (4th order; the observations do not change the steps taken, so the trajectory is
    /// the same with or without them). For a 120 Hz motion-capture stream use
    /// `period = 1/120`.
    pub fn advance_observed(
        &mut self,
        act: Actuation,
        hold: Real,
        period: Real,
        out: &mut Vec<RobotState>,
    ) -> Result<RobotState, SimError> {
        if !(period.is_finite() && period > 0.0) {
            return Err(SimError::Period { value: period });
        }
        self.advance_with(act, hold, Some(period), &mut |s| out.push(s))
    }

    fn advance_with(
        &mut self,
        act: Actuation,
        hold: Real,
        period: Option<Real>,
        emit: &mut dyn FnMut(RobotState),
    ) -> Result<RobotState, SimError> {
        act.validate()
            .map_err(|(field, value)| SimError::Actuation { field, value })?;
        if !self.input_mode.accepts(&act)
            || (self.model == Model::Kinematic && matches!(act, Actuation::WheelTorques { .. }))
        {
            return Err(SimError::NotAccepted {
                kind: act.kind(),
                mode: self.input_mode,
            });
        }
        if !(hold.is_finite() && hold >= 0.0) {
            return Err(SimError::Hold { value: hold });
        }
        let t0 = self.t;
        let t_end = t0 + hold;
        let mut y = self.y;
        if self.model == Model::Kinematic {
            // (2.17): the wheels turn at the commanded (limited) speeds at once.
            let w = act
                .wheel_speed_target(&self.params)
                .expect("kinematic model takes only speed commands");
            let tw = kinematics::twist_from_wheels(&self.params, w);
            y[3] = tw.v;
            y[4] = tw.omega;
        }
        let mut solver = self.solver.clone();
        let rhs = self.rhs(&act);
        let mut peak = rhs.torques(&y).0.max_abs();
        // Grid times k·p within a nanosecond-scale tolerance of a boundary belong to the
        // hold that ends there (the clock accumulates holds and may sit an ulp off the
        // grid); each grid time goes to exactly one hold since holds chain exactly.
        let slack = period.map_or(0.0, |p| 1e-9 * p);
        let mut next_k = period.map(|p| ((t0 / p).floor() - 1.0).max(0.0));
        solver.integrate(
            |_, y, dy| rhs.eval(y, dy),
            t0,
            &mut y,
            t_end,
            |step| {
                if self.model == Model::Dynamic && rhs.target.is_some() {
                    peak = peak.max(rhs.torques(&step.y1).0.max_abs());
                }
                if let (Some(p), Some(k)) = (period, next_k.as_mut()) {
                    loop {
                        let tk = *k * p;
                        let limit = if step.t1 < t_end {
                            step.t1
                        } else {
                            t_end + slack
                        };
                        if tk > limit {
                            break;
                        }
                        if tk > t0 + slack {
                            let yk = step.eval(tk);
                            emit(self.state_of(tk, &yk, &rhs));
                        }
                        *k += 1.0;
                    }
                }
            },
        )?;
        let end = self.state_of(t_end, &y, &rhs);
        self.solver = solver;
        self.y = y;
        self.t = t_end;
        self.actuation = act;
        self.peak_torque = peak;
        Ok(end)
    }

    /// The ground-truth state now.
    pub fn state(&self) -> RobotState {
        let rhs = self.rhs(&self.actuation);
        self.state_of(self.t, &self.y, &rhs)
    }

    /// Robot clock, s.
    pub fn time(&self) -> Real {
        self.t
    }

    /// Axle-centre pose, heading wrapped to (−π, π].
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.y[0], self.y[1], wrap_angle(self.y[2]))
    }

    /// Heading without wrapping (continuous since the start), rad.
    pub fn heading_unwrapped(&self) -> Real {
        self.y[2]
    }

    /// Forward speed v and turn rate Ω.
    pub fn twist(&self) -> Twist {
        Twist::new(self.y[3], self.y[4])
    }

    /// Wheel speeds, rad/s.
    pub fn wheel_speeds(&self) -> WheelSpeeds {
        kinematics::wheels_from_twist(&self.params, self.twist())
    }

    /// Torques the motors apply now, N·m.
    pub fn torques(&self) -> WheelTorques {
        self.state().torques
    }

    /// The largest wheel torque magnitude seen at the start and at the integrator's step
    /// points during the last hold, N·m.
    pub fn peak_torque_last_hold(&self) -> Real {
        self.peak_torque
    }

    /// The last actuation applied.
    pub fn actuation(&self) -> Actuation {
        self.actuation
    }

    /// The robot's physical parameters.
    pub fn params(&self) -> &RobotParams {
        &self.params
    }

    /// Kinematic or dynamic model.
    pub fn model(&self) -> Model {
        self.model
    }

    /// What the robot takes: wheel speeds or torques.
    pub fn input_mode(&self) -> InputMode {
        self.input_mode
    }

    /// The floor's tilt.
    pub fn slope(&self) -> Slope {
        self.slope
    }

    /// Tilts the floor from now on.
    pub fn set_slope(&mut self, slope: Slope) -> Result<(), SimError> {
        slope
            .validate()
            .map_err(|(field, value)| SimError::Slope { field, value })?;
        self.slope = slope;
        self.g_plane = slope.gravity_in_plane();
        Ok(())
    }

    /// Integrator counters since the start or the last reset.
    pub fn integrator_stats(&self) -> Stats {
        self.solver.stats()
    }

    /// The raw state vector [x, y, ψ, v, Ω, z_L, z_R, s].
    pub fn raw_state(&self) -> [Real; STATES] {
        self.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::GRAVITY;
    use approx::assert_relative_eq;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI, TAU};

    fn torque_robot(a: Real) -> RobotSim {
        RobotSim::new(SimConfig {
            params: RobotParams {
                com_offset: a,
                ..RobotParams::amigobot()
            },
            input_mode: InputMode::Torque,
            tolerances: Tolerances::new(1e-11, 1e-13),
            ..SimConfig::default()
        })
        .unwrap()
    }

    fn torques(left: Real, right: Real) -> Actuation {
        Actuation::WheelTorques { left, right }
    }

    proptest! {
        #[test]
        fn fast_right_hand_side_agrees_with_the_readable_model(
            a in -0.08..0.08f64, v in -0.6..0.6f64, om in -3.0..3.0f64, psi in -4.0..4.0f64,
            zl in -0.05..0.05f64, zr in -0.05..0.05f64, wl in -10.0..10.0f64, wr in -10.0..10.0f64,
            alpha in 0.0..0.2f64,
        ) {
            use crate::actuation::WheelSpeedLoop;
            use crate::dynamics;
            let p = RobotParams { com_offset: a, ..RobotParams::amigobot() };
            let k = Coeffs::new(&p);
            let slope = Slope::new(alpha, 0.4);
            let target = WheelSpeeds::new(wl, wr);
            let rhs = Rhs { k: &k, model: Model::Dynamic, g_plane: slope.gravity_in_plane(),
                target: Some(target), torques: WheelTorques::default() };
            let y = [0.1, 0.2, psi, v, om, zl, zr, 0.3];
            let mut dy = [0.0; STATES];
            rhs.eval(&y, &mut dy);
            let out = WheelSpeedLoop::from_params(&p).control(&p, Twist::new(v, om), [zl, zr], target);
            let g = dynamics::gravity_body(slope.gravity_in_plane(), psi);
            let rate = dynamics::twist_rate(&p, Twist::new(v, om), g, out.torques);
            let tol = 1e-9;
            prop_assert!((dy[3] - rate.dv).abs() < tol);
            prop_assert!((dy[4] - rate.domega).abs() < tol);
            prop_assert!((dy[5] - out.integral_rate[0]).abs() < tol);
            prop_assert!((dy[6] - out.integral_rate[1]).abs() < tol);
            prop_assert!((dy[0] - v * psi.cos()).abs() < 1e-15);
        }
    }

    #[test]
    fn equal_torques_accelerate_straight() {
        let mut sim = torque_robot(0.0);
        let (m, r, tau) = (3.6, 0.05, 0.2);
        for k in 1..=20 {
            let s = sim.advance(torques(tau, tau), 0.05).unwrap();
            let t = 0.05 * k as Real;
            let acc = 2.0 * tau / (m * r);
            assert_relative_eq!(s.v, acc * t, epsilon = 1e-10);
            assert_relative_eq!(s.pose.x, 0.5 * acc * t * t, epsilon = 1e-10);
            assert_relative_eq!(s.omega, 0.0, epsilon = 1e-14);
            assert_relative_eq!(s.pose.y, 0.0, epsilon = 1e-14);
            assert_relative_eq!(s.torques.left, tau, epsilon = 1e-15);
        }
        assert_relative_eq!(sim.time(), 1.0, epsilon = 1e-14);
    }

    #[test]
    fn opposite_torques_turn_in_place() {
        let a = 0.0;
        let mut sim = torque_robot(a);
        let tau = 0.05;
        let i_t = sim.params().inertia_about_axle();
        let s = sim.advance(torques(-tau, tau), 0.8).unwrap();
        assert_relative_eq!(s.v, 0.0, epsilon = 1e-14);
        assert_relative_eq!(
            s.omega,
            2.0 * (0.09 / 0.05) * tau * 0.8 / i_t,
            epsilon = 1e-10
        );
        assert_relative_eq!(s.pose.x, 0.0, epsilon = 1e-14);
        assert_relative_eq!(s.pose.y, 0.0, epsilon = 1e-14);
        let psi = 0.5 * 2.0 * (0.09 / 0.05) * tau / i_t * 0.8 * 0.8;
        assert_relative_eq!(sim.heading_unwrapped(), psi, epsilon = 1e-10);
    }

    #[test]
    fn spinning_robot_with_offset_moves_as_2_15_says() {
        for a in [0.04, -0.04] {
            let mut sim = torque_robot(a);
            let om = 3.0;
            sim.set_twist(Twist::new(0.0, om)).unwrap();
            let dt = 1e-4;
            let s = sim.advance(torques(0.0, 0.0), dt).unwrap();
            // v̇ = −a Ω² (row 1 of (2.15), without the thesis's 1/m).
            assert_relative_eq!(s.v / dt, -a * om * om, max_relative = 1e-3);
            // Ω̇ = m a v Ω / I_T: second order in t from rest in v.
            let i_t = sim.params().inertia_about_axle();
            let expected_dom = 3.6 * a * (-a * om * om) * om / i_t * dt * dt / 2.0;
            assert_relative_eq!(s.omega - om, expected_dom, max_relative = 1e-2);
            // a > 0 (G behind the axle): a spinning robot drifts backwards.
            assert!(s.v * a < 0.0);
        }
    }

    #[test]
    fn equal_torques_with_offset_still_go_straight() {
        // With Ω = 0 the coupling terms vanish: the offset does not matter.
        let mut sim = torque_robot(0.05);
        let s = sim.advance(torques(0.1, 0.1), 1.0).unwrap();
        assert_relative_eq!(s.v, 0.2 / (3.6 * 0.05), epsilon = 1e-10);
        assert_relative_eq!(s.omega, 0.0, epsilon = 1e-14);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn free_motion_conserves_kinetic_energy(
            a in -0.08..0.08f64, v in -0.5..0.5f64, om in -4.0..4.0f64,
        ) {
            // With no torque on a level floor d/dt(½ m v² + ½ I_T Ω²) = 0 by (2.15).
            let mut sim = torque_robot(a);
            sim.set_twist(Twist::new(v, om)).unwrap();
            let i_t = sim.params().inertia_about_axle();
            let e0 = 0.5 * 3.6 * v * v + 0.5 * i_t * om * om;
            for _ in 0..10 {
                let s = sim.advance(torques(0.0, 0.0), 0.5).unwrap();
                let e = 0.5 * 3.6 * s.v * s.v + 0.5 * i_t * s.omega * s.omega;
                prop_assert!((e - e0).abs() <= 1e-8 * e0.max(1e-6), "{e} vs {e0}");
            }
        }
    }

    fn slope_robot(a: Real, heading: Real, slope: Slope, mode: InputMode) -> RobotSim {
        RobotSim::new(SimConfig {
            params: RobotParams {
                com_offset: a,
                ..RobotParams::amigobot()
            },
            input_mode: mode,
            slope,
            tolerances: Tolerances::new(1e-11, 1e-13),
            initial_pose: Pose2::new(0.0, 0.0, heading),
            ..SimConfig::default()
        })
        .unwrap()
    }

    #[test]
    fn robot_without_torque_rolls_down_a_slope() {
        let alpha: Real = 0.1;
        let delta: Real = 0.6;
        let gs = GRAVITY * alpha.sin();
        for (heading, sign) in [(delta, 1.0), (delta + PI, -1.0)] {
            let mut sim = slope_robot(0.0, heading, Slope::new(alpha, delta), InputMode::Torque);
            let s = sim.advance(torques(0.0, 0.0), 1.0).unwrap();
            // Facing downhill it rolls forward, facing uphill backward: downhill both times.
            assert_relative_eq!(s.v, sign * gs, epsilon = 1e-9);
            assert_relative_eq!(s.pose.x, 0.5 * gs * delta.cos(), epsilon = 1e-9);
            assert_relative_eq!(s.pose.y, 0.5 * gs * delta.sin(), epsilon = 1e-9);
        }
        // Initial acceleration at an oblique heading: g sin α cos(ψ − δ).
        let mut sim = slope_robot(
            0.0,
            delta + 1.0,
            Slope::new(alpha, delta),
            InputMode::Torque,
        );
        let dt = 1e-3;
        let s = sim.advance(torques(0.0, 0.0), dt).unwrap();
        assert_relative_eq!(s.v / dt, gs * 1.0f64.cos(), max_relative = 1e-3);
    }

    #[test]
    fn offset_robot_across_a_slope_turns_its_nose_uphill() {
        let (alpha, delta, a): (Real, Real, Real) = (0.1, 0.0, 0.05);
        let mut sim = slope_robot(a, FRAC_PI_2, Slope::new(alpha, delta), InputMode::Torque);
        let dt = 1e-3;
        let s = sim.advance(torques(0.0, 0.0), dt).unwrap();
        let i_t = sim.params().inertia_about_axle();
        let expected = 3.6 * a * GRAVITY * alpha.sin() / i_t;
        assert_relative_eq!(s.omega / dt, expected, max_relative = 1e-3);
        // Heading moves from +90° toward 180° (uphill is −x here).
        assert!(s.omega > 0.0);
    }

    #[test]
    fn wheel_speed_loop_holds_the_robot_on_a_slope() {
        let mut sim = slope_robot(0.0, 0.0, Slope::new(0.1, 0.0), InputMode::WheelSpeed);
        let mut max_x: Real = 0.0;
        for _ in 0..30 {
            let s = sim.advance(Actuation::STOP, 0.1).unwrap();
            max_x = max_x.max(s.pose.x.abs());
        }
        let s = sim.state();
        assert_relative_eq!(s.v, 0.0, epsilon = 1e-6);
        // Holding needs torque against gravity: τ_L + τ_R = m g sin α r.
        assert_relative_eq!(
            s.torques.left + s.torques.right,
            -3.6 * GRAVITY * 0.1f64.sin() * 0.05,
            max_relative = 1e-4
        );
        assert!(max_x < 0.01, "slid {max_x} m");
    }

    #[test]
    fn wheel_speed_loop_reaches_the_commanded_speeds() {
        let mut sim = RobotSim::new(SimConfig::default()).unwrap();
        let target = WheelSpeeds::new(2.0, 4.0);
        let cmd = Actuation::WheelSpeeds {
            left: target.left,
            right: target.right,
        };
        for _ in 0..10 {
            sim.advance(cmd, 0.1).unwrap();
        }
        let w = sim.wheel_speeds();
        assert_relative_eq!(w.left, 2.0, epsilon = 1e-5);
        assert_relative_eq!(w.right, 4.0, epsilon = 1e-5);
        // Critically damped: no overshoot on the way.
        let mut sim = RobotSim::new(SimConfig::default()).unwrap();
        let mut obs = Vec::new();
        sim.advance_observed(cmd, 1.0, 0.005, &mut obs).unwrap();
        assert_eq!(obs.len(), 200);
        assert!(obs.iter().all(|s| s.wheel_speeds.right <= 4.0 + 1e-9));
        // A twist command maps through inverse kinematics.
        let tw = Actuation::Twist { v: 0.2, omega: 0.5 };
        for _ in 0..10 {
            sim.advance(tw, 0.1).unwrap();
        }
        assert_relative_eq!(sim.twist().v, 0.2, epsilon = 1e-6);
        assert_relative_eq!(sim.twist().omega, 0.5, epsilon = 1e-6);
    }

    #[test]
    fn wheel_speed_loop_saturates_torque_then_settles() {
        // With λ = 20 rad/s a full-speed step needs 0.33 N·m at most: a weaker motor
        // (0.2 N·m) saturates.
        let weak = SimConfig {
            params: RobotParams {
                max_wheel_torque: 0.2,
                ..RobotParams::amigobot()
            },
            ..SimConfig::default()
        };
        let mut sim = RobotSim::new(weak).unwrap();
        let tmax = sim.params().max_wheel_torque;
        let cmd = Actuation::WheelSpeeds {
            left: 10.0,
            right: 10.0,
        };
        let mut obs = Vec::new();
        sim.advance_observed(cmd, 0.1, 0.001, &mut obs).unwrap();
        assert_relative_eq!(sim.peak_torque_last_hold(), tmax, epsilon = 1e-12);
        let saturated: Vec<&RobotState> = obs
            .iter()
            .filter(|s| (s.torques.left - tmax).abs() < 1e-12)
            .collect();
        assert!(
            saturated.len() >= 10,
            "saturated for {} ms",
            saturated.len()
        );
        // While saturated the robot accelerates at 2 τ_max/(m r), no faster.
        let full = 2.0 * tmax / (3.6 * 0.05);
        for w in saturated.windows(2) {
            let dv = (w[1].v - w[0].v) / (w[1].t - w[0].t);
            assert!(dv <= full * (1.0 + 1e-4), "dv/dt = {dv} above {full}");
        }
        for _ in 0..10 {
            sim.advance(cmd, 0.1).unwrap();
        }
        assert_relative_eq!(sim.wheel_speeds().left, 10.0, epsilon = 1e-5);
        assert!(sim.torques().max_abs() < 1e-5);
        // Overshoot stays small thanks to anti-windup.
        let mut sim = RobotSim::new(weak).unwrap();
        let mut obs = Vec::new();
        sim.advance_observed(cmd, 1.0, 0.002, &mut obs).unwrap();
        let peak = obs.iter().map(|s| s.wheel_speeds.left).fold(0.0, Real::max);
        assert!(peak < 10.0 * 1.02, "overshoot to {peak}");
        assert!(obs.iter().all(|s| s.torques.max_abs() <= tmax + 1e-12));
    }

    #[test]
    fn torque_commands_saturate_at_the_limit() {
        let mut sim = torque_robot(0.0);
        let s = sim.advance(torques(-5.0, 5.0), 0.1).unwrap();
        assert_relative_eq!(s.torques.right, 0.8, epsilon = 1e-15);
        assert_relative_eq!(s.torques.left, -0.8, epsilon = 1e-15);
        let i_t = sim.params().inertia_about_axle();
        assert_relative_eq!(s.omega, 2.0 * 1.8 * 0.8 * 0.1 / i_t, epsilon = 1e-9);
    }

    #[test]
    fn kinematic_model_traces_an_exact_circle() {
        let mut sim = RobotSim::new(SimConfig {
            model: Model::Kinematic,
            tolerances: Tolerances::new(1e-11, 1e-13),
            initial_pose: Pose2::new(1.0, 0.0, FRAC_PI_2),
            ..SimConfig::default()
        })
        .unwrap();
        let (v, om) = (0.3, 0.6);
        let radius = v / om;
        // Centre to the left of the heading.
        let centre = (1.0 - radius, 0.0);
        let period = TAU / om;
        let holds = 105;
        let hold = period / holds as Real;
        let mut obs = Vec::new();
        for _ in 0..holds {
            let s = sim
                .advance_observed(
                    Actuation::Twist { v, omega: om },
                    hold,
                    1.0 / 120.0,
                    &mut obs,
                )
                .unwrap();
            let d = ((s.pose.x - centre.0).powi(2) + (s.pose.y - centre.1).powi(2)).sqrt();
            assert_relative_eq!(d, radius, epsilon = 1e-9);
            assert_relative_eq!(s.v, v, epsilon = 1e-15);
        }
        for s in &obs {
            let d = ((s.pose.x - centre.0).powi(2) + (s.pose.y - centre.1).powi(2)).sqrt();
            assert_relative_eq!(d, radius, epsilon = 1e-8);
        }
        assert_eq!(obs.len(), (period * 120.0).floor() as usize);
        let end = sim.pose();
        assert_relative_eq!(end.x, 1.0, epsilon = 1e-9);
        assert_relative_eq!(end.y, 0.0, epsilon = 1e-9);
        assert_relative_eq!(sim.time(), period, epsilon = 1e-12);
        // Encoders: each wheel turned its speed times the elapsed time.
        let wa = sim.wheel_angles();
        assert_relative_eq!(wa.left, (v - 0.09 * om) / 0.05 * period, epsilon = 1e-8);
        assert_relative_eq!(wa.right, (v + 0.09 * om) / 0.05 * period, epsilon = 1e-8);
        // Torques are not modelled, and wheel speeds follow the twist at once.
        assert_relative_eq!(sim.torques().max_abs(), 0.0);
        assert_relative_eq!(
            sim.wheel_speeds().right,
            (v + 0.09 * om) / 0.05,
            epsilon = 1e-12
        );
    }

    #[test]
    fn observations_sit_on_the_clock_grid_and_do_not_change_the_trajectory() {
        let run = |observe: bool| {
            let mut sim = RobotSim::new(SimConfig::default()).unwrap();
            let mut obs = Vec::new();
            for k in 0..20 {
                let act = Actuation::Twist {
                    v: 0.1 + 0.01 * k as Real,
                    omega: 0.3 * (k as Real).sin(),
                };
                if observe {
                    sim.advance_observed(act, 0.1, 1.0 / 120.0, &mut obs)
                        .unwrap();
                } else {
                    sim.advance(act, 0.1).unwrap();
                }
            }
            (sim.raw_state(), obs)
        };
        let (with, obs) = run(true);
        let (without, _) = run(false);
        assert_eq!(with.map(f64::to_bits), without.map(f64::to_bits));
        assert_eq!(obs.len(), 240);
        for (k, s) in obs.iter().enumerate() {
            assert_relative_eq!(s.t, (k + 1) as Real / 120.0, epsilon = 1e-12);
        }
        assert!(obs.windows(2).all(|w| w[0].t < w[1].t));
    }

    #[test]
    fn same_inputs_give_identical_bits() {
        let run = || {
            let mut sim = RobotSim::new(SimConfig {
                params: RobotParams {
                    com_offset: 0.03,
                    ..RobotParams::amigobot()
                },
                slope: Slope::new(0.05, 1.0),
                ..SimConfig::default()
            })
            .unwrap();
            let mut trace = Vec::new();
            for k in 0..50 {
                let act = Actuation::Twist {
                    v: 0.3 * (k as Real * 0.3).sin(),
                    omega: 0.8 * (k as Real * 0.17).cos(),
                };
                let s = sim.advance_observed(act, 0.1, 0.01, &mut trace).unwrap();
                trace.push(s);
            }
            trace
                .iter()
                .flat_map(|s| {
                    [
                        s.t,
                        s.pose.x,
                        s.pose.y,
                        s.pose.theta,
                        s.v,
                        s.omega,
                        s.torques.left,
                        s.torques.right,
                    ]
                })
                .map(f64::to_bits)
                .collect::<Vec<u64>>()
        };
        let a = run();
        assert!(!a.is_empty());
        assert_eq!(a, run());
    }

    #[test]
    fn refusals_name_the_problem_and_leave_the_state() {
        let mut sim = RobotSim::new(SimConfig::default()).unwrap();
        let before = sim.raw_state();
        assert!(matches!(
            sim.advance(torques(0.1, 0.1), 0.1),
            Err(SimError::NotAccepted {
                kind: "wheel_torques",
                mode: InputMode::WheelSpeed
            })
        ));
        let err = sim
            .advance(
                Actuation::WheelSpeeds {
                    left: Real::INFINITY,
                    right: 0.0,
                },
                0.1,
            )
            .unwrap_err();
        assert!(err.to_string().contains("wheel_speeds.left"));
        assert!(matches!(
            sim.advance(Actuation::STOP, -0.1),
            Err(SimError::Hold { .. })
        ));
        assert!(matches!(
            sim.advance_observed(Actuation::STOP, 0.1, 0.0, &mut Vec::new()),
            Err(SimError::Period { .. })
        ));
        assert_eq!(before.map(f64::to_bits), sim.raw_state().map(f64::to_bits));
        assert!(matches!(
            RobotSim::new(SimConfig {
                model: Model::Kinematic,
                input_mode: InputMode::Torque,
                ..SimConfig::default()
            }),
            Err(SimError::KinematicTorque)
        ));
        assert!(matches!(
            RobotSim::new(SimConfig {
                slope: Slope::new(2.0, 0.0),
                ..SimConfig::default()
            }),
            Err(SimError::Slope { field: "angle", .. })
        ));
        let bad = RobotSim::new(SimConfig {
            params: RobotParams {
                mass: -1.0,
                ..RobotParams::amigobot()
            },
            ..SimConfig::default()
        })
        .unwrap_err();
        assert!(bad.to_string().contains("mass"));
        // A zero hold is a no-op that still answers with the state.
        let s = sim.advance(Actuation::STOP, 0.0).unwrap();
        assert_relative_eq!(s.t, 0.0);
    }
}
