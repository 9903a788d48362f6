//! Compressed rosbag2 bags (`ros2 bag record --compression-mode file|message --compression-format
//! zstd`), read as [`MessageStore`]s, and the compression the tests' writers need to make them.
//!
//! Takes a storage file (`.mcap` or `.db3`) and the bag's compression mode from `metadata.yaml`
//! (rosbag2's `compression_mode: FILE | MESSAGE`, `compression_format: zstd`); gives the messages as
//! the uncompressed bag would. Message mode: each message's serialized bytes are one zstd frame,
//! decompressed as it is read. File mode: each storage file is one zstd stream (`NAME.mcap.zstd`),
//! decompressed to a temporary file beside the system's others when the bag is opened (to list its
//! topics, then removed) and again when its messages are read, one file at a time, the temporary file
//! removed as soon as its messages have been read. Memory holds one zstd window and what the storage
//! reader holds (one chunk or one message), never a whole file.
//!
//! The files may be hostile: every decompressed size is bounded by
//! [`decompressed_limit`]`(compressed size)` — [`super::bag::MAX_EXPANSION`] (1032) times the
//! compressed size, at least 1 MiB, at most 4 GiB — and going past it is an error naming the file and
//! message, never an allocation.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::bag::{MessageStore, RawMessage, TopicInfo, decompressed_limit};
use crate::io::ReadError;

/// rosbag2's `compression_mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Each storage file compressed whole.
    File,
    /// Each message's bytes compressed.
    Message,
}

/// Reads `compression_mode` and `compression_format` of a `metadata.yaml`; `None` when uncompressed.
pub fn mode_of(yaml: &Path, text: &str) -> Result<Option<Mode>, ReadError> {
    let value = |key: &str| {
        text.lines()
            .find_map(|l| l.trim().strip_prefix(key))
            .map(|v| v.trim().trim_matches(|c| c == '"' || c == '\'').to_string())
            .unwrap_or_default()
    };
    let mode = value("compression_mode:");
    let format = value("compression_format:");
    let mode = match mode.to_ascii_lowercase().as_str() {
        "" | "none" => return Ok(None),
        "file" => Mode::File,
        "message" => Mode::Message,
        _ => {
            return Err(ReadError::Unsupported {
                path: yaml.to_path_buf(),
                what: format!("rosbag2 compression mode `{mode}` (file and message are read)"),
            });
        }
    };
    if !format.eq_ignore_ascii_case("zstd") {
        return Err(ReadError::Unsupported {
            path: yaml.to_path_buf(),
            what: format!(
                "rosbag2 compression format `{format}` (zstd is read; decompress with `ros2 bag \
                 convert`)"
            ),
        });
    }
    Ok(Some(mode))
}

/// Decompresses one zstd stream from `src` into `out`, refusing more than `limit` bytes.
fn decompress_bounded(src: impl Read, out: &mut impl Write, limit: u64) -> Result<u64, String> {
    let decoder = zstd::stream::read::Decoder::new(src).map_err(|e| e.to_string())?;
    let mut bounded = decoder.take(limit + 1);
    let n = std::io::copy(&mut bounded, out).map_err(|e| format!("zstd data is damaged: {e}"))?;
    if n > limit {
        return Err(format!(
            "decompresses to more than {limit} bytes, the limit for its compressed size"
        ));
    }
    Ok(n)
}

/// A message-mode store: the storage's messages with their bytes decompressed.
pub struct MessageCompressed {
    inner: Box<dyn MessageStore>,
    compressed: Vec<u8>,
}

impl MessageCompressed {
    pub fn new(inner: Box<dyn MessageStore>) -> Self {
        Self {
            inner,
            compressed: Vec::new(),
        }
    }
}

