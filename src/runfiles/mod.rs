//! The run's own files (docs/design.md, "Files the tool writes"): what `detect`, `track`, `filter`
//! and `simulate` write and what `eval` reads back. Each file has one module holding its schema, its
//! writer and its reader:
//!
//! | file | written by | read by |
//! | ---- | ---------- | ------- |
//! | `detections.csv` | [`DetectionsWriter`] | [`read_detections`] → [`DetectionRow`] |
//! | `candidates.csv` | [`CandidatesWriter`] | |
//! | `tracks.csv` | [`TracksWriter`] | [`read_tracks`] → [`TrackRow`] |
//! | `truth.csv` | [`write_truth`] ← [`TruthRow`] | [`read_truth`] |
//! | `person.csv` | [`write_people`] ← [`PersonRow`] | |
//! | `summary.json` | [`Summary::write`] | [`read_summary`] → [`Summary`] |
//! | `filter`'s measurements | | [`MeasurementReader`] |
//!
//! CSV columns are found by their header names, so their order does not matter and extra columns are
//! ignored. A reading error is a [`FileError`] naming the file, the line and the column; a writing
//! error a [`WriteError`] naming the file.
//!
//! ```
//! use startrack::runfiles::{self, TruthRow};
//! # let dir = tempfile::tempdir()?;
//! let path = dir.path().join("truth.csv");
//! let rows = [TruthRow { frame: 0, stamp_s: 0.0, x_m: 2.0, visible_points: 120, ..TruthRow::default() }];
//! runfiles::write_truth(&path, &rows)?;
//! assert_eq!(runfiles::read_truth(&path)?, rows);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod detections;
mod measurements;
mod people;
mod summary;
mod table;
mod tracks;
mod truth;

use std::path::{Path, PathBuf};

pub use detections::{
    CANDIDATES_HEADER, CandidateFate, CandidatesWriter, DETECTIONS_HEADER, DetectionRow,
    DetectionsWriter, read_detections, read_detections_from,
};
pub use measurements::{MeasurementFrame, MeasurementReader};
pub use people::{PERSON_COLUMNS, PersonRow, write_people};
pub use summary::{LatencyStats, Summary, parse_summary, read_summary};
pub use tracks::{
    TRACK_ID_COLUMN, TRACKS_COLUMNS, TrackRow, TracksWriter, read_tracks, read_tracks_from,
    tracks_header,
};
pub use truth::{TRUTH_COLUMNS, TruthRow, read_truth, read_truth_from, write_truth};

/// A run file that cannot be read, naming the file and, for CSV, the line and column.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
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
}

impl FileError {
    /// A CSV error of `path` at the line the error gives.
    fn csv(path: &Path, source: csv::Error) -> Self {
        let line = source.position().map_or(0, |p| p.line());
        Self::Csv {
            path: path.to_path_buf(),
            line,
            source,
        }
    }
}

/// A failure writing a run file, naming it.
#[derive(Debug, thiserror::Error)]
#[error("writing {path}: {source}")]
pub struct WriteError {
    pub path: PathBuf,
    pub source: std::io::Error,
}
