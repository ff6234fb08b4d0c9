//! In-place turns: the one predicate that says a reference sample turns in place
//! ([`is_turn`]) and the turn sub-law the laws share while it does, in a kinematic form
//! ([`twist`], for every speed output: De Luca's, Kanayama's and the potential pilot's)
//! and an acceleration form ([`heading_acceleration`], for the potential pilot's torques).
//! Why each law needs it and the gains are in `docs/pilot.md`, "In-place turns". It
//! depends on no other module of the crate; the laws depend on it.
//!
//! During a turn the reference holds its position (v_r = 0, ẋ_r = ẏ_r = ẍ_r = ÿ_r = 0)
//! while θ_r(t) turns at ω_r = θ̇_r with ω̇_r = θ̈_r. There the laws' position feedback has
//! nothing to act on (the potential's force and De Luca's u vanish with the robot on the
//! point, Kanayama's heading term is scaled by v_r), so the turn sub-law tracks the
//! heading instead, with ω_r (taken ahead by the robot's lag) or ω̇_r as feedforward, and
//! corrects the position only along the robot's axis, slowly.

use rumbo_curve::Sample;
use rumbo_math::{Pose2, Real, wrap_angle};
use rumbo_robot::RobotParams;

/// The largest |v|, |ẋ|, |ẏ| (m/s) and |v̇|, |ẍ|, |ÿ| (m/s²) of a reference that holds its
/// position (round-off of a composed trajectory, not motion).
pub const AT_REST: Real = 1e-9;

/// The smallest |ω| (rad/s) or |ω̇| (rad/s²) of a reference that turns.
pub const TURNING: Real = 1e-9;

/// Whether `reference` turns in place: it holds its position (speed, velocity and
/// accelerations at most [`AT_REST`]) and turns or is about to (|ω_r| or |ω̇_r| above
/// [`TURNING`]: the first instant of a turn has ω_r = 0, ω̇_r = α). A reference at rest
/// that does not turn (a trajectory's end) and one starting to move from rest (v̇_r ≠ 0)
/// are not turns. The one place this is decided. O(1).
pub fn is_turn(reference: &Sample) -> bool {
    let r = reference;
    let still = [r.v, r.dx, r.dy, r.dv, r.ddx, r.ddy]
        .iter()
        .all(|x| x.abs() <= AT_REST);
    still && (r.omega.abs() > TURNING || r.domega.abs() > TURNING)
}

/// Within this distance (m) of a reference at rest the robot is held there ([`is_hold`]).
pub const HOLD_RADIUS: Real = 0.2;

/// Closer than this (m) to a held point the robot only keeps the final heading.
pub const HOLD_REACHED: Real = 0.01;

/// Whether `reference` is at rest and does not turn (a trajectory's end, held after it)
/// with the robot within [`HOLD_RADIUS`] of it: then a law singular at v = 0 (De Luca's)
/// holds the robot with the turn sub-law (ω_r = 0: it keeps the final heading and corrects
/// along its axis) instead of driving on at its guard speed and circling the point. O(1).
pub fn is_hold(reference: &Sample, pose: &Pose2) -> bool {
    let r = reference;
    let still = [r.v, r.dx, r.dy, r.dv, r.ddx, r.ddy, r.omega, r.domega]
        .iter()
        .all(|x| x.abs() <= AT_REST);
    still && (r.x - pose.x).hypot(r.y - pose.y) <= HOLD_RADIUS
}

/// Gains of the kinematic turn sub-law ([`twist`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnGains {
    /// Heading gain k_θ, 1/s: Ω = ω_ff + k_θ wrap(θ_r − θ).
    pub heading: Real,
    /// Along-axis gain k_x, 1/s: v = k_x e_x, e_x the position error on the robot's axis.
    pub along: Real,
    /// |v| limit of the along-axis correction, m/s.
    pub max_speed: Real,
}

/// The default heading gain of the kinematic turn sub-law, 1/s: a heading error decays
/// as e^{−3 t} (a 0.33 s time constant, three 10 Hz periods).
pub const HEADING_GAIN: Real = 3.0;

/// The hold law's gains: the turn sub-law's, with up to 0.1 m/s to reach the point (the
/// speed below which a robot counts as slow for arrival).
pub const HOLD_GAINS: TurnGains = TurnGains {
    heading: HEADING_GAIN,
    along: ALONG_GAIN,
    max_speed: 0.1,
};

/// The default along-axis gain of the kinematic turn sub-law, 1/s.
pub const ALONG_GAIN: Real = 1.0;

