//! A simulated run end to end, in memory: the simulator's frames through the [`Pipeline`], the
//! run's rows written through the real `detections.csv` and `tracks.csv` writers, read back and
//! scored against the simulator's truth by [`crate::eval`].
//!
//! What the quality tests, the measurement example and anyone comparing settings on simulated
//! scenes share: one call per scenario, no files.
//!
//! [`run_random_scene`] does the same on a random scene ([`sim::random_scene`]) with the configuration
//! drawn for it, and scores the run against the scene bank's bars ([`bank_bars`]); [`BankAggregate`]
//! sums a sensor's runs (`startrack bench-scenes`, docs/simulator.md).

use std::path::Path;

use crate::config::Config;
use crate::eval::{self, EvalError, EvalOptions, Metrics};
use crate::pipeline::{FrameOutput, Pipeline, PipelineError};
use crate::robot::RobotModel;
use crate::runfiles::{
    self, DetectionRow, DetectionsWriter, FileError, PersonRow, TrackRow, TracksWriter, TruthRow,
    WriteError,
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
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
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
    /// Where the scenario's walking people were, per frame they were in the room (floor frame).
    pub people: Vec<PersonRow>,
}

/// Simulates `scenario` and runs it through a [`Pipeline`] with `config`, the tracker's prior from
/// `robot`, and scores it against the robot the simulator rendered (`RobotSpec::built`: as built
/// when the scenario says so); `on_frame` sees every frame's output with its truth (robot 0's, with several robots;
/// for logging or figures). With several robots the truth has a row per robot per frame, the tracks
/// a row per reported track (`target.max_robots`), and the metrics carry `Metrics::mot`.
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
    let mut people = Vec::new();
    {
        let mut tracks = TracksWriter::new(&mut tracks_csv, config.tracker.test_angle_count())?;
        let mut detections = DetectionsWriter::new(&mut detections_csv, Path::new("memory"))?;
        let simulator = sim::Simulator::new(scenario)?;
        for i in 0..simulator.frame_count() {
            let (frame, rows) = simulator.frame_all(i);
            people.extend(simulator.people_at(i));
            let out = pipeline.step(&frame, &mut ())?;
            for track in out.track_rows() {
                tracks.write(track)?;
            }
            detections.write_row(out.index, out.stamp_s, out.robot_candidate())?;
            on_frame(&out, &rows[0]);
            truth.extend(rows);
        }
        tracks.flush()?;
        detections.finish()?;
    }
    let tracks = runfiles::read_tracks_from(&tracks_csv[..], Path::new("tracks.csv"))?;
    let detections =
        runfiles::read_detections_from(&detections_csv[..], Path::new("detections.csv"))?;
    // The truth footprint is the robot the simulator rendered (as built), not the tracker's prior.
    let metrics = eval::evaluate(
        &truth,
        &tracks,
        Some(&detections),
        &scenario.robot.built(scenario.seed)?,
        &EvalOptions::default(),
    )?;
    Ok(SimulatedRun {
        truth,
        tracks,
        detections,
        metrics,
        ground_plane: pipeline.detector().map(|d| d.plane().coefficients()),
        people,
    })
}

/// What every run of the random-scene bank must reach (docs/simulator.md, "The scene bank").
pub mod bank_bars {
    /// A confirmed track within this long after the robot first shows 50 points.
    pub const CONFIRM_S: f64 = 1.0;
    /// Position RMSE of every run.
    pub const RUN_RMSE_M: f64 = 0.05;
    /// False detections, as a fraction of a run's frames.
    pub const FALSE_FRACTION: f64 = 0.01;
    /// A detection or reported track this near a walking person's centre, and beyond the eval gate
    /// from every robot, is the person taken for the robot (a person is 0.35 m wide and strides
    /// 0.7 m: their legs lie within 0.45 m of the centre). No run may have one.
    pub const ON_PERSON_M: f64 = 0.5;
}

/// One run of the random-scene bank: a sensor in the random scene of a seed.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SceneRun {
    pub sensor: crate::config::Sensor,
    pub seed: u64,
    /// Room size (x, y) and the number of objects in it.
    pub room_m: [f64; 2],
    pub objects: usize,
    pub metrics: Metrics,
    /// Seconds from the first frame with ≥ 50 robot points to the first confirmed track.
    pub confirmed_after_s: Option<f64>,
    /// The per-run bars ([`bank_bars`]) this run fails, in words; empty when it passes.
    pub fails: Vec<String>,
    /// With a walking person: the frames they are in the room, and the frames in which the
    /// detection or a reported track is on them ([`on_person_frames`]). `None` without a person.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub person_frames: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub on_person_frames: Option<usize>,
}

