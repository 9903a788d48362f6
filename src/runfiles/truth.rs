//! The ground truth of a simulated run, `truth.csv` (docs/design.md, "Files the tool writes").
//!
//! [`write_truth`] takes [`TruthRow`]s (floor frame: x forward, y left, z up; (x, y) the robot's body
//! centre, the centre of its footprint) and writes the columns [`TRUTH_COLUMNS`]; [`read_truth`]
//! reads them back. A run with several robots has one row per robot per frame, told apart by
//! `robot_id` (0 for the only robot of a single-robot run; a file without the column, written before
//! it existed, reads as robot 0). (The frames' `timestamps.csv` belongs to the frames folder:
//! [`crate::io::write_timestamps`].)

use std::io::Read;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::table::{Table, open, transpose};
use super::{FileError, WriteError};

/// The columns of `truth.csv`, for the writer and the reader (the fields of [`TruthRow`], in order).
pub const TRUTH_COLUMNS: [&str; 9] = [
    "frame",
    "stamp_s",
    "x_m",
    "y_m",
    "heading_rad",
    "vx_mps",
    "vy_mps",
    "visible_points",
    "robot_id",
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
    /// This robot's points (label 1) in that frame.
    pub visible_points: usize,
    /// Which robot: 0 to N − 1 in a run with N robots (0 when there is one).
    pub robot_id: u32,
}

/// Writes `truth.csv` (a header row, then one row per frame).
pub fn write_truth(path: &Path, rows: &[TruthRow]) -> Result<(), WriteError> {
    super::table::write_rows(path, &TRUTH_COLUMNS, rows)
}

/// Reads `truth.csv`.
pub fn read_truth(path: &Path) -> Result<Vec<TruthRow>, FileError> {
    read_truth_from(open(path)?, path)
}

/// Reads truth rows from any reader; `path` names it in errors.
pub fn read_truth_from<R: Read>(reader: R, path: &Path) -> Result<Vec<TruthRow>, FileError> {
    let mut table = Table::new(reader, path)?;
    let required: [&'static str; 8] = std::array::from_fn(|i| TRUTH_COLUMNS[i]);
    let c = transpose(required.map(|name| table.column(name)))?;
    let robot_id = table.optional_column("robot_id");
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
            robot_id: match robot_id {
                Some(col) => rec.required(col)?,
                None => 0,
            },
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
                robot_id: 0,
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
            "frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,visible_points,robot_id\n0,0.0,2.0,-0.8,"
        ));
        assert!(text.lines().nth(1).unwrap().ends_with(",1234,0"), "{text}");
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
    fn a_file_without_robot_id_is_robot_0_and_a_bad_id_is_named() {
        let p = Path::new("truth.csv");
        let old =
            "frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,visible_points\n3,0.3,1,2,0,0,0,7\n";
        let rows = read_truth_from(old.as_bytes(), p).unwrap();
        assert_eq!((rows[0].frame, rows[0].robot_id), (3, 0));
        let two = "frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,visible_points,robot_id\n\
                   0,0,1,2,0,0,0,7,0\n0,0,3,4,0,0,0,9,1\n";
        let rows = read_truth_from(two.as_bytes(), p).unwrap();
        assert_eq!(rows.iter().map(|r| r.robot_id).collect::<Vec<_>>(), [0, 1]);
        let bad = two.replace(",9,1", ",9,-1");
        let e = read_truth_from(bad.as_bytes(), p).unwrap_err().to_string();
        assert!(e.contains("truth.csv:3") && e.contains("robot_id"), "{e}");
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
