//! The planner's own settings (the `[planner]` table).
//!
//! The mission clients (trajectory, controller, gateway) are plaintext unless their address
//! is `https://` or their `*_tls` table is set:
//!
//! ```toml
//! [planner]
//! gateway_address = "gateway.lab:50054"
//! gateway_tls = { ca = "ca.pem", domain = "gateway.lab", cert = "planner.pem", key = "planner.key" }
//! ```
//!
//! `recording_dir` (env `RUMBO_PLANNER_RECORDING_DIR`): where a Navigate's `recording_path`
//! (a plain relative name) is written; empty, the default, records nothing.

use std::path::PathBuf;

use rumbo_kit::client::ClientTls;
use rumbo_kit::config::{ConfigError, ServiceConfig};
use serde::{Deserialize, Serialize};

/// The largest `max_map_vertices` accepted: ten times the default (the visibility graph of
/// a million vertices would not fit in memory).
pub const MAX_MAP_VERTICES_LIMIT: usize = 10 * crate::planner::DEFAULT_MAX_MAP_VERTICES;

/// `[planner]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// Where stored maps are kept (one JSON file per map, written atomically). Empty keeps
    /// maps in memory only (they are lost on restart).
    pub data_dir: String,
    /// How many configuration spaces (grown obstacles + visibility graph per map version
    /// and footprint) are kept for repeated plans.
    pub cache_capacity: usize,
    /// Where `Navigate` finds the navigator (`host:port` or a URI).
    pub trajectory_address: String,
    /// TLS to the navigator (`ca`, `domain`, `cert`, `key`); empty: plaintext.
    pub trajectory_tls: ClientTls,
    /// Where `Navigate` finds the pilot.
    pub controller_address: String,
    /// TLS to the pilot; empty: plaintext.
    pub controller_tls: ClientTls,
    /// Where `Navigate` reads the robot's pose.
    pub gateway_address: String,
    /// TLS to the gateway; empty: plaintext.
    pub gateway_tls: ClientTls,
    /// Bearer token for the gateway (role observer at least); empty sends none.
    pub gateway_token: String,
    /// How many times `Navigate` re-plans from where the robot is when the pilot aborts for
    /// deviation (a request may ask for another number).
    pub max_replans: u32,
    /// The directory a Navigate's `recording_path` (a plain relative name) is written
    /// into, created at start if missing; empty (the default): the planner records nothing
    /// and refuses requests that ask it to (docs/tools.md, "Server-side recordings").
    pub recording_dir: String,
    /// The most vertices (bounds and obstacles) a map may have; `PutMap`, `Plan` and
    /// `Navigate` refuse a larger one with RESOURCE_EXHAUSTED (a build's time grows with
    /// the square of the vertices: docs/planner.md, "Callers who leave").
    pub max_map_vertices: usize,
    /// Where maps are kept (`[planner.store]`): JSON files in `data_dir` (the default) or
    /// etcd, shared by every replica (docs/map-store.md).
    pub store: StoreSettings,
}

/// Which kind of map store (`planner.store.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StoreKind {
    /// One JSON file per map in `planner.data_dir` (memory only if it is empty).
    #[default]
    Files,
    /// etcd (v3 API) at `planner.store.endpoints`, shared and watched by every replica.
    Etcd,
}

/// `[planner.store]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StoreSettings {
    /// `files` (the default) or `etcd`.
    pub kind: StoreKind,
    /// etcd's client URLs (`http://host:2379`, or `https://` with `tls`).
    pub endpoints: Vec<String>,
    /// Every key of the store is under this prefix.
    pub prefix: String,
    /// TLS to etcd (`ca`, `domain`, `cert`, `key`); a client certificate is how the
    /// planner authenticates (etcd takes its common name as the user).
    pub tls: ClientTls,
    /// How long one request to the store may take (s).
    pub timeout: f64,
    /// Start with no maps, and keep trying, when the store does not answer at start
    /// (otherwise the planner exits 64 naming `planner.store.endpoints`).
    pub start_degraded: bool,
}

impl Default for StoreSettings {
    fn default() -> Self {
        Self {
            kind: StoreKind::Files,
            endpoints: vec!["http://127.0.0.1:2379".into()],
            prefix: "/rumbo/maps/".into(),
            tls: ClientTls::default(),
            timeout: 5.0,
            start_degraded: false,
        }
    }
}

impl StoreSettings {
    fn validate(&self) -> Result<(), ConfigError> {
        if self.kind != StoreKind::Etcd {
            return Ok(());
        }
        if self.endpoints.is_empty() {
            return Err(ConfigError::new(
                "store.endpoints",
                "is empty: etcd's client URLs are needed with store.kind = \"etcd\"",
            ));
        }
        for endpoint in &self.endpoints {
            rumbo_kit::client::validate_peer(endpoint, "store.endpoints", &self.tls, "store.tls")?;
        }
        if self.prefix.is_empty() {
            return Err(ConfigError::new("store.prefix", "must not be empty"));
        }
        if !(self.timeout.is_finite() && self.timeout > 0.0 && self.timeout <= 600.0) {
            return Err(ConfigError::new(
                "store.timeout",
                format!("{}: must be between 0 and 600 s", self.timeout),
            ));
        }
        Ok(())
    }
}

