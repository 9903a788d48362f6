//! How well a learnt shape (`tracker.shape = "learn"`) matches the robot: the contour's IoU with
//! the true footprint beside a baseline that outputs the prior circle at the same estimated pose,
//! and the radial error split by the body angles the sensor has seen and those it has not.
//!
//! Takes a run's truth and reported tracks, the robot the simulator rendered, the tracker's prior
//! radius and the time from which to measure (after a turn has shown the sensor a second side);
//! gives a [`LearntShape`]. A body angle φ of the true footprint (body frame) is *seen* in a frame
//! when the robot is visible (≥ `min_visible_points`) and the footprint's outward normal at φ faces
//! the sensor, which stands at the floor frame's origin (`docs/design.md`, "Frames and units");
//! occlusion by other objects is not modelled, so "seen" is what the geometry offers. A body angle
//! counts as seen once it has been seen in any frame up to the one measured.
//!
//! The radial error is taken along the estimated contour's own rays: from the estimated centre in
//! the direction of each dense contour sample, the estimated radius minus the distance to the true
//! footprint's boundary. It therefore includes the centre's error, as the IoU does.

use std::collections::HashMap;
use std::f64::consts::TAU;

use serde::Serialize;

use super::EvalOptions;
use super::shape::{self, ContourInterpolator};
use crate::robot::RobotModel;
use crate::runfiles::{TrackRow, TruthRow};

/// Body-angle bins of the seen set (1° each).
const BINS: usize = 360;

/// A learnt shape's quality over the measured frames (those from `from_s` with a track and a
/// shape). `None` fields: no frame defines them.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct LearntShape {
    /// Frames measured.
    pub frames: usize,
    /// Mean IoU of the estimated contour with the true footprint.
    pub mean_iou: Option<f64>,
    /// Mean IoU of the prior circle, centred on the estimated centre, with the true footprint.
    pub baseline_iou: Option<f64>,
    /// RMS radial error over the seen body angles, in metres.
    pub seen_rmse_m: Option<f64>,
    /// The share of body angles seen by the last measured frame.
    pub seen_fraction: f64,
    /// RMS radial error over the unseen body angles, in metres.
    pub unseen_rmse_m: Option<f64>,
    /// Mean of (estimated radius − prior radius) over the unseen body angles, in metres: near 0
    /// when the contour stays at the prior there.
    pub unseen_from_prior_m: Option<f64>,
}

