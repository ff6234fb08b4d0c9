//! The mission (`Navigate`, the top level of thesis figure 2.5): plan from where the robot
//! is, have the navigator make a trajectory, have the pilot follow it, plan again after a
//! deviation, and tell the caller what happens. See docs/planner.md, "The mission".
//!
//! - [`request`]: the `NavigateRequest` checked at the edge, into a [`Mission`];
//! - [`run`]: the run, step by step, and its recording;
//! - [`local`]: the obstacles the robot sensed that its map lacks, for the re-plans;
//! - [`events`]: what the caller's stream is told.

pub mod events;
pub mod local;
pub mod request;
pub mod run;

use rumbo_geometry::{Footprint, Polygon};
use rumbo_kit::trace::TracedChannel;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::gateway::v1 as gw;
use rumbo_proto::trajectory::v1 as traj;

pub use request::Mission;
pub use run::run;

/// The services a mission drives, over channels that carry the mission's trace context
/// ([`rumbo_kit::trace::traced`]).
#[derive(Clone)]
pub struct MissionClients {
    /// The navigator, which turns each plan into a trajectory.
    pub trajectory: traj::trajectory_service_client::TrajectoryServiceClient<TracedChannel>,
    /// The pilot, which has the robot follow the trajectory.
    pub controller: ctl::controller_service_client::ControllerServiceClient<TracedChannel>,
    /// The robot gateway, read for the robot's pose before each plan.
    pub gateway: gw::robot_gateway_service_client::RobotGatewayServiceClient<TracedChannel>,
    /// `authorization` metadata for the gateway, if configured.
    pub gateway_token: Option<tonic::metadata::MetadataValue<tonic::metadata::Ascii>>,
}

/// The default planning footprint: the square of half-side 0.18 m that bounds the
/// AmigoBot at every heading (thesis section 2.7, figure 2.7; docs/design.md,
/// "Conventions").
pub fn amigobot_footprint() -> Footprint {
    Footprint::polygon(Polygon::rectangle(-0.18, -0.18, 0.18, 0.18).expect("a square"))
}

/// The default motion limits of a mission (MobileSim's AmigoBot profile with a gentler top
/// speed; docs/design.md, "Conventions").
pub fn default_limits() -> traj::Limits {
    traj::Limits {
        max_speed: 0.3,
        max_acceleration: 0.3,
        max_turn_rate: 0.87,
        max_wheel_speed: 10.0,
        wheel_radius: 0.05,
        half_track: 0.09,
        ..Default::default()
    }
}
