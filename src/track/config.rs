//! Tracker configuration (filled in by the tracker work).

use serde::{Deserialize, Serialize};

use crate::config::ConfigError;

/// Tracker parameters.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {}

impl TrackerConfig {
    /// Checks every range once; the error names the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        Ok(())
    }
}
