//! `startrack track --fusion FUSION.toml [--input NAME=PATH ...] --out DIR`: several sensors'
//! recordings, one track in the world frame (docs/fusion.md).
//!
//! Opens every sensor's recording, merges their frames by stamp (the earliest next frame first, the
//! file's first sensor on a tie) and runs them through a [`FusionPipeline`]. Writes `DIR/tracks.csv`
//! (the fused track, world frame, one row per frame taken), `DIR/NAME/tracks.csv` (each sensor's own
//! track in its floor frame, for `startrack calibrate`) and `DIR/fusion.json` (per sensor: frames,
//! frames taken and dropped as late, its floor frame in the world and the tilt between its fitted
//! floor and the extrinsics').

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;
use startrack::fusion::config::FloorPose;
use startrack::fusion::{Extrinsics, FusedStep, FusionFile, FusionPipeline};
use startrack::io::{FrameSource, OpenOptions};
use startrack::runfiles::TracksWriter;
use startrack::{Config, Frame, RobotModel};

/// A fitted floor this far (degrees) from the extrinsics' floor is reported: the pose or the fit is
/// wrong.
const WARN_TILT_DEG: f64 = 2.0;

#[derive(Debug, Serialize)]
struct SensorSummary {
    name: String,
    input: PathBuf,
    frames: usize,
    taken: usize,
    late: usize,
    world_from_floor: Option<FloorPose>,
    tilt_deg: Option<f64>,
}

/// `name=path` pairs from `--input`.
fn parse_inputs(inputs: &[String]) -> anyhow::Result<Vec<(String, PathBuf)>> {
    inputs
        .iter()
        .map(|s| {
            let (name, path) = s
                .split_once('=')
                .with_context(|| format!("--input {s:?}: expected NAME=PATH"))?;
            anyhow::ensure!(
                !name.is_empty() && !path.is_empty(),
                "--input {s:?}: expected NAME=PATH, both non-empty"
            );
            Ok((name.to_string(), PathBuf::from(path)))
        })
        .collect()
}

pub fn run(fusion: &Path, inputs: &[String], out: &Path, threads: u8) -> anyhow::Result<()> {
    let file = FusionFile::load(fusion)?;
    let overrides = parse_inputs(inputs)?;
    for (name, _) in &overrides {
        anyhow::ensure!(
            file.sensor.iter().any(|s| &s.name == name),
            "--input {name}=…: {} has no sensor named {name:?} (it has {})",
            fusion.display(),
            file.sensor
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let mut sensors = Vec::new();
    let mut sources: Vec<Box<dyn FrameSource>> = Vec::new();
    let mut paths = Vec::new();
    for (i, spec) in file.sensor.iter().enumerate() {
        let path = overrides
            .iter()
            .rev()
            .find(|(n, _)| n == &spec.name)
            .map(|(_, p)| p.clone())
            .or_else(|| spec.input.clone())
            .with_context(|| {
                format!(
                    "sensor {:?} has no recording: give `input` in {} or --input {}=PATH",
                    spec.name,
                    fusion.display(),
                    spec.name
                )
            })?;
        let config = Config::load(spec.preset, spec.config.as_deref())
            .with_context(|| format!("loading sensor {:?}'s configuration", spec.name))?;
        let extrinsics: Extrinsics = spec.extrinsics(&format!("sensor[{i}]"))?;
        let options = OpenOptions {
            rate_hz: config.sensor.rate_hz,
            topic: spec.topic.clone(),
        };
        let source = startrack::io::open(&path, &options)
            .with_context(|| format!("opening {} (sensor {:?})", path.display(), spec.name))?;
        sources.push(match threads {
            1 => source,
            _ => Box::new(
                startrack::io::Prefetch::new(source, 2)
                    .context("starting the reader thread (`--threads 1` reads on one thread)")?,
            ),
        });
        sensors.push((config, extrinsics));
        paths.push(path);
    }
    let robot = match &sensors[0].0.target.urdf {
        Some(urdf) => RobotModel::from_urdf_file(urdf)?,
        None => RobotModel::turtlebot4(),
    };
    let mut pipeline = FusionPipeline::new(&sensors, &robot)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let radii = sensors[0].0.tracker.test_angle_count();
    let fused_path = out.join("tracks.csv");
    let mut fused = TracksWriter::create(&fused_path, radii)
        .with_context(|| format!("creating {}", fused_path.display()))?;
    let mut own = Vec::new();
    for (spec, (config, _)) in file.sensor.iter().zip(&sensors) {
        let dir = out.join(&spec.name);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join("tracks.csv");
        own.push(
            TracksWriter::create(&path, config.tracker.test_angle_count())
                .with_context(|| format!("creating {}", path.display()))?,
        );
    }
    let mut heads: Vec<Option<Frame>> = Vec::new();
    let mut read = vec![0usize; sources.len()];
    let mut next_frame = |k: usize, sources: &mut Vec<Box<dyn FrameSource>>| {
        sources[k]
            .next()
            .transpose()
            .with_context(|| format!("reading frame {} of {}", read[k], paths[k].display()))
            .inspect(|f| read[k] += usize::from(f.is_some()))
    };
    for k in 0..sources.len() {
        heads.push(next_frame(k, &mut sources)?);
    }
    while let Some(k) = (0..heads.len())
        .filter(|&k| heads[k].is_some())
        .min_by(|&a, &b| {
            let stamp = |k: usize| heads[k].as_ref().map_or(f64::INFINITY, |f| f.stamp_s);
            stamp(a).total_cmp(&stamp(b))
        })
    {
        let frame = heads[k].take().expect("the chosen sensor has a frame");
        let step = pipeline
            .step(k, &frame, &mut ())
            .with_context(|| format!("sensor {:?}", file.sensor[k].name))?;
        for track in step.output.track_rows() {
            own[k].write(track)?;
        }
        if let FusedStep::Taken { output, .. } = &step.fused {
            fused.write(output)?;
        }
        heads[k] = next_frame(k, &mut sources)?;
    }
    fused.flush()?;
    for w in &mut own {
        w.flush()?;
    }
    let summary: Vec<SensorSummary> = file
        .sensor
        .iter()
        .enumerate()
        .map(|(k, spec)| {
            let floor = pipeline.floors()[k];
            SensorSummary {
                name: spec.name.clone(),
                input: paths[k].clone(),
                frames: read[k],
                taken: pipeline.fused().taken_frames()[k],
                late: pipeline.fused().late_frames()[k],
                world_from_floor: floor.map(|(x, _)| FloorPose::from_se2(&x)),
                tilt_deg: floor.map(|(_, t)| t.to_degrees()),
            }
        })
        .collect();
    let path = out.join("fusion.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&summary).context("serialising fusion.json")? + "\n",
    )
    .with_context(|| format!("writing {}", path.display()))?;
    for s in &summary {
        outln!(
            "{}: {} frames, {} taken, {} late{}",
            s.name,
            s.frames,
            s.taken,
            s.late,
            s.world_from_floor.map_or(String::new(), |f| format!(
                "; floor frame in the world at ({:.3}, {:.3}) m, {:.2}°",
                f.x_m, f.y_m, f.yaw_deg
            ))
        );
        if let Some(t) = s.tilt_deg.filter(|t| *t > WARN_TILT_DEG) {
            eprintln!(
                "warning: {}: its fitted floor is {t:.1}° from the floor its world_from_sensor gives; check the pose",
                s.name
            );
        }
    }
    outln!("wrote {} (fused track, world frame)", fused_path.display());
    Ok(())
}
