//! `startrack track INPUT --sensor S --out DIR`: detection and tracking over a recording ->
//! detections.csv, tracks.csv, summary.json, tracks.svg; `--truth` evaluates in the same run, `--mcap` writes the
//! points, tracks and contours for a viewer.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use startrack::RobotModel;
use startrack::eval::{self, EvalOptions};
use startrack::plot;
use startrack::runfiles;

use super::common::InputArgs;
use super::eval::{RunFiles, TruthArgs, evaluate_files, format_alignment, metrics_json};
use super::run::{self, RunOptions};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
    /// Evaluate against the truth: `--truth=CSV`, or `--truth` alone for the truth.csv in INPUT (or
    /// beside its frames folder); `--truth=REC --truth-topic /odom` for a recording's poses, aligned
    /// to the tracks. The value needs the `=`, so `--truth INPUT` reads INPUT.
    #[arg(long, value_name = "CSV|REC", num_args = 0..=1, require_equals = true)]
    pub truth: Option<Option<PathBuf>>,
    #[command(flatten)]
    pub poses: TruthArgs,
    /// Also write the input points (in the floor frame), each track (`nav_msgs/msg/Odometry` on
    /// /startrack/track) and its contour (`geometry_msgs/msg/PolygonStamped` on /startrack/contour).
    #[arg(long, value_name = "OUT.mcap")]
    pub mcap: Option<PathBuf>,
    /// 1: read, detect and track on one thread; 2: read the next frames on a second thread while
    /// the current one is detected and tracked (the same results).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub threads: u8,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (config, source) = args.input.open()?;
    // Two frames ahead at most: enough to hide a slow read, and bounded memory.
    let source: Box<dyn startrack::io::FrameSource> = match args.threads {
        1 => source,
        _ => Box::new(
            startrack::io::Prefetch::new(source, 2)
                .context("starting the reader thread (`--threads 1` reads on one thread)")?,
        ),
    };
    let truth = match &args.truth {
        None if args.poses.is_poses() => {
            anyhow::bail!("--truth-topic/--align need --truth=REC (the recording or CSV of poses)")
        }
        None => None,
        Some(None) if args.poses.is_poses() => {
            anyhow::bail!("--truth-topic/--align need the recording: --truth=REC")
        }
        Some(None) => Some(find_truth(&args.input.input)?),
        Some(Some(p)) => Some(p.clone()),
    };
    let robot = match &config.target.urdf {
        Some(urdf) => RobotModel::from_urdf_file(urdf)?,
        None => RobotModel::turtlebot4(),
    };
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_message("tracking");
        bar
    });
    let run_options = RunOptions {
        out: &args.input.out,
        mcap: args.mcap.clone(),
        keep_cloud_from: None,
    };
    let result = run::run(source, &config, &robot, &run_options, |i| {
        if let Some(bar) = &bar {
            bar.set_position(i as u64 + 1);
        }
    })
    .with_context(|| format!("tracking {}", args.input.input.display()));
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let result = result?;
    let s = &result.summary;
    outln!(
        "{} frames, robot detected in {} ({:.1} %), {:.2} ms per frame (median); wrote {}",
        s.frames.unwrap_or(0),
        s.detected_frames.unwrap_or(0),
        100.0 * s.detected_fraction.unwrap_or(0.0),
        s.ms_per_frame().unwrap_or(0.0),
        args.input.out.display()
    );
    let Some(truth) = truth else {
        return write_figure(&args, &result.contours, &[], &robot);
    };
    let files = RunFiles {
        truth: &truth,
        tracks: &args.input.out.join("tracks.csv"),
        detections: Some(&args.input.out.join("detections.csv")),
        summary: Some(&args.input.out.join("summary.json")),
        poses: args.poses.is_poses().then_some(&args.poses),
    };
    let e = evaluate_files(
        &files,
        config.target.urdf.as_deref(),
        &EvalOptions::default(),
    )?;
    write_figure(&args, &result.contours, &e.truth, &robot)?;
    if let Some(a) = &e.alignment {
        out!("{}", format_alignment(a));
    }
    out!("{}", eval::format_metrics(&e.metrics));
    let path = args.input.out.join("eval.json");
    std::fs::write(&path, metrics_json(&e.metrics, e.alignment.as_ref())?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// `tracks.svg`: the estimated path and shapes (and the truth, when given) in the floor frame.
fn write_figure(
    args: &Args,
    contours: &[Vec<[f64; 2]>],
    truth: &[runfiles::TruthRow],
    robot: &RobotModel,
) -> anyhow::Result<()> {
    let tracks = runfiles::read_tracks(&args.input.out.join("tracks.csv"))?;
    let measurements: Vec<plot::FramePoints> = contours
        .iter()
        .enumerate()
        .map(|(frame, points_m)| plot::FramePoints { frame, points_m })
        .collect();
    let title = format!(
        "{}: {}",
        args.input.sensor.sensor,
        args.input.input.display()
    );
    plot::plot_tracking(
        &args.input.out.join("tracks.svg"),
        &plot::TrackingFigure {
            title: &title,
            truth,
            tracks: &tracks,
            measurements: &measurements,
            robot,
            show_frames: &[],
            contour: EvalOptions::default().contour,
        },
    )?;
    Ok(())
}

/// truth.csv in INPUT, or beside the frames folder INPUT names.
fn find_truth(input: &Path) -> anyhow::Result<PathBuf> {
    let dir = if input.is_dir() {
        input
    } else {
        input.parent().unwrap_or(Path::new("."))
    };
    let candidates = [dir.join("truth.csv"), dir.join("../truth.csv")];
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .with_context(|| {
            format!(
                "--truth: no truth.csv in {} or its parent; give the file",
                dir.display()
            )
        })
}
