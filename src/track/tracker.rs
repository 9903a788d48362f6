//! The track's life cycle around the filter (`docs/tracker.md`, "Track life cycle", "Heading").
//!
//! Takes, frame by frame, a stamp and the frame's contour points (or none); gives a [`TrackOutput`].
//! A track starts on the first detection (prior extent from the robot description, centre corrected
//! for the one-sided view, velocity 0), coasts on frames without one (predict only), and ends after
//! `max_coast_s` without detections or when its position std passes `max_position_std_m`; the next
//! detection starts a new one. A numerical failure of the filter is returned as a value in
//! [`TrackOutput::failure`] and the track restarts — no NaN is ever emitted. [`Tracker`] is the only
//! type in the crate that keeps state from frame to frame.

use nalgebra::{Matrix2, Vector2};

use super::TrackError;
use super::contour::{Contour, ContourExtractor};
use super::iekf::{IekfOptions, update_with_noise};
use super::model::{CX, CY, Estimate, Model, predict};
use crate::config::TrackerConfig;
use crate::detect::Detection;
use crate::geometry::{FloorFrame, wrap_angle};
use crate::robot::RobotModel;

/// The state of the track after a frame (the `status` column of tracks.csv).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TrackStatus {
    /// Updated with this frame's points.
    Tracking,
    /// Predicted only: no detection in this frame.
    Coasting,
    /// No track.
    None,
}

impl TrackStatus {
    /// The `status` column value of tracks.csv.
    pub fn name(self) -> &'static str {
        match self {
            TrackStatus::Tracking => "tracking",
            TrackStatus::Coasting => "coasting",
            TrackStatus::None => "none",
        }
    }

    /// True for `tracking` and `coasting`: there is an estimate.
    pub fn has_track(self) -> bool {
        matches!(self, TrackStatus::Tracking | TrackStatus::Coasting)
    }
}

/// What the tracker gives for one frame.
#[derive(Debug)]
pub struct TrackOutput {
    /// The frame index given to [`Tracker::step`].
    pub frame: usize,
    /// The frame's stamp, in seconds.
    pub stamp_s: f64,
    pub status: TrackStatus,
    /// The estimate at `stamp_s` (`None` when status is `None`).
    pub estimate: Option<Estimate>,
    /// The reported heading: the robot's facing from its velocity, kept through stops and
    /// reversals (the rule in docs/tracker.md, "Heading"; `None` without a track).
    pub heading_rad: Option<f64>,
    /// Gauss–Newton iterations of this frame's update (0 when coasting).
    pub iterations: usize,
    /// True when the update's stop test passed (or no update ran).
    pub converged: bool,
    /// Points used by the update.
    pub points_used: usize,
    /// Non-finite input points skipped.
    pub points_skipped: usize,
    /// True when a new track started at this frame.
    pub started: bool,
    /// The filter failure that ended the previous track at this frame, if any.
    pub failure: Option<TrackError>,
    /// The track's id from the track manager (never reused in a run); `None` without a track and
    /// for the single-track [`Tracker`].
    pub track_id: Option<u64>,
}

/// The tracker predicted to one frame's stamp ([`Tracker::predict`]): what the detector is hinted
/// with and what [`Tracker::update`] completes.
#[derive(Debug)]
pub struct Prediction {
    frame: usize,
    stamp_s: f64,
    /// The current track predicted to `stamp_s`, or the failure that ends it; `None` without a track.
    predicted: Option<Result<Track, TrackError>>,
}

impl Prediction {
    /// The frame index given to [`Tracker::predict`].
    pub fn frame(&self) -> usize {
        self.frame
    }

    /// The frame's stamp, in seconds.
    pub fn stamp_s(&self) -> f64 {
        self.stamp_s
    }

    /// The current track's estimate predicted to this frame, if there is a track.
    pub fn estimate(&self) -> Option<&Estimate> {
        match &self.predicted {
            Some(Ok(track)) => Some(&track.estimate),
            _ => None,
        }
    }
}

impl TrackOutput {
    /// The output of a frame without a track (status `None`), to fill in.
    pub(crate) fn none(frame: usize, stamp_s: f64) -> Self {
        Self {
            frame,
            stamp_s,
            status: TrackStatus::None,
            estimate: None,
            heading_rad: None,
            iterations: 0,
            converged: true,
            points_used: 0,
            points_skipped: 0,
            started: false,
            failure: None,
            track_id: None,
        }
    }
}

