//! `startrack info INPUT [--topic NAME]`: what a recording, a frames directory or a cloud file holds.
//!
//! Prints the input's `describe()` lines as `key: value` (format, frames, where stamps come from,
//! fields; for one cloud file its finite point count and, when organized, `width x height`).

use std::path::PathBuf;

use anyhow::Context;
use startrack::io::OpenOptions;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A directory of .pcd/.ply frames, a directory holding a frames/ folder, a .pcd/.ply file, or a
    /// recording.
    pub input: PathBuf,
    /// The topic to describe in a bag (default: the only point-cloud topic); a librealsense stream
    /// may be named by its prefix, `/device_0/sensor_0/Depth_0`.
    #[arg(long, value_name = "NAME")]
    pub topic: Option<String>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let options = OpenOptions {
        topic: args.topic,
        ..OpenOptions::default()
    };
    // The error already names the path.
    let source = startrack::io::open(&args.input, &options).context("startrack info")?;
    for (key, value) in source.describe() {
        outln!("{key}: {value}");
    }
    Ok(())
}
