//! Readers for the files a run writes (docs/design.md, "Files the tool writes"): `truth.csv`
//! (simulator), `tracks.csv`, `detections.csv` and `summary.json` (track), as plain row structs.
//!
//! Columns are found by their header names, so their order does not matter and extra columns are
//! ignored; a missing column, an unparsable field or a malformed CSV line is an [`EvalError`] naming the
//! file, the line (1-based, the header is line 1) and the column. An empty field is an unknown value
//! (`None`).

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::EvalError;

/// One row of `truth.csv` (written by the simulator, `io::truth`).
pub use crate::io::truth::TruthRow;

/// A track row's status.
pub use crate::track::TrackStatus;

/// One row of `tracks.csv`: the tracker's estimate in the floor frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackRow {
    pub frame: usize,
    pub stamp_s: f64,
    pub status: TrackStatus,
    pub x_m: Option<f64>,
    pub y_m: Option<f64>,
    /// The reported heading (from the velocity when moving).
    pub heading_rad: Option<f64>,
    /// The filter's ψ: the floor-frame direction of body angle 0 of the radii.
    pub psi_rad: Option<f64>,
    pub vx_mps: Option<f64>,
    pub vy_mps: Option<f64>,
    pub yaw_rate_rps: Option<f64>,
    pub pxx_m2: Option<f64>,
    pub pxy_m2: Option<f64>,
    pub pyy_m2: Option<f64>,
    pub pos_std_m: Option<f64>,
    /// `r{i}_m`: the extent radius at body angle 2πi/N; empty when the row has no shape.
    pub radii_m: Vec<f64>,
}

impl TrackRow {
    /// A row with no track (status `none`, every field unknown).
    pub fn none(frame: usize, stamp_s: f64) -> Self {
        Self {
            frame,
            stamp_s,
            status: TrackStatus::None,
            x_m: None,
            y_m: None,
            heading_rad: None,
            psi_rad: None,
            vx_mps: None,
            vy_mps: None,
            yaw_rate_rps: None,
            pxx_m2: None,
            pxy_m2: None,
            pyy_m2: None,
            pos_std_m: None,
            radii_m: Vec::new(),
        }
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

/// A stage's latency over a run, in milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencyStats {
    pub median: f64,
    pub p95: f64,
}

/// What evaluation reads from `summary.json`; other keys are ignored.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Summary {
    pub frames: Option<usize>,
    pub detected_frames: Option<usize>,
    pub detected_fraction: Option<f64>,
    /// `latency_ms`: per stage and `total` (when the file has it), sorted by stage name.
    pub latency_ms: BTreeMap<String, LatencyStats>,
}

impl Summary {
    /// The median total latency per frame, when the file gives a `total`.
    pub fn ms_per_frame(&self) -> Option<f64> {
        self.latency_ms.get("total").map(|s| s.median)
    }
}

/// Reads `truth.csv`.
pub fn read_truth(path: &Path) -> Result<Vec<TruthRow>, EvalError> {
    read_truth_from(open(path)?, path)
}

/// Reads `tracks.csv`.
pub fn read_tracks(path: &Path) -> Result<Vec<TrackRow>, EvalError> {
    read_tracks_from(open(path)?, path)
}

/// Reads `detections.csv`.
pub fn read_detections(path: &Path) -> Result<Vec<DetectionRow>, EvalError> {
    read_detections_from(open(path)?, path)
}

/// Reads `summary.json`.
pub fn read_summary(path: &Path) -> Result<Summary, EvalError> {
    let text = std::fs::read_to_string(path).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_summary(&text, path)
}

