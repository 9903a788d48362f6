//! Odometry as ground truth (docs/recordings.md, "Odometry as ground truth"): the robot's own poses,
//! in their own frame and clock, turned into per-frame truth in the floor frame.
//!
//! Takes the poses ([`Pose2`], e.g. from `/odom` via `io::poses`) and the run's tracks; gives one
//! [`TruthRow`] per track row the poses cover, and an [`AlignmentReport`]. The model: floor pose =
//! `floor_from_odom` (an unknown SE(2) transform) applied to the odometry pose at track time + an
//! unknown clock offset. [`AlignMode::Se2`] estimates both from the tracked positions with
//! [`super::align::align`] (closed-form 2-D rigid fit, 1-D offset search bounded by
//! `max_time_offset_s`); [`AlignMode::None`] takes the poses as already in the floor frame and clock;
//! [`AlignMode::Window`] keeps the offset of the whole run but fits the transform on a window of
//! `window_s` around each frame, so slow odometry drift is followed, and reports the drift rate: how
//! far the alignment of the last window puts the robot from where the first window's alignment puts it,
//! per metre the odometry travelled between the two windows' centres.
//!
//! The odometry does not say whether the sensor saw the robot, so every covered frame's
//! `visible_points` is the caller's value (the detection threshold: every covered frame counts).
//! Velocities are central differences of the interpolated poses (±[`VELOCITY_HALF_STEP_S`]); a pose
//! source without headings gets the direction of motion.

use serde::Serialize;

use super::align::{self, Alignment, OdomSample, Se2, fit_se2, interpolate};
use crate::geometry::wrap_angle;
use crate::io::poses::Pose2;
use crate::runfiles::{TrackRow, TruthRow};
use crate::track::TrackStatus;

/// Half the time step of the velocity's central difference (s).
pub const VELOCITY_HALF_STEP_S: f64 = 0.05;

/// A window's positions must spread at least this far (RMS about their centroid, m) for its own yaw;
/// a window with less (the robot standing) keeps the whole run's yaw and fits only the translation.
const MIN_WINDOW_SPREAD_M: f64 = 0.1;

/// Pairs a window needs for a fit of its own.
const MIN_WINDOW_PAIRS: usize = 5;

/// How the poses are brought into the floor frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AlignMode {
    /// Already in the floor frame and the tracks' clock.
    None,
    /// One SE(2) transform and one clock offset for the whole run.
    #[default]
    Se2,
    /// The run's clock offset, a transform per sliding window, and the drift rate.
    Window,
}

/// Alignment settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignOptions {
    pub mode: AlignMode,
    /// The clock offset is searched in [−this, this] (s).
    pub max_time_offset_s: f64,
    /// The offset search's grid step (s), refined below it.
    pub step_s: f64,
    /// [`AlignMode::Window`]: the window length (s).
    pub window_s: f64,
}

impl Default for AlignOptions {
    fn default() -> Self {
        Self {
            mode: AlignMode::Se2,
            max_time_offset_s: 1.0,
            step_s: 0.02,
            window_s: 10.0,
        }
    }
}

/// One window of [`AlignMode::Window`]'s report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowFit {
    /// Track time span of the window (s).
    pub start_s: f64,
    pub end_s: f64,
    /// Odometry distance travelled at the window's mean pair time (m).
    pub distance_m: f64,
    /// The centroid of the window's odometry positions, in the odometry frame (m).
    pub odom_centroid_m: [f64; 2],
    pub yaw_rad: f64,
    pub t_m: [f64; 2],
    pub residual_rms_m: f64,
    pub pairs: usize,
}

impl WindowFit {
    fn se2(&self) -> Se2 {
        Se2 {
            yaw_rad: self.yaw_rad,
            t_m: self.t_m,
        }
    }
}

/// What the alignment found (printed by `eval`, and in eval.json as `alignment`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlignmentReport {
    pub mode: AlignMode,
    /// Where the poses came from.
    pub source: String,
    /// Odometry time = track time + this (s).
    pub time_offset_s: f64,
    /// `floor_from_odom` of the whole run.
    pub yaw_rad: f64,
    pub t_m: [f64; 2],
    /// RMS distance of the tracked positions from the aligned poses (m): the whole run's transform,
    /// or with windows each frame's own.
    pub residual_rms_m: f64,
    /// Tracked positions paired with poses.
    pub pairs: usize,
    /// Frames with truth (covered by the poses after the offset).
    pub truth_frames: usize,
    /// Track rows outside the poses' span (left out of the evaluation).
    pub frames_outside: usize,
    /// Odometry distance travelled over the covered frames (m).
    pub distance_m: f64,
    /// [`AlignMode::Window`]: net drift per metre travelled (m/m), over consecutive windows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift_rate: Option<f64>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub windows: Vec<WindowFit>,
}

