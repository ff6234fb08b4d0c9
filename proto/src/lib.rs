//! The rumbo gRPC contract, generated from `proto/rumbo/**/v1/*.proto`.
//!
//! Each package is a module: [`common`], [`planner`], [`trajectory`], [`controller`],
//! [`gateway`], [`simulator`]. [`FILE_DESCRIPTOR_SET`] is the encoded descriptor set that
//! every server registers for reflection.

#![allow(clippy::large_enum_variant, clippy::doc_lazy_continuation)]

pub mod codec;

/// Shared messages (`rumbo.common.v1`).
pub mod common {
    /// Version 1 of the package (`rumbo.common.v1`), generated from its `.proto` files.
    pub mod v1 {
        tonic::include_proto!("rumbo.common.v1");
    }
}
/// The mission planner (`rumbo.planner.v1`).
pub mod planner {
    /// Version 1 of the package (`rumbo.planner.v1`), generated from its `.proto` files.
    pub mod v1 {
        tonic::include_proto!("rumbo.planner.v1");
    }
}
/// The navigator (`rumbo.trajectory.v1`).
pub mod trajectory {
    /// Version 1 of the package (`rumbo.trajectory.v1`), generated from its `.proto` files.
    pub mod v1 {
        tonic::include_proto!("rumbo.trajectory.v1");
    }
}
/// The pilot (`rumbo.controller.v1`).
pub mod controller {
    /// Version 1 of the package (`rumbo.controller.v1`), generated from its `.proto` files.
    pub mod v1 {
        tonic::include_proto!("rumbo.controller.v1");
    }
}
/// The robot gateway (`rumbo.gateway.v1`).
pub mod gateway {
    /// Version 1 of the package (`rumbo.gateway.v1`), generated from its `.proto` files.
    pub mod v1 {
        tonic::include_proto!("rumbo.gateway.v1");
    }
}
/// The simulator (`rumbo.simulator.v1`).
pub mod simulator {
    /// Version 1 of the package (`rumbo.simulator.v1`), generated from its `.proto` files.
    pub mod v1 {
        tonic::include_proto!("rumbo.simulator.v1");
    }
}

/// The encoded `FileDescriptorSet` of the whole contract, for gRPC server reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("rumbo_descriptor");

/// Fully qualified names of the five services, in the order of their default ports.
pub const SERVICE_NAMES: [&str; 5] = [
    "rumbo.planner.v1.PlannerService",
    "rumbo.trajectory.v1.TrajectoryService",
    "rumbo.controller.v1.ControllerService",
    "rumbo.gateway.v1.RobotGatewayService",
    "rumbo.simulator.v1.SimulatorService",
];
