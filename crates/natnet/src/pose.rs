//! From a rigid body's pose in Motive's frame (position, quaternion) to a planar pose
//! (x, y, θ) in the `map` frame, for Motive's Y-up (its default) and Z-up conventions,
//! through a calibration. Equations: docs/natnet.md, "Poses in the map frame".

/// Motive's up axis (its streaming setting "Up Axis").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpAxis {
    /// +Y up, the ground plane X–Z (Motive's default).
    #[default]
    Y,
    /// +Z up, the ground plane X–Y.
    Z,
}

/// A signed Motive axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// +X.
    PlusX,
    /// −X.
    MinusX,
    /// +Y.
    PlusY,
    /// −Y.
    MinusY,
    /// +Z.
    PlusZ,
    /// −Z.
    MinusZ,
}

impl Axis {
    /// The unit vector.
    pub fn vector(self) -> [f64; 3] {
        match self {
            Axis::PlusX => [1.0, 0.0, 0.0],
            Axis::MinusX => [-1.0, 0.0, 0.0],
            Axis::PlusY => [0.0, 1.0, 0.0],
            Axis::MinusY => [0.0, -1.0, 0.0],
            Axis::PlusZ => [0.0, 0.0, 1.0],
            Axis::MinusZ => [0.0, 0.0, -1.0],
        }
    }

    /// Parses `"x"`, `"-x"`, `"+z"`, ….
    pub fn parse(text: &str) -> Option<Self> {
        Some(match text.trim().to_ascii_lowercase().as_str() {
            "x" | "+x" => Axis::PlusX,
            "-x" => Axis::MinusX,
            "y" | "+y" => Axis::PlusY,
            "-y" => Axis::MinusY,
            "z" | "+z" => Axis::PlusZ,
            "-z" => Axis::MinusZ,
            _ => return None,
        })
    }
}

/// How Motive's frame sits in the map: the up axis, the Motive axis along which the
/// planar x axis runs, and the planar transform from there to the map (a yaw, then a
/// translation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Motive's up axis.
    pub up: UpAxis,
    /// The Motive axis `a` that is the planar frame's x axis (it must lie in the ground
    /// plane); the planar y axis is `b = u × a` (u the up axis), so (a, b, u) is
    /// right-handed and θ is counter-clockwise seen from above. The robot's forward axis
    /// is taken as `a` in the body frame too (a body created in Motive aligned with the
    /// world has θ = 0).
    pub x_axis: Axis,
    /// Map coordinates (m) of Motive's origin.
    pub offset: [f64; 2],
    /// Angle (rad) from the map's x axis to the planar x axis `a`, counter-clockwise.
    pub yaw: f64,
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            up: UpAxis::Y,
            x_axis: Axis::PlusX,
            offset: [0.0, 0.0],
            yaw: 0.0,
        }
    }
}

/// Why a calibration or a body's pose cannot be converted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PoseError {
    /// The x axis is the up axis (or its opposite).
    #[error("the map's x axis must lie in Motive's ground plane")]
    AxisNotInGroundPlane,
    /// A non-finite position or quaternion, or a quaternion far from unit length.
    #[error("non-finite or degenerate pose")]
    Invalid,
    /// The body's forward axis is (nearly) vertical: no heading.
    #[error("the body's forward axis is vertical")]
    NoHeading,
}

/// A planar pose: position (m) and heading θ (rad, in (−π, π]) in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarPose {
    /// Along the map's x axis (m).
    pub x: f64,
    /// Along the map's y axis (m).
    pub y: f64,
    /// Counter-clockwise from the map's x axis (rad).
    pub theta: f64,
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Rotates `v` by the unit quaternion (qx, qy, qz, qw):
/// R(q) v = v + 2 w (q⃗ × v) + 2 q⃗ × (q⃗ × v).
pub fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let qv = [q[0], q[1], q[2]];
    let w = q[3];
    let t = cross(qv, v);
    let u = cross(qv, t);
    [
        v[0] + 2.0 * (w * t[0] + u[0]),
        v[1] + 2.0 * (w * t[1] + u[1]),
        v[2] + 2.0 * (w * t[2] + u[2]),
    ]
}

fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

impl Calibration {
    /// The up axis u as a unit vector.
    pub fn up_vector(&self) -> [f64; 3] {
        match self.up {
            UpAxis::Y => [0.0, 1.0, 0.0],
            UpAxis::Z => [0.0, 0.0, 1.0],
        }
    }

    /// The planar axes (a, b) in Motive's frame; an error when `x_axis` is not in the
    /// ground plane.
    pub fn axes(&self) -> Result<([f64; 3], [f64; 3]), PoseError> {
        let u = self.up_vector();
        let a = self.x_axis.vector();
        if dot(a, u).abs() > 0.5 {
            return Err(PoseError::AxisNotInGroundPlane);
        }
        Ok((a, cross(u, a)))
    }

