//! Metrics of a run against ground truth (docs/tracker.md, "Evaluation"): detection rate and false
//! detections, the paper's detected fraction, position / velocity RMSE, heading error while moving,
//! contour IoU, radial extent RMSE and position NEES; per-frame error series for plots.
//!
//! Rows are matched by `frame`. Truth is the reference: a tracks or detections row whose frame is not in
//! the truth, or a frame listed twice in one file, is an [`EvalError`] naming the file; a truth frame
//! with no tracks row counts as "no track" and one with no detections row as "not detected", and both are
//! counted (`frames_without_track_row`, `frames_without_detection_row`) so a truncated run shows.
//!
//! - Detection (over truth frames with `visible_points ≥ min_visible_points`): a hit is a `detected` row
//!   whose box centre is within `gate_m` of the true centre, horizontally in the floor frame. A false
//!   detection is any `detected` row that is not within the gate (in any frame). The detected fraction
//!   is the paper's count without truth: detected rows / rows (98 % Cube, 91 % D435i in the paper).
//! - Tracking (over frames whose status is `tracking` or `coasting`): position error
//!   `‖(x, y) − (x, y)_true‖`, velocity error `‖v − v_true‖`, heading error `wrap(heading − heading_true)`
//!   in (−π, π] only where the *estimated* speed is ≥ `min_speed_mps` (the tracker reports a heading
//!   from its velocity there) and the track has run `heading_settle_s` (a run of consecutive frames
//!   with a track starts the clock); RMSEs over those frames.
//! - Bias along the sensor ray: the position error split into its component along the unit vector
//!   from the floor-frame origin (the point below the sensor) to the true position (`radial`, negative
//!   = towards the sensor) and across it (`tangential`, counter-clockwise positive); their means and
//!   standard deviations tell bias from scatter.
//! - Shape: IoU of the estimated contour ([`shape::contour_polygon`], `contour_samples` vertices) with
//!   the footprint `robot.footprint(footprint_segments)` posed at the true pose; the radial RMSE compares
//!   each `r_i` with the true footprint's radius at the same body angle `2πi/N` (estimate measured from
//!   ψ, truth from the true heading), pooled over frames and angles.
//! - Consistency: NEES `eᵀ P⁻¹ e`, e = estimated − true position, P = [[pxx, pxy], [pxy, pyy]]; frames
//!   with a covariance that is not positive definite are left out (counted as `nees_frames` missing).

use std::collections::{BTreeMap, HashMap};
use std::f64::consts::TAU;

use serde::Serialize;

use super::EvalError;
use super::shape::{self, ContourInterpolation, ContourInterpolator};
use crate::geometry::wrap_angle;
use crate::robot::RobotModel;
use crate::runfiles::{DetectionRow, LatencyStats, Summary, TrackRow, TruthRow};
use crate::track::TrackStatus;

/// Evaluation settings; `Default` gives the values the demo and the quality bar use.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalOptions {
    /// A frame counts for the detection rate when the truth has at least this many robot points (50).
    pub min_visible_points: usize,
    /// A detection matches when its box centre is this close to the true centre, horizontally (0.25 m).
    pub gate_m: f64,
    /// The heading error is measured where the estimated speed is at least this (0.05 m/s).
    pub min_speed_mps: f64,
    /// ... and the track has existed this long, in seconds (2 s: the velocity needs a few frames).
    pub heading_settle_s: f64,
    /// How the contour is interpolated between the radii (the GP with the paper's kernel).
    pub contour: ContourInterpolation,
    /// Vertices of the estimated contour polygon (360).
    pub contour_samples: usize,
    /// Segments per circle of the true footprint (64).
    pub footprint_segments: usize,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            min_visible_points: 50,
            gate_m: 0.25,
            min_speed_mps: 0.05,
            heading_settle_s: 2.0,
            contour: ContourInterpolation::default(),
            contour_samples: 360,
            footprint_segments: 64,
        }
    }
}

