//! The navigator service (thesis section 2.7, annex C; docs/design.md, "Services and how a
//! mission flows"):
//! time-parametrised, limit-respecting, collision-checked references.

pub mod convert;
pub mod error;
pub mod grpc;
pub mod navigator;
pub mod settings;

/// Default port (docs/design.md, "Contract decisions").
pub const DEFAULT_PORT: u16 = 50052;