    /// Checks the calibration (axis in the ground plane, finite numbers).
    pub fn validate(&self) -> Result<(), PoseError> {
        self.axes()?;
        if !(self.offset[0].is_finite() && self.offset[1].is_finite() && self.yaw.is_finite()) {
            return Err(PoseError::Invalid);
        }
        Ok(())
    }

    /// The map pose of a body at `position` (m) with orientation `q` (qx, qy, qz, qw) in
    /// Motive's frame:
    ///
    /// p = (a·P, b·P), f = R(q) a, θ' = atan2(b·f, a·f) (the body's forward axis projected
    /// on the ground plane), then x = o + Rot(ψ) p, θ = θ' + ψ (o = `offset`, ψ = `yaw`).
    ///
    /// O(1). The quaternion is normalised first; one of norm below 0.5 (or non-finite
    /// numbers) is [`PoseError::Invalid`]; a forward axis within 10⁻⁶ of vertical is
    /// [`PoseError::NoHeading`]. Tilt of the body (a robot on a ramp) does not change θ
    /// beyond the projection.
    pub fn to_map(&self, position: [f64; 3], q: [f64; 4]) -> Result<PlanarPose, PoseError> {
        let (a, b) = self.axes()?;
        if !position.iter().chain(q.iter()).all(|v| v.is_finite()) {
            return Err(PoseError::Invalid);
        }
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < 0.5 {
            return Err(PoseError::Invalid);
        }
        let q = q.map(|v| v / norm);
        let f = rotate(q, a);
        let (fa, fb) = (dot(f, a), dot(f, b));
        if fa.hypot(fb) < 1e-6 {
            return Err(PoseError::NoHeading);
        }
        let (px, py) = (dot(position, a), dot(position, b));
        let (s, c) = self.yaw.sin_cos();
        Ok(PlanarPose {
            x: self.offset[0] + c * px - s * py,
            y: self.offset[1] + s * px + c * py,
            theta: wrap(fb.atan2(fa) + self.yaw),
        })
    }

    /// [`Calibration::to_map`] of a decoded rigid body (its f32 fields widened).
    pub fn body_to_map(&self, body: &crate::packet::RigidBody) -> Result<PlanarPose, PoseError> {
        self.to_map(
            body.position.map(f64::from),
            body.orientation.map(f64::from),
        )
    }

