//! The controller's own settings (the `[controller]` table).
//!
//! ```toml
//! [controller]
//! gateway_address = "127.0.0.1:50054"   # where Follow finds the robots
//! gateway_token = ""                    # bearer token (role pilot); empty sends none
//! gateway_tls = { ca = "ca.pem", cert = "controller.pem", key = "controller.key" }  # optional
//! max_follows = 1000                    # concurrent Follows; more are RESOURCE_EXHAUSTED
//! holder = "rumbo-controller"           # lease holder name (the robot id is appended)
//! lease_ttl = 2.0                       # s, renewed by every command
//! recording_dir = ""                    # Follow's recording_path names go here; empty: off
//! ```
//!
//! Environment: `RUMBO_CONTROLLER_GATEWAY_ADDRESS`, `RUMBO_CONTROLLER_GATEWAY_TOKEN`,
//! `RUMBO_CONTROLLER_RECORDING_DIR`, …

use rumbo_kit::client::ClientTls;
use rumbo_kit::config::{ConfigError, ServiceConfig};
use serde::{Deserialize, Serialize};

/// `[controller]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSettings {
    /// Where `Follow` finds the robot gateway (`host:port` or a URI).
    pub gateway_address: String,
    /// Bearer token for the gateway (role pilot); empty sends none.
    pub gateway_token: String,
    /// TLS towards the gateway (empty: plaintext); see rumbo-kit's `ClientTls`.
    pub gateway_tls: ClientTls,
    /// How many `Follow`s may run at once; more are answered RESOURCE_EXHAUSTED.
    pub max_follows: usize,
    /// The lease holder name shown to other pilots (`<holder>/<robot id>`).
    pub holder: String,
    /// Time to live of the lease (s, in (0, 3600]); every command renews it.
    pub lease_ttl: f64,
    /// The directory a Follow's `recording_path` (a plain relative name) is written into,
    /// created at start if missing; empty (the default): the controller records nothing
    /// and refuses requests that ask it to (docs/tools.md, "Server-side recordings").
    pub recording_dir: String,
}

impl Default for ControllerSettings {
    fn default() -> Self {
        Self {
            gateway_address: "127.0.0.1:50054".into(),
            gateway_token: String::new(),
            gateway_tls: ClientTls::default(),
            max_follows: 1000,
            holder: "rumbo-controller".into(),
            lease_ttl: 2.0,
            recording_dir: String::new(),
        }
    }
}

impl ServiceConfig for ControllerSettings {
    fn validate(&self) -> Result<(), ConfigError> {
        rumbo_kit::client::validate_peer(
            &self.gateway_address,
            "gateway_address",
            &self.gateway_tls,
            "gateway_tls",
        )?;
        if self.gateway_token.chars().any(|c| !c.is_ascii_graphic()) {
            return Err(ConfigError::new(
                "gateway_token",
                "must be printable ASCII without spaces",
            ));
        }
        if self.max_follows == 0 || self.max_follows > 100_000 {
            return Err(ConfigError::new(
                "max_follows",
                format!("{}: must be between 1 and 100000", self.max_follows),
            ));
        }
        if self.holder.is_empty() || self.holder.len() > 64 {
            return Err(ConfigError::new(
                "holder",
                format!("{:?}: 1-64 characters", self.holder),
            ));
        }
        if !(self.lease_ttl.is_finite() && self.lease_ttl > 0.0 && self.lease_ttl <= 3600.0) {
            return Err(ConfigError::new(
                "lease_ttl",
                format!("{}: must be in (0, 3600] s", self.lease_ttl),
            ));
        }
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
    fn defaults_are_valid_and_bad_values_name_the_setting() {
        ControllerSettings::default().validate().unwrap();
        let cases = [
            (
                ControllerSettings {
                    max_follows: 0,
                    ..Default::default()
                },
                "max_follows",
            ),
            (
                ControllerSettings {
                    lease_ttl: -1.0,
                    ..Default::default()
                },
                "lease_ttl",
            ),
            (
                ControllerSettings {
                    gateway_token: "a b".into(),
                    ..Default::default()
                },
                "gateway_token",
            ),
            (
                ControllerSettings {
                    gateway_address: "http://[::1".into(),
                    ..Default::default()
                },
                "gateway_address",
            ),
            (
                ControllerSettings {
                    recording_dir: "a\0b".into(),
                    ..Default::default()
                },
                "recording_dir",
            ),
        ];
        for (s, field) in cases {
            assert_eq!(s.validate().unwrap_err().field, field);
        }
    }
}
