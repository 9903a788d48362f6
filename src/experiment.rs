//! A simulated run end to end, in memory: the simulator's frames through the [`Pipeline`], the
//! run's rows written through the real `detections.csv` and `tracks.csv` writers, read back and
//! scored against the simulator's truth by [`crate::eval`].
//!
//! What the quality tests, the measurement example and anyone comparing settings on simulated
//! scenes share: one call per scenario, no files.

use std::path::Path;

use crate::config::Config;
use crate::eval::{self, EvalError, EvalOptions, Metrics};
use crate::pipeline::{FrameOutput, Pipeline, PipelineError};
use crate::robot::RobotModel;
use crate::runfiles::{
    self, DetectionRow, DetectionsWriter, FileError, TrackRow, TracksWriter, TruthRow, WriteError,
};
use crate::sim::{self, Scenario, SimError};
use crate::track::TrackError;

/// Why a simulated run failed.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error("simulating: {0}")]
    Sim(#[from] SimError),
    #[error("setting up the tracker: {0}")]
    Tracker(#[from] TrackError),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error("writing tracks.csv in memory: {0}")]
    Tracks(#[from] std::io::Error),
    #[error("writing detections.csv in memory: {0}")]
    Detections(#[from] WriteError),
    #[error(transparent)]
    Read(#[from] FileError),
    #[error(transparent)]
    Eval(#[from] EvalError),
}

/// One simulated run: what the run files would hold, and its metrics.
#[derive(Debug, Clone)]
pub struct SimulatedRun {
    pub truth: Vec<TruthRow>,
    pub tracks: Vec<TrackRow>,
    pub detections: Vec<DetectionRow>,
    pub metrics: Metrics,
    /// The fitted ground plane `[a, b, c, d]` in the sensor frame.
    pub ground_plane: Option<[f64; 4]>,
}

/// Simulates `scenario` and runs it through a [`Pipeline`] with `config`, the tracker's prior from
/// `robot`; `on_frame` sees every frame's output with its truth (for logging or figures).
///
/// ```
/// use startrack::{Config, RobotModel, Sensor, experiment, sim};
///
/// let scenario = sim::Scenario {
///     duration_s: 2.0,
///     ..sim::Scenario::preset(Sensor::Cube1, sim::Trajectory::straight())
/// };
/// let run = experiment::run_simulated(
///     &scenario,
///     &Config::preset(Sensor::Cube1),
///     &RobotModel::turtlebot4(),
///     |_, _| {},
/// )?;
/// assert_eq!(run.metrics.frames, run.truth.len());
/// assert!(run.metrics.detection_rate.is_some_and(|r| r > 0.5));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run_simulated(
    scenario: &Scenario,
    config: &Config,
    robot: &RobotModel,
    mut on_frame: impl FnMut(&FrameOutput, &TruthRow),
) -> Result<SimulatedRun, ExperimentError> {
    let mut pipeline = Pipeline::new(config, robot)?;
    let (mut truth, mut tracks_csv, mut detections_csv) = (Vec::new(), Vec::new(), Vec::new());
    {
        let mut tracks = TracksWriter::new(&mut tracks_csv, config.tracker.test_angles)?;
        let mut detections = DetectionsWriter::new(&mut detections_csv, Path::new("memory"))?;
        for (frame, row) in sim::run(scenario)? {
            let out = pipeline.step(&frame, &mut ())?;
            if let Some(track) = &out.track {
                tracks.write(track)?;
            }
            detections.write_row(out.index, out.stamp_s, out.robot_candidate())?;
            on_frame(&out, &row);
            truth.push(row);
        }
        tracks.flush()?;
        detections.finish()?;
    }
    let tracks = runfiles::read_tracks_from(&tracks_csv[..], Path::new("tracks.csv"))?;
    let detections =
        runfiles::read_detections_from(&detections_csv[..], Path::new("detections.csv"))?;
    let metrics = eval::evaluate(
        &truth,
        &tracks,
        Some(&detections),
        robot,
        &EvalOptions::default(),
    )?;
    Ok(SimulatedRun {
        truth,
        tracks,
        detections,
        metrics,
        ground_plane: pipeline.detector().map(|d| d.plane().coefficients()),
    })
}