/// One truth frame's errors; `None` where the frame has no track or the value is not defined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrameError {
    pub frame: usize,
    pub stamp_s: f64,
    /// `none` when the tracks file has no row for this frame.
    pub status: TrackStatus,
    pub position_error_m: Option<f64>,
    /// Position error along the ray from the floor-frame origin (negative: towards the sensor).
    pub radial_error_m: Option<f64>,
    /// Position error across that ray (counter-clockwise positive).
    pub tangential_error_m: Option<f64>,
    pub velocity_error_mps: Option<f64>,
    /// Wrapped to (−π, π]; only where the track is settled and moving (module docs).
    pub heading_error_rad: Option<f64>,
    pub iou: Option<f64>,
    /// RMS over the test angles of (estimated − true) radius.
    pub radial_rmse_m: Option<f64>,
    pub nees: Option<f64>,
}

/// A run's metrics (JSON names as in the demo's `summary.json`); `None` where no frame defines it.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Metrics {
    /// Truth frames.
    pub frames: usize,
    /// Truth frames with the robot visible (≥ `min_visible_points`).
    pub visible_frames: usize,
    /// Visible frames with a matching detection (needs detections).
    pub detected_visible_frames: Option<usize>,
    /// detected_visible_frames / visible_frames.
    pub detection_rate: Option<f64>,
    /// Detections farther than the gate from the true centre.
    pub false_detections: Option<usize>,
    /// Detection rows with `detected = true`.
    pub detected_frames: Option<usize>,
    /// detected_frames / detection rows: the paper's figure, without truth.
    pub detected_fraction: Option<f64>,
    pub frames_without_detection_row: Option<usize>,
    /// Frames with status tracking or coasting.
    pub track_frames: usize,
    pub frames_without_track_row: usize,
    pub position_rmse_m: Option<f64>,
    /// Mean and standard deviation of the radial error (module docs): the bias along the ray.
    pub radial_bias_m: Option<f64>,
    pub radial_std_m: Option<f64>,
    /// The same across the ray.
    pub tangential_bias_m: Option<f64>,
    pub tangential_std_m: Option<f64>,
    pub velocity_rmse_mps: Option<f64>,
    pub heading_rmse_rad: Option<f64>,
    /// Frames where the heading error was measured (settled and moving).
    pub heading_frames: usize,
    pub mean_iou: Option<f64>,
    pub radial_rmse_m: Option<f64>,
    pub mean_nees: Option<f64>,
    pub nees_frames: usize,
    /// Median total latency from summary.json ([`Metrics::attach_summary`]).
    pub ms_per_frame: Option<f64>,
    /// Per stage, from summary.json.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub latency_ms: BTreeMap<String, LatencyStats>,
    /// With several robots (or several tracks in a frame): the multi-object metrics (MOTA, MOTP,
    /// IDF1, ID switches, fragmentations; [`super::mot`]). The fields above are then over robot
    /// frames (docs/tracker.md, "Several robots").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mot: Option<super::MotMetrics>,
}

impl Metrics {
    /// Adds the latency of a `summary.json`.
    pub fn attach_summary(&mut self, summary: &Summary) {
        self.ms_per_frame = summary.ms_per_frame();
        self.latency_ms = summary.latency_ms.clone();
    }
}

/// Evaluates a run against the truth.
///
/// Returns the [`Metrics`]; [`evaluate_series`] also gives the per-frame errors for plots.
///
/// ```
/// use startrack::eval::{evaluate, EvalOptions};
/// use startrack::runfiles::{TrackRow, TruthRow};
/// use startrack::TrackStatus;
/// use startrack::RobotModel;
/// let truth = [TruthRow { frame: 0, stamp_s: 0.0, x_m: 1.0, y_m: 0.0, heading_rad: 0.0,
///                         vx_mps: 0.0, vy_mps: 0.0, visible_points: 100, robot_id: 0 }];
/// let mut track = TrackRow::none(0, 0.0);
/// track.status = TrackStatus::Tracking;
/// (track.x_m, track.y_m) = (Some(1.1), Some(0.0));
/// let m = evaluate(&truth, &[track], None, &RobotModel::turtlebot4(), &EvalOptions::default())?;
/// assert!((m.position_rmse_m.unwrap() - 0.1).abs() < 1e-12);
/// # Ok::<(), startrack::eval::EvalError>(())
/// ```
pub fn evaluate(
    truth: &[TruthRow],
    tracks: &[TrackRow],
    detections: Option<&[DetectionRow]>,
    robot: &RobotModel,
    options: &EvalOptions,
) -> Result<Metrics, EvalError> {
    evaluate_series(truth, tracks, detections, robot, options).map(|(m, _)| m)
}

