//! Kanayama, Kimura, Miyazaki & Noguchi, "A stable tracking control method for an
//! autonomous mobile robot" (ICRA 1990), a kinematic baseline: v = v_r cos e_θ + kx e_x,
//! Ω = Ω_r + v_r (ky e_y + kθ sin e_θ), the errors in the robot's frame (`docs/pilot.md`).

use rumbo_curve::Sample;
use rumbo_math::{Real, check, wrap_angle};
use rumbo_robot::{Actuation, RobotParams};

use crate::turn::{self, TurnGains};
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

    /// (v, Ω) while the reference turns in place, where the law's heading feedback
    /// v_r (ky e_y + kθ sin e_θ) vanishes with v_r: the kinematic turn sub-law
    /// [`turn::twist`], Ω = ω_ff + k_θ wrap(e_θ) with the default k_θ
    /// ([`turn::HEADING_GAIN`], 1/s), v = kx e_x (the law's own v at v_r = 0) clamped to
    /// [`turn::MAX_SPEED`], for a twist held `dt` s on `robot_params`. O(1).
    pub fn turn_twist(
        &self,
        robot_params: &RobotParams,
        robot: &Measurement,
        r: &Sample,
        dt: Real,
    ) -> (Real, Real) {
        let gains = TurnGains {
            along: self.kx,
            ..TurnGains::default()
        };
        turn::twist(&gains, robot_params, &robot.pose, r, dt)
    }
}

/// The command for `output` (`WheelSpeeds` or `Twist`), held `dt` s: the law's
/// [`KanayamaParams::twist`], or while the reference turns in place ([`turn::is_turn`])
/// [`KanayamaParams::turn_twist`]. O(1).
pub fn command(
    p: &KanayamaParams,
    output: Output,
    robot_params: &RobotParams,
    robot: &Measurement,
    reference: &Sample,
    dt: Real,
) -> Actuation {
    let (v, omega) = if turn::is_turn(reference) {
        p.turn_twist(robot_params, robot, reference, dt)
    } else {
        p.twist(robot, reference)
    };
    speed_command(robot_params, output, v, omega)
}
