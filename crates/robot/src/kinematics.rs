//! Kinematics of the differential drive: wheel speeds ↔ body twist (2.4)-(2.5) and the
//! kinematic model (2.17).
//!
//! Wheels are named left and right. The thesis numbers them 1 and 2 ambiguously (its text
//! puts a2 at the right wheel, while (2.5) and the input matrix of (2.15) turn the robot
//! counter-clockwise when wheel 2 is faster): rumbo reads wheel 1 as the left and wheel 2
//! as the right one, which makes (2.5) turn counter-clockwise when the right wheel is
//! faster. Wheel speeds are positive when the wheel rolls the robot forward.

use crate::params::RobotParams;
use rumbo_math::{Pose2, Real};

/// Angular speeds of the two wheels, rad/s, positive rolling forward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelSpeeds {
    /// Left wheel (rad/s).
    pub left: Real,
    /// Right wheel (rad/s).
    pub right: Real,
}

impl WheelSpeeds {
    /// The speeds `left` and `right` (rad/s).
    pub const fn new(left: Real, right: Real) -> Self {
        Self { left, right }
    }

    /// The larger of the two magnitudes, rad/s.
    pub fn max_abs(&self) -> Real {
        self.left.abs().max(self.right.abs())
    }

    /// Scales both wheels by the same factor so that neither exceeds `limit` (rad/s):
    /// the ratio of the wheel speeds, and so the curvature of the path, is kept.
    /// A non-positive limit stops both wheels; an infinite one leaves them as they are.
    pub fn limited(self, limit: Real) -> Self {
        let m = self.max_abs();
        if m <= limit {
            self
        } else if limit <= 0.0 {
            Self::default()
        } else {
            let s = limit / m;
            Self::new(self.left * s, self.right * s)
        }
    }
}

/// Angles the two wheels have turned, rad (what the encoders count), positive forward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelAngles {
    /// Left wheel (rad).
    pub left: Real,
    /// Right wheel (rad).
    pub right: Real,
}

/// Body twist at the axle centre C: forward speed `v` (m/s) along the body x axis and
/// turn rate `omega` (rad/s, counter-clockwise positive).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Forward speed (m/s).
    pub v: Real,
    /// Turn rate (rad/s, counter-clockwise positive).
    pub omega: Real,
}

impl Twist {
    /// The twist `v` (m/s), `omega` (rad/s).
    pub const fn new(v: Real, omega: Real) -> Self {
        Self { v, omega }
    }
}

/// Forward kinematics (2.4)-(2.5): v = r(ω_R + ω_L)/2, Ω = r(ω_R − ω_L)/(2b). O(1).
pub fn twist_from_wheels(params: &RobotParams, w: WheelSpeeds) -> Twist {
    let r = params.wheel_radius;
    let b = params.half_track;
    Twist {
        v: 0.5 * r * (w.right + w.left),
        omega: 0.5 * r * (w.right - w.left) / b,
    }
}

/// Inverse kinematics, the inverse of (2.4)-(2.5): ω_R = (v + bΩ)/r, ω_L = (v − bΩ)/r.
/// O(1).
pub fn wheels_from_twist(params: &RobotParams, t: Twist) -> WheelSpeeds {
    let r = params.wheel_radius;
    let b = params.half_track;
    WheelSpeeds {
        left: (t.v - b * t.omega) / r,
        right: (t.v + b * t.omega) / r,
    }
}

/// The kinematic model (2.17): (ẋ, ẏ, ψ̇) = (v cos ψ, v sin ψ, Ω) of the axle centre, in
/// the floor's frame, returned as a `Pose2` of rates (m/s, m/s, rad/s).
pub fn pose_rate(pose: &Pose2, t: Twist) -> Pose2 {
    let (s, c) = pose.theta.sin_cos();
    Pose2::new(t.v * c, t.v * s, t.omega)
}

