//! The controller service (DESIGN.md section 2): the pilot of thesis sections 2.5-2.6.
//!
//! Domain modules, named after their mathematics: [`potential`] (2.22)-(2.29),
//! [`de_luca`] (2.30)-(2.32), [`open_loop`] (2.21), [`kanayama`] (Kanayama et al. 1990),
//! their common vocabulary and the pure step function in [`law`], and the closed loop
//! against a simulated robot in [`closed_loop`] (the thesis's experiments E1/E2). The gRPC
//! adapter is [`grpc`] with [`convert`] and [`error`].

pub mod closed_loop;
pub mod convert;
pub mod de_luca;
pub mod error;
pub mod grpc;
pub mod kanayama;
pub mod law;
pub mod open_loop;
pub mod potential;

/// Default port (DESIGN.md section 3).
pub const DEFAULT_PORT: u16 = 50053;
