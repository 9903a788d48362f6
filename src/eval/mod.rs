//! Evaluation against ground truth (docs/tracker.md, "Evaluation"): a run's files, read with
//! [`crate::runfiles`], measured against the simulator's truth ([`Metrics`]: detection rate, RMSEs,
//! contour IoU, NEES) and formatted as a table ([`markdown_table`], [`RunReport`]). [`evaluate`] is
//! the entry point. For several robots and tracks, [`mot_metrics`] gives the multi-object metrics
//! (CLEAR MOT, fragmentations, IDF1) from per-frame positions ([`mot`]); [`evaluate`] gives them
//! (`Metrics::mot`) for a run with several robots in the truth or several tracks in a frame.

pub mod align;
mod learnt;
pub(crate) mod metrics;
pub mod mot;
mod multi;
pub mod odometry;
pub(crate) mod report;
pub(crate) mod shape;

pub use learnt::{LearntShape, learnt_shape};
pub use metrics::{
    EvalOptions, FrameError, Metrics, evaluate, evaluate_series, frame_errors, position_nees,
};
pub use mot::{FrameMatches, MotError, MotFrame, MotMetrics, mot_matches, mot_metrics};
pub use multi::{is_multi_robot, mot_frames};
pub use report::{RunReport, format_metrics, markdown_table, paper_detection_rate};
pub use shape::ContourInterpolation;

/// An input that cannot be evaluated: a run file that cannot be read, naming the file and, for CSV,
/// the line and column, or rows that do not fit the truth.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    File(#[from] crate::runfiles::FileError),
    #[error("{file}: frame {frame} appears twice")]
    DuplicateFrame { file: &'static str, frame: usize },
    #[error("truth: frame {frame} lists robot {robot_id} twice")]
    DuplicateRobot { frame: usize, robot_id: u32 },
    #[error("tracks: frame {frame} lists track {track_id} twice")]
    DuplicateTrack { frame: usize, track_id: u64 },
    #[error("multi-object metrics: {0}")]
    Mot(#[from] MotError),
    #[error("{file}: frame {frame} is not in the truth ({count} such frames)")]
    FrameNotInTruth {
        file: &'static str,
        frame: usize,
        count: usize,
    },
}
