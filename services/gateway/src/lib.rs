//! The robot gateway service (docs/design.md, "Services and how a mission flows";
//! docs/gateway.md): the one door to every robot.
//!
//! Top-down: `main.rs` (config, serve), [`grpc`] (the adapter) and [`convert`], then the
//! domain: [`hub`] (the robots), [`robot`] (one robot's link supervisor, lease, watchdog
//! and state broadcast), [`lease`], [`watchdog`], [`auth`], the [`backend`] trait with
//! its simulator and ARCOS implementations, and the [`arcos`] protocol client.

pub mod arcos;
pub mod auth;
pub mod backend;
pub mod convert;
pub mod error;
pub mod fleet;
pub mod grpc;
pub mod hub;
pub mod lease;
pub mod robot;
pub mod settings;
pub mod state;
pub mod watchdog;

/// Default port (docs/design.md, "Conventions").
pub const DEFAULT_PORT: u16 = 50054;
