//! rumbo-robot: the differential-drive robot of the thesis, chapter 2 — its parameters,
//! kinematics (2.4)-(2.5), (2.17), dynamics (2.13)/(2.15) and inverse dynamics
//! (2.21)/(2.29), the Dormand–Prince integrator the thesis's simulations used (`ode45`),
//! the actuation modes (torques, the robot's own wheel-speed loop, twists), a simulated
//! robot that advances command by command, noisy sensors, and range sensors (the
//! AmigoBot's sonar ring, a lidar) ray-cast against the robot's world.
//!
//! Pure domain code: no transport types. Units are SI; angles in radians,
//! counter-clockwise positive; positions in the floor's (map) frame.

pub mod actuation;
pub mod dynamics;
pub mod integrate;
pub mod kinematics;
pub mod limits;
pub mod params;
pub mod ranging;
pub mod sensors;
pub mod sim;

pub use actuation::{Actuation, InputMode, WheelSpeedLoop};
pub use dynamics::{Slope, TwistRate, WheelTorques};
pub use integrate::{Dopri5, IntegrateError, Tolerances};
pub use kinematics::{Twist, WheelAngles, WheelSpeeds};
pub use params::{GRAVITY, ParamError, RobotParams};
pub use ranging::{
    AMIGO_SONAR, Mount, Ranger, RangingConfig, RangingError, Reading, SONAR_BEAM_WIDTH, Scene,
    Segment, SensorKind,
};
pub use sensors::{
    DelayLine, Mocap, MocapConfig, Observation, Odometry, OdometryConfig, SensorError, Source,
};
pub use sim::{Model, RobotSim, RobotState, SimConfig, SimError};