/// The truth for a run's frames and how it was aligned.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignedTruth {
    pub truth: Vec<TruthRow>,
    pub report: AlignmentReport,
}

/// The poses as [`OdomSample`]s, sorted, headings from the motion where the source has none.
fn samples(poses: &[Pose2]) -> Vec<OdomSample> {
    let mut out: Vec<OdomSample> = poses
        .iter()
        .map(|p| OdomSample {
            stamp_s: p.stamp_s,
            x_m: p.x_m,
            y_m: p.y_m,
            heading_rad: p.heading_rad.unwrap_or(f64::NAN),
        })
        .collect();
    out.sort_by(|a, b| a.stamp_s.total_cmp(&b.stamp_s));
    if out.iter().any(|o| o.heading_rad.is_nan()) {
        // Direction of motion over steps of at least 1 cm, held where the robot stands.
        let mut last = None;
        let mut from = 0;
        for i in 0..out.len() {
            let (dx, dy) = (out[i].x_m - out[from].x_m, out[i].y_m - out[from].y_m);
            if dx.hypot(dy) >= 0.01 {
                let h = dy.atan2(dx);
                for o in &mut out[from..i] {
                    if o.heading_rad.is_nan() {
                        o.heading_rad = h;
                    }
                }
                last = Some(h);
                from = i;
            }
        }
        for o in &mut out {
            if o.heading_rad.is_nan() {
                o.heading_rad = last.unwrap_or(0.0);
            }
        }
    }
    out
}

/// Cumulative path length at each sample (m).
fn distances(odom: &[OdomSample]) -> Vec<f64> {
    let mut s = 0.0;
    let mut out = Vec::with_capacity(odom.len());
    for (i, o) in odom.iter().enumerate() {
        if i > 0 {
            s += (o.x_m - odom[i - 1].x_m).hypot(o.y_m - odom[i - 1].y_m);
        }
        out.push(s);
    }
    out
}

/// The path length at `stamp_s`, linear between samples.
fn distance_at(odom: &[OdomSample], dist: &[f64], stamp_s: f64) -> Option<f64> {
    let i = odom.partition_point(|o| o.stamp_s < stamp_s);
    let b = odom.get(i)?;
    if b.stamp_s == stamp_s || i == 0 {
        return (b.stamp_s == stamp_s).then_some(dist[i]);
    }
    let a = &odom[i - 1];
    let w = (stamp_s - a.stamp_s) / (b.stamp_s - a.stamp_s);
    Some(dist[i - 1] + w * (dist[i] - dist[i - 1]))
}

/// A tracked position with the odometry position at its time + offset.
#[derive(Debug, Clone, Copy)]
struct Pair {
    stamp_s: f64,
    odom: [f64; 2],
    track: [f64; 2],
}

fn pairs(track: &[(f64, [f64; 2])], odom: &[OdomSample], offset_s: f64) -> Vec<Pair> {
    track
        .iter()
        .filter_map(|&(t, p)| {
            interpolate(odom, t + offset_s).map(|o| Pair {
                stamp_s: t,
                odom: [o.x_m, o.y_m],
                track: p,
            })
        })
        .collect()
}

