//! The ground truth of a simulated run, `truth.csv` (docs/design.md, "Files the tool writes").
//!
//! [`write_truth`] takes [`TruthRow`]s (floor frame: x forward, y left, z up; (x, y) the robot's body
//! centre, the centre of its footprint) and writes the columns [`TRUTH_COLUMNS`]; [`read_truth`]
//! reads them back. (The frames' `timestamps.csv` belongs to the frames folder:
//! [`crate::io::write_timestamps`].)

use std::io::Read;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::table::{Table, open, transpose};
use super::{FileError, WriteError};

/// The columns of `truth.csv`, for the writer and the reader (the fields of [`TruthRow`], in order).
pub const TRUTH_COLUMNS: [&str; 8] = [
    "frame",
    "stamp_s",
    "x_m",
    "y_m",
    "heading_rad",
    "vx_mps",
    "vy_mps",
    "visible_points",
];

/// The robot's true state in one frame, in the floor frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TruthRow {
    /// 0-based frame index.
    pub frame: usize,
    pub stamp_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    /// Robot points (label 1) in that frame.
    pub visible_points: usize,
}

/// Writes `truth.csv` (a header row, then one row per frame).
pub fn write_truth(path: &Path, rows: &[TruthRow]) -> Result<(), WriteError> {
    let error = |e: csv::Error| WriteError {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    };
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_path(path)
        .map_err(error)?;
    w.write_record(TRUTH_COLUMNS).map_err(error)?;
    for r in rows {
        w.serialize(r).map_err(error)?;
    }
    w.flush().map_err(|source| WriteError {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads `truth.csv`.
pub fn read_truth(path: &Path) -> Result<Vec<TruthRow>, FileError> {
    read_truth_from(open(path)?, path)
}

/// Reads truth rows from any reader; `path` names it in errors.
pub fn read_truth_from<R: Read>(reader: R, path: &Path) -> Result<Vec<TruthRow>, FileError> {
    let mut table = Table::new(reader, path)?;
    let c = TRUTH_COLUMNS.map(|name| table.column(name));
    let c = transpose(c)?;
    let mut rows = Vec::new();
    while let Some(rec) = table.next_record()? {
        rows.push(TruthRow {
            frame: rec.required(c[0])?,
            stamp_s: rec.required(c[1])?,
            x_m: rec.required(c[2])?,
            y_m: rec.required(c[3])?,
            heading_rad: rec.required(c[4])?,
            vx_mps: rec.required(c[5])?,
            vy_mps: rec.required(c[6])?,
            visible_points: rec.required(c[7])?,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_round_trips_with_the_documented_header() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("truth.csv");
        let rows = vec![
            TruthRow {
                frame: 0,
                stamp_s: 0.0,
                x_m: 2.0,
                y_m: -0.8,
                heading_rad: 1.25,
                vx_mps: 0.0,
                vy_mps: 0.2,
                visible_points: 1234,
            },
            TruthRow {
                frame: 1,
                stamp_s: 1.0 / 30.0,
                ..TruthRow::default()
            },
        ];
        write_truth(&p, &rows).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with(
            "frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,visible_points\n0,0.0,2.0,-0.8,"
        ));
        assert_eq!(read_truth(&p).unwrap(), rows);
        std::fs::write(
            &p,
            "frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,visible_points\nx,1,0,0,0,0,0,0\n",
        )
        .unwrap();
        let e = read_truth(&p).unwrap_err().to_string();
        assert!(e.contains("truth.csv:2") && e.contains("frame"), "{e}");
    }

    #[test]
    fn empty_and_header_only_files_give_no_rows() {
        let p = Path::new("truth.csv");
        let rows = read_truth_from(
            "frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,visible_points\n".as_bytes(),
            p,
        )
        .unwrap();
        assert!(rows.is_empty());
        let e = read_truth_from("".as_bytes(), p).unwrap_err().to_string();
        assert!(e.contains("truth.csv") && e.contains("frame"), "{e}");
    }
}
