//! The gateway's callers: rumbo-kit's one authentication scheme (`rumbo_kit::auth`,
//! docs/security.md), re-exported where the gateway's modules use it.

pub use rumbo_kit::auth::{AuthError, Authenticator, Principal, Role};