/// The frames of `run` in which the detection or a reported track lies within
/// [`bank_bars::ON_PERSON_M`] of a walking person's centre and farther than the eval gate from every
/// robot's true centre: the person reported as the robot. Sorted.
pub fn on_person_frames(run: &SimulatedRun) -> Vec<usize> {
    let gate_m = EvalOptions::default().gate_m;
    let on_person = |frame: usize, x: f64, y: f64| {
        let near_person = run
            .people
            .iter()
            .filter(|p| p.frame == frame)
            .any(|p| (p.x_m - x).hypot(p.y_m - y) <= bank_bars::ON_PERSON_M);
        let near_robot = run
            .truth
            .iter()
            .filter(|t| t.frame == frame)
            .any(|t| (t.x_m - x).hypot(t.y_m - y) <= gate_m);
        near_person && !near_robot
    };
    let mut frames: Vec<usize> = run
        .detections
        .iter()
        .filter(|d| d.detected)
        .filter_map(|d| Some((d.frame, d.x_m?, d.y_m?)))
        .chain(
            run.tracks
                .iter()
                .filter(|t| t.status.has_track())
                .filter_map(|t| Some((t.frame, t.x_m?, t.y_m?))),
        )
        .filter(|&(f, x, y)| on_person(f, x, y))
        .map(|(f, _, _)| f)
        .collect();
    frames.sort_unstable();
    frames.dedup();
    frames
}

/// Runs `sensor` in the random scene of `seed` ([`sim::random_scene`]) with the configuration
/// drawn for it; `on_frame` sees every frame.
pub fn run_random_scene(
    sensor: crate::config::Sensor,
    seed: u64,
    on_frame: impl FnMut(&FrameOutput, &TruthRow),
) -> Result<(sim::RandomScene, SceneRun), ExperimentError> {
    run_random_scene_with(sensor, seed, 1, false, None, on_frame)
}

/// [`run_random_scene`] with `robots` robots: with 2 or 3, the scene's path is replaced by crossing
/// paths ([`sim::with_crossing_robots`], drawn from the same seed), the configuration's area is
/// drawn around all of them and `target.max_robots` is `robots`; the metrics then carry
/// `Metrics::mot` (its ID switches are bench-scenes' column). With `person`, a person walks past
/// robot 0 ([`sim::with_person`], drawn from the same seed; the configuration is unchanged: a user
/// would not draw the operation area around passers-by). With `overlay`, the keys of that TOML file
/// are merged over the configuration drawn for the room ([`crate::Config::load_over`]), as a user
/// would set their own options in their room. The per-run bars are robot 0's
/// confirmation, the pooled RMSE and false detections, and with a person no frame on the person.
pub fn run_random_scene_with(
    sensor: crate::config::Sensor,
    seed: u64,
    robots: usize,
    person: bool,
    overlay: Option<&std::path::Path>,
    on_frame: impl FnMut(&FrameOutput, &TruthRow),
) -> Result<(sim::RandomScene, SceneRun), ExperimentError> {
    let mut scene = sim::random_scene(sensor, seed)?;
    let robot = scene.scenario.robot.model()?;
    if robots > 1 {
        scene.scenario = sim::with_crossing_robots(scene.scenario, None, robots, seed)?;
        scene.config = sim::scene_config(&scene.scenario, &robot);
        scene.config.target.max_robots = robots;
    }
    if person {
        scene.scenario = sim::with_person(scene.scenario, seed)?;
    }
    if overlay.is_some() {
        scene.config = crate::Config::load_over(scene.config, overlay)?;
    }
    let run = run_simulated(&scene.scenario, &scene.config, &robot, on_frame)?;
    let on_person = person.then(|| on_person_frames(&run).len());
    let person_frames = person.then(|| {
        let mut f: Vec<usize> = run.people.iter().map(|p| p.frame).collect();
        f.dedup();
        f.len()
    });
    let visible_s = run
        .truth
        .iter()
        .find(|t| t.visible_points >= 50)
        .map(|t| t.stamp_s);
    let confirmed_s = run
        .tracks
        .iter()
        .find(|t| t.status.has_track())
        .map(|t| t.stamp_s);
    let confirmed_after_s = visible_s.zip(confirmed_s).map(|(v, c)| c - v);
    let m = run.metrics;
    let mut fails = Vec::new();
    match confirmed_after_s {
        Some(s) if s <= bank_bars::CONFIRM_S => {}
        Some(s) => fails.push(format!("confirmed {s:.2} s after visible")),
        None if visible_s.is_some() => fails.push("never confirmed".into()),
        None => fails.push("the robot never shows 50 points".into()),
    }
    match m.position_rmse_m {
        Some(e) if e > bank_bars::RUN_RMSE_M => fails.push(format!("RMSE {:.1} cm", 100.0 * e)),
        _ => {}
    }
    let false_fraction = m.false_detections.unwrap_or(0) as f64 / m.frames.max(1) as f64;
    if false_fraction > bank_bars::FALSE_FRACTION {
        fails.push(format!("{:.1} % false detections", 100.0 * false_fraction));
    }
    if let Some(n) = on_person.filter(|&n| n > 0) {
        fails.push(format!("{n} frames on the person"));
    }
    let room = &scene.scenario.scene.room;
    let out = SceneRun {
        sensor,
        seed,
        room_m: [room.max_m[0] - room.min_m[0], room.max_m[1] - room.min_m[1]],
        objects: scene.scenario.scene.objects.len(),
        metrics: m,
        confirmed_after_s,
        fails,
        person_frames,
        on_person_frames: on_person,
    };
    Ok((scene, out))
}