#[derive(Debug, Clone)]
struct Track {
    estimate: Estimate,
    last_detection_s: f64,
    facing: Facing,
}

/// The tracker: the model, the current track if any, and the last stamp.
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackerConfig,
    model: Model,
    options: IekfOptions,
    track: Option<Track>,
    last_stamp_s: Option<f64>,
    /// Finite input points of the current frame (reused).
    finite: Vec<Vector2<f64>>,
    /// Their sensor covariances, when the frame's contour came with them (reused).
    finite_noise: Vec<Matrix2<f64>>,
    contour: ContourExtractor,
}

impl Tracker {
    /// A tracker for `config` (validated here) with the prior extent from `robot`.
    pub fn new(config: &TrackerConfig, robot: &RobotModel) -> Result<Self, TrackError> {
        let model = Model::new(config, robot)?;
        Ok(Self {
            options: IekfOptions::from_config(config),
            config: config.clone(),
            model,
            track: None,
            last_stamp_s: None,
            finite: Vec::new(),
            finite_noise: Vec::new(),
            contour: ContourExtractor::new(config, robot),
        })
    }

    /// The filter's model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// The current track's latest estimate, if there is a track.
    pub fn estimate(&self) -> Option<&Estimate> {
        self.track.as_ref().map(|t| &t.estimate)
    }

    /// Predicts the current track to the frame at `stamp_s`: the first half of a frame, once per
    /// frame. The `Prediction` goes to
    /// [`Tracker::update`] (or [`Tracker::update_points`]) with the frame's detection.
    ///
    /// A track that has gone unseen for more than `max_coast_s` ends here. Errors: a non-finite
    /// stamp, or a stamp before the previous frame's (both name the frame); repeated stamps are fine
    /// (T = 0). A failed prediction is not an error: it ends the track, reported by the update.
    pub fn predict(&mut self, frame: usize, stamp_s: f64) -> Result<Prediction, TrackError> {
        advance_clock(&mut self.last_stamp_s, frame, stamp_s)?;
        // A track that has gone unseen too long ends, even if this frame has points.
        if let Some(track) = &self.track
            && stamp_s - track.last_detection_s > self.config.max_coast_s
        {
            self.track = None;
        }
        let predicted = self.track.as_ref().map(|t| {
            predict(&t.estimate, stamp_s - t.estimate.stamp_s, &self.model).map(|estimate| Track {
                estimate,
                last_detection_s: t.last_detection_s,
                facing: t.facing,
            })
        });
        Ok(Prediction {
            frame,
            stamp_s,
            predicted,
        })
    }

    /// Completes the frame of `prediction` with the frame's detection: extracts its contour points
    /// (gated against the predicted track) and updates, starts or coasts the track.
    ///
    /// Returns the track's output and the contour points fed to the filter.
    pub fn update(
        &mut self,
        prediction: Prediction,
        detection: Option<&Detection>,
        floor: &FloorFrame,
    ) -> (TrackOutput, Contour) {
        let contour = detection.map_or_else(Contour::default, |d| {
            let gate = prediction.estimate().map(|e| (e, &self.model));
            self.contour
                .extract(&d.points, d.times.as_deref(), floor, gate)
        });
        let out = self.update_points_from(
            prediction,
            &contour.points,
            &contour.noise,
            Vector2::zeros(),
        );
        (out, contour)
    }

    /// Completes the frame of `prediction` with its contour points (`None` or empty: no detection),
    /// for callers with their own detector. Filter failures restart the track and are reported in
    /// [`TrackOutput::failure`].
    pub fn update_points(
        &mut self,
        prediction: Prediction,
        points: Option<&[Vector2<f64>]>,
    ) -> TrackOutput {
        self.update_points_from(prediction, points.unwrap_or(&[]), &[], Vector2::zeros())
    }

