//! Ground-truth files of a simulated run: `truth.csv` and `timestamps.csv` (docs/design.md, "Files the
//! tool writes").
//!
//! Takes [`TruthRow`]s (floor frame: x forward, y left, z up; (x, y) the robot's body centre, the
//! centre of its footprint) and frame stamps, gives the CSV files; `eval::read_truth` reads `truth.csv` back.
//! Columns: `frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,visible_points` and `file,stamp_s`
//! (`file` relative to the frames folder, e.g. `000000.pcd`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::ReadError;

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

/// One row of `timestamps.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StampRow {
    /// The frame's file, relative to the frames folder.
    pub file: String,
    pub stamp_s: f64,
}

fn write_rows<T: Serialize>(path: &Path, rows: &[T]) -> Result<(), ReadError> {
    let to_io = |e: csv::Error| ReadError::io(path, std::io::Error::other(e));
    let mut w = csv::Writer::from_path(path).map_err(to_io)?;
    for r in rows {
        w.serialize(r).map_err(to_io)?;
    }
    w.flush().map_err(|e| ReadError::io(path, e))
}

/// Writes `truth.csv` (a header row, then one row per frame).
pub fn write_truth(path: &Path, rows: &[TruthRow]) -> Result<(), ReadError> {
    write_rows(path, rows)
}

/// Writes `timestamps.csv` (`file,stamp_s`).
pub fn write_timestamps(path: &Path, rows: &[StampRow]) -> Result<(), ReadError> {
    write_rows(path, rows)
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
        assert_eq!(crate::eval::read_truth(&p).unwrap(), rows);
        let s = dir.path().join("timestamps.csv");
        write_timestamps(
            &s,
            &[StampRow {
                file: "000000.pcd".into(),
                stamp_s: 0.5,
            }],
        )
        .unwrap();
        assert_eq!(
            std::fs::read_to_string(&s).unwrap(),
            "file,stamp_s\n000000.pcd,0.5\n"
        );
        std::fs::write(
            &p,
            "frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,visible_points\nx,1,0,0,0,0,0,0\n",
        )
        .unwrap();
        let e = crate::eval::read_truth(&p).unwrap_err().to_string();
        assert!(e.contains("truth.csv:2") && e.contains("frame"), "{e}");
    }
}
