//! De Luca's law (2.30)-(2.32) and Kanayama's law checked formula by formula: each is
//! evaluated here by hand, straight from its source, at random states, and compared with
//! what [`law::step`] answers, to 1e-12.
//!
//! The hand evaluations are written from the thesis's text (section 2.6) and from Kanayama
//! et al. (ICRA 1990), not from the implementation, with the one correction the code
//! makes (`docs/pilot.md`): the thesis prints De Luca's feedback as u = K(x − x_r) + u_r,
//! which with table 2.2's positive gains is unstable; the error enters as K(x_r − x).

use std::f64::consts::PI;

use rumbo_curve::Sample;
use rumbo_math::{Pose2, Real};
use rumbo_pilot::de_luca::DeLucaParams;
use rumbo_pilot::kanayama::KanayamaParams;
use rumbo_pilot::law::{self, ControllerSpec, Law};
use rumbo_pilot::vocabulary::{ControllerState, Measurement, Output};
use rumbo_robot::{Actuation, RobotParams};

/// splitmix64: a seeded, dependency-free source of test states.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    fn in_range(&mut self, lo: Real, hi: Real) -> Real {
        lo + (hi - lo) * (self.next() >> 11) as Real / (1u64 << 53) as Real
    }
}

/// A random robot measurement and reference sample (the reference's derivatives
/// consistent with its speed and heading).
fn random_situation(rng: &mut Rng) -> (Measurement, Sample) {
    let t = rng.in_range(0.0, 50.0);
    let robot = Measurement {
        t,
        pose: Pose2::new(
            rng.in_range(-2.0, 2.0),
            rng.in_range(-2.0, 2.0),
            rng.in_range(-PI, PI),
        ),
        v: rng.in_range(-0.5, 0.5),
        omega: rng.in_range(-1.0, 1.0),
    };
    let theta = rng.in_range(-PI, PI);
    let v = rng.in_range(-0.6, 0.6);
    let reference = Sample {
        t,
        x: rng.in_range(-2.0, 2.0),
        y: rng.in_range(-2.0, 2.0),
        theta,
        v,
        omega: rng.in_range(-1.0, 1.0),
        dx: v * theta.cos(),
        dy: v * theta.sin(),
        ddx: rng.in_range(-0.5, 0.5),
        ddy: rng.in_range(-0.5, 0.5),
        dv: rng.in_range(-0.3, 0.3),
        domega: rng.in_range(-0.5, 0.5),
    };
    (robot, reference)
}

fn close(got: Real, want: Real, what: &str) {
    assert!(
        (got - want).abs() <= 1e-12 * want.abs().max(1.0),
        "{what}: step gives {got}, the equations {want}"
    );
}

fn twist(command: Actuation) -> (Real, Real) {
    match command {
        Actuation::Twist { v, omega } => (v, omega),
        other => panic!("a twist expected, got {other:?}"),
    }
}

/// The De Luca controller of thesis section 2.6 for one period `dt`, by hand.
///
/// The robot's Cartesian velocity is (ẋ, ẏ) = η (cos ψ, sin ψ) (the kinematic model, with
/// v = η by (2.31)). The new inputs are the feedforward plus the corrected feedback,
///   u1 = ẍ_r + k1 (x_r − x) + k2 (ẋ_r − ẋ),   u2 = ÿ_r + k3 (y_r − y) + k4 (ẏ_r − ẏ),
/// and then
///   η̇ = u1 cos ψ + u2 sin ψ                         (2.30)
///   v  = η                                          (2.31)
///   Ω' = (u2 cos ψ − u1 sin ψ) / η                  (2.32)
/// Over a period the inputs are held: Ω' is the one at the period's start, η moves by
/// η̇ dt, and the speed sent is (2.31)'s v = η averaged over the period, η + η̇ dt / 2.
/// |η| is kept at least `min_speed`, its sign kept (0 counts as forward), since (2.32)
/// divides by η. Answers (v sent, Ω' sent, η at the period's end).
fn de_luca_by_hand(
    p: &DeLucaParams,
    eta: Real,
    robot: &Measurement,
    r: &Sample,
    dt: Real,
) -> (Real, Real, Real) {
    let at_least = |e: Real| {
        if e.abs() >= p.min_speed {
            e
        } else if e < 0.0 {
            -p.min_speed
        } else {
            p.min_speed
        }
    };
    let eta = at_least(eta);
    let psi = robot.pose.theta;
    let x_dot = eta * psi.cos();
    let y_dot = eta * psi.sin();
    let u1 = r.ddx + p.k1 * (r.x - robot.pose.x) + p.k2 * (r.dx - x_dot);
    let u2 = r.ddy + p.k3 * (r.y - robot.pose.y) + p.k4 * (r.dy - y_dot);
    let eta_dot = u1 * psi.cos() + u2 * psi.sin();
    let omega = (u2 * psi.cos() - u1 * psi.sin()) / eta;
    (
        eta + 0.5 * dt * eta_dot,
        omega,
        at_least(eta + dt * eta_dot),
    )
}

/// The AmigoBot without motion limits: these tests check the laws' equations, not the
/// cut to the robot's limits that `law::step` applies after them (`rumbo_robot::limits`).
fn unlimited() -> RobotParams {
    RobotParams {
        max_speed: Real::INFINITY,
        max_turn_rate: Real::INFINITY,
        max_wheel_speed: Real::INFINITY,
        max_wheel_torque: Real::INFINITY,
        ..RobotParams::amigobot()
    }
}

