//! Frames from cloud files: a directory of `.pcd`/`.ply` frames, or one such file.
//!
//! Takes the INPUT path of docs/design.md ("a directory of `.pcd`/`.ply` frames (sorted by name), or a
//! directory holding such a `frames/` folder, or a single file") and gives a [`FrameSource`] that reads
//! one file per frame as it is asked for. Stamps come from a `timestamps.csv` (`file,stamp_s`, `file`
//! relative to the frames folder) in the frames folder or the directory holding it, else from the frame
//! index divided by [`OpenOptions::rate_hz`].

use std::collections::HashMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use super::{pcd, ply};
use crate::cloud::{Frame, PointCloud};
use crate::io::{FrameSource, OpenOptions, ReadError};

/// The name of the stamp file looked for beside the frames.
pub const TIMESTAMPS_FILE: &str = "timestamps.csv";

/// A cloud file read whole, with what `startrack info` reports about it.
#[derive(Debug, Clone, PartialEq)]
pub struct CloudFile {
    /// The finite points.
    pub cloud: PointCloud,
    /// Points dropped because a coordinate was not finite.
    pub dropped_non_finite: usize,
    /// `PCD binary_compressed (VERSION 0.7)`, `PLY binary_little_endian`.
    pub format: String,
    /// The per-point fields (PCD) or vertex properties (PLY), comma-separated.
    pub fields: String,
}

impl CloudFile {
    /// `key: value` lines for `startrack info`: format, points (finite), fields, organized size.
    pub fn describe(&self) -> Vec<(String, String)> {
        let mut lines = vec![
            ("format".to_string(), self.format.clone()),
            ("points".to_string(), self.cloud.len().to_string()),
            (
                "non-finite points dropped".to_string(),
                self.dropped_non_finite.to_string(),
            ),
            ("fields".to_string(), self.fields.clone()),
        ];
        if let Some((w, h)) = self.cloud.organized {
            lines.push((
                "organized".to_string(),
                format!("{w} x {h} (width x height)"),
            ));
        }
        if self.cloud.labels.is_some() {
            let robot = self
                .cloud
                .labels
                .iter()
                .flatten()
                .filter(|&&l| l == 1)
                .count();
            lines.push(("points labelled 1 (robot)".to_string(), robot.to_string()));
        }
        if let Some(times) = &self.cloud.times {
            let (lo, hi) = times
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &t| {
                    (lo.min(t), hi.max(t))
                });
            let span = if times.is_empty() {
                "none (no points)".to_string()
            } else {
                format!("{lo:.6} .. {hi:.6} s after the stamp (field `time`)")
            };
            lines.push(("point times".to_string(), span));
        }
        lines
    }
}

/// True when `path` names a `.pcd` or `.ply` file (by extension, any case).
pub fn is_cloud_file(path: &Path) -> bool {
    matches!(cloud_kind(path), Some(Kind::Pcd | Kind::Ply))
}

#[derive(Clone, Copy)]
enum Kind {
    Pcd,
    Ply,
}

fn cloud_kind(path: &Path) -> Option<Kind> {
    let ext = path.extension().and_then(OsStr::to_str)?;
    if ext.eq_ignore_ascii_case("pcd") {
        Some(Kind::Pcd)
    } else if ext.eq_ignore_ascii_case("ply") {
        Some(Kind::Ply)
    } else {
        None
    }
}

/// Reads a `.pcd` or `.ply` file (chosen by extension).
pub fn read_cloud_file(path: &Path) -> Result<CloudFile, ReadError> {
    match cloud_kind(path) {
        Some(Kind::Pcd) => {
            let pcd = pcd::read_pcd_file(path)?;
            Ok(CloudFile {
                format: format!(
                    "PCD {} (VERSION {})",
                    pcd.header.encoding, pcd.header.version
                ),
                fields: pcd.header.fields_text(),
                cloud: pcd.cloud,
                dropped_non_finite: pcd.dropped_non_finite,
            })
        }
        Some(Kind::Ply) => {
            let ply = ply::read_ply_file(path)?;
            let elements: Vec<String> = ply
                .elements
                .iter()
                .map(|(name, n)| format!("{name} {n}"))
                .collect();
            Ok(CloudFile {
                format: format!("PLY {} (elements: {})", ply.format, elements.join(", ")),
                fields: ply.vertex_properties.join(", "),
                cloud: ply.cloud,
                dropped_non_finite: ply.dropped_non_finite,
            })
        }
        None => Err(ReadError::Input {
            path: path.to_path_buf(),
            what: "expected a .pcd or .ply file".into(),
        }),
    }
}

