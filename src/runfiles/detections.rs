//! `detections.csv` and `candidates.csv` (docs/design.md, "Files the tool writes").
//!
//! [`DetectionsWriter`] takes one row per input frame: the frame index, its stamp and the robot's
//! candidate, if any; writes [`DETECTIONS_HEADER`] with the box centre in the floor frame and empty
//! fields when nothing was detected; [`read_detections`] reads it back as [`DetectionRow`]s. [`CandidatesWriter`]
//! takes every candidate cluster of every frame ([`CANDIDATES_HEADER`]): its box, cost, whether it
//! was offered to the track manager, the track it went to and whether it is the robot. Rows stream
//! to the file as they come.

use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::table::{Column, Table, open};
use super::{FileError, WriteError};
use crate::detect::Candidate;

/// The header row of `detections.csv`, for the writer and the reader.
pub const DETECTIONS_HEADER: &str = "frame,stamp_s,detected,cost,points,x_m,y_m,z_m,l1_m,l2_m,l3_m";

/// The header row of `candidates.csv`.
pub const CANDIDATES_HEADER: &str = "frame,stamp_s,candidate,cost,points,x_m,y_m,z_m,l1_m,l2_m,l3_m,cut,offered,track_id,robot,part";

/// What the tracking made of one candidate, for its `candidates.csv` row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CandidateFate {
    /// Offered to the track manager (J ≤ γ3, not cut by the height cap).
    pub offered: bool,
    /// The track it was associated with or started.
    pub track_id: Option<u64>,
    /// The robot's candidate this frame.
    pub robot: bool,
    /// Offered to the confirmed tracks as a part of the robot (J > γ3, fits inside the robot, not
    /// cut: [`Candidate::may_be_part`]).
    pub part: bool,
}

/// A streaming `candidates.csv` writer.
#[derive(Debug)]
pub struct CandidatesWriter<W: Write = BufWriter<File>> {
    out: W,
    path: PathBuf,
}

impl CandidatesWriter<BufWriter<File>> {
    /// Creates (or truncates) the file and writes the header.
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        Self::new(create_buffered(path)?, path)
    }
}

impl<W: Write> CandidatesWriter<W> {
    /// A writer over any sink; `path` names it in errors. Writes the header.
    pub fn new(mut out: W, path: &Path) -> Result<Self, WriteError> {
        writeln!(out, "{CANDIDATES_HEADER}").map_err(|source| WriteError {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self {
            out,
            path: path.to_path_buf(),
        })
    }

    /// Writes one row per candidate of a frame; `fates[i]` belongs to `candidates[i]`.
    pub fn write_frame(
        &mut self,
        frame: usize,
        stamp_s: f64,
        candidates: &[Candidate],
        fates: &[CandidateFate],
    ) -> Result<(), WriteError> {
        for (i, (c, fate)) in candidates.iter().zip(fates).enumerate() {
            let [l1, l2, l3] = c.obb.edges_m;
            let p = c.center_floor;
            let track = fate.track_id.map_or(String::new(), |id| id.to_string());
            writeln!(
                self.out,
                "{frame},{stamp_s},{i},{},{},{},{},{},{l1},{l2},{l3},{},{},{track},{},{}",
                c.cost, c.points, p.x, p.y, p.z, c.cut, fate.offered, fate.robot, fate.part
            )
            .map_err(|source| WriteError {
                path: self.path.clone(),
                source,
            })?;
        }
        Ok(())
    }

    /// Flushes buffered rows to the file.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.out.flush().map_err(|source| WriteError {
            path: self.path.clone(),
            source,
        })
    }
}

/// A streaming `detections.csv` writer.
#[derive(Debug)]
pub struct DetectionsWriter<W: Write = BufWriter<File>> {
    out: W,
    path: PathBuf,
    rows: usize,
}

impl DetectionsWriter<BufWriter<File>> {
    /// Creates (or truncates) the file and writes the header.
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        Self::new(create_buffered(path)?, path)
    }
}