/// How an operator turns the planner's recordings on (named when a request asks for one
/// while they are off).
pub const RECORDING_SETTING: &str = "planner.recording_dir (env RUMBO_PLANNER_RECORDING_DIR)";

impl Default for PlannerSettings {
    fn default() -> Self {
        let state = std::env::var_os("XDG_STATE_HOME")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/state")));
        let data_dir = state
            .map(|s| s.join("rumbo/planner/maps").display().to_string())
            .unwrap_or_default();
        Self {
            data_dir,
            cache_capacity: 32,
            trajectory_address: "127.0.0.1:50052".into(),
            trajectory_tls: ClientTls::default(),
            controller_address: "127.0.0.1:50053".into(),
            controller_tls: ClientTls::default(),
            gateway_address: "127.0.0.1:50054".into(),
            gateway_tls: ClientTls::default(),
            gateway_token: String::new(),
            max_replans: 1,
            recording_dir: String::new(),
            max_map_vertices: crate::planner::DEFAULT_MAX_MAP_VERTICES,
            store: StoreSettings::default(),
        }
    }
}

impl ServiceConfig for PlannerSettings {
    fn validate(&self) -> Result<(), ConfigError> {
        if self.cache_capacity == 0 || self.cache_capacity > 100_000 {
            return Err(ConfigError::new(
                "cache_capacity",
                format!("{}: must be between 1 and 100000", self.cache_capacity),
            ));
        }
        for (field, address, tls_field, tls) in [
            (
                "trajectory_address",
                &self.trajectory_address,
                "trajectory_tls",
                &self.trajectory_tls,
            ),
            (
                "controller_address",
                &self.controller_address,
                "controller_tls",
                &self.controller_tls,
            ),
            (
                "gateway_address",
                &self.gateway_address,
                "gateway_tls",
                &self.gateway_tls,
            ),
        ] {
            rumbo_kit::client::validate_peer(address, field, tls, tls_field)?;
        }
        if !(1..=MAX_MAP_VERTICES_LIMIT).contains(&self.max_map_vertices) {
            return Err(ConfigError::new(
                "max_map_vertices",
                format!(
                    "{}: must be between 1 and {MAX_MAP_VERTICES_LIMIT}",
                    self.max_map_vertices
                ),
            ));
        }
        if self.max_replans > 100 {
            return Err(ConfigError::new(
                "max_replans",
                format!("{}: at most 100", self.max_replans),
            ));
        }
        self.store.validate()?;
        if self.recording_dir.contains('\0') {
            return Err(ConfigError::new(
                "recording_dir",
                "must not contain a NUL character",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vertex_bound_defaults_to_a_building_floor_and_is_checked() {
        let settings = PlannerSettings::default();
        assert_eq!(settings.max_map_vertices, 100_000);
        assert!(settings.validate().is_ok());
        for bad in [0, MAX_MAP_VERTICES_LIMIT + 1] {
            let err = PlannerSettings {
                max_map_vertices: bad,
                ..PlannerSettings::default()
            }
            .validate()
            .unwrap_err();
            assert_eq!(err.field, "max_map_vertices");
            assert!(err.message.starts_with(&format!("{bad}: ")), "{err}");
        }
    }

    #[test]
    fn an_etcd_store_needs_endpoints_a_prefix_and_a_sane_timeout() {
        let etcd = |store: StoreSettings| PlannerSettings {
            store: StoreSettings {
                kind: StoreKind::Etcd,
                ..store
            },
            ..PlannerSettings::default()
        };
        assert!(etcd(StoreSettings::default()).validate().is_ok());
        for (store, field) in [
            (
                StoreSettings {
                    endpoints: vec![],
                    ..StoreSettings::default()
                },
                "store.endpoints",
            ),
            (
                StoreSettings {
                    endpoints: vec!["not a url at all".into()],
                    ..StoreSettings::default()
                },
                "store.endpoints",
            ),
            (
                StoreSettings {
                    prefix: String::new(),
                    ..StoreSettings::default()
                },
                "store.prefix",
            ),
            (
                StoreSettings {
                    timeout: f64::NAN,
                    ..StoreSettings::default()
                },
                "store.timeout",
            ),
        ] {
            let err = etcd(store).validate().unwrap_err();
            assert_eq!(err.field, field, "{err}");
        }
        // The file store ignores the etcd settings.
        let files = PlannerSettings {
            store: StoreSettings {
                endpoints: vec![],
                ..StoreSettings::default()
            },
            ..PlannerSettings::default()
        };
        assert!(files.validate().is_ok());
    }
}