/// One cloud file as a source of one frame (stamp 0).
#[derive(Debug)]
pub struct SingleFile {
    path: PathBuf,
    file: CloudFile,
    taken: bool,
}

impl SingleFile {
    /// Reads the file now, so that [`FrameSource::describe`] can report its points and fields.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        Ok(Self {
            path: path.to_path_buf(),
            file: read_cloud_file(path)?,
            taken: false,
        })
    }
}

impl Iterator for SingleFile {
    type Item = Result<Frame, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.taken {
            return None;
        }
        self.taken = true;
        Some(Ok(Frame {
            stamp_s: 0.0,
            cloud: std::mem::take(&mut self.file.cloud),
        }))
    }
}

impl FrameSource for SingleFile {
    fn describe(&self) -> Vec<(String, String)> {
        let mut lines = vec![
            ("path".to_string(), self.path.display().to_string()),
            ("frames".to_string(), "1".to_string()),
            (
                "stamps".to_string(),
                "none (one file: stamp 0 s)".to_string(),
            ),
        ];
        lines.extend(self.file.describe());
        lines
    }
}

/// A directory of cloud files, read one per frame in name order.
#[derive(Debug)]
pub struct FramesDir {
    /// The folder holding the frames.
    dir: PathBuf,
    /// The frames, sorted by file name.
    files: Vec<PathBuf>,
    /// One stamp per file.
    stamps_s: Vec<f64>,
    /// Where the stamps come from, for `describe`.
    stamps_from: String,
    next: usize,
}

impl FramesDir {
    /// Opens `path`: a folder of frames, or a folder holding a `frames/` folder of them.
    ///
    /// Lists the frames and reads `timestamps.csv` now; the frames themselves are read by `next()`.
    pub fn open(path: &Path, options: &OpenOptions) -> Result<Self, ReadError> {
        let nested = path.join("frames");
        let dir = if nested.is_dir() {
            nested
        } else {
            path.to_path_buf()
        };
        let files = list_frames(&dir)?;
        if files.is_empty() {
            return Err(ReadError::Input {
                path: path.to_path_buf(),
                what: "no .pcd or .ply frames (expected a directory of frames, a directory holding a frames/ folder, a .pcd/.ply file, or a recording)".into(),
            });
        }
        // The frames folder, then the directory holding it (INPUT itself, or the parent when INPUT is
        // a folder named `frames`).
        let mut candidates = vec![dir.join(TIMESTAMPS_FILE)];
        if dir != path {
            candidates.push(path.join(TIMESTAMPS_FILE));
        } else if dir.file_name() == Some(OsStr::new("frames"))
            && let Some(parent) = dir.parent()
        {
            candidates.push(parent.join(TIMESTAMPS_FILE));
        }
        let (stamps_s, stamps_from) = match candidates.into_iter().find(|c| c.is_file()) {
            Some(csv) => {
                let stamps = read_timestamps(&csv, &dir, &files)?;
                (stamps, format!("{}", csv.display()))
            }
            None => {
                let rate_hz = options.rate_hz;
                if !(rate_hz.is_finite() && rate_hz > 0.0) {
                    return Err(ReadError::Input {
                        path: path.to_path_buf(),
                        what: format!(
                            "no {TIMESTAMPS_FILE}, and the frame rate {rate_hz} Hz cannot give stamps"
                        ),
                    });
                }
                let stamps = (0..files.len()).map(|i| i as f64 / rate_hz).collect();
                (
                    stamps,
                    format!("frame index / {rate_hz} Hz (no {TIMESTAMPS_FILE})"),
                )
            }
        };
        Ok(Self {
            dir,
            files,
            stamps_s,
            stamps_from,
            next: 0,
        })
    }

    /// The frame files, sorted by name.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// The stamp of each frame, in seconds.
    pub fn stamps_s(&self) -> &[f64] {
        &self.stamps_s
    }
}

