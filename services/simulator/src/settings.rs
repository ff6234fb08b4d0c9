//! The simulator's own settings (the `[simulator]` table).

use rumbo_kit::config::{ConfigError, ServiceConfig};
use serde::{Deserialize, Serialize};

use crate::world::WorldConfig;

/// `[simulator]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulatorSettings {
    /// Rate at which the one ticker task advances every real-time robot, Hz (1-1000).
    pub tick_hz: f64,
    /// Rate of the ODOMETRY (and TRUTH) observations of real-time robots, Hz (0 < rate
    /// <= tick_hz).
    pub odometry_hz: f64,
    /// Observation batches buffered per Connect stream; a stream that falls further
    /// behind loses observations (real time, or another stream's lock-step answers).
    pub subscriber_buffer: usize,
    /// Most robots one simulator holds.
    pub max_robots: usize,
}

impl Default for SimulatorSettings {
    fn default() -> Self {
        Self {
            tick_hz: 100.0,
            odometry_hz: 10.0,
            subscriber_buffer: 256,
            max_robots: 100_000,
        }
    }
}

impl SimulatorSettings {
    /// The world's configuration from these settings.
    pub fn world(&self) -> WorldConfig {
        WorldConfig {
            odometry_hz: self.odometry_hz,
            subscriber_buffer: self.subscriber_buffer,
            max_robots: self.max_robots,
        }
    }
}

impl ServiceConfig for SimulatorSettings {
    fn validate(&self) -> Result<(), ConfigError> {
        if !(self.tick_hz.is_finite() && (1.0..=1000.0).contains(&self.tick_hz)) {
            return Err(ConfigError::new(
                "tick_hz",
                format!("{}: must be between 1 and 1000", self.tick_hz),
            ));
        }
        if !(self.odometry_hz.is_finite()
            && self.odometry_hz > 0.0
            && self.odometry_hz <= self.tick_hz)
        {
            return Err(ConfigError::new(
                "odometry_hz",
                format!(
                    "{}: must be > 0 and <= tick_hz ({})",
                    self.odometry_hz, self.tick_hz
                ),
            ));
        }
        if self.subscriber_buffer == 0 || self.subscriber_buffer > 1 << 20 {
            return Err(ConfigError::new(
                "subscriber_buffer",
                format!("{}: must be between 1 and 1048576", self.subscriber_buffer),
            ));
        }
        if self.max_robots == 0 {
            return Err(ConfigError::new("max_robots", "0: must be at least 1"));
        }
        Ok(())
    }
}
