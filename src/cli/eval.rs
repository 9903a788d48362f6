//! `startrack eval`: reads truth.csv, tracks.csv and optionally detections.csv and summary.json, prints
//! the metrics of `startrack::eval` and writes them as JSON when asked.
//!
//! With `--truth-topic` (or `--align`), the truth is a pose series instead: a recording's Odometry /
//! PoseStamped / PoseWithCovarianceStamped / TFMessage topic, or a `stamp_s,x_m,y_m[,heading_rad]`
//! CSV, aligned to the tracks (`startrack::eval::odometry`; docs/recordings.md, "Odometry as ground
//! truth"); the alignment is printed before the metrics and written as `alignment` in the JSON.
//!
//! The robot: `--robot URDF`, else the one `scenario.toml` beside truth.csv names (a top-level
//! `robot_urdf`, `urdf` or `robot` string, or `urdf` in a `[robot]` table; a relative path is taken
//! from the scenario's folder; `turtlebot4`, or a `…turtlebot4.urdf` not found there, names the shipped
//! model), else the shipped TurtleBot 4.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use startrack::RobotModel;
use startrack::eval::odometry::{self, AlignMode, AlignOptions, AlignmentReport};
use startrack::eval::{self, EvalOptions};
use startrack::io::poses::{self, PoseQuery};
use startrack::runfiles::{self, TrackRow};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Ground truth: the simulator's truth.csv, or with --truth-topic a recording (or with --align a
    /// CSV of poses).
    #[arg(long, value_name = "CSV|REC")]
    pub truth: PathBuf,
    #[command(flatten)]
    pub poses: TruthArgs,
    /// The tracker's tracks.csv.
    #[arg(long, value_name = "CSV")]
    pub tracks: PathBuf,
    /// The detector's detections.csv, for the detection rate.
    #[arg(long, value_name = "CSV")]
    pub detections: Option<PathBuf>,
    /// The robot's URDF (default: scenario.toml beside the truth, else the shipped TurtleBot 4).
    #[arg(long, value_name = "URDF")]
    pub robot: Option<PathBuf>,
    /// The run's summary.json, for the latency per frame.
    #[arg(long, value_name = "JSON")]
    pub summary: Option<PathBuf>,
    /// Also write the metrics to this JSON file.
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,
    /// Frames need at least this many robot points in the truth to count for the detection rate.
    #[arg(long, default_value_t = 50)]
    pub min_visible_points: usize,
    /// A detection matches when its box centre is within this distance of the true centre (m).
    #[arg(long, default_value_t = 0.25)]
    pub gate_m: f64,
}

/// How `--truth` is read when it is a pose series rather than the simulator's truth.csv.
#[derive(clap::Args, Debug, Clone)]
pub struct TruthArgs {
    /// Read the truth from this topic of the --truth recording (nav_msgs/Odometry,
    /// geometry_msgs/PoseStamped or PoseWithCovarianceStamped, tf2_msgs/TFMessage), aligned to the
    /// tracks.
    #[arg(long, value_name = "TOPIC")]
    pub truth_topic: Option<String>,
    /// For a /tf topic: the transform's parent frame (e.g. odom).
    #[arg(long, value_name = "FRAME")]
    pub truth_frame: Option<String>,
    /// For a /tf topic: the transform's child frame (e.g. base_link). For an Odometry topic that
    /// carries several bodies (the simulator's /truth with several robots: robot_0, robot_1, …):
    /// the child_frame_id of the one to read.
    #[arg(long, value_name = "FRAME")]
    pub truth_child_frame: Option<String>,
    /// How the truth poses meet the floor frame: se2 (one transform and clock offset, estimated;
    /// the default), none (already in the floor frame and clock), window (a transform per window
    /// of --window-s, and the drift rate). Given with a CSV, reads it as stamp_s,x_m,y_m[,heading_rad].
    #[arg(long, value_enum, value_name = "MODE")]
    pub align: Option<AlignArg>,
    /// The clock offset between truth and tracks is searched within ± this (s).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub max_time_offset: f64,
    /// --align window: the window length (s).
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub window_s: f64,
}

/// `--align` values.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlignArg {
    None,
    Se2,
    Window,
}

impl Default for TruthArgs {
    /// As the command line has it with none of these options given.
    fn default() -> Self {
        Self {
            truth_topic: None,
            truth_frame: None,
            truth_child_frame: None,
            align: None,
            max_time_offset: 1.0,
            window_s: 10.0,
        }
    }
}

impl TruthArgs {
    /// Whether the truth is a pose series (not the simulator's truth.csv).
    pub fn is_poses(&self) -> bool {
        self.truth_topic.is_some()
            || self.align.is_some()
            || self.truth_frame.is_some()
            || self.truth_child_frame.is_some()
    }

