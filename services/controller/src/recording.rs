//! A Follow's recording: each step's observed pose, reference, command and robot state,
//! at the pose's robot time, into the run's MCAP file (`rumbo-record`).

use rumbo_math::Real;
use rumbo_pilot::follow::{Feedback, Observation};
use rumbo_record::Recorder;
use rumbo_robot::Actuation;

/// A step as recorded: pose, reference, command and state at the pose's robot time.
pub(crate) fn record_step(
    recorder: &mut Recorder,
    obs: &Observation,
    feedback: &Feedback,
    hold: Real,
    reactive: Option<(&[rumbo_math::Point2], (Real, Real))>,
) {
    let t = feedback.t;
    recorder.record_pose(t, &feedback.pose);
    if let Some((echoes, force)) = reactive {
        recorder.record_reactive(t, &feedback.pose, echoes, force);
    }
    let r = &feedback.reference;
    recorder.record_reference(t, &rumbo_math::Pose2::new(r.x, r.y, r.theta));
    let wheels = |[left, right]: [Real; 2]| rumbo_record::Wheels { left, right };
    let mode = match feedback.command {
        Actuation::WheelTorques { left, right } => {
            rumbo_record::CommandMode::WheelTorques(rumbo_record::Wheels { left, right })
        }
        Actuation::WheelSpeeds { left, right } => {
            rumbo_record::CommandMode::WheelSpeeds(rumbo_record::Wheels { left, right })
        }
        Actuation::Twist { v, omega } => rumbo_record::CommandMode::Twist { v, omega },
    };
    recorder.record_command(t, &rumbo_record::Command { mode, hold });
    let m = &obs.measurement;
    recorder.record_state(
        m.t,
        &rumbo_record::RobotState {
            v: m.v,
            omega: m.omega,
            wheel_speeds: obs.wheels.speeds.map(wheels),
            wheel_torques: obs.wheels.torques.map(wheels),
        },
    );
}
