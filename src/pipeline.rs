//! The per-frame loop ([`Pipeline`]) and its stage timing ([`StageClock`]).

use crate::cloud::Frame;
use crate::config::Config;
use crate::detect::Candidate;
use crate::detect::{DetectError, Detector, FrameDetection};
use crate::geometry::FloorFrame;
use crate::robot::RobotModel;
use crate::runfiles::CandidateFate;
use crate::track::{Contour, Offer, TrackError, TrackManager, TrackOutput, TrackStage};

/// A stage of [`Pipeline::step`], reported to the caller's [`StageClock`] as it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Detection (and, on the first frame, the ground-plane fit).
    Detect,
    /// Association, the tracks' updates and the choice of the robot.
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
    /// The detector's result: every candidate cluster, and the paper's choice of the robot (the
    /// lowest cost with J ≤ γ3).
    pub detection: FrameDetection,
    /// The floor frame of the fitted ground plane (where the contour and the track live).
    pub floor: FloorFrame,
    /// Per candidate: the id of the track it was associated with or started (`None` when it was not
    /// offered or no track took it; always `None` for a detection-only pipeline).
    pub associations: Vec<Option<u64>>,
    /// The candidate that is the robot this frame: the reported track's; while no track is
    /// confirmed, the detector's choice when it was the only candidate offered; for a
    /// detection-only pipeline, the detector's choice.
    pub robot: Option<usize>,
    /// Parts of the robot ([`Candidate::may_be_part`]) were offered to the confirmed tracks this
    /// frame (a tracking pipeline with `tracker.manager.parts`).
    pub parts_offered: bool,
    /// The reported robot's contour points this frame (floor frame; empty when none).
    pub contour: Contour,
    /// The reported robot's track after this frame; `None` for a detection-only pipeline.
    pub track: Option<TrackOutput>,
    /// The reported robot's track id.
    pub track_id: Option<u64>,
    /// Every reported track after this frame, in rank order, each with its id (`target.max_robots`
    /// of them at most; the first is `track`). Empty for a detection-only pipeline or without a
    /// confirmed track.
    pub reported: Vec<TrackOutput>,
    /// Per entry of `reported`: its candidate this frame, if any.
    pub reported_candidates: Vec<Option<usize>>,
}

impl FrameOutput {
    /// The robot's candidate this frame, if any.
    pub fn robot_candidate(&self) -> Option<&Candidate> {
        self.robot.map(|i| &self.detection.candidates[i])
    }

    /// The frame's tracks.csv rows: one per reported track when several are reported, else the
    /// reported robot's row (its `none` row without a track); empty for a detection-only pipeline.
    pub fn track_rows(&self) -> Vec<&TrackOutput> {
        if self.reported.len() > 1 {
            self.reported.iter().collect()
        } else {
            self.track.iter().collect()
        }
    }

    /// What became of each candidate (for `candidates.csv`).
    pub fn fates(&self, max_cost: f64) -> Vec<CandidateFate> {
        (0..self.detection.candidates.len())
            .map(|i| CandidateFate {
                offered: self.detection.candidates[i].may_be_robot(max_cost),
                part: self.parts_offered && self.detection.candidates[i].may_be_part(max_cost),
                track_id: self.associations[i],
                robot: self.robot == Some(i) || self.reported_candidates.contains(&Some(i)),
            })
            .collect()
    }
}

