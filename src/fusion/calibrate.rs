//! Extrinsics from the robot itself (docs/fusion.md, "Calibration"): the SE(2) transform between two
//! sensors' floor frames from their tracks of the same run.
//!
//! Takes the reference sensor's and the other sensor's tracks.csv rows and the reference's floor
//! frame in the world; gives the other sensor's floor frame in the world, the clock offset and the RMS
//! residual. The fit is [`crate::eval::odometry::align_truth`]'s, with the reference's track in the
//! place of the odometry: `other_floor_from_reference_floor` by the closed-form 2-D rigid fit, the
//! clock offset by its 1-D search. On a straight path at constant speed the offset and a shift along
//! the path cannot be told apart: with synchronised clocks, bound the offset to 0.

use crate::eval::align::Se2;
use crate::eval::odometry::{AlignOptions, AlignmentReport, align_truth};
use crate::io::poses::Pose2;
use crate::runfiles::TrackRow;
use crate::track::TrackStatus;

/// What [`calibrate`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The other sensor's floor frame in the world.
    pub world_from_floor: Se2,
    /// `other_floor_from_reference_floor`, as fitted.
    pub other_from_reference: Se2,
    /// The reference's time = the other's + this (s).
    pub time_offset_s: f64,
    /// RMS distance between the other's tracked positions and the reference's, mapped (m).
    pub residual_rms_m: f64,
    /// Position pairs the fit used.
    pub pairs: usize,
    /// The alignment's full report.
    pub report: AlignmentReport,
}

/// Estimates the other sensor's floor frame in the world from `other`'s and `reference`'s tracks of
/// the same run, `world_from_reference` the reference's floor frame in the world. Only rows with
/// status `tracking` take part. Errors (in words): fewer than two reference positions, no overlap.
///
/// ```
/// use startrack::eval::align::Se2;
/// use startrack::eval::odometry::AlignOptions;
/// use startrack::fusion::calibrate;
/// use startrack::runfiles::TrackRow;
/// use startrack::TrackStatus;
///
/// // The robot on a curve, seen by the reference and by a sensor whose floor frame is the
/// // reference's moved 0.4 m along y.
/// let row = |frame: usize, t: f64, dy: f64| TrackRow {
///     status: TrackStatus::Tracking,
///     x_m: Some(2.0 + 0.5 * (0.5 * t).sin()),
///     y_m: Some(0.2 * t - dy),
///     ..TrackRow::none(frame, t)
/// };
/// let reference: Vec<TrackRow> = (0..100).map(|i| row(i, 0.1 * i as f64, 0.0)).collect();
/// let other: Vec<TrackRow> = (0..100).map(|i| row(i, 0.1 * i as f64, 0.4)).collect();
/// let c = calibrate(&reference, &other, &Se2::default(), &AlignOptions::default())?;
/// assert!((c.world_from_floor.t_m[1] - 0.4).abs() < 1e-6 && c.world_from_floor.yaw_rad.abs() < 1e-6);
/// # Ok::<(), String>(())
/// ```
pub fn calibrate(
    reference: &[TrackRow],
    other: &[TrackRow],
    world_from_reference: &Se2,
    options: &AlignOptions,
) -> Result<Calibration, String> {
    let poses: Vec<Pose2> = reference
        .iter()
        .filter(|r| r.status == TrackStatus::Tracking)
        .filter_map(|r| {
            Some(Pose2 {
                stamp_s: r.stamp_s,
                x_m: r.x_m?,
                y_m: r.y_m?,
                heading_rad: r.heading_rad,
            })
        })
        .collect();
    let aligned = align_truth(&poses, other, options, "the reference sensor's track", 0)?;
    let report = aligned.report;
    let other_from_reference = Se2 {
        yaw_rad: report.yaw_rad,
        t_m: report.t_m,
    };
    Ok(Calibration {
        world_from_floor: super::compose(
            world_from_reference,
            &super::inverse(&other_from_reference),
        ),
        other_from_reference,
        time_offset_s: report.time_offset_s,
        residual_rms_m: report.residual_rms_m,
        pairs: report.pairs,
        report,
    })
}