impl Iterator for FramesDir {
    type Item = Result<Frame, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        let i = self.next;
        let file = self.files.get(i)?;
        self.next += 1;
        Some(read_cloud_file(file).map(|f| Frame {
            stamp_s: self.stamps_s[i],
            cloud: f.cloud,
        }))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.files.len() - self.next;
        (left, Some(left))
    }
}

impl FrameSource for FramesDir {
    fn describe(&self) -> Vec<(String, String)> {
        let pcd = self
            .files
            .iter()
            .filter(|f| matches!(cloud_kind(f), Some(Kind::Pcd)))
            .count();
        let mut lines = vec![
            (
                "format".to_string(),
                format!(
                    "directory of frames ({pcd} .pcd, {} .ply)",
                    self.files.len() - pcd
                ),
            ),
            ("path".to_string(), self.dir.display().to_string()),
            ("frames".to_string(), self.files.len().to_string()),
            ("stamps".to_string(), self.stamps_from.clone()),
        ];
        if let (Some(first), Some(last)) = (self.stamps_s.first(), self.stamps_s.last()) {
            lines.push((
                "time span".to_string(),
                format!("{first:.3} s .. {last:.3} s ({:.3} s)", last - first),
            ));
        }
        if let Some(first) = self.files.first() {
            let name = first.file_name().map(|n| n.to_string_lossy().into_owned());
            lines.push(("first frame".to_string(), name.unwrap_or_default()));
            match read_cloud_file(first) {
                Ok(file) => {
                    for (key, value) in file.describe() {
                        lines.push((format!("first frame {key}"), value));
                    }
                }
                Err(e) => lines.push(("first frame error".to_string(), e.to_string())),
            }
        }
        lines
    }
}

/// The `.pcd`/`.ply` files directly in `dir` (not hidden), sorted by file name.
fn list_frames(dir: &Path) -> Result<Vec<PathBuf>, ReadError> {
    let entries = std::fs::read_dir(dir).map_err(|e| ReadError::io(dir, e))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| ReadError::io(dir, e))?;
        let path = entry.path();
        let hidden = entry.file_name().to_string_lossy().starts_with('.');
        if !hidden && is_cloud_file(&path) && path.is_file() {
            files.push(path);
        }
    }
    files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    Ok(files)
}

/// One row of `timestamps.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StampRow {
    /// The frame's file, relative to the frames folder.
    pub file: String,
    pub stamp_s: f64,
}

/// Writes `timestamps.csv` (`file,stamp_s`), which [`FramesDir`] reads back.
pub fn write_timestamps(path: &Path, rows: &[StampRow]) -> Result<(), ReadError> {
    let to_io = |e: csv::Error| ReadError::io(path, std::io::Error::other(e));
    let mut w = csv::Writer::from_path(path).map_err(to_io)?;
    for r in rows {
        w.serialize(r).map_err(to_io)?;
    }
    w.flush().map_err(|e| ReadError::io(path, e))
}

