//! `startrack demo [--out DIR]`: the paper's experiment end to end on the built-in simulated scene.
//!
//! Simulates the Cube 1 and the D435i observing the same TurtleBot 4 on `straight` and `turn`, runs the
//! detector and tracker exactly as `startrack track` does (in memory: no frame files), evaluates
//! against the simulator's truth, and writes per run `truth.csv`, `scenario.toml`, `detections.csv`,
//! `tracks.csv`, `summary.json`, `eval.json` and figures, plus `report.md` and `summary.json` over all
//! runs. Prints the comparison table, and under it the aggregate of the first `--bank N` random scenes
//! (`startrack bench-scenes`, written to `DIR/bank/`).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use rayon::prelude::*;
use serde::Serialize;
use startrack::eval::{self, EvalOptions, Metrics, RunReport, paper_detection_rate};
use startrack::plot::{self, DetectionFigure, FramePoints, TrackingFigure};
use startrack::runfiles;
use startrack::sim::{self, Scenario, Trajectory};
use startrack::{Config, Sensor};

use super::bench_scenes;
use super::demo_fusion::{self, FusedSummary, SensorRun};
use super::run::{self, KeptFrame, Measured, RunOptions};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    pub out: PathBuf,
    /// Seed of the simulated sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Random scenes of the scene bank to run as well (seeds 0 … N−1, both sensors), whose
    /// aggregate goes under the table; 0 for none. `startrack bench-scenes` runs more.
    #[arg(long, value_name = "N", default_value_t = 6)]
    pub bank: u64,
}

/// One sensor × trajectory run of the demo's `summary.json`.
#[derive(Debug, Serialize)]
struct RunSummary {
    sensor: Sensor,
    trajectory: String,
    frames: usize,
    detected_fraction: Option<f64>,
    detection_rate: Option<f64>,
    paper_detection_rate: f64,
    position_rmse_m: Option<f64>,
    velocity_rmse_mps: Option<f64>,
    mean_iou: Option<f64>,
    mean_nees: Option<f64>,
    ms_per_frame: Option<f64>,
    /// Every metric of the run.
    metrics: Metrics,
    /// The run's folder, relative to the demo's.
    dir: String,
}

struct Run {
    sensor: Sensor,
    trajectory: Trajectory,
}

struct Finished {
    sensor: Sensor,
    trajectory: String,
    metrics: Metrics,
    dir: String,
    kept: Option<KeptFrame>,
    /// What the fused rows take from the run.
    measured: Vec<Measured>,
    truth: Vec<startrack::runfiles::TruthRow>,
    tracks: Vec<startrack::runfiles::TrackRow>,
    world_from_sensor: nalgebra::Isometry3<f64>,
    true_world_from_floor: startrack::eval::align::Se2,
    /// The robot the simulator rendered, as built.
    built: startrack::RobotModel,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    // The long camera runs first, so that the two cores stay busy to the end.
    let runs = [
        Run {
            sensor: Sensor::D435i,
            trajectory: Trajectory::turn(),
        },
        Run {
            sensor: Sensor::D435i,
            trajectory: Trajectory::straight(),
        },
        Run {
            sensor: Sensor::Cube1,
            trajectory: Trajectory::straight(),
        },
        Run {
            sensor: Sensor::Cube1,
            trajectory: Trajectory::turn(),
        },
    ];
    let scenarios: Vec<Scenario> = runs
        .iter()
        .map(|r| Scenario {
            seed: args.seed,
            ..Scenario::preset(r.sensor, r.trajectory.clone())
        })
        .collect();
    let progress = Progress::new(&scenarios)?;
    let started = std::time::Instant::now();
    let results: Vec<anyhow::Result<Finished>> = runs
        .par_iter()
        .zip(&scenarios)
        .enumerate()
        .map(|(i, (r, scenario))| {
            run_one(out, r.sensor, scenario, |frame| progress.tick(i, frame))
                .with_context(|| format!("demo run {} / {}", r.sensor, r.trajectory.name))
        })
        .collect();
    progress.finish();
    let mut finished = results.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    // Report in the paper's order: Cube first, straight before turn.
    finished.sort_by_key(|f| (f.sensor != Sensor::Cube1, f.trajectory != "straight"));

