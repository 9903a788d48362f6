//! Readers and writers: point-cloud files, recordings, and the CSV outputs.
//!
//! [`open_input`] turns the INPUT argument of `detect`, `track` and `info` into a [`FrameSource`], a
//! stream of [`Frame`]s read one at a time: a recording (`recordings`), a directory of `.pcd`/`.ply`
//! frames or one such file ([`frames_dir`], with [`pcd`] and [`ply`] reading the files), or a Cube CSV
//! export ([`cube_csv`]). [`poses`] reads robot poses (odometry) for evaluation. Every error names the
//! file and where in it.

pub mod bag;
pub mod bfpc;
pub mod cdr;
pub mod compressed;
pub mod cube_csv;
pub mod db3_write;
pub mod depth;
pub mod detections;
pub mod frames_dir;
mod lzf;
pub mod mcap_read;
pub mod mcap_write;
pub mod pcd;
pub mod ply;
pub mod pointcloud2;
pub mod poses;
mod protobuf;
pub mod realsense;
pub mod recordings;
pub mod ros1bag;
pub mod sqlite3;
pub mod topic_list;
pub mod tracks;
pub mod truth;

use std::path::{Path, PathBuf};

use crate::cloud::Frame;

/// A reading error, naming the file and the place in it.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The content is not what the format requires.
    #[error("{path}: {at}: {what}")]
    Malformed {
        path: PathBuf,
        /// Where: `byte 1234`, `header line 5`, `message 17`, `key frame_id`, ...
        at: String,
        /// What is wrong, and what was expected.
        what: String,
    },
    /// A valid file using a feature this reader does not handle.
    #[error("{path}: unsupported: {what}")]
    Unsupported { path: PathBuf, what: String },
    /// The input cannot be used as asked (no frames, an ambiguous topic, ...).
    #[error("{path}: {what}")]
    Input { path: PathBuf, what: String },
}

impl ReadError {
    /// A [`ReadError::Malformed`] for `path`.
    pub fn malformed(path: &Path, at: impl Into<String>, what: impl Into<String>) -> Self {
        Self::Malformed {
            path: path.to_path_buf(),
            at: at.into(),
            what: what.into(),
        }
    }

    /// A [`ReadError::Io`] for `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Options for opening an input.
#[derive(Debug, Clone)]
pub struct OpenOptions {
    /// Frame rate for stamps when the input carries none (frame index / rate).
    pub rate_hz: f64,
    /// The topic to read from a bag; `None` takes the only suitable one.
    pub topic: Option<String>,
}

impl Default for OpenOptions {
    fn default() -> Self {
        Self {
            rate_hz: 10.0,
            topic: None,
        }
    }
}

/// A stream of frames read one at a time.
pub trait FrameSource: Iterator<Item = Result<Frame, ReadError>> {
    /// What the input holds, as `key: value` lines for `startrack info` (format, frames, topics,
    /// fields, time span, where stamps come from).
    fn describe(&self) -> Vec<(String, String)>;
}

/// Opens INPUT: a recording, a Blickfeld CSV export (a directory of per-frame CSVs, or one), a
/// directory of `.pcd`/`.ply` frames (sorted by name), a directory holding such a `frames/` folder, or
/// a single `.pcd`/`.ply` file.
///
/// Directories are streamed: each `next()` reads one file. Stamps come from `timestamps.csv`
/// (`file,stamp_s`) in the frames folder or the directory holding it, else from the frame index /
/// `options.rate_hz`; a single cloud file is one frame at stamp 0.
///
/// ```
/// # let dir = tempfile::tempdir().unwrap();
/// let cloud = startrack::PointCloud::from_points(vec![[1.0, 2.0, 3.0]]);
/// startrack::io::pcd::write_file(&dir.path().join("000.pcd"), &cloud).unwrap();
/// let options = startrack::io::OpenOptions { rate_hz: 2.0, ..Default::default() };
/// let frames: Vec<_> = startrack::io::open_input(dir.path(), &options).unwrap().collect();
/// assert_eq!(frames.len(), 1);
/// assert_eq!(frames[0].as_ref().unwrap().cloud, cloud);
/// ```
pub fn open_input(path: &Path, options: &OpenOptions) -> Result<Box<dyn FrameSource>, ReadError> {
    if let Some(source) = recordings::open(path, options)? {
        return Ok(source);
    }
    let metadata = std::fs::metadata(path).map_err(|e| ReadError::io(path, e))?;
    if let Some(topic) = &options.topic {
        return Err(ReadError::Input {
            path: path.to_path_buf(),
            what: format!(
                "topic `{topic}` given, but this is not a bag (topics apply to bags only)"
            ),
        });
    }
    if let Some(source) = cube_csv::CubeCsv::open(path, options)? {
        return Ok(Box::new(source));
    }
    if metadata.is_dir() {
        return Ok(Box::new(frames_dir::FramesDir::open(path, options)?));
    }
    if frames_dir::is_cloud_file(path) {
        return Ok(Box::new(frames_dir::SingleFile::open(path)?));
    }
    Err(ReadError::Unsupported {
        path: path.to_path_buf(),
        what: "not a recording this tool reads, a .pcd or .ply file, or a directory of them".into(),
    })
}
