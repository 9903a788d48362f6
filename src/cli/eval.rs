//! `startrack eval`: reads truth.csv, tracks.csv and optionally detections.csv and summary.json, prints
//! the metrics of `startrack::eval` and writes them as JSON when asked.
//!
//! The robot: `--robot URDF`, else the one `scenario.toml` beside truth.csv names (a top-level
//! `robot_urdf`, `urdf` or `robot` string, or `urdf` in a `[robot]` table; a relative path is taken
//! from the scenario's folder; `turtlebot4`, or a `…turtlebot4.urdf` not found there, names the shipped
//! model), else the shipped TurtleBot 4.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use startrack::RobotModel;
use startrack::eval::{self, EvalOptions};
use startrack::runfiles;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Ground truth (the simulator's truth.csv).
    #[arg(long, value_name = "CSV")]
    pub truth: PathBuf,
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
    };
    let (metrics, robot, robot_source) = evaluate_files(&files, args.robot.as_deref(), &options)?;
    println!("robot: {} ({robot_source})", robot.name);
    print!("{}", eval::format_metrics(&metrics));
    if let Some(out) = &args.json {
        let text = serde_json::to_string_pretty(&metrics).context("serialising the metrics")?;
        std::fs::write(out, text + "\n").with_context(|| format!("writing {}", out.display()))?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

/// The files of one run to evaluate.
pub struct RunFiles<'a> {
    pub truth: &'a Path,
    pub tracks: &'a Path,
    pub detections: Option<&'a Path>,
    pub summary: Option<&'a Path>,
}

/// Reads a run's files and evaluates them; also returns the robot used and where it came from.
pub fn evaluate_files(
    files: &RunFiles,
    robot: Option<&Path>,
    options: &EvalOptions,
) -> anyhow::Result<(eval::Metrics, RobotModel, String)> {
    let (robot, robot_source) = load_robot(robot, files.truth)?;
    let truth = runfiles::read_truth(files.truth)?;
    let tracks = runfiles::read_tracks(files.tracks)?;
    let detections = files
        .detections
        .map(runfiles::read_detections)
        .transpose()?;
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
    Ok((metrics, robot, robot_source))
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
