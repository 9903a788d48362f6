//! Arguments and helpers several subcommands share.

use std::path::PathBuf;

use anyhow::Context;
use startrack::{Config, Sensor};

/// `--sensor S [--config FILE]`.
#[derive(clap::Args, Debug, Clone)]
pub struct SensorArgs {
    /// Sensor preset: `cube1` or `d435i`.
    #[arg(long, value_parser = parse_sensor)]
    pub sensor: Sensor,
    /// TOML file whose keys override the preset.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

impl SensorArgs {
    /// The preset with the file's overrides, validated.
    pub fn load(&self) -> anyhow::Result<Config> {
        Config::load(self.sensor, self.config.as_deref())
            .with_context(|| format!("loading the {} configuration", self.sensor))
    }
}

/// Parses a sensor name for clap.
pub fn parse_sensor(s: &str) -> Result<Sensor, String> {
    s.parse()
        .map_err(|e: startrack::config::ConfigError| e.to_string())
}