    /// [`Tracker::update_points`] with each point's sensor covariance (`noise` empty: none) and the
    /// sensor's position in the tracker's frame, for points that do not come from a sensor at the
    /// origin (several sensors in one world frame, `crate::fusion`): a new track's centre is moved
    /// away from `sensor_m` rather than from the origin (docs/tracker.md, "Initialisation").
    pub fn update_points_from(
        &mut self,
        prediction: Prediction,
        points: &[Vector2<f64>],
        noise: &[Matrix2<f64>],
        sensor_m: Vector2<f64>,
    ) -> TrackOutput {
        let Prediction {
            frame,
            stamp_s,
            predicted,
        } = prediction;
        self.finite.clear();
        self.finite_noise.clear();
        let mut points_skipped = 0;
        for (i, p) in points.iter().enumerate() {
            if p.x.is_finite() && p.y.is_finite() {
                self.finite.push(*p);
                if let Some(n) = noise.get(i) {
                    self.finite_noise.push(*n);
                }
            } else {
                points_skipped += 1;
            }
        }
        let detected = !self.finite.is_empty();
        let mut out = TrackOutput {
            points_skipped,
            ..TrackOutput::none(frame, stamp_s)
        };
        self.track = None;
        match predicted {
            Some(Ok(track)) => match self.advance(track, stamp_s, detected, &mut out) {
                Ok(next) => self.track = next,
                Err(e) => out.failure = Some(e),
            },
            Some(Err(e)) => out.failure = Some(e),
            None => {}
        }
        if self.track.is_none() && detected {
            self.start(stamp_s, sensor_m, &mut out);
        }
        if let Some(track) = &mut self.track {
            track.facing.observe(&track.estimate, &self.config);
            out.heading_rad = Some(track.facing.heading(&track.estimate));
            out.estimate = Some(track.estimate.clone());
        } else {
            out.status = TrackStatus::None;
        }
        out
    }

    /// Advances to the frame at `stamp_s` with its contour points (`None` or empty: no detection):
    /// [`Tracker::predict`] then [`Tracker::update_points`].
    ///
    /// Errors: a non-finite stamp, or a stamp before the previous frame's (both name the frame).
    /// Repeated stamps are fine (T = 0). Filter failures restart the track and are reported in
    /// [`TrackOutput::failure`].
    pub fn step(
        &mut self,
        frame: usize,
        stamp_s: f64,
        points: Option<&[Vector2<f64>]>,
    ) -> Result<TrackOutput, TrackError> {
        let prediction = self.predict(frame, stamp_s)?;
        Ok(self.update_points(prediction, points))
    }

    /// Updates the predicted track with this frame's points (or coasts it); `Ok(None)` when it ends.
    fn advance(
        &self,
        predicted: Track,
        stamp_s: f64,
        detected: bool,
        out: &mut TrackOutput,
    ) -> Result<Option<Track>, TrackError> {
        let (estimate, last_detection_s) = if detected {
            let up = update_with_noise(
                &predicted.estimate,
                &self.finite,
                &self.finite_noise,
                &self.model,
                &self.options,
            )?;
            out.iterations = up.iterations;
            out.converged = up.converged;
            out.points_used = up.points_used;
            out.status = TrackStatus::Tracking;
            (up.estimate, stamp_s)
        } else {
            out.status = TrackStatus::Coasting;
            (predicted.estimate, predicted.last_detection_s)
        };
        if !estimate.is_finite() {
            return Err(TrackError::NonFinite { what: "estimate" });
        }
        if estimate.pos_std_m() > self.config.max_position_std_m {
            out.status = TrackStatus::None;
            return Ok(None);
        }
        Ok(Some(Track {
            estimate,
            last_detection_s,
            facing: predicted.facing,
        }))
    }

    /// Starts a track from this frame's points seen from `sensor_m` (and updates it with them).
    fn start(&mut self, stamp_s: f64, sensor_m: Vector2<f64>, out: &mut TrackOutput) {
        // The initial centre is moved away from the sensor: start in the sensor's place, then shift
        // back (ψ and the velocity start at 0, so only the centre moves).
        let relative: Vec<Vector2<f64>> = self.finite.iter().map(|p| p - sensor_m).collect();
        let Some(mut initial) = self
            .model
            .initial_estimate(stamp_s, &relative, &self.config)
        else {
            return;
        };
        initial.x[CX] += sensor_m.x;
        initial.x[CY] += sensor_m.y;
        match update_with_noise(
            &initial,
            &self.finite,
            &self.finite_noise,
            &self.model,
            &self.options,
        ) {
            Ok(up) if up.estimate.is_finite() => {
                out.iterations = up.iterations;
                out.converged = up.converged;
                out.points_used = up.points_used;
                out.status = TrackStatus::Tracking;
                out.started = true;
                self.track = Some(Track {
                    estimate: up.estimate,
                    last_detection_s: stamp_s,
                    facing: Facing::default(),
                });
            }
            Ok(_) => {
                out.failure
                    .get_or_insert(TrackError::NonFinite { what: "estimate" });
            }
            Err(e) => {
                out.failure.get_or_insert(e);
            }
        }
    }
}

