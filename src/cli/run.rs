//! Detection and tracking over a stream of frames with the library's [`Pipeline`], writing
//! detections.csv, candidates.csv, tracks.csv, summary.json and optionally an MCAP: what `startrack track` and
//! `startrack demo` share.
//!
//! Latency is measured here, in the binary, through the pipeline's [`StageClock`]: the library never
//! reads a clock.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use startrack::TrackOutput;
use startrack::io::ReadError;
use startrack::io::{McapRecorder, Recorder, topics};
use startrack::live::messages::{track_odometry, track_polygon};
use startrack::runfiles::TracksWriter;
use startrack::runfiles::{CandidatesWriter, DetectionsWriter, LatencyStats, Summary};
use startrack::{Config, FloorFrame, Frame, Pipeline, PointCloud, RobotModel};
use startrack::{Detector, PriorSource};
use startrack::{FrameOutput, Stage, StageClock};

/// Where a run writes, besides `out/detections.csv`, `out/tracks.csv` and `out/summary.json`.
pub struct RunOptions<'a> {
    pub out: &'a Path,
    /// Also write the input points, tracks and contours as a rosbag2 MCAP here.
    pub mcap: Option<PathBuf>,
    /// Keep one frame's cloud and detection for a detection figure: the first frame with a detection
    /// at or after this index (one copy per run, not one per frame).
    pub keep_cloud_from: Option<usize>,
}

/// One frame's points and the robot's, kept for a detection figure.
pub struct KeptFrame {
    pub index: usize,
    pub cloud: PointCloud,
    pub robot_points: Vec<[f32; 3]>,
    pub floor: FloorFrame,
}

/// What a run leaves in memory for the demo's figures.
pub struct RunResult {
    pub summary: Summary,
    /// Per frame: the contour points fed to the tracker (floor frame).
    pub contours: Vec<Vec<[f64; 2]>>,
    pub kept: Option<KeptFrame>,
    /// Per frame: its stamp, the floor frame and the robot's contour with its covariances (what a
    /// fused tracker takes from this sensor).
    pub measured: Vec<Measured>,
}

/// One frame's robot contour as the sensor's pipeline gave it.
pub struct Measured {
    pub stamp_s: f64,
    pub floor: FloorFrame,
    pub contour: startrack::Contour,
}

/// Detects and tracks every frame of `frames`, writing the run's files into `options.out`.
///
/// Rows already written are flushed before an error is returned.
pub fn run<I>(
    frames: I,
    config: &Config,
    robot: &RobotModel,
    options: &RunOptions,
    mut on_frame: impl FnMut(usize),
) -> anyhow::Result<RunResult>
where
    I: Iterator<Item = Result<Frame, ReadError>>,
{
    let out = options.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut files = RunFiles::create(out, options.mcap.as_deref(), config)?;
    let mut pipeline = Pipeline::new(config, robot).context("setting up the tracker")?;
    let mut state = RunState::default();
    let mut kept: Option<KeptFrame> = None;

    let result = (|| -> anyhow::Result<()> {
        let mut frames = frames.enumerate();
        loop {
            // Reading: decoding the frame, or with a `Prefetch` source the wait for its reader.
            let read = Instant::now();
            let Some((index, frame)) = frames.next() else {
                break;
            };
            let frame = frame.with_context(|| format!("reading frame {index}"))?;
            let mut clock = Laps::new();
            clock.read = read.elapsed();
            let out = pipeline.step(&frame, &mut clock)?;
            if index == 0
                && let Some(d) = pipeline.detector()
            {
                warn_about_meshes(d);
            }
            let write = Instant::now();
            files.write(&frame, &out, config)?;
            clock.write = write.elapsed();
            state.record(&out, &clock);
            state.measured.push(Measured {
                stamp_s: out.stamp_s,
                floor: out.floor,
                contour: out.contour.clone(),
            });
            if let (Some(from), Some(robot), Some(detector)) =
                (options.keep_cloud_from, out.robot, pipeline.detector())
                && index >= from
                && kept.is_none()
            {
                kept = Some(KeptFrame {
                    index,
                    cloud: frame.cloud.clone(),
                    robot_points: detector.candidate_points(robot).to_vec(),
                    floor: out.floor,
                });
            }
            on_frame(index);
        }
        Ok(())
    })();
    // Keep what was written, whatever happened.
    let finished = files.finish();
    result?;
    finished?;
    if state.frames == 0 {
        anyhow::bail!("the input holds no frame");
    }

    let summary = Summary {
        frames: Some(state.frames),
        detected_frames: Some(state.detected),
        detected_fraction: Some(state.detected as f64 / state.frames as f64),
        latency_ms: [
            ("read", &mut state.read_ms),
            ("detect", &mut state.detect_ms),
            ("track", &mut state.track_ms),
            ("write", &mut state.write_ms),
            ("total", &mut state.total_ms),
        ]
        .into_iter()
        .map(|(stage, samples)| (stage.to_string(), LatencyStats::of_samples(samples)))
        .collect(),
        ground_plane: pipeline.detector().map(|d| d.plane().coefficients()),
        config: Some(config.clone()),
    };
    summary.write(&out.join("summary.json"))?;
    Ok(RunResult {
        summary,
        contours: state.contours,
        kept,
        measured: state.measured,
    })
}

/// The run's files as they are written, frame by frame.
struct RunFiles {
    detections: DetectionsWriter,
    candidates: CandidatesWriter,
    tracks: TracksWriter<std::fs::File>,
    tracks_path: PathBuf,
    mcap: Option<McapRecorder>,
}

