//! The trajectory service (DESIGN.md section 2).

pub mod grpc;

/// Default port (DESIGN.md section 3).
pub const DEFAULT_PORT: u16 = 50052;