/// The transform of a window's pairs: its own fit, else (too few, too little spread) the run's yaw
/// with the window's translation, else the run's transform.
fn fit_window(window: &[Pair], global: Se2) -> Se2 {
    if window.is_empty() {
        return global;
    }
    let a: Vec<[f64; 2]> = window.iter().map(|p| p.odom).collect();
    let b: Vec<[f64; 2]> = window.iter().map(|p| p.track).collect();
    let n = a.len() as f64;
    let ma = a
        .iter()
        .fold([0.0, 0.0], |s, q| [s[0] + q[0] / n, s[1] + q[1] / n]);
    let spread = (a
        .iter()
        .map(|q| (q[0] - ma[0]).powi(2) + (q[1] - ma[1]).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    if window.len() >= MIN_WINDOW_PAIRS
        && spread >= MIN_WINDOW_SPREAD_M
        && let Some(x) = fit_se2(&a, &b)
    {
        return x;
    }
    let mb = b
        .iter()
        .fold([0.0, 0.0], |s, q| [s[0] + q[0] / n, s[1] + q[1] / n]);
    let r = Se2 {
        yaw_rad: global.yaw_rad,
        t_m: [0.0, 0.0],
    }
    .apply(ma);
    Se2 {
        yaw_rad: global.yaw_rad,
        t_m: [mb[0] - r[0], mb[1] - r[1]],
    }
}

fn rms_residual(pairs: &[Pair], x: &dyn Fn(&Pair) -> Se2) -> f64 {
    if pairs.is_empty() {
        return 0.0;
    }
    let sq: f64 = pairs
        .iter()
        .map(|p| {
            let q = x(p).apply(p.odom);
            (q[0] - p.track[0]).powi(2) + (q[1] - p.track[1]).powi(2)
        })
        .sum();
    (sq / pairs.len() as f64).sqrt()
}

/// The pairs within `window_s / 2` of `stamp_s` (`pairs` sorted by stamp).
fn window_around(pairs: &[Pair], stamp_s: f64, window_s: f64) -> &[Pair] {
    let lo = pairs.partition_point(|p| p.stamp_s < stamp_s - window_s / 2.0);
    let hi = pairs.partition_point(|p| p.stamp_s <= stamp_s + window_s / 2.0);
    &pairs[lo..hi.max(lo)]
}

/// Aligns `poses` to `tracks` and gives the truth of every track row they cover. `source` names the
/// poses in the report; `visible_points` is every covered frame's value.
pub fn align_truth(
    poses: &[Pose2],
    tracks: &[TrackRow],
    options: &AlignOptions,
    source: &str,
    visible_points: usize,
) -> Result<AlignedTruth, String> {
    let odom = samples(poses);
    if odom.len() < 2 {
        return Err(format!("{source}: {} poses; at least 2 needed", odom.len()));
    }
    if options.mode == AlignMode::Window
        && !(options.window_s.is_finite() && options.window_s > 0.0)
    {
        return Err(format!(
            "the window length must be positive, got {} s",
            options.window_s
        ));
    }
    let mut track: Vec<(f64, [f64; 2])> = tracks
        .iter()
        .filter(|r| r.status == TrackStatus::Tracking)
        .filter_map(|r| Some((r.stamp_s, [r.x_m?, r.y_m?])))
        .filter(|(t, p)| t.is_finite() && p[0].is_finite() && p[1].is_finite())
        .collect();
    track.sort_by(|a, b| a.0.total_cmp(&b.0));
    let global: Alignment = match options.mode {
        AlignMode::None => {
            let identity = Se2::default();
            let p = pairs(&track, &odom, 0.0);
            Alignment {
                time_offset_s: 0.0,
                floor_from_odom: identity,
                residual_rms_m: rms_residual(&p, &|_| identity),
                pairs: p.len(),
            }
        }
        AlignMode::Se2 | AlignMode::Window => {
            align::align(&track, &odom, options.max_time_offset_s, options.step_s)
                .map_err(|e| format!("aligning {source} with the tracks: {e}"))?
        }
    };
    let offset = global.time_offset_s;
    let run_pairs = pairs(&track, &odom, offset);
    let dist = distances(&odom);
    let mut report = AlignmentReport {
        mode: options.mode,
        source: source.to_string(),
        time_offset_s: offset,
        yaw_rad: global.floor_from_odom.yaw_rad,
        t_m: global.floor_from_odom.t_m,
        residual_rms_m: global.residual_rms_m,
        pairs: global.pairs,
        truth_frames: 0,
        frames_outside: 0,
        distance_m: 0.0,
        drift_rate: None,
        windows: Vec::new(),
    };
    let transform_at = |stamp_s: f64| -> Se2 {
        match options.mode {
            AlignMode::Window => fit_window(
                window_around(&run_pairs, stamp_s, options.window_s),
                global.floor_from_odom,
            ),
            _ => global.floor_from_odom,
        }
    };
    if options.mode == AlignMode::Window {
        report.residual_rms_m = rms_residual(&run_pairs, &|p| transform_at(p.stamp_s));
        window_report(&run_pairs, &odom, &dist, offset, options, &mut report);
    }
    let mut truth = Vec::new();
    let (mut first_s, mut last_s) = (None, None);
    for r in tracks {
        let t = r.stamp_s + offset;
        let Some(o) = interpolate(&odom, t) else {
            report.frames_outside += 1;
            continue;
        };
        let x = transform_at(r.stamp_s);
        let p = x.apply([o.x_m, o.y_m]);
        let h = VELOCITY_HALF_STEP_S;
        let (a, b) = (
            interpolate(&odom, t - h).unwrap_or(o),
            interpolate(&odom, t + h).unwrap_or(o),
        );
        let dt = b.stamp_s - a.stamp_s;
        let (pa, pb) = (x.apply([a.x_m, a.y_m]), x.apply([b.x_m, b.y_m]));
        let (vx, vy) = if dt > 0.0 {
            ((pb[0] - pa[0]) / dt, (pb[1] - pa[1]) / dt)
        } else {
            (0.0, 0.0)
        };
        first_s.get_or_insert(t);
        last_s = Some(t);
        truth.push(TruthRow {
            frame: r.frame,
            stamp_s: r.stamp_s,
            x_m: p[0],
            y_m: p[1],
            heading_rad: wrap_angle(o.heading_rad + x.yaw_rad),
            vx_mps: vx,
            vy_mps: vy,
            visible_points,
            robot_id: 0,
        });
    }
    report.truth_frames = truth.len();
    if let (Some(a), Some(b)) = (first_s, last_s) {
        let d = |t| distance_at(&odom, &dist, t).unwrap_or(0.0);
        report.distance_m = d(b) - d(a);
    }
    if truth.is_empty() {
        return Err(format!(
            "{source}: no track row's stamp (+ {offset:.3} s) falls within the poses' span \
             {:.3} .. {:.3} s",
            odom[0].stamp_s,
            odom[odom.len() - 1].stamp_s
        ));
    }
    Ok(AlignedTruth { truth, report })
}

/// Consecutive windows of `window_s` over the paired positions, each fitted on its own, and the
/// drift rate: the vector sum of the steps between consecutive full windows over the distance
/// travelled from the first one's centre to the last one's.
fn window_report(
    run_pairs: &[Pair],
    odom: &[OdomSample],
    dist: &[f64],
    offset_s: f64,
    options: &AlignOptions,
    report: &mut AlignmentReport,
) {
    let global = Se2 {
        yaw_rad: report.yaw_rad,
        t_m: report.t_m,
    };
    let Some(first) = run_pairs.first() else {
        return;
    };
    let mut lo = 0;
    let mut k = 0.0;
    while lo < run_pairs.len() {
        let end_s = first.stamp_s + (k + 1.0) * options.window_s;
        let hi = lo + run_pairs[lo..].partition_point(|p| p.stamp_s < end_s);
        k += 1.0;
        let w = &run_pairs[lo..hi];
        if w.is_empty() {
            continue;
        }
        lo = hi;
        let x = fit_window(w, global);
        let n = w.len() as f64;
        let mean_t = w.iter().map(|p| p.stamp_s).sum::<f64>() / n;
        let c = w.iter().fold([0.0, 0.0], |s, p| {
            [s[0] + p.odom[0] / n, s[1] + p.odom[1] / n]
        });
        report.windows.push(WindowFit {
            start_s: w[0].stamp_s,
            end_s: w[w.len() - 1].stamp_s,
            distance_m: distance_at(odom, dist, mean_t + offset_s).unwrap_or(0.0),
            odom_centroid_m: c,
            yaw_rad: x.yaw_rad,
            t_m: x.t_m,
            residual_rms_m: rms_residual(w, &|_| x),
            pairs: w.len(),
        });
    }
    // A last window much shorter than the others is fitted on too little: drift from the last full one.
    let full: Vec<&WindowFit> = report
        .windows
        .iter()
        .filter(|w| w.end_s - w.start_s >= 0.5 * options.window_s && w.pairs >= MIN_WINDOW_PAIRS)
        .collect();
    // Each step from one window to the next is taken midway between their centroids, where both
    // fits are well determined (no long lever arm on a window's yaw); the steps add as vectors, so
    // the fits' noise does not add up the way their lengths would.
    let mut sum = [0.0, 0.0];
    for pair in full.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let m = [
            0.5 * (a.odom_centroid_m[0] + b.odom_centroid_m[0]),
            0.5 * (a.odom_centroid_m[1] + b.odom_centroid_m[1]),
        ];
        let (pa, pb) = (a.se2().apply(m), b.se2().apply(m));
        sum = [sum[0] + pb[0] - pa[0], sum[1] + pb[1] - pa[1]];
    }
    if let (Some(a), Some(b)) = (full.first(), full.last())
        && b.distance_m - a.distance_m > 0.0
    {
        report.drift_rate = Some(sum[0].hypot(sum[1]) / (b.distance_m - a.distance_m));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track_row(frame: usize, stamp_s: f64, p: [f64; 2]) -> TrackRow {
        TrackRow {
            status: TrackStatus::Tracking,
            x_m: Some(p[0]),
            y_m: Some(p[1]),
            ..TrackRow::none(frame, stamp_s)
        }
    }

    /// A robot on an oval curve (a circle would confuse a clock offset with a rotation); odometry at 50 Hz in a frame rotated by 0.5 rad
    /// and shifted, its clock 0.3 s ahead, with `drift` of the distance travelled added along +x.
    fn run(drift: f64) -> (Vec<Pose2>, Vec<TrackRow>, Se2) {
        let floor_from_odom = Se2 {
            yaw_rad: 0.5,
            t_m: [1.0, -2.0],
        };
        let odom_from_floor = |p: [f64; 2]| {
            let (s, c) = (-0.5f64).sin_cos();
            let q = [p[0] - 1.0, p[1] + 2.0];
            [c * q[0] - s * q[1], s * q[0] + c * q[1]]
        };
        let floor = |t: f64| {
            [
                (0.2 * t).cos(),
                0.6 * (0.2 * t).sin() + 0.3 * (0.1 * t).sin(),
            ]
        };
        let poses = (30..=3000)
            .map(|k| {
                let t = k as f64 * 0.02;
                let o = odom_from_floor(floor(t - 0.3));
                let s = 0.2 * (t - 0.3).max(0.0);
                Pose2 {
                    stamp_s: t,
                    x_m: o[0] + drift * s,
                    y_m: o[1],
                    heading_rad: None,
                }
            })
            .collect();
        let tracks = (0..550)
            .map(|k| track_row(k, 0.1 * k as f64, floor(0.1 * k as f64)))
            .collect();
        (poses, tracks, floor_from_odom)
    }

    #[test]
    fn offset_transform_and_truth_are_recovered() {
        let (poses, tracks, x) = run(0.0);
        let a = align_truth(&poses, &tracks, &AlignOptions::default(), "test", 50).unwrap();
        let r = &a.report;
        assert!((r.time_offset_s - 0.3).abs() < 1e-3, "{r:?}");
        assert!((r.yaw_rad - x.yaw_rad).abs() < 1e-4, "{r:?}");
        assert!(
            (r.t_m[0] - 1.0).abs() < 1e-3 && (r.t_m[1] + 2.0).abs() < 1e-3,
            "{r:?}"
        );
        // The tracks at 0, 0.1, 0.2 s (and 0.3 s, with the offset found a hair short) precede the
        // odometry.
        assert!((3..=4).contains(&r.frames_outside), "{r:?}");
        let t = a.truth.iter().find(|t| t.frame == 100).unwrap();
        let y = 0.6 * 2f64.sin() + 0.3 * 1f64.sin();
        assert!(
            (t.x_m - 2f64.cos()).abs() < 1e-3 && (t.y_m - y).abs() < 1e-3,
            "{t:?}"
        );
        // The heading comes from the motion: along the velocity.
        let (vx, vy) = (-0.2 * 2f64.sin(), 0.12 * 2f64.cos() + 0.03 * 1f64.cos());
        assert!(
            wrap_angle(t.heading_rad - vy.atan2(vx)).abs() < 1e-2,
            "{t:?}"
        );
        assert!(
            (t.vx_mps - vx).abs() < 1e-3 && (t.vy_mps - vy).abs() < 1e-3,
            "{t:?}"
        );
    }

    #[test]
    fn windows_report_the_drift_rate() {
        let (poses, tracks, _) = run(0.01);
        let options = AlignOptions {
            mode: AlignMode::Window,
            window_s: 10.0,
            ..AlignOptions::default()
        };
        let a = align_truth(&poses, &tracks, &options, "test", 50).unwrap();
        let drift = a.report.drift_rate.unwrap();
        assert!((drift - 0.01).abs() < 0.002, "{:?}", a.report);
        assert!(a.report.windows.len() >= 5);
        // Followed by the windows, the drift leaves a small residual; one transform cannot.
        let one = align_truth(&poses, &tracks, &AlignOptions::default(), "test", 50).unwrap();
        assert!(
            a.report.residual_rms_m < 0.5 * one.report.residual_rms_m,
            "{a:?} {one:?}"
        );
        let none = AlignOptions {
            mode: AlignMode::None,
            ..AlignOptions::default()
        };
        let n = align_truth(&poses, &tracks, &none, "test", 50).unwrap();
        assert_eq!(n.report.time_offset_s, 0.0);
        assert!(align_truth(&poses[..1], &tracks, &none, "test", 50).is_err());
    }
}