    for sensor in Sensor::ALL {
        if let Some(f) = finished
            .iter()
            .find(|f| f.sensor == sensor && f.trajectory == "straight")
        {
            write_detection_figure(out, f)?;
        }
    }
    let reports: Vec<RunReport> = finished
        .iter()
        .map(|f| RunReport {
            sensor: f.sensor,
            trajectory: &f.trajectory,
            metrics: &f.metrics,
        })
        .collect();
    let mut table = eval::markdown_table(&reports);
    let fused = fused_rows(out, &finished)?;
    let singles: Vec<_> = finished
        .iter()
        .map(|f| {
            (
                f.sensor,
                f.trajectory.as_str(),
                &f.metrics,
                demo_fusion::updates_hz(&f.tracks),
            )
        })
        .collect();
    table += &format!(
        "\nOne track from both sensors, in the world frame (docs/fusion.md): with the simulator's \
         poses (known) and with the D435i's floor frame calibrated from the two tracks \
         (calibrated; error against the simulator's pose):\n\n{}",
        demo_fusion::table(&singles, &fused)
    );
    let mut bank = Vec::new();
    if args.bank > 0 {
        let (_, aggregate) =
            bench_scenes::run_bank(0, args.bank - 1, &Sensor::ALL, 1, false, &out.join("bank"))?;
        table += &format!(
            "\nOn {} random scenes nobody tuned on (`startrack bench-scenes --scenes {}`; runs in bank/):\n\n",
            args.bank, args.bank
        );
        for a in &aggregate {
            table += &format!("- {}\n", bench_scenes::aggregate_line(a));
        }
        bank = aggregate;
    }
    write_report(out, &finished, &table)?;
    let summary: Vec<RunSummary> = finished.iter().map(run_summary).collect();
    let path = out.join("summary.json");
    let text = serde_json::to_string_pretty(
        &serde_json::json!({ "seed": args.seed, "runs": summary, "fused": fused, "bank": bank }),
    )
    .context("serialising the demo summary")?;
    std::fs::write(&path, text + "\n").with_context(|| format!("writing {}", path.display()))?;

