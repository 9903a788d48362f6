//! Evaluation of a run with several robots (docs/tracker.md, "Several robots"): truth.csv with one
//! row per robot per frame (`robot_id`), tracks.csv with one row per reported track per frame
//! (`track_id`).
//!
//! Per frame the tracks are matched to the robots by the CLEAR MOT rule of [`super::mot`] (the
//! previous frame's pairs kept while within the gate, the rest by the Hungarian method on the
//! distance, pairs beyond `gate_m` forbidden), which gives the multi-object metrics
//! ([`super::MotMetrics`]: MOTA, MOTP, ID switches, fragmentations after Bernardin & Stiefelhagen
//! 2008; IDF1 after Ristani et al. 2016). The single-robot metrics are then taken over robot frames:
//! each robot against the track matched to it in that frame (no track when none was), pooled over
//! the robots; the detection metrics score detections.csv's one detection per frame against the
//! robot nearest to it (robot 0 in frames without a detection).

use std::collections::{BTreeMap, HashSet};

use super::metrics::{
    Metrics, check_frames_in_truth, detection_metrics, frame_errors, index_by_frame,
    tracking_metrics,
};
use super::mot::{MotFrame, mot_matches};
use super::{EvalError, EvalOptions, FrameError};
use crate::robot::RobotModel;
use crate::runfiles::{DetectionRow, TrackRow, TruthRow};

/// Whether the run has several robots in the truth (a `robot_id` other than 0) or several track
/// rows in a frame: then [`super::evaluate`] matches tracks to robots per frame and gives
/// `Metrics::mot`.
pub fn is_multi_robot(truth: &[TruthRow], tracks: &[TrackRow]) -> bool {
    if truth.iter().any(|t| t.robot_id != 0) {
        return true;
    }
    let mut seen = HashSet::with_capacity(tracks.len());
    tracks.iter().any(|t| !seen.insert(t.frame))
}

/// The run as [`MotFrame`]s: one per truth frame, in frame order, with every robot of the truth
/// and every track row that has a track (a row without `track_id` counts as track 0).
///
/// Errors: a robot or a track listed twice in a frame, a track row whose frame is not in the truth.
pub fn mot_frames(truth: &[TruthRow], tracks: &[TrackRow]) -> Result<Vec<MotFrame>, EvalError> {
    let mut frames: BTreeMap<usize, MotFrame> = BTreeMap::new();
    for t in truth {
        let f = frames.entry(t.frame).or_insert_with(|| MotFrame {
            frame: t.frame,
            ..MotFrame::default()
        });
        if f.truth.iter().any(|(id, _)| *id == t.robot_id) {
            return Err(EvalError::DuplicateRobot {
                frame: t.frame,
                robot_id: t.robot_id,
            });
        }
        f.truth.push((t.robot_id, [t.x_m, t.y_m]));
    }
    for r in tracks {
        let Some(f) = frames.get_mut(&r.frame) else {
            return Err(EvalError::FrameNotInTruth {
                file: "tracks",
                frame: r.frame,
                count: tracks.iter().filter(|o| !has_frame(truth, o.frame)).count(),
            });
        };
        let (Some(x), Some(y)) = (r.x_m, r.y_m) else {
            continue;
        };
        if !r.status.has_track() {
            continue;
        }
        let id = r.track_id.unwrap_or(0);
        if f.tracks.iter().any(|(t, _)| *t == id) {
            return Err(EvalError::DuplicateTrack {
                frame: r.frame,
                track_id: id,
            });
        }
        f.tracks.push((id, [x, y]));
    }
    Ok(frames.into_values().collect())
}

fn has_frame(truth: &[TruthRow], frame: usize) -> bool {
    truth.iter().any(|t| t.frame == frame)
}

/// [`super::evaluate_series`] for several robots (module docs); the series has one entry per
/// truth row, robot by robot.
pub(super) fn evaluate_multi(
    truth: &[TruthRow],
    tracks: &[TrackRow],
    detections: Option<&[DetectionRow]>,
    robot: &RobotModel,
    options: &EvalOptions,
) -> Result<(Metrics, Vec<FrameError>), EvalError> {
    let frames = mot_frames(truth, tracks)?;
    let (mot, matches) = mot_matches(&frames, options)?;
    let robots: Vec<u32> = {
        let mut ids: Vec<u32> = truth.iter().map(|t| t.robot_id).collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    };
    // Each frame's track rows by id, and its robot → track pairs.
    let mut rows: BTreeMap<(usize, u64), &TrackRow> = BTreeMap::new();
    for r in tracks.iter().filter(|r| r.status.has_track()) {
        rows.insert((r.frame, r.track_id.unwrap_or(0)), r);
    }
    let pairs: BTreeMap<(usize, u32), u64> = matches
        .iter()
        .flat_map(|m| m.pairs.iter().map(move |&(r, t)| ((m.frame, r), t)))
        .collect();
    let mut series = Vec::with_capacity(truth.len());
    for &id in &robots {
        let mine: Vec<TruthRow> = truth.iter().filter(|t| t.robot_id == id).copied().collect();
        let matched: Vec<TrackRow> = mine
            .iter()
            .map(|t| match pairs.get(&(t.frame, id)) {
                Some(&track) => rows[&(t.frame, track)].clone(),
                None => TrackRow::none(t.frame, t.stamp_s),
            })
            .collect();
        series.extend(frame_errors(&mine, &matched, robot, options)?);
    }
    let frame_set: HashSet<usize> = truth.iter().map(|t| t.frame).collect();
    let track_frames: HashSet<usize> = tracks.iter().map(|t| t.frame).collect();
    let mut metrics = Metrics {
        frames: frame_set.len(),
        frames_without_track_row: frame_set.difference(&track_frames).count(),
        ..Metrics::default()
    };
    if let Some(detections) = detections {
        let reference = nearest_robots(truth, detections);
        let by_frame = index_by_frame(&reference, |t| t.frame, "truth")?;
        check_frames_in_truth(detections.iter().map(|d| d.frame), &by_frame, "detections")?;
        metrics.visible_frames = reference
            .iter()
            .filter(|t| t.visible_points >= options.min_visible_points)
            .count();
        detection_metrics(&reference, &by_frame, detections, options, &mut metrics)?;
    } else {
        metrics.visible_frames = truth
            .iter()
            .filter(|t| t.visible_points >= options.min_visible_points)
            .count();
    }
    tracking_metrics(&series, &mut metrics);
    metrics.mot = Some(mot);
    Ok((metrics, series))
}

