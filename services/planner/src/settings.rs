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

use std::path::PathBuf;

use rumbo_kit::client::ClientTls;
use rumbo_kit::config::{ConfigError, ServiceConfig};
use serde::{Deserialize, Serialize};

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
}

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
        if self.max_replans > 100 {
            return Err(ConfigError::new(
                "max_replans",
                format!("{}: at most 100", self.max_replans),
            ));
        }
        Ok(())
    }
}
