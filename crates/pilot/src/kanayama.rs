//! Kanayama, Kimura, Miyazaki & Noguchi, "A stable tracking control method for an
//! autonomous mobile robot" (ICRA 1990), a kinematic baseline: v = v_r cos e_θ + kx e_x,
//! Ω = Ω_r + v_r (ky e_y + kθ sin e_θ), the errors in the robot's frame (`docs/pilot.md`).

use rumbo_curve::Sample;
use rumbo_math::{Real, check, wrap_angle};
use rumbo_robot::{Actuation, RobotParams};

use crate::vocabulary::{LawError, Measurement, Output, speed_command};

/// Gains of Kanayama's law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KanayamaParams {
    /// Along-track gain, 1/s. Default 1.0.
    pub kx: Real,
    /// Cross-track gain, 1/m². Default 10.0.
    pub ky: Real,
    /// Heading gain, 1/m. Default 3.0.
    pub ktheta: Real,
}

impl Default for KanayamaParams {
    fn default() -> Self {
        Self {
            kx: 1.0,
            ky: 10.0,
            ktheta: 3.0,
        }
    }
}

impl KanayamaParams {
    /// Fields named `kanayama.<field>`.
    pub fn validate(&self) -> Result<(), LawError> {
        check::non_negative("kanayama.kx", self.kx)?;
        check::non_negative("kanayama.ky", self.ky)?;
        check::non_negative("kanayama.ktheta", self.ktheta)?;
        Ok(())
    }

    /// (v, Ω) of the law at the measured pose. O(1).
    pub fn twist(&self, robot: &Measurement, r: &Sample) -> (Real, Real) {
        let (s, c) = robot.pose.theta.sin_cos();
        let dx = r.x - robot.pose.x;
        let dy = r.y - robot.pose.y;
        let ex = c * dx + s * dy;
        let ey = -s * dx + c * dy;
        let eth = wrap_angle(r.theta - robot.pose.theta);
        (
            r.v * eth.cos() + self.kx * ex,
            r.omega + r.v * (self.ky * ey + self.ktheta * eth.sin()),
        )
    }
}

/// The command for `output` (`WheelSpeeds` or `Twist`). O(1).
pub fn command(
    p: &KanayamaParams,
    output: Output,
    robot_params: &RobotParams,
    robot: &Measurement,
    reference: &Sample,
) -> Actuation {
    let (v, omega) = p.twist(robot, reference);
    speed_command(robot_params, output, v, omega)
}