    out!("{table}");
    outln!(
        "\nwrote {} (report.md, summary.json, figures) in {:.1} s",
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn run_one(
    out: &Path,
    sensor: Sensor,
    scenario: &Scenario,
    on_frame: impl Fn(usize),
) -> anyhow::Result<Finished> {
    let name = scenario.trajectory.name.clone();
    let dir_name = format!("{sensor}_{name}");
    let dir = out.join(&dir_name);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let config = Config::preset(sensor);
    let robot = scenario.robot.model()?;
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(&scenario_path, scenario.to_toml())
        .with_context(|| format!("writing {}", scenario_path.display()))?;

    let frames = sim::run(scenario)?;
    let mut truth = Vec::new();
    let stream = frames.map(|(frame, row)| {
        truth.push(row);
        Ok(frame)
    });
    let options = RunOptions {
        out: &dir,
        mcap: None,
        // A detection figure from the middle of the run.
        keep_cloud_from: Some((scenario.duration_s / 2.0 * config.sensor.rate_hz) as usize),
    };
    let result = run::run(stream, &config, &robot, &options, on_frame)?;
    let world_from_sensor = scenario.sensor.pose.world_from_sensor(sensor);
    let true_world_from_floor =
        startrack::fusion::simulated::true_world_from_floor(&sim::Simulator::new(scenario)?);
    let truth_path = dir.join("truth.csv");
    startrack::runfiles::write_truth(&truth_path, &truth)?;

    // Evaluate from the files, as `startrack eval` would.
    let truth_rows = runfiles::read_truth(&truth_path)?;
    let tracks = runfiles::read_tracks(&dir.join("tracks.csv"))?;
    let detections = runfiles::read_detections(&dir.join("detections.csv"))?;
    let summary = runfiles::read_summary(&dir.join("summary.json"))?;
    let eval_options = EvalOptions::default();
    // The truth is the robot the simulator rendered, as built; the tracker had its description.
    let built = scenario.robot.built(scenario.seed)?;
    let (mut metrics, series) = eval::evaluate_series(
        &truth_rows,
        &tracks,
        Some(&detections),
        &built,
        &eval_options,
    )?;
    metrics.attach_summary(&summary);
    let eval_path = dir.join("eval.json");
    let text = serde_json::to_string_pretty(&metrics).context("serialising the metrics")?;
    std::fs::write(&eval_path, text + "\n")
        .with_context(|| format!("writing {}", eval_path.display()))?;

    let title = format!("{}, {name}", sensor_label(sensor));
    let measurements: Vec<FramePoints> = result
        .contours
        .iter()
        .enumerate()
        .map(|(frame, points_m)| FramePoints { frame, points_m })
        .collect();
    plot::plot_tracking(
        &dir.join("tracking.svg"),
        &TrackingFigure {
            title: &title,
            truth: &truth_rows,
            tracks: &tracks,
            measurements: &measurements,
            robot: &built,
            show_frames: &[],
            contour: eval_options.contour,
        },
    )?;
    plot::plot_errors(&dir.join("errors.svg"), &title, &series)?;
    Ok(Finished {
        sensor,
        trajectory: name,
        metrics,
        dir: dir_name,
        kept: result.kept,
        measured: result.measured,
        truth: truth_rows,
        tracks,
        world_from_sensor,
        true_world_from_floor,
        built,
    })
}

fn sensor_run(f: &Finished) -> SensorRun<'_> {
    SensorRun {
        sensor: f.sensor,
        measured: &f.measured,
        truth: &f.truth,
        tracks: &f.tracks,
        world_from_sensor: f.world_from_sensor,
        true_world_from_floor: f.true_world_from_floor,
        built: &f.built,
    }
}

/// Per trajectory with both sensors' runs: the fused rows (known and calibrated extrinsics).
fn fused_rows(out: &Path, finished: &[Finished]) -> anyhow::Result<Vec<FusedSummary>> {
    let robot = startrack::RobotModel::turtlebot4();
    let mut rows = Vec::new();
    for trajectory in ["straight", "turn"] {
        let find = |s: Sensor| {
            finished
                .iter()
                .find(|f| f.sensor == s && f.trajectory == trajectory)
        };
        let (Some(cube), Some(cam)) = (find(Sensor::Cube1), find(Sensor::D435i)) else {
            continue;
        };
        rows.extend(
            demo_fusion::fused_rows(
                out,
                trajectory,
                &[sensor_run(cube), sensor_run(cam)],
                &robot,
            )
            .with_context(|| format!("fusing the two sensors on {trajectory}"))?,
        );
    }
    Ok(rows)
}

fn write_detection_figure(out: &Path, f: &Finished) -> anyhow::Result<()> {
    let Some(kept) = &f.kept else {
        return Ok(());
    };
    let (background, robot) =
        plot::split_to_floor(&kept.cloud.points, &kept.robot_points, &kept.floor);
    let title = format!(
        "{}, {} frame {}: detected robot points (blue)",
        sensor_label(f.sensor),
        f.trajectory,
        kept.index
    );
    let path = out.join(format!("detection_{}.svg", f.sensor));
    plot::plot_detection(&path, &DetectionFigure::new(&title, &background, &robot))?;
    Ok(())
}

fn write_report(out: &Path, runs: &[Finished], table: &str) -> anyhow::Result<()> {
    let mut md = String::from(
        "# startrack demo\n\nThe paper's experiment on the simulated default scene: a Blickfeld Cube 1 \
         and an Intel RealSense D435i observe the same TurtleBot 4 drive `straight` and `turn`. \
         Detection rate: frames where the detected box centre lies within 0.25 m of the true centre \
         (floor frame, horizontally), over frames with at least 50 robot points; the paper's figure, \
         counted without ground truth, in parentheses. ms/frame: median detection + tracking time \
         per frame during this run (the four runs share the machine's cores; the benches give \
         single-core figures).\n\n",
    );
    md.push_str(table);
    md.push_str("\n## Detection\n\n");
    for sensor in Sensor::ALL {
        let file = format!("detection_{sensor}.svg");
        if out.join(&file).is_file() {
            md.push_str(&format!(
                "![{} detection]({file})\n\n",
                sensor_label(sensor)
            ));
        }
    }
    md.push_str("## Tracking\n\n");
    for f in runs {
        md.push_str(&format!(
            "### {} — {}\n\n![tracking]({}/tracking.svg)\n\n![errors over time]({}/errors.svg)\n\n",
            sensor_label(f.sensor),
            f.trajectory,
            f.dir,
            f.dir
        ));
    }
    let path = out.join("report.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))
}

fn run_summary(f: &Finished) -> RunSummary {
    let m = &f.metrics;
    RunSummary {
        sensor: f.sensor,
        trajectory: f.trajectory.clone(),
        frames: m.frames,
        detected_fraction: m.detected_fraction,
        detection_rate: m.detection_rate,
        paper_detection_rate: paper_detection_rate(f.sensor),
        position_rmse_m: m.position_rmse_m,
        velocity_rmse_mps: m.velocity_rmse_mps,
        mean_iou: m.mean_iou,
        mean_nees: m.mean_nees,
        ms_per_frame: m.ms_per_frame,
        metrics: m.clone(),
        dir: f.dir.clone(),
    }
}

fn sensor_label(sensor: Sensor) -> &'static str {
    match sensor {
        Sensor::Cube1 => "Cube 1",
        Sensor::D435i => "D435i",
    }
}

/// One progress bar per run, on a terminal only.
struct Progress {
    bars: Option<(indicatif::MultiProgress, Vec<indicatif::ProgressBar>)>,
}

impl Progress {
    fn new(scenarios: &[Scenario]) -> anyhow::Result<Self> {
        if !std::io::stderr().is_terminal() {
            return Ok(Self { bars: None });
        }
        let multi = indicatif::MultiProgress::new();
        let style =
            indicatif::ProgressStyle::with_template("{prefix:>16} {bar:40} {pos}/{len} frames")
                .context("progress bar template")?;
        let bars = scenarios
            .iter()
            .map(|s| {
                let frames = sim::Simulator::new(s)
                    .map(|sim| sim.frame_count())
                    .unwrap_or(0);
                let bar = multi.add(indicatif::ProgressBar::new(frames as u64));
                bar.set_style(style.clone());
                bar.set_prefix(format!("{} {}", s.sensor.kind, s.trajectory.name));
                bar
            })
            .collect();
        Ok(Self {
            bars: Some((multi, bars)),
        })
    }

    fn tick(&self, run: usize, frame: usize) {
        if let Some((_, bars)) = &self.bars {
            bars[run].set_position(frame as u64 + 1);
        }
    }

    fn finish(&self) {
        if let Some((multi, bars)) = &self.bars {
            for b in bars {
                b.finish_and_clear();
            }
            let _ = multi.clear();
        }
    }
}