/// Creates (or truncates) `path` for buffered writing.
fn create_buffered(path: &Path) -> Result<BufWriter<File>, WriteError> {
    let file = File::create(path).map_err(|source| WriteError {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(BufWriter::new(file))
}

impl<W: Write> DetectionsWriter<W> {
    /// A writer over any sink; `path` names it in errors. Writes the header.
    pub fn new(out: W, path: &Path) -> Result<Self, WriteError> {
        let mut w = Self {
            out,
            path: path.to_path_buf(),
            rows: 0,
        };
        let r = writeln!(w.out, "{DETECTIONS_HEADER}");
        w.check(r)?;
        Ok(w)
    }

    fn check(&self, r: std::io::Result<()>) -> Result<(), WriteError> {
        r.map_err(|source| WriteError {
            path: self.path.clone(),
            source,
        })
    }

    /// Writes the row of one frame: the robot's candidate, if any.
    pub fn write_row(
        &mut self,
        frame: usize,
        stamp_s: f64,
        robot: Option<&Candidate>,
    ) -> Result<(), WriteError> {
        let r = match robot {
            None => writeln!(self.out, "{frame},{stamp_s},false,,,,,,,,"),
            Some(c) => {
                let [l1, l2, l3] = c.obb.edges_m;
                let p = c.center_floor;
                writeln!(
                    self.out,
                    "{frame},{stamp_s},true,{},{},{},{},{},{l1},{l2},{l3}",
                    c.cost, c.points, p.x, p.y, p.z
                )
            }
        };
        self.check(r)?;
        self.rows += 1;
        Ok(())
    }

    /// The number of rows written so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Flushes buffered rows to the file.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        let r = self.out.flush();
        self.check(r)
    }

    /// Flushes and returns the sink.
    pub fn finish(mut self) -> Result<W, WriteError> {
        self.flush()?;
        Ok(self.out)
    }
}

/// One row of `detections.csv`: the detector's box in the floor frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DetectionRow {
    pub frame: usize,
    pub stamp_s: f64,
    pub detected: bool,
    pub cost: Option<f64>,
    /// Points in the robot cluster (0 when nothing was detected).
    pub points: Option<usize>,
    /// Box centre.
    pub x_m: Option<f64>,
    pub y_m: Option<f64>,
    pub z_m: Option<f64>,
    /// Box edges, l1 ≥ l2 ≥ l3.
    pub l1_m: Option<f64>,
    pub l2_m: Option<f64>,
    pub l3_m: Option<f64>,
}

/// Reads `detections.csv`.
pub fn read_detections(path: &Path) -> Result<Vec<DetectionRow>, FileError> {
    read_detections_from(open(path)?, path)
}

/// Reads detection rows from any reader; `path` names it in errors.
pub fn read_detections_from<R: Read>(
    reader: R,
    path: &Path,
) -> Result<Vec<DetectionRow>, FileError> {
    let mut table = Table::new(reader, path)?;
    let c: Vec<Column> = DETECTIONS_HEADER
        .split(',')
        .map(|name| table.column(name))
        .collect::<Result<_, _>>()?;
    let mut rows = Vec::new();
    while let Some(rec) = table.next_record()? {
        let detected = match rec.text(c[2]) {
            "true" => true,
            "false" => false,
            other => return Err(rec.invalid(c[2], other, "expected `true` or `false`")),
        };
        rows.push(DetectionRow {
            frame: rec.required(c[0])?,
            stamp_s: rec.required(c[1])?,
            detected,
            cost: rec.optional(c[3])?,
            points: rec.optional(c[4])?,
            x_m: rec.optional(c[5])?,
            y_m: rec.optional(c[6])?,
            z_m: rec.optional(c[7])?,
            l1_m: rec.optional(c[8])?,
            l2_m: rec.optional(c[9])?,
            l3_m: rec.optional(c[10])?,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::OrientedBox;
    use nalgebra::{Matrix3, Vector3};

    fn detection() -> Candidate {
        Candidate {
            obb: OrientedBox {
                center: Vector3::new(1.0, 2.0, 3.0),
                axes: Matrix3::identity(),
                edges_m: [0.4, 0.3, 0.2],
            },
            points: 3,
            features: [0.0; 7],
            cost: 0.25,
            center_floor: Vector3::new(1.5, -0.5, 0.125),
            cut: false,
            fill: None,
            part: false,
        }
    }

    #[test]
    fn rows_match_the_design() {
        let mut w = DetectionsWriter::new(Vec::new(), Path::new("d.csv")).unwrap();
        w.write_row(0, 0.0, None).unwrap();
        w.write_row(1, 0.25, Some(&detection())).unwrap();
        assert_eq!(w.rows(), 2);
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], DETECTIONS_HEADER);
        assert_eq!(lines[1], "0,0,false,,,,,,,,");
        assert_eq!(lines[2], "1,0.25,true,0.25,3,1.5,-0.5,0.125,0.4,0.3,0.2");
        for l in &lines {
            assert_eq!(l.split(',').count(), 11);
        }
    }

    #[test]
    fn errors_name_the_file() {
        let e = DetectionsWriter::create(Path::new("/nonexistent-dir/detections.csv")).unwrap_err();
        assert!(
            e.to_string().contains("/nonexistent-dir/detections.csv"),
            "{e}"
        );
    }
}