    fn options(&self) -> anyhow::Result<AlignOptions> {
        if !(self.max_time_offset.is_finite() && self.max_time_offset >= 0.0) {
            bail!(
                "--max-time-offset must be a number >= 0 (s), got {}",
                self.max_time_offset
            );
        }
        if !(self.window_s.is_finite() && self.window_s > 0.0) {
            bail!(
                "--window-s must be a positive number (s), got {}",
                self.window_s
            );
        }
        Ok(AlignOptions {
            mode: match self.align.unwrap_or(AlignArg::Se2) {
                AlignArg::None => AlignMode::None,
                AlignArg::Se2 => AlignMode::Se2,
                AlignArg::Window => AlignMode::Window,
            },
            max_time_offset_s: self.max_time_offset,
            window_s: self.window_s,
            ..AlignOptions::default()
        })
    }
}

/// The alignment as lines for people.
pub fn format_alignment(r: &AlignmentReport) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(out, "truth:                {}", r.source);
    let mode = match r.mode {
        AlignMode::None => "none (poses taken as floor frame and track clock)",
        AlignMode::Se2 => "se2 (one transform and clock offset for the run)",
        AlignMode::Window => "window (clock offset for the run, a transform per window)",
    };
    let _ = writeln!(out, "alignment:            {mode}");
    let _ = writeln!(
        out,
        "time offset:          {:+.4} s (truth time = track time + offset)",
        r.time_offset_s
    );
    let _ = writeln!(
        out,
        "floor_from_truth:     yaw {:+.3} deg, t ({:+.4}, {:+.4}) m",
        r.yaw_rad.to_degrees(),
        r.t_m[0],
        r.t_m[1]
    );
    let _ = writeln!(
        out,
        "residual:             {:.2} cm RMS over {} tracked positions",
        100.0 * r.residual_rms_m,
        r.pairs
    );
    let _ = writeln!(
        out,
        "truth frames:         {} ({} track rows outside the poses' span, left out); {:.2} m travelled",
        r.truth_frames, r.frames_outside, r.distance_m
    );
    if r.mode == AlignMode::Window {
        let drift = r.drift_rate.map_or_else(
            || "- (fewer than 2 full windows)".into(),
            |d| format!("{:.2} % of distance travelled", 100.0 * d),
        );
        let _ = writeln!(
            out,
            "drift rate:           {drift} ({} windows)",
            r.windows.len()
        );
    }
    out
}

/// The metrics as JSON, with the alignment when there is one.
pub fn metrics_json(
    metrics: &eval::Metrics,
    alignment: Option<&AlignmentReport>,
) -> anyhow::Result<String> {
    let mut value = serde_json::to_value(metrics).context("serialising the metrics")?;
    if let (Some(a), Some(map)) = (alignment, value.as_object_mut()) {
        map.insert(
            "alignment".into(),
            serde_json::to_value(a).context("serialising the alignment")?,
        );
    }
    Ok(serde_json::to_string_pretty(&value).context("serialising the metrics")? + "\n")
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.gate_m.is_finite() && args.gate_m > 0.0) {
        bail!("--gate-m must be a positive number, got {}", args.gate_m);
    }
    let options = EvalOptions {
        min_visible_points: args.min_visible_points,
        gate_m: args.gate_m,
        ..EvalOptions::default()
    };
    let files = RunFiles {
        truth: &args.truth,
        tracks: &args.tracks,
        detections: args.detections.as_deref(),
        summary: args.summary.as_deref(),
        poses: args.poses.is_poses().then_some(&args.poses),
    };
    let e = evaluate_files(&files, args.robot.as_deref(), &options)?;
    outln!("robot: {} ({})", e.robot.name, e.robot_source);
    if let Some(a) = &e.alignment {
        out!("{}", format_alignment(a));
    }
    out!("{}", eval::format_metrics(&e.metrics));
    if let Some(out) = &args.json {
        let text = metrics_json(&e.metrics, e.alignment.as_ref())?;
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
        outln!("wrote {}", out.display());
    }
    Ok(())
}

/// The files of one run to evaluate.
pub struct RunFiles<'a> {
    pub truth: &'a Path,
    pub tracks: &'a Path,
    pub detections: Option<&'a Path>,
    pub summary: Option<&'a Path>,
    /// `Some`: the truth is a pose series, read and aligned so.
    pub poses: Option<&'a TruthArgs>,
}

/// A run evaluated.
pub struct Evaluation {
    pub metrics: eval::Metrics,
    pub robot: RobotModel,
    /// Where the robot came from.
    pub robot_source: String,
    /// The truth the metrics are against (aligned, for a pose series).
    pub truth: Vec<runfiles::TruthRow>,
    pub alignment: Option<AlignmentReport>,
}