impl MessageStore for MessageCompressed {
    fn path(&self) -> &Path {
        self.inner.path()
    }
    fn format(&self) -> String {
        format!("{}, zstd per message", self.inner.format())
    }
    fn topics(&self) -> &[TopicInfo] {
        self.inner.topics()
    }
    fn time_span_ns(&self) -> Option<(u64, u64)> {
        self.inner.time_span_ns()
    }
    fn details(&self) -> Vec<(String, String)> {
        self.inner.details()
    }
    fn next_message(&mut self, wanted: &[bool], msg: &mut RawMessage) -> Result<bool, ReadError> {
        if !self.inner.next_message(wanted, msg)? {
            return Ok(false);
        }
        std::mem::swap(&mut self.compressed, &mut msg.data);
        msg.data.clear();
        let limit = decompressed_limit(self.compressed.len() as u64);
        decompress_bounded(&self.compressed[..], &mut msg.data, limit).map_err(|what| {
            ReadError::malformed(self.inner.path(), msg.at.clone(), format!("message {what}"))
        })?;
        Ok(true)
    }
}

/// A temporary decompressed copy of a file-mode storage file, removed on drop.
struct TempFile(PathBuf);

impl Drop for TempFile {
    fn drop(&mut self) {
        // Nothing to report to: a file left behind in the temp directory is harmless.
        let _ = std::fs::remove_file(&self.0);
    }
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Where file-mode copies go: the system temp directory, named after the process and file.
pub fn temp_prefix() -> String {
    format!("startrack-zstd-{}-", std::process::id())
}

/// Decompresses `path` (a `NAME.EXT.zstd` file) to a new temporary `NAME.EXT`.
fn decompress_to_temp(path: &Path) -> Result<TempFile, ReadError> {
    let len = std::fs::metadata(path)
        .map_err(|e| ReadError::io(path, e))?
        .len();
    let inner_name = path
        .file_stem()
        .map_or_else(|| "bag".into(), |s| s.to_string_lossy().into_owned());
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let temp = TempFile(std::env::temp_dir().join(format!("{}{n}-{inner_name}", temp_prefix())));
    let out = File::options()
        .write(true)
        .create_new(true)
        .open(&temp.0)
        .map_err(|e| ReadError::io(&temp.0, e))?;
    let src = BufReader::new(File::open(path).map_err(|e| ReadError::io(path, e))?);
    let mut out = BufWriter::new(out);
    decompress_bounded(src, &mut out, decompressed_limit(len))
        .map_err(|what| ReadError::malformed(path, "zstd stream", what))?;
    out.flush().map_err(|e| ReadError::io(&temp.0, e))?;
    Ok(temp)
}

/// Names the compressed file, not the temporary copy, in an error of the storage reader.
fn renamed(e: ReadError, path: &Path) -> ReadError {
    let path = path.to_path_buf();
    match e {
        ReadError::Io { source, .. } => ReadError::Io { path, source },
        ReadError::Malformed { at, what, .. } => ReadError::Malformed {
            path,
            at: format!("decompressed, {at}"),
            what,
        },
        ReadError::Unsupported { what, .. } => ReadError::Unsupported { path, what },
        ReadError::Input { what, .. } => ReadError::Input { path, what },
    }
}

/// Opens a storage file of a kind by path (the caller's `.mcap` / `.db3` readers).
pub type Opener = fn(&Path) -> Result<Box<dyn MessageStore>, ReadError>;

/// A file-mode storage file: topics listed at open, messages decompressed when first asked for.
pub struct FileCompressed {
    path: PathBuf,
    open_inner: Opener,
    topics: Vec<TopicInfo>,
    format: String,
    span_ns: Option<(u64, u64)>,
    /// The decompressed copy being read (dropped first: the store before its file).
    inner: Option<(Box<dyn MessageStore>, TempFile)>,
    finished: bool,
}

impl FileCompressed {
    /// Decompresses `path` once to list its topics, and removes the copy again.
    pub fn open(path: &Path, open_inner: Opener) -> Result<Self, ReadError> {
        let temp = decompress_to_temp(path)?;
        let store = open_inner(&temp.0).map_err(|e| renamed(e, path))?;
        Ok(Self {
            path: path.to_path_buf(),
            open_inner,
            topics: store.topics().to_vec(),
            format: store.format(),
            span_ns: store.time_span_ns(),
            inner: None,
            finished: false,
        })
    }
}

impl MessageStore for FileCompressed {
    fn path(&self) -> &Path {
        &self.path
    }
    fn format(&self) -> String {
        format!("{}, zstd per file", self.format)
    }
    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }
    fn time_span_ns(&self) -> Option<(u64, u64)> {
        self.span_ns
    }
    fn next_message(&mut self, wanted: &[bool], msg: &mut RawMessage) -> Result<bool, ReadError> {
        if self.finished {
            return Ok(false);
        }
        if self.inner.is_none() {
            let temp = decompress_to_temp(&self.path)?;
            let store = (self.open_inner)(&temp.0).map_err(|e| renamed(e, &self.path))?;
            if store.topics() != self.topics.as_slice() {
                return Err(ReadError::malformed(
                    &self.path,
                    "zstd stream",
                    "decompresses to different topics the second time (file changed while read)",
                ));
            }
            self.inner = Some((store, temp));
        }
        let Some((store, _)) = self.inner.as_mut() else {
            return Ok(false);
        };
        match store.next_message(wanted, msg) {
            Ok(true) => Ok(true),
            Ok(false) => {
                // Done with this file: remove its copy before the next file is decompressed.
                self.inner = None;
                self.finished = true;
                Ok(false)
            }
            Err(e) => Err(renamed(e, &self.path)),
        }
    }
}