/// [`evaluate`], plus one [`FrameError`] per truth frame, sorted by frame (with several robots, one
/// per truth row: each robot's frames, robot 0 first; see [`super::is_multi_robot`]).
pub fn evaluate_series(
    truth: &[TruthRow],
    tracks: &[TrackRow],
    detections: Option<&[DetectionRow]>,
    robot: &RobotModel,
    options: &EvalOptions,
) -> Result<(Metrics, Vec<FrameError>), EvalError> {
    if super::is_multi_robot(truth, tracks) {
        return super::multi::evaluate_multi(truth, tracks, detections, robot, options);
    }
    let truth_by_frame = index_by_frame(truth, |t| t.frame, "truth")?;
    let mut metrics = Metrics {
        frames: truth.len(),
        visible_frames: truth
            .iter()
            .filter(|t| t.visible_points >= options.min_visible_points)
            .count(),
        ..Metrics::default()
    };
    if let Some(detections) = detections {
        detection_metrics(truth, &truth_by_frame, detections, options, &mut metrics)?;
    }
    let series = frame_errors(truth, tracks, robot, options)?;
    metrics.frames_without_track_row = truth.len() - {
        let by_frame = index_by_frame(tracks, |t| t.frame, "tracks")?;
        truth
            .iter()
            .filter(|t| by_frame.contains_key(&t.frame))
            .count()
    };
    tracking_metrics(&series, &mut metrics);
    Ok((metrics, series))
}

/// The tracking metrics of a series of frame errors, into `metrics`.
pub(super) fn tracking_metrics(series: &[FrameError], metrics: &mut Metrics) {
    metrics.track_frames = series.iter().filter(|e| e.status.has_track()).count();
    metrics.position_rmse_m = rms(series.iter().filter_map(|e| e.position_error_m));
    (metrics.radial_bias_m, metrics.radial_std_m) =
        mean_std(series.iter().filter_map(|e| e.radial_error_m));
    (metrics.tangential_bias_m, metrics.tangential_std_m) =
        mean_std(series.iter().filter_map(|e| e.tangential_error_m));
    metrics.velocity_rmse_mps = rms(series.iter().filter_map(|e| e.velocity_error_mps));
    metrics.heading_rmse_rad = rms(series.iter().filter_map(|e| e.heading_error_rad));
    metrics.heading_frames = series
        .iter()
        .filter(|e| e.heading_error_rad.is_some())
        .count();
    metrics.mean_iou = mean(series.iter().filter_map(|e| e.iou));
    metrics.radial_rmse_m = rms(series.iter().filter_map(|e| e.radial_rmse_m));
    metrics.mean_nees = mean(series.iter().filter_map(|e| e.nees));
    metrics.nees_frames = series.iter().filter(|e| e.nees.is_some()).count();
}

/// One [`FrameError`] per truth frame, sorted by frame.
pub fn frame_errors(
    truth: &[TruthRow],
    tracks: &[TrackRow],
    robot: &RobotModel,
    options: &EvalOptions,
) -> Result<Vec<FrameError>, EvalError> {
    let truth_by_frame = index_by_frame(truth, |t| t.frame, "truth")?;
    let tracks_by_frame = index_by_frame(tracks, |t| t.frame, "tracks")?;
    check_frames_in_truth(tracks.iter().map(|t| t.frame), &truth_by_frame, "tracks")?;
    let footprint = robot.footprint(options.footprint_segments);
    let mut order: Vec<&TruthRow> = truth.iter().collect();
    order.sort_by_key(|t| t.frame);
    // One interpolator per number of radii (a run has one).
    let mut interpolators: HashMap<usize, Option<ContourInterpolator>> = HashMap::new();
    let mut out = Vec::with_capacity(order.len());
    // Stamp of the first frame of the current run of frames with a track.
    let mut run_start: Option<f64> = None;
    for t in order {
        let none;
        let row = match tracks_by_frame.get(&t.frame) {
            Some(&i) => &tracks[i],
            None => {
                none = TrackRow::none(t.frame, t.stamp_s);
                &none
            }
        };
        let interpolator = interpolators
            .entry(row.radii_m.len())
            .or_insert_with(|| {
                ContourInterpolator::new(
                    options.contour,
                    row.radii_m.len(),
                    options.contour_samples,
                )
            })
            .as_ref();
        run_start = match (row.status.has_track(), run_start) {
            (false, _) => None,
            (true, None) => Some(t.stamp_s),
            (true, start) => start,
        };
        let settled = run_start.is_some_and(|s| t.stamp_s - s >= options.heading_settle_s);
        out.push(frame_error(
            t,
            row,
            &footprint,
            interpolator,
            settled,
            options,
        ));
    }
    Ok(out)
}