/// The truth of a run: truth.csv, or a pose series aligned to the tracks read by `tracks` (the truth
/// is read first, so an error in it is reported before any in the tracks).
pub fn load_truth(
    path: &Path,
    poses: Option<&TruthArgs>,
    tracks: impl FnOnce() -> anyhow::Result<Vec<TrackRow>>,
    options: &EvalOptions,
) -> anyhow::Result<(
    Vec<runfiles::TruthRow>,
    Vec<TrackRow>,
    Option<AlignmentReport>,
)> {
    let default = TruthArgs::default();
    let is_csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    // A recording given without --truth-topic: the reader's error lists its pose topics.
    let recording = poses.is_none() && !is_csv && poses::is_recording(path);
    let poses = if recording { Some(&default) } else { poses };
    let Some(args) = poses else {
        let truth = runfiles::read_truth(path)?;
        return Ok((truth, tracks()?, None));
    };
    let align = args.options()?;
    let query = PoseQuery {
        topic: args.truth_topic.clone(),
        frame: args.truth_frame.clone(),
        child_frame: args.truth_child_frame.clone(),
    };
    let series = poses::read_poses(path, &query)?;
    let tracks = tracks()?;
    let aligned = odometry::align_truth(
        &series.poses,
        &tracks,
        &align,
        &series.source,
        options.min_visible_points,
    )
    .map_err(anyhow::Error::msg)?;
    Ok((aligned.truth, tracks, Some(aligned.report)))
}

/// Reads a run's files and evaluates them, with the robot used and where it came from.
pub fn evaluate_files(
    files: &RunFiles,
    robot: Option<&Path>,
    options: &EvalOptions,
) -> anyhow::Result<Evaluation> {
    let (robot, robot_source) = load_robot(robot, files.truth)?;
    let (truth, mut tracks, alignment) = load_truth(
        files.truth,
        files.poses,
        || Ok(runfiles::read_tracks(files.tracks)?),
        options,
    )?;
    let mut detections = files
        .detections
        .map(runfiles::read_detections)
        .transpose()?;
    if alignment.is_some() {
        // Frames the poses do not cover have no truth: they are left out, not scored as misses.
        let covered: std::collections::HashSet<usize> = truth.iter().map(|t| t.frame).collect();
        tracks.retain(|r| covered.contains(&r.frame));
        if let Some(d) = detections.as_mut() {
            d.retain(|r| covered.contains(&r.frame));
        }
    }
    let mut metrics = eval::evaluate(&truth, &tracks, detections.as_deref(), &robot, options)
        .with_context(|| {
            format!(
                "evaluating {} against {}",
                files.tracks.display(),
                files.truth.display()
            )
        })?;
    if let Some(path) = files.summary {
        metrics.attach_summary(&runfiles::read_summary(path)?);
    }
    Ok(Evaluation {
        metrics,
        robot,
        robot_source,
        truth,
        alignment,
    })
}

/// The robot model and where it came from.
fn load_robot(explicit: Option<&Path>, truth: &Path) -> anyhow::Result<(RobotModel, String)> {
    if let Some(urdf) = explicit {
        let model = RobotModel::from_urdf_file(urdf)?;
        return Ok((model, format!("--robot {}", urdf.display())));
    }
    let dir = truth.parent().unwrap_or(Path::new("."));
    let scenario = dir.join("scenario.toml");
    if !scenario.is_file() {
        return Ok((RobotModel::turtlebot4(), "shipped TurtleBot 4".into()));
    }
    // A simulated run's robot as built (the simulator's own scenario, with an as-built outline).
    if let Ok(s) = startrack::sim::Scenario::load(&scenario)
        && s.robot.as_built.is_some()
    {
        let model = s
            .robot
            .built(s.seed)
            .with_context(|| format!("the robot of {}", scenario.display()))?;
        return Ok((
            model,
            format!(
                "{} as built (seed {}), named by {}",
                s.robot.name,
                s.seed,
                scenario.display()
            ),
        ));
    }
    let text = std::fs::read_to_string(&scenario)
        .with_context(|| format!("reading {}", scenario.display()))?;
    let table: toml::Table =
        toml::from_str(&text).with_context(|| format!("parsing {}", scenario.display()))?;
    let named = ["robot_urdf", "urdf", "robot"]
        .iter()
        .find_map(|k| table.get(*k).and_then(toml::Value::as_str))
        .or_else(|| {
            table
                .get("robot")
                .and_then(toml::Value::as_table)
                .and_then(|t| t.get("urdf").or_else(|| t.get("path")))
                .and_then(toml::Value::as_str)
        });
    match named {
        None => Ok((
            RobotModel::turtlebot4(),
            format!(
                "shipped TurtleBot 4; {} names no robot URDF",
                scenario.display()
            ),
        )),
        Some(name) if name.eq_ignore_ascii_case("turtlebot4") => Ok((
            RobotModel::turtlebot4(),
            format!("shipped TurtleBot 4, named by {}", scenario.display()),
        )),
        Some(file) if !dir.join(file).is_file() && file.ends_with("turtlebot4.urdf") => Ok((
            RobotModel::turtlebot4(),
            format!(
                "shipped TurtleBot 4 ({} names `{file}`, not found beside it)",
                scenario.display()
            ),
        )),
        Some(file) => {
            let urdf = dir.join(file);
            let model = RobotModel::from_urdf_file(&urdf)
                .with_context(|| format!("the robot named by {}", scenario.display()))?;
            Ok((
                model,
                format!("{}, named by {}", urdf.display(), scenario.display()),
            ))
        }
    }
}
