//! Shared numeric vocabulary of every rumbo crate.
//!
//! All quantities are SI (m, s, rad, kg, N, N·m). Positions are in the `map` frame of
//! ROS REP-105 unless a function says otherwise; angles are counter-clockwise positive.
//! [`check`] holds the numeric field checks (finite, positive, bounded, …) of every crate.

pub mod check;

/// The scalar type of every computation in rumbo.
pub type Real = f64;
/// A free vector in the plane (a displacement, a velocity).
pub type Vec2 = nalgebra::Vector2<Real>;
/// A point in the plane.
pub type Point2 = nalgebra::Point2<Real>;

/// A planar pose: position `(x, y)` in metres and heading `theta` in radians,
/// counter-clockwise from the frame's x axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// Position along the frame's x axis (m).
    pub x: Real,
    /// Position along the frame's y axis (m).
    pub y: Real,
    /// Heading, counter-clockwise from the frame's x axis (rad).
    pub theta: Real,
}

impl Pose2 {
    /// The pose at `(x, y)` (m) heading `theta` (rad); `theta` is kept as given, not wrapped.
    pub const fn new(x: Real, y: Real, theta: Real) -> Self {
        Self { x, y, theta }
    }

    /// The position part.
    pub fn position(&self) -> Point2 {
        Point2::new(self.x, self.y)
    }

    /// Unit vector along the body x axis (forward), in the frame of the pose.
    pub fn heading(&self) -> Vec2 {
        Vec2::new(self.theta.cos(), self.theta.sin())
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: Real) -> Real {
    let two_pi = std::f64::consts::TAU;
    let mut w = a.rem_euclid(two_pi);
    if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::PI;

    #[test]
    fn wrap_angle_maps_into_half_open_interval() {
        assert_relative_eq!(wrap_angle(3.0 * PI), PI, epsilon = 1e-12);
        assert_relative_eq!(wrap_angle(-PI), PI, epsilon = 1e-12);
        assert_relative_eq!(wrap_angle(0.5), 0.5, epsilon = 1e-15);
        assert_relative_eq!(wrap_angle(-0.5 - 4.0 * PI), -0.5, epsilon = 1e-12);
    }

    #[test]
    fn heading_is_unit_and_points_along_theta() {
        let p = Pose2::new(1.0, 2.0, PI / 2.0);
        assert_relative_eq!(p.heading().norm(), 1.0, epsilon = 1e-15);
        assert_relative_eq!(p.heading().y, 1.0, epsilon = 1e-15);
    }
}
