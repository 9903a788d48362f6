//! ROS 1 bags (format v2.0) as a [`MessageStore`].
//!
//! Takes a `.bag` file; gives its topics (connections merged by topic) with message counts from the
//! index section (connection and chunk info records at `index_pos`; a linear scan when the bag is
//! unindexed), and streams message data records chunk by chunk: one chunk (uncompressed, `lz4` in
//! the LZ4 frame format ROS's roslz4 writes, or `bz2`) is held in memory at a time. Follows the format
//! at wiki.ros.org/Bags/Format/2.0: records are `u32 header_len, header, u32 data_len, data`, header
//! fields `u32 len, name=value`. Every length is checked against the file size (and a chunk's
//! decompressed size against [`super::bag::decompressed_limit`]) before anything is allocated.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::bag::{MessageStore, RawMessage, TopicInfo, decompressed_limit};
use super::cdr::Encoding;
use crate::io::ReadError;

const MAGIC: &[u8] = b"#ROSBAG V2.0\n";

mod op {
    pub const MESSAGE_DATA: u8 = 0x02;
    pub const BAG_HEADER: u8 = 0x03;
    pub const INDEX_DATA: u8 = 0x04;
    pub const CHUNK: u8 = 0x05;
    pub const CHUNK_INFO: u8 = 0x06;
    pub const CONNECTION: u8 = 0x07;
}

/// The value of header field `name` in a record header, checking the header's structure.
fn field<'a>(header: &'a [u8], name: &[u8]) -> Result<Option<&'a [u8]>, String> {
    let mut rest = header;
    while !rest.is_empty() {
        let Some((len, tail)) = rest.split_first_chunk::<4>() else {
            return Err("header field length cut short".into());
        };
        let len = u32::from_le_bytes(*len) as usize;
        if len > tail.len() {
            return Err(format!(
                "header field of {len} bytes overruns the {}-byte header",
                header.len()
            ));
        }
        let (f, tail) = tail.split_at(len);
        let eq = f
            .iter()
            .position(|&b| b == b'=')
            .ok_or("header field without `=`")?;
        if &f[..eq] == name {
            return Ok(Some(&f[eq + 1..]));
        }
        rest = tail;
    }
    Ok(None)
}

fn required<'a>(header: &'a [u8], name: &str) -> Result<&'a [u8], String> {
    field(header, name.as_bytes())?.ok_or_else(|| format!("header field `{name}` missing"))
}

fn le_u32(v: &[u8], name: &str) -> Result<u32, String> {
    <[u8; 4]>::try_from(v)
        .map(u32::from_le_bytes)
        .map_err(|_| format!("header field `{name}` is {} bytes, expected 4", v.len()))
}

fn le_u64(v: &[u8], name: &str) -> Result<u64, String> {
    <[u8; 8]>::try_from(v)
        .map(u64::from_le_bytes)
        .map_err(|_| format!("header field `{name}` is {} bytes, expected 8", v.len()))
}

/// ROS time (sec u32, nsec u32) in ns.
fn time_ns(v: &[u8], name: &str) -> Result<u64, String> {
    let t = le_u64(v, name)?;
    Ok((t & 0xffff_ffff) * 1_000_000_000 + (t >> 32))
}

fn op_of(header: &[u8]) -> Result<u8, String> {
    match required(header, "op")? {
        [b] => Ok(*b),
        v => Err(format!(
            "header field `op` is {} bytes, expected 1",
            v.len()
        )),
    }
}

/// One record read from the file: its header and data (buffers reused).
#[derive(Default)]
struct Record {
    offset: u64,
    header: Vec<u8>,
    data: Vec<u8>,
}

/// Sequential reader of top-level records with bounds checks against the file size.
struct RecordReader {
    path: PathBuf,
    file: BufReader<File>,
    pos: u64,
    len: u64,
}

