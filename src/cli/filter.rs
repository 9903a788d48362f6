//! `startrack filter MEASUREMENTS.csv --out DIR [--config FILE] [--preset paper|reference]`: the
//! GP-EOT tracker alone on 2D contour points (`frame,stamp_s,x_m,y_m`, one row per point, frames in
//! order), writing DIR/tracks.csv — for people who bring their own detector, and for comparing with
//! other implementations. The prior extent is the shipped TurtleBot 4's.
//!
//! Rows start at the first listed frame. Frames with no rows between two listed frame numbers are
//! frames without detection (the tracker coasts); their stamps are interpolated linearly between the
//! listed frames around them.

use std::path::PathBuf;

use anyhow::Context;
use startrack::Config;
use startrack::runfiles::{MeasurementReader, TracksWriter};
use startrack::{RobotModel, Sensor};
use startrack::{TrackStatus, Tracker};
use startrack::{TrackerConfig, TrackerPreset};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// CSV of contour points: `frame,stamp_s,x_m,y_m`, one row per point, frames in order.
    pub measurements: PathBuf,
    /// Output directory (created if needed) for tracks.csv.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// TOML as `startrack config` prints it: its `[tracker]` table overrides the preset (the other
    /// tables are checked but unused).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Tracker preset: `paper` (default) or `reference` (zero-mean GP, one EKF step).
    #[arg(long, default_value = "paper", value_parser = parse_preset)]
    pub preset: TrackerPreset,
}

fn parse_preset(s: &str) -> Result<TrackerPreset, String> {
    s.parse().map_err(|e: startrack::ConfigError| e.to_string())
}

/// The preset's tracker configuration with the file's `[tracker]` keys over it, validated (the
/// file's other tables are checked over the Cube 1 preset, as `Config::load` checks them).
fn load_tracker_config(
    preset: TrackerPreset,
    file: Option<&std::path::Path>,
) -> anyhow::Result<TrackerConfig> {
    let mut base = Config::preset(Sensor::Cube1);
    base.tracker = preset.config();
    Ok(Config::load_over(base, file)?.tracker)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let config = load_tracker_config(args.preset, args.config.as_deref())?;
    let mut tracker =
        Tracker::new(&config, &RobotModel::turtlebot4()).context("building the tracker")?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let tracks_path = args.out.join("tracks.csv");
    let mut writer = TracksWriter::create(&tracks_path, config.test_angle_count())
        .with_context(|| format!("creating {}", tracks_path.display()))?;
    let reader = MeasurementReader::open(&args.measurements)?;

    let (mut frames, mut tracking, mut failures) = (0usize, 0usize, 0usize);
    let mut previous: Option<(usize, f64)> = None;
    for item in reader {
        let measured = item?;
        // Frames without rows between the previous listed frame and this one: no detection.
        if let Some((f0, t0)) = previous {
            let span = (measured.frame - f0) as f64;
            for gap in f0 + 1..measured.frame {
                let stamp_s = t0 + (measured.stamp_s - t0) * (gap - f0) as f64 / span;
                let out = tracker.step(gap, stamp_s, None)?;
                writer
                    .write(&out)
                    .with_context(|| format!("writing {}", tracks_path.display()))?;
                frames += 1;
            }
        }
        let out = tracker.step(measured.frame, measured.stamp_s, Some(&measured.points))?;
        if out.status == TrackStatus::Tracking {
            tracking += 1;
        }
        if let Some(e) = &out.failure {
            failures += 1;
            eprintln!("startrack: frame {}: track restarted: {e}", measured.frame);
        }
        writer
            .write(&out)
            .with_context(|| format!("writing {}", tracks_path.display()))?;
        frames += 1;
        previous = Some((measured.frame, measured.stamp_s));
    }
    writer
        .flush()
        .with_context(|| format!("writing {}", tracks_path.display()))?;
    outln!(
        "{frames} frames, {tracking} tracked, {failures} filter failures -> {}",
        tracks_path.display()
    );
    Ok(())
}
