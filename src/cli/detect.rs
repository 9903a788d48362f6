//! `startrack detect INPUT --sensor S [--config FILE] --out DIR [--topic NAME]`: the paper's detector
//! over every frame of a recording -> DIR/detections.csv, and a one-line summary.
//!
//! The ground plane is fitted on the first frame (paper Algorithm 1, initialisation); each frame then
//! gives one row. On an error the rows written so far are flushed before the error is reported.

use std::io::IsTerminal;

use anyhow::Context;
use startrack::Pipeline;
use startrack::runfiles::DetectionsWriter;

use super::common::InputArgs;
use super::run::warn_about_meshes;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (config, source) = args.input.open()?;
    std::fs::create_dir_all(&args.input.out)
        .with_context(|| format!("creating {}", args.input.out.display()))?;
    let csv_path = args.input.out.join("detections.csv");
    let mut writer = DetectionsWriter::create(&csv_path)?;

    let progress = if std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_message("detecting");
        Some(bar)
    } else {
        None
    };
    let mut pipeline = Pipeline::detect_only(&config);
    let (mut frames, mut detected) = (0usize, 0usize);
    let result = (|| -> anyhow::Result<()> {
        for (index, frame) in source.enumerate() {
            let frame = frame.with_context(|| {
                format!("reading frame {index} of {}", args.input.input.display())
            })?;
            let out = pipeline.step(&frame, &mut ())?;
            if index == 0
                && let Some(d) = pipeline.detector()
            {
                warn_about_meshes(d);
            }
            writer.write_row(index, frame.stamp_s, out.robot_candidate())?;
            frames += 1;
            detected += usize::from(out.robot.is_some());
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
    outln!(
        "frames: {frames}, detected: {detected} ({percent:.1} %) -> {}",
        csv_path.display()
    );
    Ok(())
}