/// Measures a learnt shape (see the module docs); `prior_radius_m` is the tracker's prior circle.
pub fn learnt_shape(
    truth: &[TruthRow],
    tracks: &[TrackRow],
    robot: &RobotModel,
    prior_radius_m: f64,
    from_s: f64,
    options: &EvalOptions,
) -> LearntShape {
    let footprint = robot.footprint(options.footprint_segments);
    let mut seen = vec![false; BINS];
    let mut out = LearntShape::default();
    let by_frame: HashMap<usize, &TrackRow> = tracks.iter().map(|r| (r.frame, r)).collect();
    let samples = options.contour_samples;
    let baseline_radii = vec![prior_radius_m; samples.max(1)];
    let (mut iou, mut base, mut seen_sq, mut unseen_sq, mut unseen_dev) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut interpolator: Option<(usize, ContourInterpolator)> = None;
    let mut truth_rows: Vec<&TruthRow> = truth.iter().filter(|t| t.robot_id == 0).collect();
    truth_rows.sort_by_key(|t| t.frame);
    for t in truth_rows {
        let posed = shape::posed_polygon(&footprint, [t.x_m, t.y_m], t.heading_rad);
        if t.visible_points >= options.min_visible_points {
            mark_seen(&footprint, t, &mut seen);
        }
        if t.stamp_s < from_s {
            continue;
        }
        let Some(r) = by_frame.get(&t.frame) else {
            continue;
        };
        let (Some(x), Some(y), Some(psi)) = (r.x_m, r.y_m, r.psi_rad) else {
            continue;
        };
        if !r.status.has_track() || r.radii_m.is_empty() {
            continue;
        }
        let n = r.radii_m.len();
        if interpolator.as_ref().is_none_or(|(m, _)| *m != n) {
            interpolator = ContourInterpolator::new(options.contour, n, samples).map(|i| (n, i));
        }
        let Some((_, interp)) = &interpolator else {
            continue;
        };
        let (Some(est), Some(radii)) = (
            interp.polygon([x, y], psi, &r.radii_m),
            interp.radii(&r.radii_m),
        ) else {
            continue;
        };
        out.frames += 1;
        iou.push(shape::iou(&est, &posed));
        let circle = (0..samples)
            .map(|j| {
                let (s, c) = (TAU * j as f64 / samples as f64).sin_cos();
                [x + baseline_radii[j] * c, y + baseline_radii[j] * s]
            })
            .collect::<Vec<_>>();
        base.push(shape::iou(&circle, &posed));
        // The true footprint about the estimated centre, to measure along the estimate's rays.
        let relative: Vec<[f64; 2]> = posed.iter().map(|p| [p[0] - x, p[1] - y]).collect();
        for (j, est_r) in radii.iter().enumerate() {
            let alpha = psi + TAU * j as f64 / samples as f64;
            let Some(true_r) = shape::radius_along(&relative, alpha) else {
                continue;
            };
            // The body angle of the true boundary point this ray meets.
            let hit = [x + true_r * alpha.cos(), y + true_r * alpha.sin()];
            let phi = (hit[1] - t.y_m).atan2(hit[0] - t.x_m) - t.heading_rad;
            let err = est_r - true_r;
            if seen[bin(phi)] {
                seen_sq.push(err * err);
            } else {
                unseen_sq.push(err * err);
                unseen_dev.push(est_r - prior_radius_m);
            }
        }
        out.seen_fraction = seen.iter().filter(|s| **s).count() as f64 / BINS as f64;
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    out.mean_iou = mean(&iou);
    out.baseline_iou = mean(&base);
    out.seen_rmse_m = mean(&seen_sq).map(f64::sqrt);
    out.unseen_rmse_m = mean(&unseen_sq).map(f64::sqrt);
    out.unseen_from_prior_m = mean(&unseen_dev);
    out
}

fn bin(body_angle_rad: f64) -> usize {
    ((body_angle_rad.rem_euclid(TAU) / TAU * BINS as f64) as usize).min(BINS - 1)
}

/// Marks the body angles whose footprint boundary faces the sensor (at the floor-frame origin) in
/// truth frame `t`.
fn mark_seen(footprint: &[[f64; 2]], t: &TruthRow, seen: &mut [bool]) {
    let (s, c) = t.heading_rad.sin_cos();
    // The sensor in the body frame.
    let (dx, dy) = (-t.x_m, -t.y_m);
    let eye = [c * dx + s * dy, -s * dx + c * dy];
    for (k, flag) in seen.iter_mut().enumerate() {
        let phi = TAU * (k as f64 + 0.5) / BINS as f64;
        if let Some((p, normal)) = boundary_at(footprint, phi)
            && normal[0] * (eye[0] - p[0]) + normal[1] * (eye[1] - p[1]) > 0.0
        {
            *flag = true;
        }
    }
}

/// The boundary point of a counter-clockwise convex polygon about the origin along `angle_rad`,
/// with the outward normal of the edge it lies on.
fn boundary_at(polygon: &[[f64; 2]], angle_rad: f64) -> Option<([f64; 2], [f64; 2])> {
    let r = shape::radius_along(polygon, angle_rad)?;
    let p = [r * angle_rad.cos(), r * angle_rad.sin()];
    let n = polygon.len();
    (0..n)
        .map(|i| (polygon[i], polygon[(i + 1) % n]))
        .map(|(a, b)| {
            let e = [b[0] - a[0], b[1] - a[1]];
            let len = e[0].hypot(e[1]).max(f64::MIN_POSITIVE);
            // Distance of p from the edge's line, and its outward (right-hand) normal.
            let normal = [e[1] / len, -e[0] / len];
            let off = ((p[0] - a[0]) * normal[0] + (p[1] - a[1]) * normal[1]).abs();
            (off, normal)
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .map(|(_, normal)| (p, normal))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::TrackStatus;

    fn truth(frame: usize, heading: f64) -> TruthRow {
        TruthRow {
            frame,
            stamp_s: frame as f64,
            x_m: 2.0,
            y_m: 0.0,
            heading_rad: heading,
            vx_mps: 0.0,
            vy_mps: 0.0,
            visible_points: 100,
            robot_id: 0,
        }
    }

    fn track(frame: usize, radii: Vec<f64>) -> TrackRow {
        TrackRow {
            status: TrackStatus::Tracking,
            x_m: Some(2.0),
            y_m: Some(0.0),
            psi_rad: Some(0.0),
            radii_m: radii,
            ..TrackRow::none(frame, frame as f64)
        }
    }

    fn box_robot() -> RobotModel {
        RobotModel::from_urdf_str(
            include_str!("../../assets/box_amr.urdf"),
            std::path::Path::new("box_amr.urdf"),
        )
        .unwrap()
    }

    #[test]
    fn no_tracks_no_figures_and_the_truth_scores_one() {
        let robot = box_robot();
        let o = EvalOptions::default();
        let none = learnt_shape(&[truth(0, 0.0)], &[], &robot, 0.27, 0.0, &o);
        assert_eq!(none.frames, 0);
        assert!(none.mean_iou.is_none() && none.seen_rmse_m.is_none());
        // Facing away (+x), the sensor at the origin sees the rear face only: a quarter of the
        // body angles or so (the rear face spans ±33.7° about 180°).
        let fp = robot.footprint(64);
        let n = 24;
        let radii: Vec<f64> = (0..n)
            .map(|i| shape::radius_along(&fp, TAU * i as f64 / n as f64).unwrap())
            .collect();
        let m = learnt_shape(
            &[truth(0, 0.0)],
            &[track(0, radii)],
            &robot,
            robot.footprint_mean_radius_m(),
            0.0,
            &o,
        );
        assert_eq!(m.frames, 1);
        assert!((m.seen_fraction - 67.4 / 360.0).abs() < 0.01, "{m:?}");
        // The exact radii at 24 test angles: the interpolation between them rounds the corners
        // (IoU 0.958, 1 cm RMS over the rear face and its corners).
        assert!(m.mean_iou.unwrap() > 0.95, "{m:?}");
        assert!(m.seen_rmse_m.unwrap() < 0.012, "{m:?}");
        assert!(m.baseline_iou.unwrap() < 0.9, "{m:?}");
    }

    #[test]
    fn the_prior_circle_is_the_baseline_and_stays_at_the_prior_unseen() {
        let robot = box_robot();
        let r0 = robot.footprint_mean_radius_m();
        let m = learnt_shape(
            &[truth(0, 0.0)],
            &[track(0, vec![r0; 24])],
            &robot,
            r0,
            0.0,
            &EvalOptions::default(),
        );
        assert!(
            (m.mean_iou.unwrap() - m.baseline_iou.unwrap()).abs() < 1e-3,
            "{m:?}"
        );
        assert!(m.unseen_from_prior_m.unwrap().abs() < 1e-3, "{m:?}");
        // The rear face is 0.3 m from the centre, the circle 0.27 m.
        assert!(m.seen_rmse_m.unwrap() > 0.02, "{m:?}");
    }
}
