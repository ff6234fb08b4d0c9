//! The simulator service (docs/design.md, "Services and how a mission flows";
//! docs/simulator.md): the thesis's vehicle — the dynamic model (2.13)/(2.15) or the kinematic
//! model (2.17), integrated by Dormand–Prince 5(4) as `ode45` — many independent robots, each
//! with a lock-step or real-time clock, a motion-capture pose stream, wheel odometry and an
//! optional map to collide with.
//!
//! Reading order: `main.rs`, [`grpc`] (the adapter) and [`fleet`] (the batched many-robot stream), [`convert`] (contract ⇄ domain),
//! [`world`] (the domain: robots, clocks, observations, collisions).

pub mod convert;
pub mod error;
pub mod fleet;
pub mod grpc;
pub mod settings;
pub mod world;

/// Default port (docs/design.md, "Conventions").
pub const DEFAULT_PORT: u16 = 50055;