impl RecordReader {
    fn open(path: &Path) -> Result<Self, ReadError> {
        let file = File::open(path).map_err(|e| ReadError::io(path, e))?;
        let len = file.metadata().map_err(|e| ReadError::io(path, e))?.len();
        Ok(Self {
            path: path.to_path_buf(),
            file: BufReader::new(file),
            pos: 0,
            len,
        })
    }

    fn seek(&mut self, pos: u64) -> Result<(), ReadError> {
        self.file
            .seek(SeekFrom::Start(pos))
            .map_err(|e| ReadError::io(&self.path, e))?;
        self.pos = pos;
        Ok(())
    }

    fn bad(&self, at: u64, what: impl Into<String>) -> ReadError {
        ReadError::malformed(&self.path, format!("byte {at}"), what)
    }

    fn read_exact(&mut self, buf: &mut [u8]) -> Result<(), ReadError> {
        let at = self.pos;
        self.file.read_exact(buf).map_err(|e| {
            if e.kind() == std::io::ErrorKind::UnexpectedEof {
                self.bad(at, "file ends inside a record")
            } else {
                ReadError::io(&self.path, e)
            }
        })?;
        self.pos += buf.len() as u64;
        Ok(())
    }

    fn read_len(&mut self, what: &str) -> Result<usize, ReadError> {
        let at = self.pos;
        let mut b = [0u8; 4];
        self.read_exact(&mut b)?;
        let n = u64::from(u32::from_le_bytes(b));
        let left = self.len - self.pos;
        if n > left {
            return Err(self.bad(
                at,
                format!("{what} length {n} exceeds the {left} bytes left in the file"),
            ));
        }
        Ok(n as usize)
    }

    fn read_sized(&mut self, buf: &mut Vec<u8>, what: &str) -> Result<(), ReadError> {
        let n = self.read_len(what)?;
        buf.clear();
        buf.resize(n, 0);
        self.read_exact(buf)
    }

    /// The next record, `false` at the end of the file.
    fn next(&mut self, rec: &mut Record) -> Result<bool, ReadError> {
        if self.pos >= self.len {
            return Ok(false);
        }
        rec.offset = self.pos;
        self.read_sized(&mut rec.header, "record header")?;
        self.read_sized(&mut rec.data, "record data")?;
        Ok(true)
    }
}

struct Connection {
    topic: usize,
}

/// Reads the records of one decompressed chunk in order.
struct ChunkCursor {
    data: Vec<u8>,
    pos: usize,
    record: u64,
    /// File offset of the chunk record, for errors.
    offset: u64,
}

/// A ROS 1 bag v2.0.
pub struct Ros1Store {
    reader: RecordReader,
    topics: Vec<TopicInfo>,
    connections: HashMap<u32, Connection>,
    span_ns: Option<(u64, u64)>,
    compression: Vec<String>,
    chunk_count: u64,
    index_note: String,
    /// Where the data section ends (the index starts), 0 if unknown.
    index_pos: u64,
    data_start: u64,
    rec: Record,
    chunk: Option<ChunkCursor>,
    compressed: Vec<u8>,
    chunks_read: u64,
}

