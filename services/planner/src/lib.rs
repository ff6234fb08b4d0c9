//! The mission planner service (thesis section 2.7): stored maps, configuration spaces
//! cached per (map version, footprint), shortest paths, and missions. Its design:
//! docs/planner.md.

pub mod cache;
pub mod compute;
pub mod convert;
pub mod error;
pub mod flight;
pub mod grpc;
pub mod maps;
pub mod mission;
pub mod planner;
pub mod settings;
pub mod space;
pub mod store;
pub mod wire;

/// Default port (docs/design.md, "Contract decisions").
pub const DEFAULT_PORT: u16 = 50051;

/// The health entry that follows the map store: SERVING while it answers (always for
/// files), NOT_SERVING while it does not; the server's own entry stays SERVING, since
/// plans on the maps loaded go on (docs/map-store.md).
pub const STORE_HEALTH: &str = "rumbo.planner.v1.PlannerService/store";