fn open(path: &Path) -> Result<std::fs::File, EvalError> {
    std::fs::File::open(path).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads truth rows from any reader; `path` names it in errors.
pub fn read_truth_from<R: Read>(reader: R, path: &Path) -> Result<Vec<TruthRow>, EvalError> {
    let mut table = Table::new(reader, path)?;
    let c = [
        "frame",
        "stamp_s",
        "x_m",
        "y_m",
        "heading_rad",
        "vx_mps",
        "vy_mps",
        "visible_points",
    ]
    .map(|name| table.column(name));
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

/// Reads track rows from any reader; `path` names it in errors. N, the number of radii, comes from the
/// header (`r0_m` … `r{N-1}_m`, all present).
pub fn read_tracks_from<R: Read>(reader: R, path: &Path) -> Result<Vec<TrackRow>, EvalError> {
    let mut table = Table::new(reader, path)?;
    let c = crate::io::tracks::TRACKS_COLUMNS.map(|name| table.column(name));
    let c = transpose(c)?;
    let radius_columns = table.radius_columns()?;
    let mut rows = Vec::new();
    while let Some(rec) = table.next_record()? {
        let status_text = rec.text(c[2]);
        let status = match status_text {
            "tracking" => TrackStatus::Tracking,
            "coasting" => TrackStatus::Coasting,
            "none" => TrackStatus::None,
            other => {
                return Err(rec.invalid(c[2], other, "expected `tracking`, `coasting` or `none`"));
            }
        };
        let mut radii: Vec<Option<f64>> = Vec::with_capacity(radius_columns.len());
        for &col in &radius_columns {
            radii.push(rec.optional(col)?);
        }
        let known = radii.iter().filter(|r| r.is_some()).count();
        let radii_m = if known == radii.len() {
            radii.into_iter().flatten().collect()
        } else if known == 0 {
            Vec::new()
        } else {
            let missing = radii
                .iter()
                .position(Option::is_none)
                .expect("some radius is unknown");
            return Err(rec.invalid(
                radius_columns[missing],
                "",
                "some radii are given and others are empty",
            ));
        };
        rows.push(TrackRow {
            frame: rec.required(c[0])?,
            stamp_s: rec.required(c[1])?,
            status,
            x_m: rec.optional(c[3])?,
            y_m: rec.optional(c[4])?,
            heading_rad: rec.optional(c[5])?,
            psi_rad: rec.optional(c[6])?,
            vx_mps: rec.optional(c[7])?,
            vy_mps: rec.optional(c[8])?,
            yaw_rate_rps: rec.optional(c[9])?,
            pxx_m2: rec.optional(c[10])?,
            pxy_m2: rec.optional(c[11])?,
            pyy_m2: rec.optional(c[12])?,
            pos_std_m: rec.optional(c[13])?,
            radii_m,
        });
    }
    Ok(rows)
}

/// Reads detection rows from any reader; `path` names it in errors.
pub fn read_detections_from<R: Read>(
    reader: R,
    path: &Path,
) -> Result<Vec<DetectionRow>, EvalError> {
    let mut table = Table::new(reader, path)?;
    let c = [
        "frame", "stamp_s", "detected", "cost", "points", "x_m", "y_m", "z_m", "l1_m", "l2_m",
        "l3_m",
    ]
    .map(|name| table.column(name));
    let c = transpose(c)?;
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

/// Parses `summary.json` text; `path` names it in errors. `latency_ms` must be an object of
/// `{ "median": ms, "p95": ms }` objects when present.
pub fn parse_summary(text: &str, path: &Path) -> Result<Summary, EvalError> {
    let invalid = |message: String| EvalError::Summary {
        path: path.to_path_buf(),
        message,
    };
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|source| EvalError::Json {
            path: path.to_path_buf(),
            source,
        })?;
    let obj = value
        .as_object()
        .ok_or_else(|| invalid("the top level is not an object".into()))?;
    let count = |key: &str| -> Result<Option<usize>, EvalError> {
        match obj.get(key) {
            None | Some(serde_json::Value::Null) => Ok(None),
            Some(v) => v
                .as_u64()
                .map(|n| Some(n as usize))
                .ok_or_else(|| invalid(format!("`{key}` is not a non-negative integer: {v}"))),
        }
    };
    let mut summary = Summary {
        frames: count("frames")?,
        detected_frames: count("detected_frames")?,
        detected_fraction: match obj.get("detected_fraction") {
            None | Some(serde_json::Value::Null) => None,
            Some(v) => Some(
                v.as_f64()
                    .ok_or_else(|| invalid(format!("`detected_fraction` is not a number: {v}")))?,
            ),
        },
        latency_ms: BTreeMap::new(),
    };
    if let Some(latency) = obj.get("latency_ms") {
        let stages = latency
            .as_object()
            .ok_or_else(|| invalid("`latency_ms` is not an object".into()))?;
        for (stage, stats) in stages {
            let get = |key: &str| {
                stats
                    .get(key)
                    .and_then(serde_json::Value::as_f64)
                    .ok_or_else(|| {
                        invalid(format!(
                            "`latency_ms.{stage}.{key}` is missing or not a number"
                        ))
                    })
            };
            summary.latency_ms.insert(
                stage.clone(),
                LatencyStats {
                    median: get("median")?,
                    p95: get("p95")?,
                },
            );
        }
    }
    Ok(summary)
}

/// A CSV file with its header, for reading columns by name.
struct Table<R: Read> {
    reader: csv::Reader<R>,
    path: PathBuf,
    header: csv::StringRecord,
    record: csv::StringRecord,
}

impl<R: Read> Table<R> {
    fn new(reader: R, path: &Path) -> Result<Self, EvalError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(reader);
        let header = reader
            .headers()
            .map_err(|source| csv_error(path, source))?
            .clone();
        Ok(Self {
            reader,
            path: path.to_path_buf(),
            header,
            record: csv::StringRecord::new(),
        })
    }

    fn column(&self, name: &'static str) -> Result<Column, EvalError> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|index| Column { index, name })
            .ok_or_else(|| EvalError::MissingColumn {
                path: self.path.clone(),
                column: name.to_string(),
            })
    }

    /// `r0_m` … `r{N-1}_m`, in index order; an error when the indices have a gap.
    fn radius_columns(&self) -> Result<Vec<Column>, EvalError> {
        let mut found: Vec<(usize, usize)> = self
            .header
            .iter()
            .enumerate()
            .filter_map(|(col, h)| {
                let i = h
                    .strip_prefix('r')?
                    .strip_suffix("_m")?
                    .parse::<usize>()
                    .ok()?;
                Some((i, col))
            })
            .collect();
        found.sort_unstable();
        let mut out = Vec::with_capacity(found.len());
        for (expected, &(i, col)) in found.iter().enumerate() {
            if i != expected {
                return Err(EvalError::MissingColumn {
                    path: self.path.clone(),
                    column: format!("r{expected}_m"),
                });
            }
            out.push(Column {
                index: col,
                name: "r{i}_m",
            });
        }
        Ok(out)
    }

    fn next_record(&mut self) -> Result<Option<Record<'_>>, EvalError> {
        match self.reader.read_record(&mut self.record) {
            Ok(false) => Ok(None),
            Ok(true) => Ok(Some(Record {
                record: &self.record,
                header: &self.header,
                path: &self.path,
                line: self.record.position().map_or(0, |p| p.line()),
            })),
            Err(source) => Err(csv_error(&self.path, source)),
        }
    }
}