/// Moves `last_stamp_s` to `stamp_s`: an error, leaving it as it was, when the stamp is not finite or
/// before the last one (repeated stamps are fine).
pub(crate) fn advance_clock(
    last_stamp_s: &mut Option<f64>,
    frame: usize,
    stamp_s: f64,
) -> Result<(), TrackError> {
    if !stamp_s.is_finite() {
        return Err(TrackError::InvalidStamp { frame, stamp_s });
    }
    if let Some(previous_s) = *last_stamp_s
        && stamp_s < previous_s
    {
        return Err(TrackError::TimeWentBackwards {
            frame,
            stamp_s,
            previous_s,
        });
    }
    *last_stamp_s = Some(stamp_s);
    Ok(())
}

/// A wheeled robot's facing, the heading the tracker reports. A differential drive moves forwards
/// or backwards along its facing, never sideways, so the velocity gives the facing up to a half
/// turn: once the speed reaches `heading_min_speed_mps`, the facing is the velocity's direction or
/// its opposite, whichever is nearer the last facing (a reversal keeps the facing). Below that
/// speed the last facing stands, or ψ before the track has moved. The first motion is taken to be
/// forwards: a robot that starts a track by reversing is reported half a turn off until it turns.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Facing(Option<f64>);

impl Facing {
    /// Takes this frame's estimate into the facing.
    pub(crate) fn observe(&mut self, estimate: &Estimate, config: &TrackerConfig) {
        let v = estimate.velocity();
        let speed = v.norm();
        if speed >= config.heading_min_speed_mps && speed > 0.0 {
            let travel = v.y.atan2(v.x);
            self.0 = Some(match self.0 {
                Some(last) if wrap_angle(travel - last).abs() > std::f64::consts::FRAC_PI_2 => {
                    wrap_angle(travel + std::f64::consts::PI)
                }
                _ => travel,
            });
        }
    }