/// The position NEES `eᵀ P⁻¹ e` for P = [[pxx, pxy], [pxy, pyy]]; `None` unless P is positive definite.
pub fn position_nees(e_m: [f64; 2], pxx_m2: f64, pxy_m2: f64, pyy_m2: f64) -> Option<f64> {
    let det = pxx_m2 * pyy_m2 - pxy_m2 * pxy_m2;
    if !(pxx_m2 > 0.0 && det > 0.0 && det.is_finite()) {
        return None;
    }
    let [ex, ey] = e_m;
    Some((pyy_m2 * ex * ex - 2.0 * pxy_m2 * ex * ey + pxx_m2 * ey * ey) / det)
}

fn frame_error(
    t: &TruthRow,
    r: &TrackRow,
    footprint: &[[f64; 2]],
    interpolator: Option<&ContourInterpolator>,
    settled: bool,
    options: &EvalOptions,
) -> FrameError {
    let mut e = FrameError {
        frame: t.frame,
        stamp_s: t.stamp_s,
        status: r.status,
        position_error_m: None,
        radial_error_m: None,
        tangential_error_m: None,
        velocity_error_mps: None,
        heading_error_rad: None,
        iou: None,
        radial_rmse_m: None,
        nees: None,
    };
    if !r.status.has_track() {
        return e;
    }
    if let (Some(x), Some(y)) = (r.x_m, r.y_m) {
        let err = [x - t.x_m, y - t.y_m];
        e.position_error_m = Some(err[0].hypot(err[1]));
        let range = t.x_m.hypot(t.y_m);
        if range > 0.0 {
            let u = [t.x_m / range, t.y_m / range];
            e.radial_error_m = Some(err[0] * u[0] + err[1] * u[1]);
            e.tangential_error_m = Some(err[1] * u[0] - err[0] * u[1]);
        }
        if let (Some(pxx), Some(pxy), Some(pyy)) = (r.pxx_m2, r.pxy_m2, r.pyy_m2) {
            e.nees = position_nees(err, pxx, pxy, pyy);
        }
        if let (Some(psi), Some(interpolator)) = (r.psi_rad, interpolator) {
            let est = interpolator.polygon([x, y], psi, &r.radii_m);
            let true_fp = shape::posed_polygon(footprint, [t.x_m, t.y_m], t.heading_rad);
            e.iou = est.map(|est| shape::iou(&est, &true_fp));
        }
    }
    if let (Some(vx), Some(vy)) = (r.vx_mps, r.vy_mps) {
        e.velocity_error_mps = Some((vx - t.vx_mps).hypot(vy - t.vy_mps));
    }
    if let (Some(h), Some(vx), Some(vy)) = (r.heading_rad, r.vx_mps, r.vy_mps)
        && settled
        && vx.hypot(vy) >= options.min_speed_mps
    {
        e.heading_error_rad = Some(wrap_angle(h - t.heading_rad));
    }
    if !r.radii_m.is_empty() {
        let n = r.radii_m.len();
        let sq: Option<f64> = r
            .radii_m
            .iter()
            .enumerate()
            .map(|(i, est)| {
                shape::radius_along(footprint, TAU * i as f64 / n as f64)
                    .map(|tr| (est - tr).powi(2))
            })
            .sum();
        e.radial_rmse_m = sq.map(|s| (s / n as f64).sqrt());
    }
    e
}