impl Ros1Store {
    /// Opens a bag: its header and index (or a scan of its chunks when unindexed).
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let mut reader = RecordReader::open(path)?;
        let mut magic = [0u8; 13];
        reader
            .read_exact(&mut magic)
            .map_err(|_| ReadError::malformed(path, "byte 0", "too short for a ROS bag"))?;
        if magic != MAGIC {
            return Err(if magic.starts_with(b"#ROSBAG V") {
                ReadError::Unsupported {
                    path: path.to_path_buf(),
                    what: format!(
                        "ROS bag version {} (only 2.0 is read)",
                        String::from_utf8_lossy(&magic[9..12])
                    ),
                }
            } else {
                ReadError::malformed(path, "byte 0", "not a ROS bag (no #ROSBAG V2.0 line)")
            });
        }
        let mut rec = Record::default();
        if !reader.next(&mut rec)? {
            return Err(ReadError::malformed(
                path,
                "byte 13",
                "no bag header record",
            ));
        }
        let bad = |at: u64, what: String| ReadError::malformed(path, format!("byte {at}"), what);
        let header_op = op_of(&rec.header).map_err(|w| bad(13, w))?;
        if header_op != op::BAG_HEADER {
            return Err(bad(
                13,
                format!("first record has op {header_op:#04x}, expected the bag header 0x03"),
            ));
        }
        let index_pos = required(&rec.header, "index_pos")
            .and_then(|v| le_u64(v, "index_pos"))
            .map_err(|w| bad(13, w))?;
        let data_start = reader.pos;
        let mut store = Self {
            reader,
            topics: Vec::new(),
            connections: HashMap::new(),
            span_ns: None,
            compression: Vec::new(),
            chunk_count: 0,
            index_note: String::new(),
            index_pos: 0,
            data_start,
            rec,
            chunk: None,
            compressed: Vec::new(),
            chunks_read: 0,
        };
        let indexed = index_pos >= data_start && index_pos < store.reader.len;
        let index_read = if indexed {
            store.read_index(index_pos)
        } else {
            Err(bad(13, "bag is not indexed (index_pos 0)".into()))
        };
        match index_read {
            Ok(()) => {
                store.index_pos = index_pos;
                store.index_note = "index records (connections, chunk info)".into();
            }
            Err(e) => {
                store.topics.clear();
                store.connections.clear();
                store.span_ns = None;
                store.chunk_count = 0;
                let ended = store.scan().err();
                store.index_note = format!(
                    "no usable index ({e}): counted by reading the chunks{}",
                    ended.map_or_else(String::new, |e| format!(
                        "; the file ends early or is damaged: {e}"
                    ))
                );
            }
        }
        store.reader.seek(data_start)?;
        Ok(store)
    }

    fn add_connection(&mut self, header: &[u8], data: &[u8]) -> Result<u32, String> {
        let id = le_u32(required(header, "conn")?, "conn")?;
        let topic = String::from_utf8_lossy(required(header, "topic")?).into_owned();
        if self.connections.contains_key(&id) {
            return Ok(id);
        }
        let type_name = String::from_utf8_lossy(required(data, "type")?).into_owned();
        let i = match self.topics.iter().position(|t| t.name == topic) {
            Some(i) => i,
            None => {
                self.topics.push(TopicInfo {
                    name: topic,
                    type_name,
                    encoding: Some(Encoding::Ros1),
                    message_count: Some(0),
                });
                self.topics.len() - 1
            }
        };
        self.connections.insert(id, Connection { topic: i });
        Ok(id)
    }

    fn count(&mut self, conn: u32, n: u64, at: u64) -> Result<(), ReadError> {
        let c = self.connections.get(&conn).ok_or_else(|| {
            self.reader
                .bad(at, format!("connection {conn} is not defined"))
        })?;
        let t = &mut self.topics[c.topic];
        t.message_count = Some(t.message_count.unwrap_or(0).saturating_add(n));
        Ok(())
    }

    fn widen_span(&mut self, a: u64, b: u64) {
        self.span_ns = Some(self.span_ns.map_or((a, b), |(x, y)| (x.min(a), y.max(b))));
    }

    /// Reads the connection and chunk info records from `index_pos` to the end.
    fn read_index(&mut self, index_pos: u64) -> Result<(), ReadError> {
        self.reader.seek(index_pos)?;
        let mut rec = std::mem::take(&mut self.rec);
        let mut infos: Vec<(u64, Vec<u8>)> = Vec::new();
        while self.reader.next(&mut rec)? {
            let at = rec.offset;
            let bad = |w: String| ReadError::malformed(&self.reader.path, format!("byte {at}"), w);
            match op_of(&rec.header).map_err(bad)? {
                op::CONNECTION => {
                    if let Err(w) = self.add_connection(&rec.header, &rec.data) {
                        return Err(self.reader.bad(at, w));
                    }
                }
                op::CHUNK_INFO => {
                    let start =
                        required(&rec.header, "start_time").and_then(|v| time_ns(v, "start_time"));
                    let end =
                        required(&rec.header, "end_time").and_then(|v| time_ns(v, "end_time"));
                    let (start, end) = (start.map_err(bad)?, end.map_err(bad)?);
                    self.widen_span(start, end);
                    self.chunk_count += 1;
                    infos.push((at, rec.data.clone()));
                }
                _ => {}
            }
        }
        for (at, data) in infos {
            if data.len() % 8 != 0 {
                return Err(self
                    .reader
                    .bad(at, "chunk info data is not (conn, count) pairs"));
            }
            for pair in data.chunks_exact(8) {
                let conn = u32::from_le_bytes([pair[0], pair[1], pair[2], pair[3]]);
                let n = u32::from_le_bytes([pair[4], pair[5], pair[6], pair[7]]);
                self.count(conn, u64::from(n), at)?;
            }
        }
        self.rec = rec;
        Ok(())
    }

    /// Counts messages by reading every chunk (for unindexed bags).
    fn scan(&mut self) -> Result<(), ReadError> {
        self.reader.seek(self.data_start)?;
        let all = vec![true; 0];
        let mut msg = RawMessage::default();
        self.index_pos = 0;
        loop {
            match self.next_record(&all, &mut msg, true)? {
                Some((conn, t)) => {
                    let at = self.reader.pos;
                    self.count(conn, 1, at)?;
                    self.widen_span(t, t);
                }
                None => return Ok(()),
            }
        }
    }

    fn decompress_chunk(&mut self) -> Result<ChunkCursor, ReadError> {
        let at = self.rec.offset;
        let bad =
            |w: String| ReadError::malformed(&self.reader.path, format!("chunk at byte {at}"), w);
        let compression =
            String::from_utf8_lossy(required(&self.rec.header, "compression").map_err(bad)?)
                .into_owned();
        let size = u64::from(
            required(&self.rec.header, "size")
                .and_then(|v| le_u32(v, "size"))
                .map_err(bad)?,
        );
        if !self.compression.contains(&compression) {
            self.compression.push(compression.clone());
        }
        let limit = decompressed_limit(self.reader.len);
        if size > limit {
            return Err(bad(format!(
                "chunk size {size} exceeds the limit {limit} for this file"
            )));
        }
        let mut out = Vec::new();
        match compression.as_str() {
            "none" => {
                if size != self.rec.data.len() as u64 {
                    return Err(bad(format!(
                        "uncompressed chunk of size {size} holds {} bytes",
                        self.rec.data.len()
                    )));
                }
                std::mem::swap(&mut out, &mut self.rec.data);
            }
            "bz2" | "lz4" => {
                std::mem::swap(&mut self.compressed, &mut self.rec.data);
                let src = &self.compressed[..];
                let result = if compression == "bz2" {
                    bzip2::read::BzDecoder::new(src)
                        .take(size + 1)
                        .read_to_end(&mut out)
                } else {
                    lz4_flex::frame::FrameDecoder::new(src)
                        .take(size + 1)
                        .read_to_end(&mut out)
                };
                result.map_err(|e| bad(format!("{compression} data does not decompress: {e}")))?;
                if out.len() as u64 != size {
                    return Err(bad(format!(
                        "{compression} chunk decompresses to {} bytes, its header says {size}",
                        out.len()
                    )));
                }
            }
            other => {
                return Err(ReadError::Unsupported {
                    path: self.reader.path.clone(),
                    what: format!("chunk compression `{other}` at byte {at}"),
                });
            }
        }
        Ok(ChunkCursor {
            data: out,
            pos: 0,
            record: 0,
            offset: at,
        })
    }

    /// The next message data record (its connection and time), copying its data into `msg` when its
    /// topic is wanted (all topics when `scan`). `None` at the end of the data section.
    fn next_record(
        &mut self,
        wanted: &[bool],
        msg: &mut RawMessage,
        scan: bool,
    ) -> Result<Option<(u32, u64)>, ReadError> {
        loop {
            if self.chunk.is_some() {
                if let Some(found) = self.next_chunk_record(wanted, msg, scan)? {
                    return Ok(Some(found));
                }
            } else if !self.next_top_level_record(scan)? {
                return Ok(None);
            }
        }
    }

    /// Reads the current chunk's next record, dropping the chunk when it has none left: registers a
    /// connection, or gives a message data record's connection and time when `scan` or its topic is
    /// wanted.
    fn next_chunk_record(
        &mut self,
        wanted: &[bool],
        msg: &mut RawMessage,
        scan: bool,
    ) -> Result<Option<(u32, u64)>, ReadError> {
        let Some(c) = self.chunk.as_mut() else {
            return Ok(None);
        };
        if c.pos >= c.data.len() {
            self.chunk = None;
            return Ok(None);
        }
        let (offset, record) = (c.offset, c.record);
        let bad = |w: String| {
            ReadError::malformed(
                &self.reader.path,
                format!("chunk at byte {offset}, record {record}"),
                w,
            )
        };
        let (header, data, next) = split_record(&c.data, c.pos).map_err(bad)?;
        c.pos = next;
        c.record += 1;
        match op_of(header).map_err(bad)? {
            op::CONNECTION => {
                // Copied: add_connection borrows the store, which owns the chunk.
                let (h, d) = (header.to_vec(), data.to_vec());
                if (scan || self.index_pos == 0)
                    && let Err(w) = self.add_connection(&h, &d)
                {
                    return Err(ReadError::malformed(
                        &self.reader.path,
                        format!("chunk at byte {offset}, record {record}"),
                        w,
                    ));
                }
            }
            op::MESSAGE_DATA => {
                let conn = required(header, "conn")
                    .and_then(|v| le_u32(v, "conn"))
                    .map_err(bad)?;
                let t = required(header, "time")
                    .and_then(|v| time_ns(v, "time"))
                    .map_err(bad)?;
                if scan {
                    return Ok(Some((conn, t)));
                }
                let topic = self
                    .connections
                    .get(&conn)
                    .ok_or_else(|| bad(format!("message of undefined connection {conn}")))?
                    .topic;
                if wanted.get(topic).copied().unwrap_or(false) {
                    msg.topic = topic;
                    msg.log_time_ns = t;
                    msg.at = format!("chunk at byte {offset}, record {record}");
                    msg.data.clear();
                    msg.data.extend_from_slice(data);
                    return Ok(Some((conn, t)));
                }
            }
            _ => {}
        }
        Ok(None)
    }

    /// Reads the next record of the data section and acts on it: a chunk (or a lone message) becomes
    /// the current chunk, a connection is registered when the index did not give them; false at the
    /// end of the data section.
    fn next_top_level_record(&mut self, scan: bool) -> Result<bool, ReadError> {
        if self.index_pos > 0 && self.reader.pos >= self.index_pos {
            return Ok(false);
        }
        let mut rec = std::mem::take(&mut self.rec);
        let more = self.reader.next(&mut rec);
        self.rec = rec;
        if !more? {
            return Ok(false);
        }
        let at = self.rec.offset;
        let header_op = op_of(&self.rec.header)
            .map_err(|w| ReadError::malformed(&self.reader.path, format!("byte {at}"), w))?;
        match header_op {
            op::CHUNK => {
                self.chunk = Some(self.decompress_chunk()?);
                self.chunks_read += 1;
            }
            op::CONNECTION if scan || self.index_pos == 0 => {
                let (h, d) = (self.rec.header.clone(), self.rec.data.clone());
                self.add_connection(&h, &d).map_err(|w| {
                    ReadError::malformed(&self.reader.path, format!("byte {at}"), w)
                })?;
            }
            op::INDEX_DATA | op::CHUNK_INFO | op::CONNECTION | op::BAG_HEADER => {}
            // A message outside a chunk (not written by rosbag, tolerated).
            op::MESSAGE_DATA => self.chunk = Some(self.lone_message_chunk(at)),
            other => {
                return Err(ReadError::malformed(
                    &self.reader.path,
                    format!("byte {at}"),
                    format!("unknown record op {other:#04x}"),
                ));
            }
        }
        Ok(true)
    }

    /// A one-record chunk holding the current top-level record (a message data record at `at`), so
    /// that it is read like the messages in chunks.
    fn lone_message_chunk(&self, at: u64) -> ChunkCursor {
        let mut c = ChunkCursor {
            data: Vec::new(),
            pos: 0,
            record: 0,
            offset: at,
        };
        let h = &self.rec.header;
        c.data.extend_from_slice(&(h.len() as u32).to_le_bytes());
        c.data.extend_from_slice(h);
        c.data
            .extend_from_slice(&(self.rec.data.len() as u32).to_le_bytes());
        c.data.extend_from_slice(&self.rec.data);
        c
    }
}

