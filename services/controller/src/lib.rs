//! The controller service (DESIGN.md section 2): the pilot of thesis sections 2.5-2.6.
//!
//! Domain modules, named after their mathematics: [`potential`] (2.22)-(2.29),
//! [`de_luca`] (2.30)-(2.32), [`open_loop`] (2.21), [`kanayama`] (Kanayama et al. 1990),
//! their common vocabulary and the pure step function in [`law`], and the closed loop
//! against a simulated robot in [`closed_loop`] (the thesis's experiments E1/E2). `Follow`,
//! the closed loop through the robot gateway, is the pure cycle of [`follow`] driven by
//! [`fleet`] (one task per Follow, bounded, one shared gateway channel; real-time robots
//! share one batched ControlFleet stream, [`fleet_link`], and are stepped together, one
//! pass per period on one thread, by [`pacer`]). The gRPC adapter
//! is [`grpc`] with [`convert`] and [`error`]; the `[controller]` settings are [`settings`].

// TODO(#16 lints phase 2): document the public items (54 warnings), then drop this allow.
#![allow(missing_docs)]

pub mod closed_loop;
pub mod convert;
pub mod de_luca;
pub mod error;
pub mod fleet;
pub mod fleet_link;
pub mod follow;
pub mod grpc;
pub mod kanayama;
pub mod law;
pub mod open_loop;
pub mod pacer;
pub mod potential;
pub mod settings;

/// Default port (DESIGN.md section 3).
pub const DEFAULT_PORT: u16 = 50053;
