//! The controller service: the pilot of thesis sections 2.5-2.6 on gRPC. The laws, their
//! dispatch and a Follow's cycle are the `rumbo-pilot` crate; this crate puts them on the
//! wire and drives them against the robot gateway (design: `docs/pilot.md`).
//!
//! * the adapter: [`grpc`] (Step and Follow), the edge conversion [`convert`] and
//!   [`gateway_robot`] (the gateway's RobotInfo, once), the one error [`error`], the
//!   `[controller]` settings [`settings`];
//! * the Follows: [`admission`] takes them in, [`follow_task`] runs each to its end —
//!   lock-step robots on a Control stream of their own, real-time robots on the shared
//!   ControlFleet stream ([`fleet_link`]) stepped together by the [`pacer`]'s beat
//!   ([`realtime_loop`]) — and [`recording`] writes a run's MCAP file;
//! * the gateway client with its Status→error map: [`gateway_client`].

pub mod admission;
pub mod convert;
pub mod error;
pub mod fleet_link;
pub mod follow_task;
pub mod gateway_client;
pub mod gateway_robot;
pub mod grpc;
pub mod pacer;
pub mod realtime_loop;
pub mod recording;
pub mod settings;

/// Default port: the services listen on 50051-50055 in the order of a mission
/// (planner, trajectory, controller, gateway, simulator).
pub const DEFAULT_PORT: u16 = 50053;
