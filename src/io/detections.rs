//! The `detections.csv` writer (docs/design.md, "Files the tool writes").
//!
//! Takes one row per input frame: the frame index, its stamp and the detection, if any; writes
//! `frame,stamp_s,detected,cost,points,x_m,y_m,z_m,l1_m,l2_m,l3_m` with the box centre in the floor frame
//! and empty fields when nothing was detected. Rows stream to the file as they come.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::detect::Detection;

/// The header row.
pub const HEADER: &str = "frame,stamp_s,detected,cost,points,x_m,y_m,z_m,l1_m,l2_m,l3_m";

/// A failure writing the file, naming it.
#[derive(Debug, thiserror::Error)]
#[error("writing {path}: {source}")]
pub struct WriteError {
    pub path: PathBuf,
    pub source: std::io::Error,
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
        let file = File::create(path).map_err(|source| WriteError {
            path: path.to_path_buf(),
            source,
        })?;
        Self::new(BufWriter::new(file), path)
    }
}

impl<W: Write> DetectionsWriter<W> {
    /// A writer over any sink; `path` names it in errors. Writes the header.
    pub fn new(out: W, path: &Path) -> Result<Self, WriteError> {
        let mut w = Self {
            out,
            path: path.to_path_buf(),
            rows: 0,
        };
        let r = writeln!(w.out, "{HEADER}");
        w.check(r)?;
        Ok(w)
    }

    fn check(&self, r: std::io::Result<()>) -> Result<(), WriteError> {
        r.map_err(|source| WriteError {
            path: self.path.clone(),
            source,
        })
    }

    /// Writes the row of one frame.
    pub fn write_row(
        &mut self,
        frame: usize,
        stamp_s: f64,
        detection: Option<&Detection>,
    ) -> Result<(), WriteError> {
        let r = match detection {
            None => writeln!(self.out, "{frame},{stamp_s},false,,,,,,,,"),
            Some(d) => {
                let c = &d.robot;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::{Candidate, OrientedBox};
    use nalgebra::{Matrix3, Vector3};

    fn detection() -> Detection {
        Detection {
            points: vec![[0.0; 3]; 3],
            robot: Candidate {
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
            },
            others: Vec::new(),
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
        assert_eq!(lines[0], HEADER);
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