/// Compresses `path` into `path.zstd` as rosbag2's file mode does, removing `path`; returns the new
/// file's path (for writers of test bags and users converting their own).
pub fn compress_file(path: &Path) -> std::io::Result<PathBuf> {
    let mut out_name = path.as_os_str().to_owned();
    out_name.push(".zstd");
    let out = PathBuf::from(out_name);
    let src = BufReader::new(File::open(path)?);
    let mut dst = BufWriter::new(File::create(&out)?);
    zstd::stream::copy_encode(src, &mut dst, 3)?;
    dst.flush()?;
    drop(dst);
    std::fs::remove_file(path)?;
    Ok(out)
}

/// One message's bytes compressed as rosbag2's message mode does (one zstd frame).
pub fn compress_message(data: &[u8]) -> std::io::Result<Vec<u8>> {
    zstd::bulk::compress(data, 3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_from_metadata() {
        let p = Path::new("metadata.yaml");
        let yaml = |m: &str, f: &str| {
            format!("  compression_format: {f}\n  compression_mode: {m}\n  relative_file_paths:\n")
        };
        assert_eq!(mode_of(p, &yaml("\"\"", "\"\"")).unwrap(), None);
        assert_eq!(mode_of(p, "").unwrap(), None);
        assert_eq!(mode_of(p, &yaml("FILE", "zstd")).unwrap(), Some(Mode::File));
        assert_eq!(
            mode_of(p, &yaml("message", "\"zstd\"")).unwrap(),
            Some(Mode::Message)
        );
        let e = mode_of(p, &yaml("FILE", "lz4")).unwrap_err().to_string();
        assert!(e.contains("compression format `lz4`"), "{e}");
        let e = mode_of(p, &yaml("CHUNK", "zstd")).unwrap_err().to_string();
        assert!(e.contains("compression mode `CHUNK`"), "{e}");
    }

    #[test]
    fn a_bomb_stops_at_the_limit_and_damage_is_an_error() {
        let zeros = vec![0u8; 8 << 20];
        let packed = compress_message(&zeros).unwrap();
        assert!(packed.len() < 4096);
        let mut out = Vec::new();
        let e = decompress_bounded(&packed[..], &mut out, 1 << 20).unwrap_err();
        assert!(e.contains("more than 1048576 bytes"), "{e}");
        assert!(out.len() <= (1 << 20) + 1);
        let mut out = Vec::new();
        assert_eq!(
            decompress_bounded(&packed[..], &mut out, 8 << 20).unwrap(),
            8 << 20
        );
        assert!(decompress_bounded(&packed[..packed.len() / 2], &mut Vec::new(), 8 << 20).is_err());
        assert!(decompress_bounded(&b"not zstd"[..], &mut Vec::new(), 100).is_err());
        // An empty file is no zstd stream either (a bag's storage file is never empty).
        assert!(decompress_bounded(&[][..], &mut Vec::new(), 100).is_err());
    }
}