/// Reads `timestamps.csv` (`file,stamp_s`): one finite stamp per frame file, never going backwards in
/// name order. Every row must name an existing frame and every frame must have a row. `file` is
/// relative to the frames folder (a path relative to the CSV's own folder, `frames/000.pcd`, is
/// accepted too).
fn read_timestamps(csv_path: &Path, dir: &Path, files: &[PathBuf]) -> Result<Vec<f64>, ReadError> {
    let bad = |at: String, what: String| ReadError::malformed(csv_path, at, what);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_path(csv_path)
        .map_err(|e| ReadError::csv(csv_path, e))?;
    let headers = reader
        .headers()
        .map_err(|e| ReadError::csv(csv_path, e))?
        .clone();
    let column = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            bad(
                "line 1".into(),
                format!("no `{name}` column (expected the header `file,stamp_s`)"),
            )
        })
    };
    let (file_col, stamp_col) = (column("file")?, column("stamp_s")?);
    let index: HashMap<&Path, usize> = files
        .iter()
        .enumerate()
        .map(|(i, f)| (f.as_path(), i))
        .collect();
    let mut stamps: Vec<Option<(f64, u64)>> = vec![None; files.len()];
    for record in reader.records() {
        let record = record.map_err(|e| ReadError::csv(csv_path, e))?;
        let line = record.position().map_or(0, |p| p.line());
        let at = || format!("line {line}");
        let (Some(file), Some(stamp)) = (record.get(file_col), record.get(stamp_col)) else {
            return Err(bad(at(), "missing the file or stamp_s value".into()));
        };
        let stamp_s: f64 = stamp
            .parse()
            .ok()
            .filter(|s: &f64| s.is_finite())
            .ok_or_else(|| bad(at(), format!("stamp_s `{stamp}` is not a finite number")))?;
        let beside_csv = csv_path.parent().map(|p| p.join(file));
        let found = index
            .get(dir.join(file).as_path())
            .or_else(|| beside_csv.and_then(|f| index.get(f.as_path())));
        let Some(&i) = found else {
            return Err(bad(
                at(),
                format!(
                    "file `{file}` is not a .pcd/.ply frame in {}",
                    dir.display()
                ),
            ));
        };
        if stamps[i].is_some() {
            return Err(bad(at(), format!("file `{file}` listed twice")));
        }
        stamps[i] = Some((stamp_s, line));
    }
    let mut out = Vec::with_capacity(files.len());
    for (i, stamp) in stamps.into_iter().enumerate() {
        let name = files[i].file_name().unwrap_or_default().to_string_lossy();
        let Some((stamp_s, line)) = stamp else {
            return Err(bad(
                "end of file".into(),
                format!("frame `{name}` has no row"),
            ));
        };
        if let Some(&previous) = out.last()
            && stamp_s < previous
        {
            return Err(bad(
                format!("line {line}"),
                format!(
                    "stamp_s {stamp_s} of `{name}` goes backwards (the frame before it, in name order, is at {previous})"
                ),
            ));
        }
        out.push(stamp_s);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(x: f32) -> PointCloud {
        PointCloud::from_points(vec![[x, 0.0, 1.0]])
    }

    /// A folder with frames b.pcd, a.pcd, c.ply (x = 1, 0, 2) and a stray text file.
    fn frames(dir: &Path) {
        std::fs::create_dir_all(dir).unwrap();
        pcd::write_file(&dir.join("b.pcd"), &cloud(1.0)).unwrap();
        pcd::write_file(&dir.join("a.pcd"), &cloud(0.0)).unwrap();
        let ply = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n2 0 1\n";
        std::fs::write(dir.join("c.ply"), ply).unwrap();
        std::fs::write(dir.join("notes.txt"), "not a frame").unwrap();
    }

    fn read_all(source: FramesDir) -> Vec<Frame> {
        source.map(|f| f.unwrap()).collect()
    }

    fn error_text(path: &Path) -> String {
        match FramesDir::open(path, &OpenOptions::default()) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn frames_in_name_order_stamped_by_rate() {
        let tmp = tempfile::tempdir().unwrap();
        frames(tmp.path());
        let options = OpenOptions {
            rate_hz: 4.0,
            ..Default::default()
        };
        let source = FramesDir::open(tmp.path(), &options).unwrap();
        let describe = source.describe();
        assert!(describe.contains(&("frames".into(), "3".into())));
        assert!(describe.contains(&("first frame points".into(), "1".into())));
        let frames = read_all(source);
        let xs: Vec<f32> = frames.iter().map(|f| f.cloud.points[0][0]).collect();
        assert_eq!(xs, vec![0.0, 1.0, 2.0]);
        let stamps: Vec<f64> = frames.iter().map(|f| f.stamp_s).collect();
        assert_eq!(stamps, vec![0.0, 0.25, 0.5]);
    }

    #[test]
    fn simulator_layout_with_timestamps_beside_frames() {
        let tmp = tempfile::tempdir().unwrap();
        frames(&tmp.path().join("frames"));
        std::fs::write(
            tmp.path().join(TIMESTAMPS_FILE),
            "file,stamp_s\nc.ply,3.5\na.pcd,1.25\nframes/b.pcd,1.25\n",
        )
        .unwrap();
        // INPUT the directory holding frames/, or frames/ itself: the same stamps.
        for input in [tmp.path().to_path_buf(), tmp.path().join("frames")] {
            let source = FramesDir::open(&input, &OpenOptions::default()).unwrap();
            assert!(source.describe()[3].1.ends_with(TIMESTAMPS_FILE));
            let stamps: Vec<f64> = read_all(source).iter().map(|f| f.stamp_s).collect();
            assert_eq!(stamps, vec![1.25, 1.25, 3.5]);
        }
        // A timestamps.csv inside frames/ comes first.
        std::fs::write(
            tmp.path().join("frames").join(TIMESTAMPS_FILE),
            "file,stamp_s\n./a.pcd,0\nb.pcd,1\nc.ply,2\n",
        )
        .unwrap();
        let source = FramesDir::open(tmp.path(), &OpenOptions::default()).unwrap();
        assert_eq!(source.stamps_s(), &[0.0, 1.0, 2.0]);
    }

    #[test]
    fn bad_timestamps_are_errors_naming_file_and_line() {
        let tmp = tempfile::tempdir().unwrap();
        frames(tmp.path());
        let csv = tmp.path().join(TIMESTAMPS_FILE);
        let cases = [
            (
                "file,stamp_s\na.pcd,0\nb.pcd,1\nd.pcd,2\n",
                "line 4: file `d.pcd` is not",
            ),
            (
                "file,stamp_s\na.pcd,0\nb.pcd,x1\nc.ply,2\n",
                "line 3: stamp_s `x1`",
            ),
            (
                "file,stamp_s\na.pcd,0\nb.pcd,nan\nc.ply,2\n",
                "line 3: stamp_s `nan`",
            ),
            (
                "file,stamp_s\na.pcd,0\nb.pcd,2\nc.ply,1\n",
                "line 4: stamp_s 1 of `c.ply` goes backwards",
            ),
            (
                "file,stamp_s\na.pcd,0\nc.ply,1\n",
                "frame `b.pcd` has no row",
            ),
            (
                "file,stamp_s\na.pcd,0\na.pcd,0\n",
                "line 3: file `a.pcd` listed twice",
            ),
            ("name,stamp_s\na.pcd,0\n", "no `file` column"),
            ("file,stamp_s\na.pcd,0,7\n", "line 2"),
        ];
        for (text, expected) in cases {
            std::fs::write(&csv, text).unwrap();
            let e = error_text(tmp.path());
            assert!(e.contains(TIMESTAMPS_FILE), "{e}");
            assert!(e.contains(expected), "`{e}` lacks `{expected}`");
        }
    }

    #[test]
    fn empty_directory_and_bad_rate_are_errors() {
        let tmp = tempfile::tempdir().unwrap();
        assert!(error_text(tmp.path()).contains("no .pcd or .ply frames"));
        frames(tmp.path());
        let options = OpenOptions {
            rate_hz: 0.0,
            ..Default::default()
        };
        let e = FramesDir::open(tmp.path(), &options)
            .unwrap_err()
            .to_string();
        assert!(e.contains("frame rate 0 Hz"), "{e}");
    }

    #[test]
    fn a_bad_frame_is_an_error_for_that_frame_only() {
        let tmp = tempfile::tempdir().unwrap();
        frames(tmp.path());
        std::fs::write(tmp.path().join("b.pcd"), "VERSION 0.7\n").unwrap();
        let results: Vec<_> = FramesDir::open(tmp.path(), &OpenOptions::default())
            .unwrap()
            .collect();
        assert_eq!(results.len(), 3);
        assert!(results[0].is_ok() && results[2].is_ok());
        let e = results[1].as_ref().unwrap_err().to_string();
        assert!(e.contains("b.pcd") && e.contains("DATA"), "{e}");
    }

    #[test]
    fn single_file_is_one_frame_at_stamp_zero() {
        let tmp = tempfile::tempdir().unwrap();
        frames(tmp.path());
        let mut source = SingleFile::open(&tmp.path().join("c.ply")).unwrap();
        let describe = source.describe();
        assert!(describe.contains(&("points".into(), "1".into())));
        let frame = source.next().unwrap().unwrap();
        assert_eq!(frame.cloud.points, vec![[2.0, 0.0, 1.0]]);
        assert_eq!(frame.stamp_s, 0.0);
        assert!(source.next().is_none());
        let e = SingleFile::open(&tmp.path().join("notes.txt")).unwrap_err();
        assert!(e.to_string().contains("expected a .pcd or .ply file"));
    }

    #[test]
    fn timestamps_are_written_with_their_header() {
        let dir = tempfile::tempdir().unwrap();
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
    }
}
