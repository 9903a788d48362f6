//! Blickfeld Cube 1 CSV exports: a directory of per-frame CSV files, or one such file
//! (docs/recordings.md, "Blickfeld CSV export").
//!
//! Takes a path; gives a [`FrameSource`] reading one file per frame. Blickfeld's recorder writes a
//! header `X;Y;Z;DISTANCE;INTENSITY;POINT_ID;RETURN_ID;AMBIENT;TIMESTAMP`, `;`-separated values in
//! metres written like `-1.236718940734863281e+01`, TIMESTAMP in nanoseconds. Any CSV whose header
//! names x, y and z (any case, in any order, `;` or `,` separated) is read; other columns are ignored.
//! Order and stamps come from the TIMESTAMP column when the files have one (ordered by the first
//! point's, stamped at the middle of each file's span, as a scan is stamped at its middle in
//! docs/design.md), else from the file names (digit runs compared as numbers: `frame_9` before
//! `frame_10`) and the frame index over the rate. With a TIMESTAMP column each point also gets its
//! time, TIMESTAMP minus the frame's stamp (its file's mid-span), in seconds. Rows with a non-finite
//! coordinate are dropped and counted; a row that does not parse is an error naming file, line and
//! column.

use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

use crate::cloud::{Frame, PointCloud};
use crate::io::{FrameSource, OpenOptions, ReadError};

/// Longest header + first row read to learn a file's columns and first stamp.
const HEAD_BYTES: u64 = 1 << 16;

/// The columns of one export file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Columns {
    separator: u8,
    xyz: [usize; 3],
    timestamp: Option<usize>,
}

fn columns(header: &str) -> Option<Columns> {
    let separator = if header.contains(';') { b';' } else { b',' };
    let names: Vec<String> = header
        .trim_end_matches(['\r', '\n'])
        .split(separator as char)
        .map(|n| n.trim().trim_matches('"').to_ascii_lowercase())
        .collect();
    let find = |n: &str| names.iter().position(|h| h == n);
    Some(Columns {
        separator,
        xyz: [find("x")?, find("y")?, find("z")?],
        timestamp: find("timestamp"),
    })
}

/// A file's columns and its first row's TIMESTAMP (ns), from at most [`HEAD_BYTES`]; `None` when the
/// file is not such a CSV.
fn head(path: &Path) -> Result<Option<(Columns, Option<i64>)>, ReadError> {
    let file = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    let mut r = std::io::BufReader::new(file.take(HEAD_BYTES));
    let mut header = String::new();
    if r.read_line(&mut header).is_err() {
        return Ok(None);
    }
    let Some(c) = columns(&header) else {
        return Ok(None);
    };
    let mut first = String::new();
    let _ = r.read_line(&mut first);
    let stamp = c.timestamp.and_then(|t| {
        first
            .trim_end()
            .split(c.separator as char)
            .nth(t)
            .and_then(parse_stamp_ns)
    });
    Ok(Some((c, stamp)))
}

/// A TIMESTAMP in ns, written as an integer or in floating point.
fn parse_stamp_ns(text: &str) -> Option<i64> {
    let t = text.trim();
    t.parse::<i64>().ok().or_else(|| {
        t.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && v.abs() < 9.2e18)
            .map(|v| v as i64)
    })
}

/// One file read: its points, the span of its TIMESTAMPs (ns), rows dropped as non-finite.
struct FileFrame {
    cloud: PointCloud,
    stamps_ns: Option<(i64, i64)>,
    dropped: usize,
}

