//! The planner's own settings (the `[planner]` table).

use std::path::PathBuf;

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
        Ok(())
    }
}