/// Exact solution of (2.17) for a constant twist held for `dt` seconds: an arc of radius
/// v/Ω (a straight segment when |Ω dt| is tiny, where the series form avoids the 0/0).
/// The heading is not wrapped. O(1).
pub fn exact_arc(pose: &Pose2, t: Twist, dt: Real) -> Pose2 {
    let dpsi = t.omega * dt;
    let psi1 = pose.theta + dpsi;
    // Chord in the body frame of the start pose: v·dt·(sinc(dψ), (1 − cos dψ)/dψ).
    let (fx, fy) = if dpsi.abs() < 1e-6 {
        let d2 = dpsi * dpsi;
        (1.0 - d2 / 6.0, 0.5 * dpsi * (1.0 - d2 / 12.0))
    } else {
        {
            // 1 − cos dψ = 2 sin²(dψ/2), without cancellation.
            let h = (0.5 * dpsi).sin();
            (dpsi.sin() / dpsi, 2.0 * h * h / dpsi)
        }
    };
    let ds = t.v * dt;
    let (s, c) = pose.theta.sin_cos();
    Pose2::new(
        pose.x + ds * (fx * c - fy * s),
        pose.y + ds * (fx * s + fy * c),
        psi1,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    #[test]
    fn right_wheel_faster_turns_counter_clockwise() {
        let p = RobotParams::amigobot();
        let t = twist_from_wheels(&p, WheelSpeeds::new(1.0, 3.0));
        assert_relative_eq!(t.v, 0.05 * 2.0, epsilon = 1e-15);
        assert_relative_eq!(t.omega, 0.05 * 2.0 / (2.0 * 0.09), epsilon = 1e-15);
        assert!(t.omega > 0.0);
    }

    #[test]
    fn limited_keeps_the_ratio() {
        let w = WheelSpeeds::new(-5.0, 20.0).limited(10.0);
        assert_relative_eq!(w.right, 10.0, epsilon = 1e-15);
        assert_relative_eq!(w.left, -2.5, epsilon = 1e-15);
        let u = WheelSpeeds::new(1.0, 2.0).limited(Real::INFINITY);
        assert_relative_eq!(u.left, 1.0);
    }

    #[test]
    fn exact_arc_closes_a_full_circle() {
        let start = Pose2::new(1.0, -2.0, 0.3);
        let t = Twist::new(0.4, 0.8);
        let period = std::f64::consts::TAU / t.omega;
        let end = exact_arc(&start, t, period);
        assert_relative_eq!(end.x, start.x, epsilon = 1e-12);
        assert_relative_eq!(end.y, start.y, epsilon = 1e-12);
        let half = exact_arc(&start, t, period / 2.0);
        let d = ((half.x - start.x).powi(2) + (half.y - start.y).powi(2)).sqrt();
        assert_relative_eq!(d, 2.0 * t.v / t.omega, epsilon = 1e-12);
    }

    #[test]
    fn exact_arc_is_continuous_across_the_series_threshold() {
        let start = Pose2::new(0.0, 0.0, 0.7);
        let v = 0.8;
        let dt = 0.1;
        let below = exact_arc(&start, Twist::new(v, 0.999_999e-6 / dt), dt);
        let above = exact_arc(&start, Twist::new(v, 1.000_001e-6 / dt), dt);
        // The inputs differ by 2e-12 rad of turn: the outputs by about as much times ds.
        assert_relative_eq!(below.x, above.x, epsilon = 1e-12);
        assert_relative_eq!(below.y, above.y, epsilon = 1e-12);
    }

    proptest! {
        #[test]
        fn inverse_kinematics_inverts_forward(v in -1.0..1.0f64, om in -5.0..5.0f64) {
            let p = RobotParams::amigobot();
            let back = twist_from_wheels(&p, wheels_from_twist(&p, Twist::new(v, om)));
            prop_assert!((back.v - v).abs() < 1e-12);
            prop_assert!((back.omega - om).abs() < 1e-12);
        }
    }
}
