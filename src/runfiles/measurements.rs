//! The `filter` command's input: `frame,stamp_s,x_m,y_m`, one row per floor-frame contour point,
//! frames in increasing order (docs/design.md, "Files the tool reads"). [`MeasurementReader`] streams
//! it as frames of 2D points; its errors name the file and line.

use std::path::{Path, PathBuf};

use nalgebra::Vector2;

use crate::io::ReadError;

/// One frame of the measurement CSV: its index, stamp and points (possibly none).
#[derive(Debug, Clone, PartialEq)]
pub struct MeasurementFrame {
    pub frame: usize,
    pub stamp_s: f64,
    /// Floor-frame points, in metres, in file order.
    pub points: Vec<Vector2<f64>>,
}

/// One parsed row: frame, stamp, the point (none for empty x and y) and the line number.
type Row = (usize, f64, Option<Vector2<f64>>, usize);

/// Streams the frames of a `frame,stamp_s,x_m,y_m` file: consecutive rows with the same frame make
/// one frame; frame numbers must increase. A row with empty `x_m` and `y_m` lists a frame without
/// points.
pub struct MeasurementReader<R: std::io::Read> {
    path: PathBuf,
    records: csv::StringRecordsIntoIter<R>,
    line: usize,
    pending: Option<Row>,
    last_frame: Option<usize>,
    done: bool,
}

impl MeasurementReader<std::fs::File> {
    /// Opens `path` and checks its header.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let file = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
        Self::new(file, path)
    }
}

impl<R: std::io::Read> MeasurementReader<R> {
    /// Reads from `reader`; `path` names it in errors.
    pub fn new(reader: R, path: &Path) -> Result<Self, ReadError> {
        let mut csv = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(reader);
        let header = csv.headers().map_err(|e| ReadError::csv(path, e))?;
        if header.iter().ne(["frame", "stamp_s", "x_m", "y_m"]) {
            return Err(ReadError::malformed(
                path,
                "line 1",
                format!(
                    "header `{}`: expected `frame,stamp_s,x_m,y_m`",
                    header.iter().collect::<Vec<_>>().join(",")
                ),
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            records: csv.into_records(),
            line: 1,
            pending: None,
            last_frame: None,
            done: false,
        })
    }

    /// The next row: (frame, stamp, point or none, line).
    fn next_row(&mut self) -> Option<Result<Row, ReadError>> {
        let record = self.records.next()?;
        self.line += 1;
        let line = self.line;
        let at = format!("line {line}");
        let path = self.path.clone();
        let parsed = (|| {
            let record = record.map_err(|e| ReadError::csv(&path, e))?;
            if record.len() != 4 {
                return Err(ReadError::malformed(
                    &path,
                    &at,
                    format!("{} fields, expected 4", record.len()),
                ));
            }
            let frame = record[0].parse::<usize>().map_err(|_| {
                ReadError::malformed(
                    &path,
                    &at,
                    format!("frame `{}` is not an index", &record[0]),
                )
            })?;
            let num = |i: usize, name: &str| -> Result<f64, ReadError> {
                record[i]
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        ReadError::malformed(
                            &path,
                            &at,
                            format!("{name} `{}` is not a finite number", &record[i]),
                        )
                    })
            };
            let stamp_s = num(1, "stamp_s")?;
            let point = if record[2].is_empty() && record[3].is_empty() {
                None
            } else {
                Some(Vector2::new(num(2, "x_m")?, num(3, "y_m")?))
            };
            Ok((frame, stamp_s, point, line))
        })();
        Some(parsed)
    }
}

impl<R: std::io::Read> Iterator for MeasurementReader<R> {
    type Item = Result<MeasurementFrame, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let first = match self.pending.take() {
            Some(row) => row,
            None => match self.next_row() {
                None => return None,
                Some(Err(e)) => {
                    self.done = true;
                    return Some(Err(e));
                }
                Some(Ok(row)) => row,
            },
        };
        let (frame, stamp_s, point, line) = first;
        if let Some(last) = self.last_frame
            && frame <= last
        {
            self.done = true;
            return Some(Err(ReadError::malformed(
                &self.path,
                format!("line {line}"),
                format!("frame {frame} after frame {last}: frames must be in increasing order"),
            )));
        }
        self.last_frame = Some(frame);
        let mut out = MeasurementFrame {
            frame,
            stamp_s,
            points: point.into_iter().collect(),
        };
        loop {
            match self.next_row() {
                None => break,
                Some(Err(e)) => {
                    self.done = true;
                    return Some(Err(e));
                }
                Some(Ok(row)) if row.0 == frame => {
                    if row.1 != stamp_s {
                        self.done = true;
                        return Some(Err(ReadError::malformed(
                            &self.path,
                            format!("line {}", row.3),
                            format!(
                                "frame {frame} has stamp {} here but {stamp_s} on line {line}",
                                row.1
                            ),
                        )));
                    }
                    out.points.extend(row.2);
                }
                Some(Ok(row)) => {
                    self.pending = Some(row);
                    break;
                }
            }
        }
        Some(Ok(out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Vec<Result<MeasurementFrame, ReadError>> {
        MeasurementReader::new(text.as_bytes(), Path::new("m.csv"))
            .unwrap()
            .collect()
    }

    #[test]
    fn measurement_frames_group_rows() {
        let frames = read("frame,stamp_s,x_m,y_m\n0,0.0,1,2\n0,0.0,1.5,2\n2,0.2,3,4\n3,0.3,,\n");
        let frames: Vec<MeasurementFrame> = frames.into_iter().map(Result::unwrap).collect();
        assert_eq!(frames.len(), 3);
        assert_eq!(
            frames[0].points,
            vec![Vector2::new(1.0, 2.0), Vector2::new(1.5, 2.0)]
        );
        assert_eq!((frames[1].frame, frames[1].stamp_s), (2, 0.2));
        assert!(frames[2].points.is_empty());
    }

    #[test]
    fn measurement_errors_name_file_and_line() {
        let header = MeasurementReader::new("a,b\n".as_bytes(), Path::new("m.csv"));
        let err = header.err().unwrap().to_string();
        assert!(err.contains("m.csv") && err.contains("line 1"), "{err}");
        for (text, line, needle) in [
            ("frame,stamp_s,x_m,y_m\n0,0,1,2\n0,0,x,2\n", "line 3", "x_m"),
            (
                "frame,stamp_s,x_m,y_m\n1,0,1,2\n0,0.1,1,2\n",
                "line 3",
                "increasing",
            ),
            (
                "frame,stamp_s,x_m,y_m\n0,0,1,2\n0,0.5,1,2\n",
                "line 3",
                "stamp",
            ),
            (
                "frame,stamp_s,x_m,y_m\n0,0,1,2\n-1,0.5,1,2\n",
                "line 3",
                "frame",
            ),
            ("frame,stamp_s,x_m,y_m\n0,nan,1,2\n", "line 2", "stamp_s"),
        ] {
            let got = read(text);
            let err = got.into_iter().find_map(Result::err).unwrap().to_string();
            assert!(
                err.contains("m.csv") && err.contains(line) && err.contains(needle),
                "{err}"
            );
        }
    }
}
