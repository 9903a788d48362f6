//! `startrack calibrate REFERENCE OTHER`: one sensor's floor frame in another's from their tracks of
//! the same run (docs/fusion.md, "Calibration"), printed with its residual and as the fusion file's
//! `[[sensor]]` block.

use std::path::PathBuf;

use anyhow::Context;
use startrack::eval::odometry::AlignOptions;
use startrack::fusion::config::FloorPose;
use startrack::fusion::{FusionFile, FusionSensorSpec};
use startrack::runfiles;

use super::common::parse_sensor;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The reference sensor's tracks.csv (its floor frame is the world unless --reference-floor).
    pub reference: PathBuf,
    /// The other sensor's tracks.csv, of the same run.
    pub other: PathBuf,
    /// The reference's floor frame in the world: `X_M,Y_M,YAW_DEG`.
    #[arg(long, value_name = "X,Y,YAW_DEG", default_value = "0,0,0", value_parser = parse_floor)]
    pub reference_floor: FloorPose,
    /// The clock offset is searched in ±this (s); 0 for synchronised clocks (needed on a straight
    /// path at constant speed, where an offset and a shift along the path look alike).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub max_time_offset: f64,
    /// The other sensor's name and preset in the block written.
    #[arg(long, default_value = "other")]
    pub name: String,
    #[arg(long, value_parser = parse_sensor, default_value = "d435i")]
    pub preset: startrack::Sensor,
    /// Also write the block to this file.
    #[arg(long, value_name = "FILE")]
    pub write: Option<PathBuf>,
}

fn parse_floor(s: &str) -> Result<FloorPose, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e}; expected X_M,Y_M,YAW_DEG"))?;
    match v[..] {
        [x_m, y_m, yaw_deg] if v.iter().all(|v| v.is_finite()) => {
            Ok(FloorPose { x_m, y_m, yaw_deg })
        }
        _ => Err(format!(
            "{s:?}: expected three finite numbers X_M,Y_M,YAW_DEG"
        )),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.max_time_offset.is_finite() && args.max_time_offset >= 0.0,
        "--max-time-offset must be a finite number of seconds >= 0, got {}",
        args.max_time_offset
    );
    let reference = runfiles::read_tracks(&args.reference)?;
    let other = runfiles::read_tracks(&args.other)?;
    let options = AlignOptions {
        max_time_offset_s: args.max_time_offset,
        ..AlignOptions::default()
    };
    let c = startrack::fusion::calibrate(&reference, &other, &args.reference_floor.se2(), &options)
        .map_err(anyhow::Error::msg)
        .with_context(|| {
            format!(
                "calibrating {} against {}",
                args.other.display(),
                args.reference.display()
            )
        })?;
    let pose = FloorPose::from_se2(&c.world_from_floor);
    outln!(
        "{}'s floor frame in the world: ({:.4}, {:.4}) m, {:.3}°; clock offset {:.3} s; residual {:.2} mm RMS over {} positions",
        args.other.display(),
        pose.x_m,
        pose.y_m,
        pose.yaw_deg,
        c.time_offset_s,
        1e3 * c.residual_rms_m,
        c.pairs
    );
    let block = FusionSensorSpec {
        name: args.name.clone(),
        preset: args.preset,
        config: None,
        input: None,
        topic: None,
        world_from_sensor: None,
        world_from_floor: Some(pose),
    };
    let text = format!(
        "# startrack calibrate {} {}: residual {:.2} mm RMS, clock offset {:.3} s\n{}",
        args.reference.display(),
        args.other.display(),
        1e3 * c.residual_rms_m,
        c.time_offset_s,
        FusionFile {
            sensor: vec![block]
        }
        .to_toml()
    );
    out!("{text}");
    if let Some(path) = &args.write {
        std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
