//! `startrack simulate`: one sensor watching the robot drive a trajectory, written as files.
//!
//! Takes the sensor preset, a trajectory (preset name or TOML file), an optional scene file, seed,
//! duration and resolution; writes `DIR/frames/NNNNNN.pcd` (binary, fields x y z label, label 1 =
//! robot), `DIR/timestamps.csv`, `DIR/truth.csv` (floor frame) and `DIR/scenario.toml`, which
//! `--scenario` reads back to rerun the same frames byte for byte.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use rayon::prelude::*;
use startrack::Sensor;
use startrack::io::pcd;
use startrack::io::truth::{StampRow, TruthRow, write_timestamps, write_truth};
use startrack::sim::{Resolution, Scenario, Scene, Simulator, StereoModel, Trajectory};

use super::common::parse_sensor;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Sensor preset: `cube1` or `d435i`.
    #[arg(long, value_parser = parse_sensor, required_unless_present = "scenario")]
    pub sensor: Option<Sensor>,
    /// `straight`, `turn`, or a trajectory TOML file (segments or waypoints).
    #[arg(long, required_unless_present = "scenario")]
    pub trajectory: Option<String>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the noise stream.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Simulated time span (default: the trajectory's duration).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Scene TOML (default: the built-in room).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// D435i depth resolution: 848x480 (default) or 640x480.
    #[arg(long)]
    pub resolution: Option<Resolution>,
    /// D435i: keep invalid pixels as NaN points (an organized width × height cloud).
    #[arg(long)]
    pub organized: bool,
    /// Rerun a saved `scenario.toml` (the options above then override its values).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["sensor", "trajectory"])]
    pub scenario: Option<PathBuf>,
}

fn build_scenario(args: &Args) -> anyhow::Result<Scenario> {
    let mut s = match (&args.scenario, args.sensor, &args.trajectory) {
        (Some(path), _, _) => Scenario::load(path)?,
        (None, Some(sensor), Some(t)) => {
            let traj = match Trajectory::preset(t) {
                Some(traj) => traj,
                None => Trajectory::load(Path::new(t)).with_context(|| {
                    format!("--trajectory `{t}` is neither `straight`, `turn` nor a readable file")
                })?,
            };
            Scenario::preset(sensor, traj)
        }
        _ => anyhow::bail!("give --sensor and --trajectory, or --scenario"),
    };
    if let Some(seed) = args.seed {
        s.seed = seed;
    }
    if let Some(d) = args.duration_s {
        s.duration_s = d;
    }
    if let Some(path) = &args.scene {
        s.scene = Scene::load(path)?;
    }
    if let Some(r) = args.resolution {
        s.stereo = StereoModel {
            organized: s.stereo.organized,
            ..StereoModel::at(r)
        };
    }
    if args.organized {
        s.stereo.organized = true;
    }
    s.validate()?;
    Ok(s)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let scenario = build_scenario(&args)?;
    let sim = Simulator::new(&scenario).context("preparing the simulation")?;
    let frames_dir = args.out.join("frames");
    std::fs::create_dir_all(&frames_dir)
        .with_context(|| format!("creating {}", frames_dir.display()))?;
    let scenario_path = args.out.join("scenario.toml");
    std::fs::write(&scenario_path, scenario.to_toml())
        .with_context(|| format!("writing {}", scenario_path.display()))?;

    let n = sim.frame_count();
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(n as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    // Frames in parallel batches, each file written by the thread that made it; the rows are kept
    // in frame order.
    let mut truth: Vec<TruthRow> = Vec::with_capacity(n);
    let mut stamps: Vec<StampRow> = Vec::with_capacity(n);
    let batch = 32;
    for start in (0..n).step_by(batch) {
        let rows: Vec<anyhow::Result<(StampRow, TruthRow)>> = (start..(start + batch).min(n))
            .into_par_iter()
            .map(|i| {
                let (frame, row) = sim.frame(i);
                let file = format!("{i:06}.pcd");
                pcd::write_file(&frames_dir.join(&file), &frame.cloud)?;
                Ok((
                    StampRow {
                        file,
                        stamp_s: frame.stamp_s,
                    },
                    row,
                ))
            })
            .collect();
        for r in rows {
            let (s, t) = r?;
            stamps.push(s);
            truth.push(t);
        }
        bar.inc((n - start).min(batch) as u64);
    }
    bar.finish_and_clear();
    write_timestamps(&args.out.join("timestamps.csv"), &stamps)?;
    write_truth(&args.out.join("truth.csv"), &truth)?;
    let visible = truth.iter().filter(|t| t.visible_points >= 50).count();
    println!(
        "{} frames of {} / {} in {} ({} with ≥ 50 robot points)",
        n,
        scenario.sensor.kind,
        scenario.trajectory.name,
        args.out.display(),
        visible
    );
    Ok(())
}