/// The default |v| limit of the along-axis correction during a turn, m/s (De Luca's
/// default guard speed: a correction, not a motion).
pub const MAX_SPEED: Real = 0.05;

impl Default for TurnGains {
    /// [`HEADING_GAIN`], [`ALONG_GAIN`], [`MAX_SPEED`].
    fn default() -> Self {
        Self {
            heading: HEADING_GAIN,
            along: ALONG_GAIN,
            max_speed: MAX_SPEED,
        }
    }
}

/// The position error (p_r − p) on the robot's own axis (cos θ, sin θ), m: what driving
/// along it can correct. O(1).
pub fn along_axis_error(pose: &Pose2, reference: &Sample) -> Real {
    let (s, c) = pose.theta.sin_cos();
    (reference.x - pose.x) * c + (reference.y - pose.y) * s
}

/// The heading error wrap(θ_r − θ), rad, in (−π, π] (θ_r may be unwrapped). O(1).
pub fn heading_error(pose: &Pose2, reference: &Sample) -> Real {
    wrap_angle(reference.theta - pose.theta)
}

/// How late the robot's turn rate follows a twist command held `dt` s, s: the hold's
/// mean lies dt/2 after the step, and the robot's wheel-speed loop (λ²/(s + λ)², λ the
/// model's `wheel_loop_bandwidth`) follows a ramp 2/λ behind. At 10 Hz on the AmigoBot
/// (λ = 20/s): 0.05 + 0.1 = 0.15 s. O(1).
pub fn command_lag(robot: &RobotParams, dt: Real) -> Real {
    0.5 * dt + 2.0 / robot.wheel_loop_bandwidth
}

/// The turn rate a command should ask for so that the robot turns at the reference's
/// rate `lag` s later, rad/s: ω_r + lag·ω̇_r, on the turn's side (the sign of ω_r, of ω̇_r
/// at a turn's first instant) and within [0, max(|ω_r|, `max_turn_rate`)] there. The
/// extrapolation is exact on a ramp of the profile; the bounds keep it from overshooting
/// a cruise at the robot's `max_turn_rate` (the profile's peak) as a ramp up ends, and
/// from turning back as a ramp down ends. O(1).
pub fn leading_turn_rate(reference: &Sample, lag: Real, max_turn_rate: Real) -> Real {
    let side = if reference.omega > 0.0 {
        1.0
    } else if reference.omega < 0.0 {
        -1.0
    } else if reference.domega > 0.0 {
        1.0
    } else if reference.domega < 0.0 {
        -1.0
    } else {
        return 0.0;
    };
    let ceiling = reference.omega.abs().max(max_turn_rate);
    let ahead = side * (reference.omega + lag * reference.domega);
    side * ahead.clamp(0.0, ceiling)
}

/// The hold law at a reference at rest ([`is_hold`]), (v, Ω) in m/s, rad/s: farther than
/// [`HOLD_REACHED`] from the point the robot faces it (or faces away from it and backs up,
/// whichever turns less) and drives to it, v = clamp(k_x e_x, ±max_speed); closer, it turns
/// to the reference's heading. Ω = k_θ times the heading error either way. The callers use
/// [`HOLD_GAINS`]. O(1).
pub fn hold_twist(gains: &TurnGains, pose: &Pose2, reference: &Sample) -> (Real, Real) {
    let (dx, dy) = (reference.x - pose.x, reference.y - pose.y);
    let target = if dx.hypot(dy) > HOLD_REACHED {
        let bearing = dy.atan2(dx);
        let ahead = wrap_angle(bearing - pose.theta);
        if ahead.abs() <= std::f64::consts::FRAC_PI_2 {
            bearing
        } else {
            bearing + std::f64::consts::PI
        }
    } else {
        reference.theta
    };
    let v =
        (gains.along * along_axis_error(pose, reference)).clamp(-gains.max_speed, gains.max_speed);
    (v, gains.heading * wrap_angle(target - pose.theta))
}

/// The kinematic turn sub-law for a twist held `dt` s on `robot`, (v, Ω) in m/s, rad/s:
/// v = clamp(k_x e_x, ±max_speed), Ω = ω_ff + k_θ wrap(θ_r − θ), the feedforward ω_ff the
/// reference's rate [`command_lag`] ahead ([`leading_turn_rate`]). O(1).
pub fn twist(
    gains: &TurnGains,
    robot: &RobotParams,
    pose: &Pose2,
    reference: &Sample,
    dt: Real,
) -> (Real, Real) {
    let v =
        (gains.along * along_axis_error(pose, reference)).clamp(-gains.max_speed, gains.max_speed);
    let feedforward = leading_turn_rate(reference, command_lag(robot, dt), robot.max_turn_rate);
    let omega = feedforward + gains.heading * heading_error(pose, reference);
    (v, omega)
}

