//! `startrack detect INPUT --sensor S [--config FILE] --out DIR [--topic NAME]`: the paper's detector
//! over every frame of a recording -> DIR/detections.csv, and a one-line summary.
//!
//! The ground plane is fitted on the first frame (paper Algorithm 1, initialisation); each frame then
//! gives one row. On an error the rows written so far are flushed before the error is reported.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Context;
use startrack::detect::Detector;
use startrack::io::detections::DetectionsWriter;
use startrack::io::{OpenOptions, open_input};

use super::common::SensorArgs;
use super::pipeline::init_detector;

#[derive(clap::Args, Debug)]
pub struct Args {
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

pub fn run(args: Args) -> anyhow::Result<()> {
    let config = args.sensor.load()?;
    let options = OpenOptions {
        rate_hz: config.sensor.rate_hz,
        topic: args.topic.clone(),
    };
    let source = open_input(&args.input, &options)
        .with_context(|| format!("opening {}", args.input.display()))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let csv_path = args.out.join("detections.csv");
    let mut writer = DetectionsWriter::create(&csv_path)?;

    let progress = if std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_message("detecting");
        Some(bar)
    } else {
        None
    };
    let mut detector: Option<Detector> = None;
    let (mut frames, mut detected) = (0usize, 0usize);
    let result = (|| -> anyhow::Result<()> {
        for (index, frame) in source.enumerate() {
            let frame = frame
                .with_context(|| format!("reading frame {index} of {}", args.input.display()))?;
            let d = match &mut detector {
                Some(d) => d,
                None => detector.insert(init_detector(&config, &frame, index)?),
            };
            let result = d.detect(&frame.cloud);
            writer.write_row(index, frame.stamp_s, result.detection.as_ref())?;
            frames += 1;
            detected += usize::from(result.detection.is_some());
            if let Some(bar) = &progress {
                bar.set_message(format!("frame {frames}, detected {detected}"));
                bar.tick();
            }
        }
        Ok(())
    })();
    if let Some(bar) = &progress {
        bar.finish_and_clear();
    }
    // Keep what was written even when a later frame failed.
    let flushed = writer.flush();
    result?;
    flushed?;
    let percent = if frames > 0 {
        100.0 * detected as f64 / frames as f64
    } else {
        0.0
    };
    println!(
        "frames: {frames}, detected: {detected} ({percent:.1} %) -> {}",
        csv_path.display()
    );
    Ok(())
}