fn read_file(path: &Path) -> Result<FileFrame, ReadError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReadError::io(path, e))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("");
    let c = columns(header).ok_or_else(|| {
        ReadError::malformed(
            path,
            "line 1",
            format!(
                "header `{}` does not name x, y and z (expected e.g. \
                 X;Y;Z;DISTANCE;INTENSITY;POINT_ID;RETURN_ID;AMBIENT;TIMESTAMP)",
                header.chars().take(200).collect::<String>()
            ),
        )
    })?;
    let sep = c.separator as char;
    let names = ["x", "y", "z"];
    let mut points = Vec::new();
    let mut point_ns = Vec::new();
    let mut dropped = 0;
    let mut span: Option<(i64, i64)> = None;
    for (i, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(sep).collect();
        let at = |name: &str| format!("line {}, column {name}", i + 2);
        let mut p = [0f64; 3];
        for (k, &col) in c.xyz.iter().enumerate() {
            let text = fields.get(col).map_or("", |s| s.trim());
            p[k] = text.parse::<f64>().map_err(|_| {
                ReadError::malformed(
                    path,
                    at(names[k]),
                    format!(
                        "`{}` is not a number",
                        text.chars().take(40).collect::<String>()
                    ),
                )
            })?;
        }
        let ns = if let Some(t) = c.timestamp {
            let text = fields.get(t).map_or("", |s| s.trim());
            let ns = parse_stamp_ns(text).ok_or_else(|| {
                ReadError::malformed(
                    path,
                    at("TIMESTAMP"),
                    format!(
                        "`{}` is not a time in ns",
                        text.chars().take(40).collect::<String>()
                    ),
                )
            })?;
            span = Some(span.map_or((ns, ns), |(a, b)| (a.min(ns), b.max(ns))));
            Some(ns)
        } else {
            None
        };
        if p.iter().all(|v| v.is_finite()) {
            points.push([p[0] as f32, p[1] as f32, p[2] as f32]);
            point_ns.extend(ns);
        } else {
            dropped += 1;
        }
    }
    let mut cloud = PointCloud::from_points(points);
    if let Some((a, b)) = span {
        // From the stamp the reader gives the frame, mid-span (`mid_span_s`); in i128, as a
        // hostile file's span may not fit an i64.
        let half_ns = (i128::from(b) - i128::from(a)) as f64 / 2.0;
        cloud.times = Some(
            point_ns
                .iter()
                .map(|&ns| (((i128::from(ns) - i128::from(a)) as f64 - half_ns) * 1e-9) as f32)
                .collect(),
        );
    }
    Ok(FileFrame {
        cloud,
        stamps_ns: span,
        dropped,
    })
}

/// The stamp of a file whose TIMESTAMPs span `a..=b` ns: the middle, in seconds.
fn mid_span_s((a, b): (i64, i64)) -> f64 {
    (a as f64 + (i128::from(b) - i128::from(a)) as f64 / 2.0) / 1e9
}

/// The name with its digit runs as numbers, for `frame_9` < `frame_10`.
fn natural_key(name: &str) -> Vec<(u8, u128, String)> {
    let mut key = Vec::new();
    let mut rest = name;
    while !rest.is_empty() {
        let digits = rest.len() - rest.trim_start_matches(|c: char| c.is_ascii_digit()).len();
        if digits > 0 {
            let (d, r) = rest.split_at(digits);
            key.push((1, d.parse::<u128>().unwrap_or(u128::MAX), d.to_string()));
            rest = r;
        } else {
            let n = rest
                .find(|c: char| c.is_ascii_digit())
                .unwrap_or(rest.len());
            let (t, r) = rest.split_at(n);
            key.push((0, 0, t.to_string()));
            rest = r;
        }
    }
    key
}

/// Frames of a Cube CSV export, one file each.
pub struct CubeCsv {
    path: PathBuf,
    files: Vec<PathBuf>,
    /// From the TIMESTAMP columns, else the frame index / rate.
    by_timestamp: bool,
    rate_hz: f64,
    next: usize,
    dropped: usize,
}

impl CubeCsv {
    /// Opens `path` when it is a CSV export: a `.csv` file, or a directory without `.pcd`/`.ply`
    /// frames whose `.csv` files (at least one) name x, y and z in their header; `Ok(None)` otherwise.
    pub fn open(path: &Path, options: &OpenOptions) -> Result<Option<Self>, ReadError> {
        let is_csv = |p: &Path| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
        };
        let mut found: Vec<(PathBuf, Option<i64>)> = Vec::new();
        if path.is_file() {
            if !is_csv(path) {
                return Ok(None);
            }
            let (_, stamp) = head(path)?.ok_or_else(|| {
                ReadError::malformed(path, "line 1", "the header does not name x, y and z")
            })?;
            found.push((path.to_path_buf(), stamp));
        } else if path.is_dir() {
            let entries = std::fs::read_dir(path).map_err(|e| ReadError::io(path, e))?;
            let mut csvs = Vec::new();
            for entry in entries {
                let p = entry.map_err(|e| ReadError::io(path, e))?.path();
                if super::is_cloud_file(&p) {
                    return Ok(None);
                }
                if is_csv(&p) && p.is_file() {
                    csvs.push(p);
                }
            }
            for p in csvs {
                // Other CSVs beside the frames (timestamps.csv, notes) are not frames.
                if let Some((_, stamp)) = head(&p)? {
                    found.push((p, stamp));
                }
            }
            if found.is_empty() {
                return Ok(None);
            }
        } else {
            return Ok(None);
        }
        let by_timestamp = found.iter().all(|(_, s)| s.is_some());
        if by_timestamp {
            found.sort_by(|a, b| a.1.cmp(&b.1).then_with(|| a.0.cmp(&b.0)));
        } else {
            found.sort_by_cached_key(|(p, _)| {
                natural_key(
                    &p.file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                )
            });
            if !(options.rate_hz.is_finite() && options.rate_hz > 0.0) {
                return Err(ReadError::Input {
                    path: path.to_path_buf(),
                    what: format!(
                        "no TIMESTAMP column, and the frame rate {} Hz cannot give stamps",
                        options.rate_hz
                    ),
                });
            }
        }
        Ok(Some(Self {
            path: path.to_path_buf(),
            files: found.into_iter().map(|(p, _)| p).collect(),
            by_timestamp,
            rate_hz: options.rate_hz,
            next: 0,
            dropped: 0,
        }))
    }
}