    /// The reported heading.
    pub(crate) fn heading(&self, estimate: &Estimate) -> f64 {
        self.0.unwrap_or_else(|| estimate.psi())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kinematic part of the state is all `Facing` reads.
    const F0_FOR_TEST: usize = super::super::model::F0;

    #[test]
    fn the_facing_follows_the_velocity_and_survives_stops_and_reversals() {
        let config = TrackerConfig::default();
        let at = |vx: f64, vy: f64, psi: f64| {
            let mut x = nalgebra::DVector::zeros(F0_FOR_TEST);
            x[2] = psi;
            x[3] = vx;
            x[4] = vy;
            Estimate {
                stamp_s: 0.0,
                x,
                p: nalgebra::DMatrix::identity(F0_FOR_TEST, F0_FOR_TEST),
                axis_fixed: false,
            }
        };
        let mut f = Facing::default();
        // At rest before any motion: ψ.
        f.observe(&at(0.0, 0.01, 0.3), &config);
        assert_eq!(f.heading(&at(0.0, 0.01, 0.3)), 0.3);
        // Driving +y, then turning left through 60°: the facing follows.
        f.observe(&at(0.0, 0.2, 0.3), &config);
        assert!((f.heading(&at(0.0, 0.2, 0.3)) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let a = 150_f64.to_radians();
        f.observe(&at(0.2 * a.cos(), 0.2 * a.sin(), 0.3), &config);
        assert!((f.heading(&at(0.0, 0.0, 0.3)) - a).abs() < 1e-12);
        // Stopped: the facing stands. Backing up: it stays, half a turn from the velocity.
        f.observe(&at(0.01, 0.0, 0.3), &config);
        assert!((f.heading(&at(0.0, 0.0, 0.3)) - a).abs() < 1e-12);
        f.observe(&at(-0.2 * a.cos(), -0.2 * a.sin(), 0.3), &config);
        assert!((f.heading(&at(0.0, 0.0, 0.3)) - a).abs() < 1e-12);
    }

    fn arc(c: Vector2<f64>) -> Vec<Vector2<f64>> {
        (0..20)
            .map(|i| {
                let a = std::f64::consts::PI * (0.6 + 0.8 * i as f64 / 19.0);
                c + Vector2::new(0.17 * a.cos(), 0.17 * a.sin())
            })
            .collect()
    }

    #[test]
    fn a_failed_update_is_reported_and_the_track_restarts() {
        let mut tracker =
            Tracker::new(&TrackerConfig::default(), &RobotModel::turtlebot4()).unwrap();
        let pts = arc(Vector2::new(2.0, 0.0));
        assert!(tracker.step(0, 0.0, Some(&pts)).unwrap().started);
        // Corrupt the covariance: P is no longer positive definite.
        let track = tracker.track.as_mut().unwrap();
        track.estimate.p[(0, 0)] = -1.0;
        let out = tracker.step(1, 0.1, Some(&pts)).unwrap();
        assert!(
            matches!(out.failure, Some(TrackError::NotPositiveDefinite { .. })),
            "{:?}",
            out.failure
        );
        assert!(out.started);
        assert_eq!(out.status, TrackStatus::Tracking);
        let e = out.estimate.unwrap();
        assert!(e.is_finite() && e.p[(0, 0)] > 0.0);
        // Without points, a failing prediction ends the track: status none, no NaN.
        let track = tracker.track.as_mut().unwrap();
        track.estimate.x[3] = f64::NAN;
        let out = tracker.step(2, 0.2, None).unwrap();
        assert!(out.failure.is_some());
        assert_eq!(out.status, TrackStatus::None);
        assert!(out.estimate.is_none());
    }

    #[test]
    fn contour_is_gated_only_with_a_track() {
        use crate::detect::{Candidate, OrientedBox};
        use crate::geometry::Plane;
        use nalgebra::{Matrix3, Vector3};
        let plane = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap();
        let floor = FloorFrame::new(&plane, &Vector3::y()).unwrap();
        // Floor (x, y, 0.05) is sensor (−y, x, −0.95) for the Cube convention.
        let mut pts: Vec<[f32; 3]> = arc(Vector2::new(2.0, 0.0))
            .iter()
            .map(|p| [-p.y as f32, p.x as f32, -0.95])
            .collect();
        pts.push([-0.8, 2.0, -0.95]); // 0.8 m to the side: an outlier
        let detection = Detection {
            points: pts,
            times: None,
            robot: Candidate {
                obb: OrientedBox {
                    center: Vector3::zeros(),
                    axes: Matrix3::identity(),
                    edges_m: [0.3; 3],
                },
                points: 21,
                features: [0.0; 7],
                cost: 0.0,
                center_floor: Vector3::zeros(),
                cut: false,
                fill: None,
                part: false,
            },
            others: vec![],
        };
        // The outlier is the arc's outermost bin: keep the silhouette bins here.
        let mut config = TrackerConfig::default();
        config.contour.silhouette_bins = 0;
        let mut tracker = Tracker::new(&config, &RobotModel::turtlebot4()).unwrap();
        // Without a track: no gate.
        let mut fresh = tracker.clone();
        let prediction = fresh.predict(0, 0.0).unwrap();
        assert!(prediction.estimate().is_none());
        let (_, ungated) = fresh.update(prediction, Some(&detection), &floor);
        assert_eq!(ungated.gated_out, 0);
        let outlier = |p: &Vector2<f64>| (p - Vector2::new(2.0, 0.8)).norm() < 1e-6;
        assert!(ungated.points.iter().any(outlier));
        let robot: Vec<Vector2<f64>> = ungated
            .points
            .iter()
            .copied()
            .filter(|p| !outlier(p))
            .collect();
        tracker.step(0, 0.0, Some(&robot)).unwrap();
        let prediction = tracker.predict(1, 0.1).unwrap();
        let predicted = prediction.estimate().unwrap().position();
        assert!((predicted.x - 2.0).abs() < 0.05, "{predicted}");
        let (out, gated) = tracker.update(prediction, Some(&detection), &floor);
        assert_eq!(out.status, TrackStatus::Tracking);
        assert_eq!(gated.gated_out, 1);
        assert_eq!(gated.points, robot);
    }
}