    /// The inverse of [`Calibration::to_map`] for a body level on the ground plane at
    /// `height` (m) along the up axis: the Motive position and quaternion (a rotation by θ'
    /// about u) of the map pose `pose`. For the emulator and tests.
    pub fn from_map(
        &self,
        pose: PlanarPose,
        height: f64,
    ) -> Result<([f64; 3], [f64; 4]), PoseError> {
        let (a, b) = self.axes()?;
        let u = self.up_vector();
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (pose.x - self.offset[0], pose.y - self.offset[1]);
        // p = Rot(−ψ)(x − o)
        let px = c * dx + s * dy;
        let py = -s * dx + c * dy;
        let position = [0, 1, 2].map(|i| px * a[i] + py * b[i] + height * u[i]);
        let half = 0.5 * (pose.theta - self.yaw);
        let (hs, hc) = half.sin_cos();
        Ok((position, [hs * u[0], hs * u[1], hs * u[2], hc]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    const EPS: f64 = 1e-12;

    /// The quaternion of a rotation by `angle` about the unit `axis`.
    fn about(axis: [f64; 3], angle: f64) -> [f64; 4] {
        let (s, c) = (0.5 * angle).sin_cos();
        [s * axis[0], s * axis[1], s * axis[2], c]
    }

    fn close(p: PlanarPose, x: f64, y: f64, theta: f64) {
        assert_abs_diff_eq!(p.x, x, epsilon = EPS);
        assert_abs_diff_eq!(p.y, y, epsilon = EPS);
        assert_abs_diff_eq!(wrap(p.theta - theta), 0.0, epsilon = 1e-9);
    }

    #[test]
    fn y_up_hand_computed() {
        let cal = Calibration::default();
        // Identity at (1, 0.1, 2): map x = X = 1, map y = −Z = −2, heading 0.
        close(
            cal.to_map([1.0, 0.1, 2.0], [0.0, 0.0, 0.0, 1.0]).unwrap(),
            1.0,
            -2.0,
            0.0,
        );
        // 90° about +Y: (qx, qy, qz, qw) = (0, sin 45°, 0, cos 45°); X turns to −Z, which
        // is map +y, so θ = +π/2.
        let s = FRAC_PI_4.sin();
        close(
            cal.to_map([0.0; 3], [0.0, s, 0.0, s]).unwrap(),
            0.0,
            0.0,
            FRAC_PI_2,
        );
        // 180° about +Y: (0, 1, 0, 0) → θ = π.
        close(
            cal.to_map([0.0; 3], [0.0, 1.0, 0.0, 0.0]).unwrap(),
            0.0,
            0.0,
            PI,
        );
        // −45° about +Y.
        close(
            cal.to_map([0.0; 3], about([0.0, 1.0, 0.0], -FRAC_PI_4))
                .unwrap(),
            0.0,
            0.0,
            -FRAC_PI_4,
        );
    }

    #[test]
    fn z_up_hand_computed() {
        let cal = Calibration {
            up: UpAxis::Z,
            ..Calibration::default()
        };
        // Map x = X, map y = Y.
        close(
            cal.to_map([1.0, 2.0, 0.3], [0.0, 0.0, 0.0, 1.0]).unwrap(),
            1.0,
            2.0,
            0.0,
        );
        let s = FRAC_PI_4.sin();
        // 90° about +Z: (0, 0, sin 45°, cos 45°) → θ = π/2.
        close(
            cal.to_map([0.0; 3], [0.0, 0.0, s, s]).unwrap(),
            0.0,
            0.0,
            FRAC_PI_2,
        );
        // 30° about +Z.
        close(
            cal.to_map([0.0; 3], about([0.0, 0.0, 1.0], PI / 6.0))
                .unwrap(),
            0.0,
            0.0,
            PI / 6.0,
        );
        // A yaw about Y in a Z-up world is a pitch: the heading stays 0.
        close(
            cal.to_map([0.0; 3], about([0.0, 1.0, 0.0], 0.3)).unwrap(),
            0.0,
            0.0,
            0.0,
        );
    }

    #[test]
    fn calibration_rotates_then_translates() {
        let cal = Calibration {
            offset: [1.0, -1.0],
            yaw: FRAC_PI_2,
            ..Calibration::default()
        };
        // Planar p = (X, −Z) = (2, 0); rotated by 90° → (0, 2); plus the offset → (1, 1).
        close(
            cal.to_map([2.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]).unwrap(),
            1.0,
            1.0,
            FRAC_PI_2,
        );
        // x_axis = −Z under Y-up: b = Y × (−Z) = −X.
        let cal = Calibration {
            x_axis: Axis::MinusZ,
            ..Calibration::default()
        };
        close(
            cal.to_map([3.0, 0.0, -1.0], [0.0, 0.0, 0.0, 1.0]).unwrap(),
            1.0,
            -3.0,
            0.0,
        );
        // With a = −Z, 90° about +Y turns −Z to −X = b: θ = π/2 again.
        let s = FRAC_PI_4.sin();
        close(
            cal.to_map([0.0; 3], [0.0, s, 0.0, s]).unwrap(),
            0.0,
            0.0,
            FRAC_PI_2,
        );
    }

    #[test]
    fn degenerate_inputs() {
        let cal = Calibration::default();
        assert_eq!(
            cal.to_map([0.0; 3], [0.0, 0.0, 0.0, 0.0]),
            Err(PoseError::Invalid)
        );
        assert_eq!(
            cal.to_map([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
            Err(PoseError::Invalid)
        );
        // 90° about Z in a Y-up world points the forward axis straight up.
        assert_eq!(
            cal.to_map([0.0; 3], about([0.0, 0.0, 1.0], FRAC_PI_2)),
            Err(PoseError::NoHeading)
        );
        let bad = Calibration {
            x_axis: Axis::PlusY,
            ..Calibration::default()
        };
        assert_eq!(bad.validate(), Err(PoseError::AxisNotInGroundPlane));
        // A non-unit quaternion is normalised.
        let s = FRAC_PI_4.sin();
        close(
            cal.to_map([0.0; 3], [0.0, 2.0 * s, 0.0, 2.0 * s]).unwrap(),
            0.0,
            0.0,
            FRAC_PI_2,
        );
    }

    proptest::proptest! {
        #[test]
        fn from_map_inverts_to_map(
            x in -10.0..10.0f64, y in -10.0..10.0f64, theta in -3.1..3.1f64,
            ox in -5.0..5.0f64, oy in -5.0..5.0f64, yaw in -3.1..3.1f64,
            z_up in proptest::bool::ANY, axis in 0usize..4,
        ) {
            let (up, axes) = if z_up {
                (UpAxis::Z, [Axis::PlusX, Axis::MinusX, Axis::PlusY, Axis::MinusY])
            } else {
                (UpAxis::Y, [Axis::PlusX, Axis::MinusX, Axis::PlusZ, Axis::MinusZ])
            };
            let cal = Calibration { up, x_axis: axes[axis], offset: [ox, oy], yaw };
            let pose = PlanarPose { x, y, theta };
            let (p, q) = cal.from_map(pose, 0.2).unwrap();
            let back = cal.to_map(p, q).unwrap();
            proptest::prop_assert!((back.x - x).abs() < 1e-9);
            proptest::prop_assert!((back.y - y).abs() < 1e-9);
            proptest::prop_assert!(wrap(back.theta - theta).abs() < 1e-9);
        }
    }
}
