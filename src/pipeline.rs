//! The per-frame loop: detect, then track, once per frame, in the order the method prescribes.
//!
//! Takes [`Frame`]s in the sensor frame, one at a time; gives a [`FrameOutput`] per frame: the
//! detector's result (the robot and every candidate cluster), the contour points the tracker took,
//! and the track. The ground plane is fitted on the first frame (paper Algorithm 1, initialisation);
//! from then on each frame is predicted once ([`Tracker::predict`]), the prediction hints the
//! detector, and the tracker updates with the frame's detection ([`Tracker::update`]).
//!
//! The library reads no clock: a caller that measures latency passes a [`StageClock`], which
//! [`Pipeline::step`] calls as each stage ends.
//!
//! ```
//! use startrack::pipeline::Pipeline;
//! use startrack::sim::{self, Scenario, Trajectory};
//! use startrack::{Config, RobotModel, Sensor};
//!
//! let scenario = Scenario {
//!     duration_s: 1.0,
//!     ..Scenario::preset(Sensor::Cube1, Trajectory::straight())
//! };
//! let mut pipeline = Pipeline::new(&Config::preset(Sensor::Cube1), &RobotModel::turtlebot4())?;
//! for (frame, _truth) in sim::run(&scenario)? {
//!     let out = pipeline.step(&frame, &mut ())?;
//!     assert!(out.detection.detection.is_some());
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::cloud::Frame;
use crate::config::Config;
use crate::detect::{DetectError, Detector, FrameDetection};
use crate::geometry::FloorFrame;
use crate::robot::RobotModel;
use crate::track::{Contour, TrackError, TrackOutput, Tracker};

/// A stage of [`Pipeline::step`], reported to the caller's [`StageClock`] as it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Detection (and, on the first frame, the ground-plane fit).
    Detect,
    /// Contour extraction and the tracker's update.
    Track,
}

/// Told when each stage of a frame ends, so that the caller can time the stages.
pub trait StageClock {
    /// Called once per stage and frame, in order: [`Stage::Detect`], then [`Stage::Track`].
    fn stage_done(&mut self, stage: Stage);
}

/// No timing.
impl StageClock for () {
    fn stage_done(&mut self, _stage: Stage) {}
}

/// Why a frame could not be processed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The detector could not be set up on the first frame (ground plane, prior or area).
    #[error("frame {frame}: initialising the detector (ground plane): {source}")]
    Detector {
        frame: usize,
        #[source]
        source: DetectError,
    },
    /// The tracker refused the frame (a bad stamp), or its configuration.
    #[error(transparent)]
    Track(#[from] TrackError),
}

/// One frame through the pipeline.
#[derive(Debug)]
pub struct FrameOutput {
    /// The frame's 0-based index in the stream.
    pub index: usize,
    /// The frame's stamp, in seconds.
    pub stamp_s: f64,
    /// The detector's result: the robot, if found, and every candidate cluster.
    pub detection: FrameDetection,
    /// The floor frame of the fitted ground plane (where the contour and the track live).
    pub floor: FloorFrame,
    /// The contour points the tracker took (floor frame; empty without a detection or tracker).
    pub contour: Contour,
    /// The track after this frame; `None` for a detection-only pipeline.
    pub track: Option<TrackOutput>,
}

/// The detector and the tracker, driven frame by frame.
#[derive(Debug)]
pub struct Pipeline {
    config: Config,
    detector: Option<Detector>,
    tracker: Option<Tracker>,
    frames: usize,
}

impl Pipeline {
    /// Detection and tracking with `config`; `robot` gives the tracker its prior extent.
    pub fn new(config: &Config, robot: &RobotModel) -> Result<Self, TrackError> {
        Ok(Self {
            tracker: Some(Tracker::new(&config.tracker, robot)?),
            ..Self::detect_only(config)
        })
    }

    /// Detection only (paper Algorithm 1): [`FrameOutput::track`] is `None`.
    pub fn detect_only(config: &Config) -> Self {
        Self {
            config: config.clone(),
            detector: None,
            tracker: None,
            frames: 0,
        }
    }

    /// The detector, once the first frame has fitted its ground plane.
    pub fn detector(&self) -> Option<&Detector> {
        self.detector.as_ref()
    }

    /// The tracker (`None` for a detection-only pipeline).
    pub fn tracker(&self) -> Option<&Tracker> {
        self.tracker.as_ref()
    }

    /// Frames processed so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Detects and tracks the robot in the next frame of the stream.
    ///
    /// Errors: the first frame cannot set up the detector, or the frame's stamp is not finite or
    /// before the previous frame's.
    pub fn step(
        &mut self,
        frame: &Frame,
        clock: &mut impl StageClock,
    ) -> Result<FrameOutput, PipelineError> {
        let index = self.frames;
        let detector = match &mut self.detector {
            Some(d) => d,
            None => self
                .detector
                .insert(Detector::new(&self.config, &frame.cloud).map_err(|source| {
                    PipelineError::Detector {
                        frame: index,
                        source,
                    }
                })?),
        };
        let prediction = match &mut self.tracker {
            Some(t) => Some(t.predict(index, frame.stamp_s)?),
            None => None,
        };
        let hint = prediction.as_ref().and_then(|p| p.hint());
        let detection = detector.detect_near(&frame.cloud, hint.as_ref());
        clock.stage_done(Stage::Detect);
        let floor = *detector.floor();
        let (track, contour) = match (&mut self.tracker, prediction) {
            (Some(t), Some(p)) => {
                let (out, contour) = t.update(p, detection.detection.as_ref(), &floor);
                (Some(out), contour)
            }
            _ => (None, Contour::default()),
        };
        clock.stage_done(Stage::Track);
        self.frames += 1;
        Ok(FrameOutput {
            index,
            stamp_s: frame.stamp_s,
            detection,
            floor,
            contour,
            track,
        })
    }
}
