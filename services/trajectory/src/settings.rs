//! The navigator's own settings (the `[trajectory]` table).

use rumbo_kit::config::{ConfigError, ServiceConfig};
use serde::{Deserialize, Serialize};

/// `[trajectory]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectorySettings {
    /// Most samples one response may carry; requests that would produce more are
    /// INVALID_ARGUMENT.
    pub max_samples: usize,
    /// Accuracy of the certified clearance check (m).
    pub clearance_tolerance: f64,
}

impl Default for TrajectorySettings {
    fn default() -> Self {
        Self {
            max_samples: 1_000_000,
            clearance_tolerance: 1e-4,
        }
    }
}

impl ServiceConfig for TrajectorySettings {
    fn validate(&self) -> Result<(), ConfigError> {
        if self.max_samples < 2 || self.max_samples > 50_000_000 {
            return Err(ConfigError::new(
                "max_samples",
                format!("{}: must be between 2 and 50000000", self.max_samples),
            ));
        }
        if !(self.clearance_tolerance.is_finite()
            && self.clearance_tolerance > 0.0
            && self.clearance_tolerance <= 0.1)
        {
            return Err(ConfigError::new(
                "clearance_tolerance",
                format!("{}: must be in (0, 0.1] m", self.clearance_tolerance),
            ));
        }
        Ok(())
    }
}