#[test]
fn de_luca_step_is_2_30_to_2_32() {
    let mut rng = Rng(0x2030_2032);
    let robot_params = unlimited();
    for case in 0..500 {
        let p = DeLucaParams {
            k1: rng.in_range(0.0, 5.0),
            k2: rng.in_range(0.0, 5.0),
            k3: rng.in_range(0.0, 5.0),
            k4: rng.in_range(0.0, 5.0),
            min_speed: 0.05,
        };
        let spec = ControllerSpec {
            law: Law::DeLuca(p),
            output: Some(Output::Twist),
            robot: robot_params,
        };
        let (robot, reference) = random_situation(&mut rng);
        let dt = rng.in_range(0.01, 0.2);
        // η on either side of zero, some of it inside the guard band.
        let eta = rng.in_range(-0.8, 0.8);
        let state = ControllerState {
            initialized: true,
            xi: eta,
            v: rng.in_range(-0.5, 0.5),
            omega: rng.in_range(-1.0, 1.0),
            t: robot.t - dt,
        };
        let out = law::step(&spec, &state, &robot, &reference, &reference, dt).unwrap();
        let (v, omega, eta_next) = de_luca_by_hand(&p, eta, &robot, &reference, dt);
        let (got_v, got_omega) = twist(out.command);
        close(got_v, v, &format!("case {case}: v (2.31)"));
        close(got_omega, omega, &format!("case {case}: Ω' (2.32)"));
        close(out.state.xi, eta_next, &format!("case {case}: η (2.30)"));
        close(out.state.v, v, &format!("case {case}: state v"));
        close(out.state.omega, omega, &format!("case {case}: state Ω"));
        assert_eq!(out.state.t, robot.t);
        assert_eq!(out.next_lookahead, 0.0);
    }
}

#[test]
fn de_luca_starts_eta_at_the_reference_speed() {
    // An uninitialised state takes η = v_r (guarded), then runs the same equations.
    let mut rng = Rng(2031);
    let p = DeLucaParams::thesis();
    let spec = ControllerSpec {
        law: Law::DeLuca(p),
        output: Some(Output::Twist),
        robot: unlimited(),
    };
    for case in 0..100 {
        let (robot, reference) = random_situation(&mut rng);
        let out = law::step(
            &spec,
            &ControllerState::default(),
            &robot,
            &reference,
            &reference,
            0.1,
        )
        .unwrap();
        let (v, omega, eta_next) = de_luca_by_hand(&p, reference.v, &robot, &reference, 0.1);
        let (got_v, got_omega) = twist(out.command);
        assert!(out.state.initialized);
        close(got_v, v, &format!("case {case}: v"));
        close(got_omega, omega, &format!("case {case}: Ω'"));
        close(out.state.xi, eta_next, &format!("case {case}: η"));
    }
}

/// Kanayama et al. (1990), by hand: the posture error in the robot's frame,
///   (e_x, e_y) = R(−ψ) (x_r − x, y_r − y),  e_θ = θ_r − ψ,
/// and the control
///   v = v_r cos e_θ + K_x e_x,   ω = ω_r + v_r (K_y e_y + K_θ sin e_θ).
fn kanayama_by_hand(p: &KanayamaParams, robot: &Measurement, r: &Sample) -> (Real, Real) {
    let psi = robot.pose.theta;
    let (gx, gy) = (r.x - robot.pose.x, r.y - robot.pose.y);
    let e_x = psi.cos() * gx + psi.sin() * gy;
    let e_y = -psi.sin() * gx + psi.cos() * gy;
    let e_theta = r.theta - psi;
    (
        r.v * e_theta.cos() + p.kx * e_x,
        r.omega + r.v * (p.ky * e_y + p.ktheta * e_theta.sin()),
    )
}

#[test]
fn kanayama_step_is_the_1990_law() {
    let mut rng = Rng(1990);
    let robot_params = unlimited();
    for case in 0..500 {
        let p = KanayamaParams {
            kx: rng.in_range(0.0, 3.0),
            ky: rng.in_range(0.0, 20.0),
            ktheta: rng.in_range(0.0, 6.0),
        };
        let (robot, reference) = random_situation(&mut rng);
        let (v, omega) = kanayama_by_hand(&p, &robot, &reference);
        let twist_spec = ControllerSpec {
            law: Law::Kanayama(p),
            output: Some(Output::Twist),
            robot: robot_params,
        };
        let state = ControllerState {
            initialized: true,
            ..ControllerState::default()
        };
        let out = law::step(&twist_spec, &state, &robot, &reference, &reference, 0.1).unwrap();
        let (got_v, got_omega) = twist(out.command);
        close(got_v, v, &format!("case {case}: v"));
        close(got_omega, omega, &format!("case {case}: ω"));
        // The same twist as wheel speeds, (2.4)-(2.5): ω_{R,L} = (v ± b ω) / r.
        let wheels = ControllerSpec {
            output: Some(Output::WheelSpeeds),
            ..twist_spec
        };
        let out = law::step(&wheels, &state, &robot, &reference, &reference, 0.1).unwrap();
        let Actuation::WheelSpeeds { left, right } = out.command else {
            panic!("wheel speeds expected, got {:?}", out.command);
        };
        let (r, b) = (robot_params.wheel_radius, robot_params.half_track);
        close(
            left,
            (v - b * omega) / r,
            &format!("case {case}: left wheel"),
        );
        close(
            right,
            (v + b * omega) / r,
            &format!("case {case}: right wheel"),
        );
    }
}
