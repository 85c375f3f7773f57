//! The whole configuration of foresee: one TOML section per crate. Each section's type is
//! owned by its crate and documents every field (unit, default, source).

use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Every configurable parameter, by section.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Dataset layout options.
    pub dataset: DatasetConfig,
    /// Simulator: crowd, robot, odometry, tour, flow fields (`foresee-sim`).
    pub sim: foresee_sim::SimConfig,
    /// Lidar model (`foresee-lidar`); preset `sim32`, the paper's simulated sensor.
    pub lidar: foresee_lidar::LidarConfig,
}

/// Dataset options.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DatasetConfig {
    /// Frames per second of the lidar sessions (Hz). Default 10 (the paper's sensor).
    pub frame_rate_hz: f64,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        DatasetConfig { frame_rate_hz: 10.0 }
    }
}

impl Config {
    /// Defaults, overridden by a TOML file if given.
    pub fn resolve(file: Option<&Path>) -> Result<Config> {
        Ok(match file {
            Some(path) => foresee_io::config::load_toml(path)?,
            None => Config::default(),
        })
    }
}