/// The part of the turn's angular acceleration that does not depend on the robot's Ω,
/// rad/s²: c = ff·ω̇_r + k_d ω_r + k_p wrap(θ_r − θ), so that
/// Ω̇ = c − k_d Ω = ff·ω̇_r + k_d (ω_r − Ω) + k_p wrap(θ_r − θ) (`ff` 1 with feedforward,
/// 0 without). `kp` in 1/s², `kd` in 1/s. O(1).
pub fn heading_acceleration(
    kp: Real,
    kd: Real,
    feedforward: bool,
    pose: &Pose2,
    reference: &Sample,
) -> Real {
    let ff = if feedforward { reference.domega } else { 0.0 };
    ff + kd * reference.omega + kp * heading_error(pose, reference)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn turning(omega: Real, domega: Real) -> Sample {
        Sample {
            x: 1.0,
            y: -2.0,
            theta: 4.0,
            omega,
            domega,
            ..Sample::default()
        }
    }

    #[test]
    fn the_predicate_sees_turns_only() {
        assert!(is_turn(&turning(0.5, 0.0)));
        assert!(is_turn(&turning(0.0, 2.0)), "a turn's first instant");
        assert!(is_turn(&turning(-0.87, -2.0)));
        assert!(!is_turn(&turning(0.0, 0.0)), "at rest");
        let starting = Sample {
            dv: 0.3,
            ddx: 0.3,
            ..turning(0.0, 0.0)
        };
        assert!(!is_turn(&starting), "starting to move from rest");
        let moving = Sample {
            v: 0.2,
            dx: 0.2,
            ..turning(0.5, 0.0)
        };
        assert!(!is_turn(&moving), "turning while moving");
        let round_off = Sample {
            dx: 1e-12,
            ddy: -1e-12,
            ..turning(0.5, 0.0)
        };
        assert!(is_turn(&round_off));
    }

    #[test]
    fn the_sub_law_tracks_the_heading_and_clamps_the_correction() {
        let g = TurnGains::default();
        let amigo = RobotParams::amigobot();
        assert_relative_eq!(command_lag(&amigo, 0.1), 0.15, epsilon = 1e-12);
        // Cruising: the feedforward is ω_r itself. θ_r = 4 (unwrapped), robot at
        // 4 − 2π + 0.1: 0.1 rad ahead of the reference.
        let robot = Pose2::new(0.0, 0.0, 4.0 - std::f64::consts::TAU + 0.1);
        let (v, omega) = twist(&g, &amigo, &robot, &turning(0.5, 0.0), 0.1);
        assert_relative_eq!(omega, 0.5 - 0.3, epsilon = 1e-12);
        assert_relative_eq!(v.abs(), MAX_SPEED);
        let on = Pose2::new(1.0, -2.0, 4.0);
        let (v, omega) = twist(&g, &amigo, &on, &turning(0.5, 0.0), 0.1);
        assert_eq!((v, omega), (0.0, 0.5));
        // Ramps: the rate 0.15 s ahead, kept on the turn's side and below the robot's
        // max_turn_rate (0.87 rad/s).
        let (_, omega) = twist(&g, &amigo, &on, &turning(0.0, 2.0), 0.1);
        assert_relative_eq!(omega, 0.3, epsilon = 1e-12);
        assert_relative_eq!(leading_turn_rate(&turning(0.8, 2.0), 0.15, 0.87), 0.87);
        assert_relative_eq!(leading_turn_rate(&turning(-0.2, 2.0), 0.15, 0.87), 0.0);
        assert_relative_eq!(leading_turn_rate(&turning(-0.5, 2.0), 0.15, 0.87), -0.2);
        assert_relative_eq!(leading_turn_rate(&turning(0.0, -2.0), 0.15, 0.87), -0.3);
        assert_relative_eq!(leading_turn_rate(&turning(1.5, 0.0), 0.15, 0.87), 1.5);
        assert_eq!(leading_turn_rate(&turning(0.0, 0.0), 0.15, 0.87), 0.0);
        let c = heading_acceleration(5.0, 4.0, true, &on, &turning(0.5, 2.0));
        assert_relative_eq!(c, 2.0 + 4.0 * 0.5, epsilon = 1e-12);
    }
}