/// The bank's figures for one sensor over its runs.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BankAggregate {
    pub sensor: crate::config::Sensor,
    pub runs: usize,
    /// Detected visible frames over all visible frames, pooled.
    pub detection_rate: Option<f64>,
    /// The bar on `detection_rate` (98 % Cube 1, 97 % D435i).
    pub detection_bar: f64,
    pub false_detections: usize,
    pub frames: usize,
    /// Median and worst over the runs with a track.
    pub median_rmse_m: Option<f64>,
    pub worst_rmse_m: Option<f64>,
    /// Runs that never report a track.
    pub untracked_runs: usize,
    /// The bar on `median_rmse_m` (2 cm Cube 1, 3.5 cm D435i).
    pub median_rmse_bar_m: f64,
    pub median_heading_rad: Option<f64>,
    /// Runs that fail a per-run bar.
    pub failing_runs: usize,
}

impl BankAggregate {
    /// The aggregate of `sensor`'s runs in `runs` (`None` when it has none).
    pub fn of(sensor: crate::config::Sensor, runs: &[SceneRun]) -> Option<Self> {
        let mine: Vec<&SceneRun> = runs.iter().filter(|r| r.sensor == sensor).collect();
        if mine.is_empty() {
            return None;
        }
        let visible: usize = mine.iter().map(|r| r.metrics.visible_frames).sum();
        let detected: usize = mine
            .iter()
            .map(|r| r.metrics.detected_visible_frames.unwrap_or(0))
            .sum();
        let median = |mut v: Vec<f64>| -> Option<f64> {
            if v.is_empty() {
                return None;
            }
            v.sort_by(f64::total_cmp);
            let n = v.len();
            Some(if n % 2 == 1 {
                v[n / 2]
            } else {
                (v[n / 2 - 1] + v[n / 2]) / 2.0
            })
        };
        let rmse: Vec<f64> = mine
            .iter()
            .filter_map(|r| r.metrics.position_rmse_m)
            .collect();
        let (detection_bar, median_rmse_bar_m) = match sensor {
            crate::config::Sensor::Cube1 => (0.98, 0.02),
            crate::config::Sensor::D435i => (0.97, 0.035),
        };
        Some(Self {
            sensor,
            runs: mine.len(),
            detection_rate: (visible > 0).then(|| detected as f64 / visible as f64),
            detection_bar,
            false_detections: mine
                .iter()
                .map(|r| r.metrics.false_detections.unwrap_or(0))
                .sum(),
            frames: mine.iter().map(|r| r.metrics.frames).sum(),
            untracked_runs: mine.len() - rmse.len(),
            median_rmse_m: median(rmse.clone()),
            worst_rmse_m: rmse.iter().copied().reduce(f64::max),
            median_rmse_bar_m,
            median_heading_rad: median(
                mine.iter()
                    .filter_map(|r| r.metrics.heading_rmse_rad)
                    .collect(),
            ),
            failing_runs: mine.iter().filter(|r| !r.fails.is_empty()).count(),
        })
    }

    /// True when the pooled detection rate and the median RMSE reach their bars and no run fails.
    pub fn passes(&self) -> bool {
        self.detection_rate.is_some_and(|d| d >= self.detection_bar)
            && self
                .median_rmse_m
                .is_some_and(|e| e <= self.median_rmse_bar_m)
            && self.failing_runs == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::TrackStatus;

    /// A track on the person counts, one on the robot beside the person does not, and neither does
    /// one near the person's position of another frame.
    #[test]
    fn a_track_on_the_person_and_not_on_the_robot_is_counted() {
        let truth = |frame: usize| TruthRow {
            frame,
            x_m: 2.0,
            y_m: 0.0,
            visible_points: 100,
            ..TruthRow::default()
        };
        let track = |frame: usize, x: f64, y: f64| TrackRow {
            status: TrackStatus::Tracking,
            x_m: Some(x),
            y_m: Some(y),
            ..TrackRow::none(frame, 0.0)
        };
        let run = SimulatedRun {
            truth: (0..4).map(truth).collect(),
            tracks: vec![
                track(0, 2.0, 0.0),
                track(1, 2.0, 0.6),
                track(2, 2.1, 0.45),
                track(3, 2.0, 0.7),
            ],
            detections: Vec::new(),
            metrics: Metrics::default(),
            ground_plane: None,
            people: [0, 1, 2]
                .map(|frame| PersonRow {
                    frame,
                    x_m: 2.0,
                    y_m: 0.8,
                    ..PersonRow::default()
                })
                .to_vec(),
        };
        // Frame 0: on the robot. Frame 1: 0.2 m from the person, 0.6 m from the robot. Frame 2:
        // 0.36 m from the person and 0.46 m from the robot. Frame 3: the person has left.
        assert_eq!(on_person_frames(&run), vec![1, 2]);
    }
}