/// The per-frame loop, the detector and the track manager driven frame by frame: detect, then
/// track, once per frame, in the order the method prescribes.
///
/// Takes [`Frame`]s in the sensor frame, one at a time; gives a [`FrameOutput`] per frame: the
/// detector's result (every candidate cluster), the track each candidate went to, the reported
/// robot's track and the contour points it took. The ground plane is fitted on the first frame
/// (paper Algorithm 1, initialisation); from then on each frame is detected, and every candidate with
/// J ≤ γ3 that the height cap did not cut is offered to the [`TrackManager`], which predicts each
/// track once, associates, updates and picks the robot.
///
/// The library reads no clock: a caller that measures latency passes a [`StageClock`], which
/// [`Pipeline::step`] calls as each stage ends.
///
/// ```
/// use startrack::sim::{self, Scenario, Trajectory};
/// use startrack::{Config, Pipeline, RobotModel, Sensor};
///
/// let scenario = Scenario {
///     duration_s: 1.0,
///     ..Scenario::preset(Sensor::Cube1, Trajectory::straight())
/// };
/// let mut pipeline = Pipeline::new(&Config::preset(Sensor::Cube1), &RobotModel::turtlebot4())?;
/// for (frame, _truth) in sim::run(&scenario)? {
///     let out = pipeline.step(&frame, &mut ())?;
///     assert!(out.robot_candidate().is_some());
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Pipeline {
    config: Config,
    detector: Option<Detector>,
    tracker: Option<TrackManager>,
    frames: usize,
}

impl Pipeline {
    /// Detection and tracking with `config`; `robot` gives the tracker its prior extent.
    pub fn new(config: &Config, robot: &RobotModel) -> Result<Self, TrackError> {
        Ok(Self {
            tracker: Some(
                TrackManager::new(&config.tracker, robot)?
                    .with_max_robots(config.target.max_robots),
            ),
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

    /// The track manager (`None` for a detection-only pipeline).
    pub fn tracker(&self) -> Option<&TrackManager> {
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
        let detection = detector.detect(&frame.cloud);
        clock.stage_done(Stage::Detect);
        let floor = *detector.floor();
        let paper_choice = detection
            .detection
            .as_ref()
            .and_then(|d| detection.candidates.iter().position(|c| *c == d.robot));
        let mut output = FrameOutput {
            index,
            stamp_s: frame.stamp_s,
            associations: vec![None; detection.candidates.len()],
            robot: paper_choice,
            parts_offered: false,
            detection,
            floor,
            contour: Contour::default(),
            track: None,
            track_id: None,
            reported: Vec::new(),
            reported_candidates: Vec::new(),
        };
        if let Some(manager) = &mut self.tracker {
            let max_cost = self.config.target.max_cost;
            let candidates = &output.detection.candidates;
            // The whole-robot candidates, then the parts (`Candidate::may_be_part`).
            let mut offered: Vec<usize> = (0..candidates.len())
                .filter(|&i| candidates[i].may_be_robot(max_cost))
                .collect();
            let whole = offered.len();
            output.parts_offered = self.config.tracker.manager.parts;
            if output.parts_offered {
                offered
                    .extend((0..candidates.len()).filter(|&i| candidates[i].may_be_part(max_cost)));
            }
            let offers: Vec<Offer> = offered
                .iter()
                .enumerate()
                .map(|(k, &i)| {
                    let c = &candidates[i];
                    Offer {
                        centre_m: [c.center_floor.x, c.center_floor.y],
                        cost: c.cost,
                        points: detector.candidate_points(i),
                        times: detector.candidate_times(i),
                        part: k >= whole,
                    }
                })
                .collect();
            let managed = manager.step(index, frame.stamp_s, &offers, &floor)?;
            for (k, &i) in offered.iter().enumerate() {
                output.associations[i] = managed.associations[k];
            }
            // With a confirmed track the robot is the reported track's candidate (none while the
            // confirmed tracks cannot tell the robot from a look-alike: `unmoved = "alone"`).
            // Before any is confirmed, the detector's choice stands only when it was the one whole
            // candidate offered: with two, the lower cost alone cannot tell the robot from clutter,
            // and the tracks will.
            let confirmed = manager
                .tracks()
                .iter()
                .any(|t| t.stage == TrackStage::Confirmed);
            if confirmed || whole != 1 {
                output.robot = managed.reported_offer.map(|k| offered[k]);
            }
            output.contour = managed.contour;
            output.track = Some(managed.track);
            output.track_id = managed.reported_id;
            for r in managed.reported {
                output.reported_candidates.push(r.offer.map(|k| offered[k]));
                output.reported.push(r.track);
            }
        }
        clock.stage_done(Stage::Track);
        self.frames += 1;
        Ok(output)
    }
}