impl Iterator for CubeCsv {
    type Item = Result<Frame, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        let i = self.next;
        let file = self.files.get(i)?;
        self.next += 1;
        let f = match read_file(file) {
            Ok(f) => f,
            Err(e) => return Some(Err(e)),
        };
        self.dropped += f.dropped;
        let stamp_s = match (self.by_timestamp, f.stamps_ns) {
            (true, Some(span)) => mid_span_s(span),
            (true, None) => {
                return Some(Err(ReadError::Input {
                    path: file.clone(),
                    what: "no rows with a TIMESTAMP".into(),
                }));
            }
            (false, _) => i as f64 / self.rate_hz,
        };
        Some(Ok(Frame {
            stamp_s,
            cloud: f.cloud,
        }))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.files.len() - self.next;
        (left, Some(left))
    }
}

impl FrameSource for CubeCsv {
    fn describe(&self) -> Vec<(String, String)> {
        let mut lines = vec![
            (
                "format".to_string(),
                "CSV export, one file per frame (Blickfeld recorder layout: X;Y;Z;...;TIMESTAMP)"
                    .to_string(),
            ),
            ("path".to_string(), self.path.display().to_string()),
            ("frames".to_string(), self.files.len().to_string()),
            (
                "stamps".to_string(),
                if self.by_timestamp {
                    "TIMESTAMP column (ns): the middle of each file's span; ordered by the first row's"
                        .to_string()
                } else {
                    format!(
                        "frame index / {} Hz (no TIMESTAMP column); files in name order",
                        self.rate_hz
                    )
                },
            ),
        ];
        if let Some(first) = self.files.first() {
            let name = first.file_name().map(|n| n.to_string_lossy().into_owned());
            lines.push(("first frame".to_string(), name.unwrap_or_default()));
            match read_file(first) {
                Ok(f) => lines.push(("first frame points".to_string(), f.cloud.len().to_string())),
                Err(e) => lines.push(("first frame error".to_string(), e.to_string())),
            }
        }
        if self.next > 0 {
            lines.push((
                "dropped points".to_string(),
                format!(
                    "{} non-finite rows in {} frames read",
                    self.dropped, self.next
                ),
            ));
        }
        lines
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_and_names() {
        let c = columns("X;Y;Z;DISTANCE;INTENSITY;POINT_ID;RETURN_ID;AMBIENT;TIMESTAMP\n").unwrap();
        assert_eq!(
            (c.separator, c.xyz, c.timestamp),
            (b';', [0, 1, 2], Some(8))
        );
        let c = columns("intensity,z,y,x\r\n").unwrap();
        assert_eq!((c.separator, c.xyz, c.timestamp), (b',', [3, 2, 1], None));
        assert!(columns("stamp_s,x_m,y_m").is_none());
        let mut names = vec!["f_10.csv", "f_9.csv", "f_1.csv"];
        names.sort_by_key(|n| natural_key(n));
        assert_eq!(names, ["f_1.csv", "f_9.csv", "f_10.csv"]);
        assert_eq!(
            parse_stamp_ns("1700000000123456789"),
            Some(1_700_000_000_123_456_789)
        );
        assert_eq!(parse_stamp_ns("1.5e9"), Some(1_500_000_000));
        assert_eq!(parse_stamp_ns("x"), None);
    }
}
