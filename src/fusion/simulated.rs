//! A fused simulated run, in memory: several simulated sensors watching the same robot, their frames
//! merged by stamp through a [`FusionPipeline`], the fused track scored against the simulator's truth
//! in the world frame.
//!
//! What the fusion tests share with anyone comparing fused settings on simulated scenes: one call,
//! no files. The scenarios must share the scene, robot and trajectory (only the sensor differs);
//! the truth of each taken frame is its sensor's truth row brought into the world by the sensor's
//! true pose.

use std::path::Path;

use super::config::Extrinsics;
use super::{FusedStep, FusionError, FusionPipeline, FusionStepError};
use crate::config::Config;
use crate::eval::align::Se2;
use crate::eval::{self, EvalError, EvalOptions, Metrics};
use crate::geometry::wrap_angle;
use crate::robot::RobotModel;
use crate::runfiles::{self, FileError, TrackRow, TracksWriter, TruthRow};
use crate::sim::{Scenario, SimError, Simulator};

/// Why a fused simulated run failed.
#[derive(Debug, thiserror::Error)]
pub enum FusedRunError {
    #[error("simulating: {0}")]
    Sim(#[from] SimError),
    #[error(transparent)]
    Fusion(#[from] FusionError),
    #[error(transparent)]
    Step(#[from] FusionStepError),
    #[error("writing tracks.csv in memory: {0}")]
    Tracks(#[from] std::io::Error),
    #[error(transparent)]
    Read(#[from] FileError),
    #[error(transparent)]
    Eval(#[from] EvalError),
    #[error("{0}")]
    Invalid(String),
}

/// One fused simulated run.
#[derive(Debug, Clone)]
pub struct FusedRun {
    /// The truth of every taken frame, world frame.
    pub truth: Vec<TruthRow>,
    /// The fused track's rows, one per taken frame, world frame.
    pub tracks: Vec<TrackRow>,
    /// Per taken frame, its sensor.
    pub sensors: Vec<usize>,
    pub metrics: Metrics,
    /// Per sensor: frames taken and frames dropped as late.
    pub taken: Vec<usize>,
    pub late: Vec<usize>,
}

/// Each simulator's floor frame in the world (the truth frame: exact).
pub fn true_world_from_floor(sim: &Simulator) -> Se2 {
    let s = sim.scenario();
    let world_from_sensor = s.sensor.pose.world_from_sensor(s.sensor.kind);
    super::world_from_floor(&world_from_sensor, sim.floor_frame()).0
}

/// A truth row in a sensor's floor frame, brought into the world.
pub fn truth_to_world(row: &TruthRow, world_from_floor: &Se2) -> TruthRow {
    let p = world_from_floor.apply([row.x_m, row.y_m]);
    let v = super::rotation(world_from_floor) * nalgebra::Vector2::new(row.vx_mps, row.vy_mps);
    TruthRow {
        x_m: p[0],
        y_m: p[1],
        heading_rad: wrap_angle(row.heading_rad + world_from_floor.yaw_rad),
        vx_mps: v.x,
        vy_mps: v.y,
        ..*row
    }
}

/// Simulates every scenario (one per sensor, the same robot and path) and fuses their frames in
/// stamp order, the sensors' `configs` and `extrinsics` (`None`: the scenarios' true poses);
/// `keep(sensor, stamp_s)` false drops a frame before it reaches anything (a sensor that is silent).
pub fn run_simulated_fused(
    scenarios: &[Scenario],
    configs: &[Config],
    extrinsics: Option<&[Extrinsics]>,
    robot: &RobotModel,
    mut keep: impl FnMut(usize, f64) -> bool,
) -> Result<FusedRun, FusedRunError> {
    if scenarios.len() != configs.len() || extrinsics.is_some_and(|e| e.len() != configs.len()) {
        return Err(FusedRunError::Invalid(format!(
            "{} scenarios, {} configurations and {} extrinsics: one of each per sensor",
            scenarios.len(),
            configs.len(),
            extrinsics.map_or(scenarios.len(), <[_]>::len)
        )));
    }
    let sims: Vec<Simulator> = scenarios
        .iter()
        .map(Simulator::new)
        .collect::<Result<_, _>>()?;
    let truth_frames: Vec<Se2> = sims.iter().map(true_world_from_floor).collect();
    let sensors: Vec<(Config, Extrinsics)> = sims
        .iter()
        .enumerate()
        .map(|(k, sim)| {
            let s = sim.scenario();
            let e = extrinsics.map_or_else(
                || Extrinsics::WorldFromSensor(s.sensor.pose.world_from_sensor(s.sensor.kind)),
                |e| e[k],
            );
            (configs[k].clone(), e)
        })
        .collect();
    let mut pipeline = FusionPipeline::new(&sensors, robot)?;
    let mut next = vec![0usize; sims.len()];
    let mut truth = Vec::new();
    let mut order = Vec::new();
    let mut csv = Vec::new();
    {
        let mut writer = TracksWriter::new(&mut csv, configs[0].tracker.test_angle_count())?;
        // The sensor whose next frame is the earliest (the lower index on a tie).
        while let Some(k) = (0..sims.len())
            .filter(|&k| next[k] < sims[k].frame_count())
            .min_by(|&a, &b| {
                sims[a]
                    .stamp_s(next[a])
                    .total_cmp(&sims[b].stamp_s(next[b]))
            })
        {
            let i = next[k];
            next[k] += 1;
            if !keep(k, sims[k].stamp_s(i)) {
                continue;
            }
            let (frame, row) = sims[k].frame(i);
            let out = pipeline.step(k, &frame, &mut ())?;
            if let FusedStep::Taken { output, .. } = &out.fused {
                writer.write(output)?;
                truth.push(TruthRow {
                    frame: output.frame,
                    ..truth_to_world(&row, &truth_frames[k])
                });
                order.push(k);
            }
        }
        writer.flush()?;
    }
    let tracks = runfiles::read_tracks_from(&csv[..], Path::new("tracks.csv"))?;
    let metrics = eval::evaluate(&truth, &tracks, None, robot, &EvalOptions::default())?;
    Ok(FusedRun {
        truth,
        tracks,
        sensors: order,
        metrics,
        taken: pipeline.fused().taken_frames().to_vec(),
        late: pipeline.fused().late_frames().to_vec(),
    })
}