/// A record inside a chunk at `pos`: (header, data, position after it).
fn split_record(buf: &[u8], pos: usize) -> Result<(&[u8], &[u8], usize), String> {
    let take = |p: usize| -> Result<(&[u8], usize), String> {
        let len = buf
            .get(p..p + 4)
            .ok_or("chunk ends inside a record length")?;
        let n = u32::from_le_bytes([len[0], len[1], len[2], len[3]]) as usize;
        let body = buf.get(p + 4..p + 4 + n).ok_or_else(|| {
            format!(
                "record length {n} overruns the chunk ({} bytes left)",
                buf.len().saturating_sub(p + 4)
            )
        })?;
        Ok((body, p + 4 + n))
    };
    let (header, p) = take(pos)?;
    let (data, p) = take(p)?;
    Ok((header, data, p))
}

impl MessageStore for Ros1Store {
    fn path(&self) -> &Path {
        &self.reader.path
    }

    fn format(&self) -> String {
        "ROS 1 bag v2.0".into()
    }

    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    fn time_span_ns(&self) -> Option<(u64, u64)> {
        self.span_ns
    }

    fn details(&self) -> Vec<(String, String)> {
        vec![
            ("index".into(), self.index_note.clone()),
            ("chunks".into(), self.chunk_count.to_string()),
        ]
    }

    fn next_message(&mut self, wanted: &[bool], msg: &mut RawMessage) -> Result<bool, ReadError> {
        Ok(self.next_record(wanted, msg, false)?.is_some())
    }
}

/// Message counts by topic from a full scan of the chunks, ignoring the index (for tests and
/// `--verify`-style checks): `(topic, type, count)` sorted by topic.
pub fn count_by_scan(path: &Path) -> Result<Vec<(String, String, u64)>, ReadError> {
    let mut store = Ros1Store::open(path)?;
    store
        .topics
        .iter_mut()
        .for_each(|t| t.message_count = Some(0));
    store.reader.seek(store.data_start)?;
    store.chunk = None;
    let all = vec![true; store.topics.len()];
    let mut msg = RawMessage::default();
    while let Some((conn, _)) = store.next_record(&all, &mut msg, false)? {
        let at = store.reader.pos;
        store.count(conn, 1, at)?;
    }
    let mut out: Vec<(String, String, u64)> = store
        .topics
        .iter()
        .map(|t| {
            (
                t.name.clone(),
                t.type_name.clone(),
                t.message_count.unwrap_or(0),
            )
        })
        .collect();
    out.sort();
    Ok(out)
}
