//! Arguments and helpers several subcommands share.

use std::path::PathBuf;

use anyhow::Context;
use startrack::io::{FrameSource, OpenOptions};
use startrack::{Config, Sensor};

/// `INPUT --sensor S [--config FILE] --out DIR [--topic NAME]`: what `detect` and `track` read and
/// where they write.
#[derive(clap::Args, Debug, Clone)]
pub struct InputArgs {
    /// A directory of .pcd/.ply frames (or one holding `frames/`), or a single recording file.
    pub input: PathBuf,
    #[command(flatten)]
    pub sensor: SensorArgs,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The point-cloud topic to read from a bag (default: the only one); a librealsense stream
    /// may be named by its prefix, `/device_0/sensor_0/Depth_0`.
    #[arg(long, value_name = "NAME")]
    pub topic: Option<String>,
}

impl InputArgs {
    /// The configuration, and the input opened as a stream of frames.
    pub fn open(&self) -> anyhow::Result<(Config, Box<dyn FrameSource>)> {
        let config = self.sensor.load()?;
        let options = OpenOptions {
            rate_hz: config.sensor.rate_hz,
            topic: self.topic.clone(),
        };
        let source = startrack::io::open(&self.input, &options)
            .with_context(|| format!("opening {}", self.input.display()))?;
        Ok((config, source))
    }
}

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
    s.parse().map_err(|e: startrack::ConfigError| e.to_string())
}