pub(super) fn detection_metrics(
    truth: &[TruthRow],
    truth_by_frame: &HashMap<usize, usize>,
    detections: &[DetectionRow],
    options: &EvalOptions,
    m: &mut Metrics,
) -> Result<(), EvalError> {
    let det_by_frame = index_by_frame(detections, |d| d.frame, "detections")?;
    check_frames_in_truth(
        detections.iter().map(|d| d.frame),
        truth_by_frame,
        "detections",
    )?;
    let within_gate = |d: &DetectionRow| -> bool {
        let t = &truth[truth_by_frame[&d.frame]];
        match (d.x_m, d.y_m) {
            (Some(x), Some(y)) => (x - t.x_m).hypot(y - t.y_m) <= options.gate_m,
            _ => false,
        }
    };
    let hits = truth
        .iter()
        .filter(|t| t.visible_points >= options.min_visible_points)
        .filter(|t| {
            det_by_frame
                .get(&t.frame)
                .is_some_and(|&i| detections[i].detected && within_gate(&detections[i]))
        })
        .count();
    let detected = detections.iter().filter(|d| d.detected).count();
    m.detected_visible_frames = Some(hits);
    m.detection_rate = ratio(hits, m.visible_frames);
    m.false_detections = Some(
        detections
            .iter()
            .filter(|d| d.detected && !within_gate(d))
            .count(),
    );
    m.detected_frames = Some(detected);
    m.detected_fraction = ratio(detected, detections.len());
    m.frames_without_detection_row = Some(
        truth
            .iter()
            .filter(|t| !det_by_frame.contains_key(&t.frame))
            .count(),
    );
    Ok(())
}

pub(super) fn index_by_frame<T>(
    rows: &[T],
    frame: impl Fn(&T) -> usize,
    file: &'static str,
) -> Result<HashMap<usize, usize>, EvalError> {
    let mut map = HashMap::with_capacity(rows.len());
    for (i, row) in rows.iter().enumerate() {
        if map.insert(frame(row), i).is_some() {
            return Err(EvalError::DuplicateFrame {
                file,
                frame: frame(row),
            });
        }
    }
    Ok(map)
}

pub(super) fn check_frames_in_truth(
    frames: impl Iterator<Item = usize>,
    truth_by_frame: &HashMap<usize, usize>,
    file: &'static str,
) -> Result<(), EvalError> {
    let missing: Vec<usize> = frames.filter(|f| !truth_by_frame.contains_key(f)).collect();
    match missing.first() {
        None => Ok(()),
        Some(&first) => Err(EvalError::FrameNotInTruth {
            file,
            frame: first,
            count: missing.len(),
        }),
    }
}

fn ratio(a: usize, b: usize) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Mean and (population) standard deviation.
fn mean_std(values: impl Iterator<Item = f64>) -> (Option<f64>, Option<f64>) {
    let v: Vec<f64> = values.collect();
    let Some(m) = mean(v.iter().copied()) else {
        return (None, None);
    };
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64;
    (Some(m), Some(var.sqrt()))
}

fn rms(values: impl Iterator<Item = f64>) -> Option<f64> {
    mean(values.map(|v| v * v)).map(f64::sqrt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nees_of_a_known_covariance() {
        assert!((position_nees([0.1, 0.2], 0.01, 0.0, 0.04).unwrap() - 2.0).abs() < 1e-12);
        // Correlated: P = [[2, 1], [1, 2]], e = (1, 1): eᵀP⁻¹e = 2/3.
        assert!((position_nees([1.0, 1.0], 2.0, 1.0, 2.0).unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert!(position_nees([1.0, 0.0], 1.0, 1.0, 1.0).is_none());
        assert!(position_nees([1.0, 0.0], -1.0, 0.0, -1.0).is_none());
    }

    #[test]
    fn empty_inputs_give_no_values() {
        let m = evaluate(
            &[],
            &[],
            Some(&[]),
            &RobotModel::turtlebot4(),
            &EvalOptions::default(),
        )
        .unwrap();
        assert_eq!(m.frames, 0);
        assert!(m.detection_rate.is_none() && m.position_rmse_m.is_none() && m.mean_iou.is_none());
    }
}