impl RunFiles {
    /// Creates detections.csv, candidates.csv and tracks.csv in `out`, and the MCAP when asked.
    fn create(out: &Path, mcap: Option<&Path>, config: &Config) -> anyhow::Result<Self> {
        let tracks_path = out.join("tracks.csv");
        Ok(Self {
            detections: DetectionsWriter::create(&out.join("detections.csv"))?,
            candidates: CandidatesWriter::create(&out.join("candidates.csv"))?,
            tracks: TracksWriter::create(&tracks_path, config.tracker.test_angle_count())
                .with_context(|| format!("creating {}", tracks_path.display()))?,
            tracks_path,
            mcap: mcap.map(McapRecorder::create).transpose()?,
        })
    }

    /// Writes one frame's rows (and its MCAP messages).
    fn write(&mut self, frame: &Frame, out: &FrameOutput, config: &Config) -> anyhow::Result<()> {
        let (index, stamp_s) = (out.index, frame.stamp_s);
        let track = out
            .track
            .as_ref()
            .expect("a tracking pipeline gives a track output per frame");
        if let Some(failure) = &track.failure {
            eprintln!("startrack: warning: frame {index}: track restarted: {failure}");
        }
        self.detections
            .write_row(index, stamp_s, out.robot_candidate())?;
        let fates = out.fates(config.target.max_cost);
        self.candidates
            .write_frame(index, stamp_s, &out.detection.candidates, &fates)?;
        for row in out.track_rows() {
            self.tracks
                .write(row)
                .with_context(|| format!("writing {}", self.tracks_path.display()))?;
        }
        if let Some(m) = &mut self.mcap {
            write_mcap_frame(m, frame, &out.floor, track)?;
        }
        Ok(())
    }

    /// Flushes every file, whatever happened to the others.
    fn finish(mut self) -> anyhow::Result<()> {
        let flushed = self
            .detections
            .flush()
            .and_then(|()| self.candidates.flush())
            .map_err(anyhow::Error::from)
            .and_then(|()| {
                self.tracks
                    .flush()
                    .with_context(|| format!("writing {}", self.tracks_path.display()))
            });
        let finished = match self.mcap {
            Some(m) => m.finish().map_err(anyhow::Error::from),
            None => Ok(()),
        };
        flushed.and(finished)
    }
}

/// The stage times of one frame: detect and track from the pipeline's [`StageClock`] calls, read
/// and write measured around them by the loop.
struct Laps {
    start: Instant,
    read: Duration,
    detect: Duration,
    track: Duration,
    write: Duration,
}

impl Laps {
    fn new() -> Self {
        Self {
            start: Instant::now(),
            read: Duration::ZERO,
            detect: Duration::ZERO,
            track: Duration::ZERO,
            write: Duration::ZERO,
        }
    }
}

impl StageClock for Laps {
    fn stage_done(&mut self, stage: Stage) {
        let elapsed = self.start.elapsed();
        match stage {
            Stage::Detect => self.detect = elapsed,
            Stage::Track => self.track = elapsed - self.detect,
        }
    }
}

#[derive(Default)]
struct RunState {
    frames: usize,
    detected: usize,
    read_ms: Vec<f64>,
    detect_ms: Vec<f64>,
    track_ms: Vec<f64>,
    write_ms: Vec<f64>,
    /// Detect + track: the per-frame latency of the method.
    total_ms: Vec<f64>,
    contours: Vec<Vec<[f64; 2]>>,
    measured: Vec<Measured>,
}

impl RunState {
    fn record(&mut self, out: &FrameOutput, laps: &Laps) {
        self.frames += 1;
        self.detected += usize::from(out.robot.is_some());
        let (d, t) = (
            laps.detect.as_secs_f64() * 1e3,
            laps.track.as_secs_f64() * 1e3,
        );
        self.read_ms.push(laps.read.as_secs_f64() * 1e3);
        self.detect_ms.push(d);
        self.track_ms.push(t);
        self.write_ms.push(laps.write.as_secs_f64() * 1e3);
        self.total_ms.push(d + t);
        self.contours
            .push(out.contour.points.iter().map(|p| [p.x, p.y]).collect());
    }
}

/// Warns about the URDF meshes the prior left out (the prior is built from collision primitives).
pub fn warn_about_meshes(detector: &Detector) {
    let prior = detector.prior();
    if let PriorSource::Urdf(path) = &prior.source
        && !prior.meshes.is_empty()
    {
        eprintln!(
            "startrack: warning: {}: mesh collisions left out of the prior: {}",
            path.display(),
            prior.meshes.join(", ")
        );
    }
}

/// The frame's points (moved into the floor frame, so that they share a frame with the tracks in a
/// viewer), the track as Odometry and its contour as a polygon.
fn write_mcap_frame(
    m: &mut McapRecorder,
    frame: &Frame,
    floor: &FloorFrame,
    output: &TrackOutput,
) -> anyhow::Result<()> {
    const FRAME_ID: &str = "floor";
    let points = frame
        .cloud
        .points
        .iter()
        .map(|p| floor.point_to_floor_f32(p))
        .collect();
    let cloud = PointCloud {
        points,
        labels: frame.cloud.labels.clone(),
        organized: None,
        times: frame.cloud.times.clone(),
    };
    m.write_cloud(topics::POINTS, FRAME_ID, frame.stamp_s, &cloud)?;
    let (Some(odometry), Some(polygon)) = (
        track_odometry(output, "robot".into()),
        track_polygon(output),
    ) else {
        return Ok(());
    };
    m.write_odometry(topics::TRACK, FRAME_ID, frame.stamp_s, &odometry)?;
    m.write_polygon(topics::CONTOUR, FRAME_ID, frame.stamp_s, &polygon)?;
    Ok(())
}