fn csv_error(path: &Path, source: csv::Error) -> EvalError {
    let line = source.position().map_or(0, |p| p.line());
    EvalError::Csv {
        path: path.to_path_buf(),
        line,
        source,
    }
}

fn transpose<const N: usize>(
    columns: [Result<Column, EvalError>; N],
) -> Result<[Column; N], EvalError> {
    let mut out = [Column { index: 0, name: "" }; N];
    for (slot, c) in out.iter_mut().zip(columns) {
        *slot = c?;
    }
    Ok(out)
}

#[derive(Debug, Clone, Copy)]
struct Column {
    index: usize,
    name: &'static str,
}

struct Record<'a> {
    record: &'a csv::StringRecord,
    header: &'a csv::StringRecord,
    path: &'a Path,
    line: u64,
}

impl Record<'_> {
    fn text(&self, c: Column) -> &str {
        self.record.get(c.index).unwrap_or("")
    }

    fn column_name(&self, c: Column) -> String {
        self.header.get(c.index).unwrap_or(c.name).to_string()
    }

    fn invalid(&self, c: Column, value: &str, message: &str) -> EvalError {
        EvalError::Field {
            path: self.path.to_path_buf(),
            line: self.line,
            column: self.column_name(c),
            value: value.to_string(),
            message: message.to_string(),
        }
    }

    fn optional<T: std::str::FromStr + Finite>(&self, c: Column) -> Result<Option<T>, EvalError> {
        let text = self.text(c);
        if text.is_empty() {
            return Ok(None);
        }
        match text.parse::<T>() {
            Ok(v) if v.finite() => Ok(Some(v)),
            Ok(_) => Err(self.invalid(c, text, "not a finite number")),
            Err(_) => Err(self.invalid(c, text, T::EXPECTED)),
        }
    }

    fn required<T: std::str::FromStr + Finite>(&self, c: Column) -> Result<T, EvalError> {
        self.optional(c)?
            .ok_or_else(|| self.invalid(c, "", "the field is empty"))
    }
}

