//! The mission planner service (thesis section 2.7): stored maps, configuration spaces
//! cached per (map version, footprint), shortest paths, and missions. Its design:
//! docs/planner.md.

pub mod cache;
pub mod compute;
pub mod convert;
// TODO(#16 lints phase 2): error.rs (9 warnings) is documented with the error-type rework
// of #16 that owns the services' error.rs files; drop this allow when it lands.
#[allow(missing_docs)]
pub mod error;
pub mod grpc;
pub mod maps;
pub mod mission;
pub mod planner;
pub mod settings;
pub mod store;
pub mod wire;

/// Default port (docs/design.md, "Contract decisions").
pub const DEFAULT_PORT: u16 = 50051;
