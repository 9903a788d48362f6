//! `startrack track INPUT --sensor S --out DIR`: detection and tracking over a recording ->
//! detections.csv, tracks.csv, summary.json, tracks.svg; `--truth` evaluates in the same run, `--mcap` writes the
//! points, tracks and contours for a viewer. With `--fusion FILE` (and `--input NAME=PATH`, repeated)
//! several sensors' recordings feed one track in the world frame (`track_fused`).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use startrack::RobotModel;
use startrack::eval::{self, EvalOptions};
use startrack::plot;
use startrack::runfiles;

use super::common::{InputArgs, SensorArgs, parse_sensor};
use super::eval::{RunFiles, TruthArgs, evaluate_files, format_alignment, metrics_json};
use super::run::{self, RunOptions};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A directory of .pcd/.ply frames (or one holding `frames/`), or a single recording file.
    #[arg(required_unless_present = "fusion")]
    pub input: Option<PathBuf>,
    /// Sensor preset: `cube1` or `d435i`.
    #[arg(long, value_parser = parse_sensor, required_unless_present = "fusion")]
    pub sensor: Option<startrack::Sensor>,
    /// TOML file whose keys override the preset.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The point-cloud topic to read from a bag (default: the only one); a librealsense stream
    /// may be named by its prefix, `/device_0/sensor_0/Depth_0`.
    #[arg(long, value_name = "NAME")]
    pub topic: Option<String>,
    /// Several sensors, one track in the world frame: the sensors, their presets and extrinsics
    /// (docs/fusion.md). Takes the place of INPUT and --sensor.
    #[arg(long, value_name = "FUSION.toml", conflicts_with_all = ["input", "sensor", "config", "topic", "mcap"])]
    pub fusion: Option<PathBuf>,
    /// With --fusion: sensor NAME's recording (overrides the file's `input`); repeated.
    #[arg(long = "input", value_name = "NAME=PATH", requires = "fusion")]
    pub inputs: Vec<String>,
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

impl Args {
    /// The single-sensor input (`None` with --fusion).
    fn single(&self) -> Option<InputArgs> {
        Some(InputArgs {
            input: self.input.clone()?,
            sensor: SensorArgs {
                sensor: self.sensor?,
                config: self.config.clone(),
            },
            out: self.out.clone(),
            topic: self.topic.clone(),
        })
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let Some(input) = args.single() else {
        let fusion = args
            .fusion
            .as_deref()
            .context("give INPUT --sensor S, or --fusion FILE")?;
        if args.truth.is_some() || args.poses.is_poses() {
            anyhow::bail!(
                "--truth is not supported with --fusion (the fused track is in the world frame)"
            );
        }
        return super::track_fused::run(fusion, &args.inputs, &args.out, args.threads);
    };
    let (config, source) = input.open()?;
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
        Some(None) => Some(find_truth(&input.input)?),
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
        out: &input.out,
        mcap: args.mcap.clone(),
        keep_cloud_from: None,
    };
    let result = run::run(source, &config, &robot, &run_options, |i| {
        if let Some(bar) = &bar {
            bar.set_position(i as u64 + 1);
        }
    })
    .with_context(|| format!("tracking {}", input.input.display()));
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
        input.out.display()
    );
    let Some(truth) = truth else {
        return write_figure(&input, &result.contours, &[], &robot);
    };
    let files = RunFiles {
        truth: &truth,
        tracks: &input.out.join("tracks.csv"),
        detections: Some(&input.out.join("detections.csv")),
        summary: Some(&input.out.join("summary.json")),
        poses: args.poses.is_poses().then_some(&args.poses),
    };
    let e = evaluate_files(
        &files,
        config.target.urdf.as_deref(),
        &EvalOptions::default(),
    )?;
    write_figure(&input, &result.contours, &e.truth, &robot)?;
    if let Some(a) = &e.alignment {
        out!("{}", format_alignment(a));
    }
    out!("{}", eval::format_metrics(&e.metrics));
    let path = input.out.join("eval.json");
    std::fs::write(&path, metrics_json(&e.metrics, e.alignment.as_ref())?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// `tracks.svg`: the estimated path and shapes (and the truth, when given) in the floor frame.
fn write_figure(
    args: &InputArgs,
    contours: &[Vec<[f64; 2]>],
    truth: &[runfiles::TruthRow],
    robot: &RobotModel,
) -> anyhow::Result<()> {
    let tracks = runfiles::read_tracks(&args.out.join("tracks.csv"))?;
    let measurements: Vec<plot::FramePoints> = contours
        .iter()
        .enumerate()
        .map(|(frame, points_m)| plot::FramePoints { frame, points_m })
        .collect();
    let title = format!("{}: {}", args.sensor.sensor, args.input.display());
    plot::plot_tracking(
        &args.out.join("tracks.svg"),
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