/// Numbers a field can hold.
trait Finite {
    const EXPECTED: &'static str;
    fn finite(&self) -> bool;
}

impl Finite for f64 {
    const EXPECTED: &'static str = "not a number";
    fn finite(&self) -> bool {
        self.is_finite()
    }
}

impl Finite for usize {
    const EXPECTED: &'static str = "not a non-negative integer";
    fn finite(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn track_radii_count_comes_from_the_header() {
        let text = "frame,stamp_s,status,x_m,y_m,heading_rad,psi_rad,vx_mps,vy_mps,yaw_rate_rps,pxx_m2,pxy_m2,pyy_m2,pos_std_m,r0_m,r1_m,r2_m\n\
                    0,0.0,none,,,,,,,,,,,,,,\n\
                    1,0.1,tracking,1,2,0.5,0.4,0.1,0,0,0.01,0,0.01,0.1,0.17,0.18,0.19\n";
        let rows = read_tracks_from(text.as_bytes(), Path::new("tracks.csv")).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].status, TrackStatus::None);
        assert!(rows[0].radii_m.is_empty() && rows[0].x_m.is_none());
        assert_eq!(rows[1].radii_m, vec![0.17, 0.18, 0.19]);
        assert_eq!(rows[1].psi_rad, Some(0.4));
    }

    #[test]
    fn a_gap_in_the_radius_columns_is_named() {
        let text = "frame,stamp_s,status,x_m,y_m,heading_rad,psi_rad,vx_mps,vy_mps,yaw_rate_rps,pxx_m2,pxy_m2,pyy_m2,pos_std_m,r0_m,r2_m\n";
        let e = read_tracks_from(text.as_bytes(), Path::new("tracks.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("tracks.csv") && e.contains("r1_m"), "{e}");
    }

    #[test]
    fn summary_latency_and_total() {
        let s = parse_summary(
            r#"{"frames": 10, "detected_frames": 9, "detected_fraction": 0.9,
                "latency_ms": {"detect": {"median": 1.5, "p95": 2.0},
                               "total": {"median": 1.75, "p95": 2.5}}, "config": {}}"#,
            Path::new("summary.json"),
        )
        .unwrap();
        assert_eq!(s.frames, Some(10));
        assert_eq!(s.ms_per_frame(), Some(1.75));
        assert_eq!(s.latency_ms["detect"].p95, 2.0);
        let e = parse_summary(
            r#"{"latency_ms": {"detect": {"median": "x"}}}"#,
            Path::new("s.json"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("s.json") && e.contains("latency_ms.detect.median"),
            "{e}"
        );
    }
}
