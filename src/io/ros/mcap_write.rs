//! A rosbag2-compatible MCAP writer: point clouds, odometry and contour polygons, frame by frame,
//! through the [`Recorder`] trait.
//!
//! Takes clouds, track or truth states and contours (floor-frame polygons) with their stamps; gives an `.mcap` file that `ros2 bag play FILE.mcap`, Foxglove and
//! startrack's own reader accept: profile `ros2`, schema encoding `ros2msg` with the message definition
//! text (dependencies separated by `=` lines, as rosbag2 writes them), message encoding `cdr`
//! (little endian, [`super::cdr::Encoder`]); the messages are those of [`super::msgs`]. Chunks are zstd-compressed by default.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::cdr::Encoder;
use super::recorder::Recorder;

/// A writing error, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum McapWriteError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: writing MCAP: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
}

/// Writes an MCAP recording message by message (see [`Recorder`]).
pub struct McapRecorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    sequence: u32,
    encoder: Encoder,
}

impl McapRecorder {
    /// Creates `path` with zstd-compressed chunks.
    pub fn create(path: &Path) -> Result<Self, McapWriteError> {
        Self::create_with(path, Some(mcap::Compression::Zstd))
    }

    /// Creates `path` with this chunk compression (`None`: uncompressed chunks).
    pub fn create_with(
        path: &Path,
        compression: Option<mcap::Compression>,
    ) -> Result<Self, McapWriteError> {
        let file = File::create(path).map_err(|source| McapWriteError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("startrack ", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .create(BufWriter::new(file))
            .map_err(|source| McapWriteError::Mcap {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: 0,
            encoder: Encoder::new(),
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> McapWriteError {
        McapWriteError::Mcap {
            path: self.path.clone(),
            source,
        }
    }
}

impl Recorder for McapRecorder {
    type Error = McapWriteError;
    type TopicId = u16;

    fn topic(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &dyn Fn() -> String,
    ) -> Result<u16, McapWriteError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema = match self.schemas.get(type_name) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(type_name, "ros2msg", definition().as_bytes())
                    .map_err(|e| self.mcap_err(e))?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
        let id = self
            .writer
            .add_channel(schema, topic, "cdr", &metadata)
            .map_err(|e| self.mcap_err(e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write_bytes(
        &mut self,
        channel: u16,
        time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), McapWriteError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer
            .write_to_known_channel(&header, cdr)
            .map_err(|source| McapWriteError::Mcap {
                path: self.path.clone(),
                source,
            })
    }

    fn encoder(&mut self) -> &mut Encoder {
        &mut self.encoder
    }

    /// Writes the summary and closes the file.
    fn finish(mut self) -> Result<(), McapWriteError> {
        self.writer.finish().map_err(|e| self.mcap_err(e))?;
        let path = self.path.clone();
        let inner = self.writer.into_inner();
        inner
            .into_inner()
            .map_err(|e| McapWriteError::Io {
                path: path.clone(),
                source: e.into_error(),
            })?
            .sync_all()
            .map_err(|source| McapWriteError::Io { path, source })
    }
}
