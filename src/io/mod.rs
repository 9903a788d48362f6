//! Sensor data in: point-cloud files, recordings and depth images, as a stream of [`Frame`]s.
//!
//! [`open`] is the one entry point: it turns the INPUT argument of `detect`, `track` and `info` into a
//! [`FrameSource`], a stream of frames read one at a time. The readers are grouped by family:
//!
//! - `files`: PCD (ascii, binary, binary_compressed with LZF), PLY, folders of frames;
//! - `ros`: rosbag2 (MCAP and SQLite, zstd-compressed or not), ROS 1 bags, the librealsense layout,
//!   CDR and PointCloud2, and the [`Recorder`]s that write MCAP and `.db3`;
//! - `blickfeld`: the Blickfeld `.bfpc` protobuf stream;
//! - `depth`: 16-bit depth images with their camera model, and folders of depth PNGs.
//!
//! Every error is a [`ReadError`] naming the file and where in it. The run's own files (detections,
//! tracks, truth, summary) are in [`crate::runfiles`].

pub(crate) mod blickfeld;
pub(crate) mod depth;
pub(crate) mod files;
pub mod poses;
mod prefetch;
pub(crate) mod ros;

pub use depth::depth_image_mm;
pub use files::pcd::write_file as write_pcd;
pub use files::{StampRow, write_timestamps};
pub use prefetch::Prefetch;
pub use ros::db3_write::{Db3Recorder, Db3WriteError};
pub use ros::depth_messages::{DepthMessage, DepthMessageKind, DepthMessages, open_depth_messages};
pub use ros::mcap_write::{McapRecorder, McapWriteError};
pub use ros::msgs::{OdometryData, topics};
pub use ros::recorder::Recorder;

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

    /// A CSV reading error of `path` (an input's `timestamps.csv`, `filter`'s measurements): the
    /// underlying I/O error, or malformed content at its line.
    pub fn csv(path: &Path, e: csv::Error) -> Self {
        let at = e
            .position()
            .map_or_else(|| "csv".to_string(), |p| format!("line {}", p.line()));
        let what = e.to_string();
        match e.into_kind() {
            csv::ErrorKind::Io(source) => Self::io(path, source),
            _ => Self::malformed(path, at, what),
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

/// A stream of frames read one at a time; `Send`, so that it can be read ahead on another thread
/// ([`Prefetch`]).
pub trait FrameSource: Iterator<Item = Result<Frame, ReadError>> + Send {
    /// What the input holds, as `key: value` lines for `startrack info` (format, frames, topics,
    /// fields, time span, where stamps come from).
    fn describe(&self) -> Vec<(String, String)>;
}

/// Opens INPUT: a recording (a rosbag2 directory or its `metadata.yaml`, an `.mcap` or `.db3` file,
/// plain or zstd-compressed, a ROS 1 `.bag`, a Blickfeld `.bfpc`), a Blickfeld CSV export (a directory of per-frame CSVs, or one), a directory of 16-bit depth PNGs
/// with a camera_info YAML, a directory of `.pcd`/`.ply` frames (sorted by name), a directory holding
/// such a `frames/` folder, or a single `.pcd`/`.ply` file. Recordings are recognised by extension,
/// else by their first bytes.
///
/// Everything is streamed: each `next()` reads one message or file. Frames of cloud files take their
/// stamps from `timestamps.csv` (`file,stamp_s`) in the frames folder or the directory holding it, else
/// from the frame index / `options.rate_hz`; a single cloud file is one frame at stamp 0.
///
/// ```
/// # let dir = tempfile::tempdir().unwrap();
/// let cloud = startrack::PointCloud::from_points(vec![[1.0, 2.0, 3.0]]);
/// startrack::io::write_pcd(&dir.path().join("000.pcd"), &cloud).unwrap();
/// let options = startrack::io::OpenOptions { rate_hz: 2.0, ..Default::default() };
/// let frames: Vec<_> = startrack::io::open(dir.path(), &options).unwrap().collect();
/// assert_eq!(frames.len(), 1);
/// assert_eq!(frames[0].as_ref().unwrap().cloud, cloud);
/// ```
pub fn open(path: &Path, options: &OpenOptions) -> Result<Box<dyn FrameSource>, ReadError> {
    if path.file_name().is_some_and(|n| n == "metadata.yaml")
        && let Some(dir) = path.parent()
    {
        return open(dir, options);
    }
    if path.is_dir() {
        if let Some(store) = ros::open_bag(path)? {
            return ros::bag::open_store(store, options);
        }
        if path.join("metadata.yaml").is_file() {
            return Err(ReadError::Input {
                path: path.join("metadata.yaml"),
                what: "rosbag2 directory without .mcap or .db3 storage files".into(),
            });
        }
        if let Some(source) = depth::DepthDirSource::open(path, options)? {
            return Ok(Box::new(source));
        }
    } else if path.is_file() {
        if blickfeld::is_bfpc(path) {
            return Ok(Box::new(blickfeld::BfpcSource::open(path)?));
        }
        if let Some(store) = ros::open_bag(path)? {
            return ros::bag::open_store(store, options);
        }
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
    if let Some(source) = files::cube_csv::CubeCsv::open(path, options)? {
        return Ok(Box::new(source));
    }
    if metadata.is_dir() {
        return Ok(Box::new(files::FramesDir::open(path, options)?));
    }
    if files::is_cloud_file(path) {
        return Ok(Box::new(files::SingleFile::open(path)?));
    }
    Err(ReadError::Unsupported {
        path: path.to_path_buf(),
        what: "not a recording this tool reads, a .pcd or .ply file, or a directory of them".into(),
    })
}