/// One truth row per frame: the robot nearest to the frame's detection, robot 0 (the lowest id)
/// where there is none.
fn nearest_robots(truth: &[TruthRow], detections: &[DetectionRow]) -> Vec<TruthRow> {
    let mut by_frame: BTreeMap<usize, Vec<&TruthRow>> = BTreeMap::new();
    for t in truth {
        by_frame.entry(t.frame).or_default().push(t);
    }
    let detected: BTreeMap<usize, [f64; 2]> = detections
        .iter()
        .filter(|d| d.detected)
        .filter_map(|d| Some((d.frame, [d.x_m?, d.y_m?])))
        .collect();
    by_frame
        .into_iter()
        .map(|(frame, robots)| {
            let lowest = robots
                .iter()
                .min_by_key(|t| t.robot_id)
                .expect("a frame has a robot");
            let pick = match detected.get(&frame) {
                Some(p) => robots
                    .iter()
                    .min_by(|a, b| {
                        let da = (a.x_m - p[0]).hypot(a.y_m - p[1]);
                        let db = (b.x_m - p[0]).hypot(b.y_m - p[1]);
                        da.total_cmp(&db)
                    })
                    .expect("a frame has a robot"),
                None => lowest,
            };
            **pick
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::TrackStatus;

    fn robot_at(frame: usize, robot_id: u32, x: f64, y: f64) -> TruthRow {
        TruthRow {
            frame,
            stamp_s: frame as f64 * 0.1,
            x_m: x,
            y_m: y,
            visible_points: 100,
            robot_id,
            ..TruthRow::default()
        }
    }

    fn track_at(frame: usize, id: u64, x: f64, y: f64) -> TrackRow {
        TrackRow {
            status: TrackStatus::Tracking,
            x_m: Some(x),
            y_m: Some(y),
            track_id: Some(id),
            ..TrackRow::none(frame, frame as f64 * 0.1)
        }
    }

    /// Two robots crossing paths; the tracks swap at frame 2 (an ID switch for each robot).
    #[test]
    fn two_robots_whose_tracks_swap_count_two_switches_and_pool_the_errors() {
        let mut truth = Vec::new();
        let mut tracks = Vec::new();
        for k in 0..4 {
            let x = k as f64 * 0.1;
            truth.push(robot_at(k, 0, x, 0.0));
            truth.push(robot_at(k, 1, x, 1.0));
            let (a, b) = if k < 2 { (1, 2) } else { (2, 1) };
            tracks.push(track_at(k, a, x + 0.02, 0.0));
            tracks.push(track_at(k, b, x, 1.0));
        }
        assert!(is_multi_robot(&truth, &tracks));
        let m = super::super::evaluate(
            &truth,
            &tracks,
            None,
            &RobotModel::turtlebot4(),
            &EvalOptions::default(),
        )
        .unwrap();
        let mot = m.mot.unwrap();
        assert_eq!((mot.matches, mot.id_switches, mot.misses), (8, 2, 0));
        assert_eq!(m.frames, 4);
        assert_eq!(m.track_frames, 8);
        // Robot 0 is 2 cm off in every frame, robot 1 exact: RMSE √(4·0.02²/8).
        let rmse = m.position_rmse_m.unwrap();
        assert!((rmse - (0.0004f64 / 2.0).sqrt()).abs() < 1e-9, "{rmse}");
    }

    #[test]
    fn one_robot_one_track_per_frame_is_not_multi_and_duplicates_are_named() {
        let truth = vec![robot_at(0, 0, 1.0, 0.0), robot_at(1, 0, 1.0, 0.0)];
        let tracks = vec![track_at(0, 1, 1.0, 0.0), track_at(1, 1, 1.0, 0.0)];
        assert!(!is_multi_robot(&truth, &tracks));
        let twice = vec![robot_at(0, 1, 1.0, 0.0), robot_at(0, 1, 2.0, 0.0)];
        let e = mot_frames(&twice, &[]).unwrap_err().to_string();
        assert!(e.contains("frame 0") && e.contains("robot 1"), "{e}");
        let stray = vec![track_at(5, 1, 1.0, 0.0)];
        let e = mot_frames(&truth, &stray).unwrap_err().to_string();
        assert!(e.contains("frame 5"), "{e}");
    }
}
