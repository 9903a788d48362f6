//! `tracks.csv` (docs/design.md, "Files the tool writes"): [`TracksWriter`] streams rows from
//! [`TrackOutput`]s, with exactly the columns [`TRACKS_COLUMNS`], `r0_m..r{N-1}_m` and `track_id`
//! (empty fields when the status is `none`); [`read_tracks`] reads it back as [`TrackRow`]s. A
//! single-robot run has one row per input frame; with `target.max_robots` > 1 a frame has one row per
//! reported track (a `none` row when there is none), told apart by `track_id`.

use std::io::Read;
use std::io::Write;
use std::path::Path;

use serde::Serialize;

use super::FileError;
use super::table::{Table, open, transpose};
use crate::track::{TrackOutput, TrackStatus};

/// The fixed columns of tracks.csv, before the N radii.
pub const TRACKS_COLUMNS: [&str; 14] = [
    "frame",
    "stamp_s",
    "status",
    "x_m",
    "y_m",
    "heading_rad",
    "psi_rad",
    "vx_mps",
    "vy_mps",
    "yaw_rate_rps",
    "pxx_m2",
    "pxy_m2",
    "pyy_m2",
    "pos_std_m",
];

/// The column after the radii: the track's id (added after the radii, so older files without it
/// still read; they read as no id).
pub const TRACK_ID_COLUMN: &str = "track_id";

/// The full header of tracks.csv for N radii.
pub fn tracks_header(radii: usize) -> Vec<String> {
    let mut h: Vec<String> = TRACKS_COLUMNS.iter().map(|s| s.to_string()).collect();
    h.extend((0..radii).map(|i| format!("r{i}_m")));
    h.push(TRACK_ID_COLUMN.to_string());
    h
}

/// Streams tracks.csv rows.
pub struct TracksWriter<W: Write> {
    out: csv::Writer<W>,
    radii: usize,
    record: Vec<String>,
}

impl TracksWriter<std::fs::File> {
    /// Creates `path` and writes the header.
    pub fn create(path: &Path, radii: usize) -> std::io::Result<Self> {
        Self::new(std::fs::File::create(path)?, radii)
    }
}

impl<W: Write> TracksWriter<W> {
    /// A writer of estimates with `radii` extent radii; writes the header.
    pub fn new(writer: W, radii: usize) -> std::io::Result<Self> {
        let mut out = csv::Writer::from_writer(writer);
        out.write_record(tracks_header(radii))
            .map_err(std::io::Error::other)?;
        Ok(Self {
            out,
            radii,
            record: Vec::with_capacity(TRACKS_COLUMNS.len() + radii + 1),
        })
    }

    /// Writes one row: a frame's (reported) track, or its `none` row.
    pub fn write(&mut self, output: &TrackOutput) -> std::io::Result<()> {
        self.record.clear();
        self.record.push(output.frame.to_string());
        self.record.push(output.stamp_s.to_string());
        match (&output.estimate, output.status) {
            (Some(e), TrackStatus::Tracking | TrackStatus::Coasting) => {
                let cov = e.pos_cov();
                self.record.push(output.status.name().to_string());
                let heading = output.heading_rad.unwrap_or_else(|| e.psi());
                for v in [
                    e.x[0],
                    e.x[1],
                    heading,
                    e.psi(),
                    e.x[3],
                    e.x[4],
                    e.yaw_rate(),
                    cov[(0, 0)],
                    cov[(0, 1)],
                    cov[(1, 1)],
                    e.pos_std_m(),
                ] {
                    self.record.push(v.to_string());
                }
                for i in 0..self.radii {
                    let r = e.radii().get(i).copied();
                    self.record
                        .push(r.map(|r| r.to_string()).unwrap_or_default());
                }
            }
            _ => {
                self.record.push(TrackStatus::None.name().to_string());
                self.record
                    .extend(std::iter::repeat_n(String::new(), 11 + self.radii));
            }
        }
        let id = match output.status {
            TrackStatus::None => None,
            _ => output.track_id,
        };
        self.record
            .push(id.map(|id| id.to_string()).unwrap_or_default());
        self.out
            .write_record(&self.record)
            .map_err(std::io::Error::other)
    }

    /// Flushes the rows written so far.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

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
    /// The track's id (never reused within a run); `None` without a track, for `filter`'s single
    /// track, and in files written before the column existed.
    pub track_id: Option<u64>,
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
            track_id: None,
        }
    }
}

/// Reads `tracks.csv`.
pub fn read_tracks(path: &Path) -> Result<Vec<TrackRow>, FileError> {
    read_tracks_from(open(path)?, path)
}

/// Reads track rows from any reader; `path` names it in errors. N, the number of radii, comes from the
/// header (`r0_m` … `r{N-1}_m`, all present).
pub fn read_tracks_from<R: Read>(reader: R, path: &Path) -> Result<Vec<TrackRow>, FileError> {
    let mut table = Table::new(reader, path)?;
    let c = TRACKS_COLUMNS.map(|name| table.column(name));
    let c = transpose(c)?;
    let radius_columns = table.radius_columns()?;
    let id_column = table.optional_column(TRACK_ID_COLUMN);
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
            track_id: match id_column {
                Some(col) => rec.optional(col)?,
                None => None,
            },
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(rows[1].track_id, None, "a file without the column");
    }

    #[test]
    fn several_tracks_in_a_frame_keep_their_ids() {
        let text = "frame,stamp_s,status,x_m,y_m,heading_rad,psi_rad,vx_mps,vy_mps,yaw_rate_rps,pxx_m2,pxy_m2,pyy_m2,pos_std_m,r0_m,track_id\n\
                    0,0.0,none,,,,,,,,,,,,,\n\
                    1,0.1,tracking,1,2,0,0,0,0,0,0.01,0,0.01,0.1,0.17,3\n\
                    1,0.1,coasting,2,1,0,0,0,0,0,0.01,0,0.01,0.1,0.17,5\n";
        let rows = read_tracks_from(text.as_bytes(), Path::new("tracks.csv")).unwrap();
        let ids: Vec<_> = rows.iter().map(|r| (r.frame, r.track_id)).collect();
        assert_eq!(ids, [(0, None), (1, Some(3)), (1, Some(5))]);
        let bad = text.replace(",0.17,5", ",0.17,x");
        let e = read_tracks_from(bad.as_bytes(), Path::new("tracks.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("tracks.csv:4") && e.contains("track_id"), "{e}");
    }

    #[test]
    fn a_gap_in_the_radius_columns_is_named() {
        let text = "frame,stamp_s,status,x_m,y_m,heading_rad,psi_rad,vx_mps,vy_mps,yaw_rate_rps,pxx_m2,pxy_m2,pyy_m2,pos_std_m,r0_m,r2_m\n";
        let e = read_tracks_from(text.as_bytes(), Path::new("tracks.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("tracks.csv") && e.contains("r1_m"), "{e}");
    }
}
