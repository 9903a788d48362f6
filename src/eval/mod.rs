//! Evaluation against ground truth (docs/tracker.md, "Evaluation"): read a run's files ([`load`]),
//! measure it against the simulator's truth ([`metrics`]: detection rate, RMSEs, contour IoU, NEES) and
//! format the numbers as a table ([`report`]). [`evaluate`] is the entry point.

pub mod align;
pub mod load;
pub mod metrics;
pub mod odometry;
pub mod report;
pub mod shape;

use std::path::PathBuf;

pub use load::{
    DetectionRow, LatencyStats, Summary, TrackRow, TrackStatus, TruthRow, read_detections,
    read_summary, read_tracks, read_truth,
};
pub use metrics::{
    EvalOptions, FrameError, Metrics, evaluate, evaluate_series, frame_errors, position_nees,
};
pub use report::{RunReport, format_metrics, markdown_table, paper_detection_rate};
pub use shape::ContourInterpolation;

/// An input that cannot be evaluated, naming the file and, for CSV, the line and column.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("reading {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: malformed CSV: {source}")]
    Csv {
        path: PathBuf,
        line: u64,
        source: csv::Error,
    },
    #[error("{path}: no column `{column}` in the header")]
    MissingColumn { path: PathBuf, column: String },
    #[error("{path}:{line}: column `{column}`: `{value}`: {message}")]
    Field {
        path: PathBuf,
        line: u64,
        column: String,
        value: String,
        message: String,
    },
    #[error("{path}: not JSON: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{path}: {message}")]
    Summary { path: PathBuf, message: String },
    #[error("{file}: frame {frame} appears twice")]
    DuplicateFrame { file: &'static str, frame: usize },
    #[error("{file}: frame {frame} is not in the truth ({count} such frames)")]
    FrameNotInTruth {
        file: &'static str,
        frame: usize,
        count: usize,
    },
}
