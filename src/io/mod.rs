//! Readers and writers: point-cloud files, recordings, and the CSV outputs.
//!
//! [`open_input`] turns the INPUT argument of `detect`, `track` and `info` into a [`FrameSource`], a
//! stream of [`Frame`]s read one at a time. Every error names the file and where in it.

pub mod bag;
pub mod bfpc;
pub mod cdr;
pub mod db3_write;
pub mod depth;
pub mod mcap_read;
pub mod mcap_write;
pub mod pcd;
pub mod pointcloud2;
mod protobuf;
pub mod recordings;
pub mod ros1bag;
pub mod sqlite3;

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

/// Opens INPUT: a directory of `.pcd`/`.ply` frames, a directory holding such a `frames/` folder, or a
/// single recording file.
pub fn open_input(path: &Path, options: &OpenOptions) -> Result<Box<dyn FrameSource>, ReadError> {
    if let Some(source) = recordings::open(path, options)? {
        return Ok(source);
    }
    Err(ReadError::Unsupported {
        path: path.to_path_buf(),
        what: "input kind not recognised".into(),
    })
}
