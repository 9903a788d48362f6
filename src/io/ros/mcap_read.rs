//! MCAP files (rosbag2's default storage since ROS 2 Iron) as a [`MessageStore`].
//!
//! Takes an `.mcap` file; gives its topics (from the summary section, or from a first streaming pass
//! when the file has no summary) and streams its messages in file order, one chunk in memory at a
//! time: memory scales with the largest chunk, not the file. Chunks compressed with zstd or lz4 are
//! read. Records are parsed by [`super::mcap_records`], which checks every length in the file
//! against the bytes left in its record or file before allocating, and bounds each chunk's
//! decompressed size by [`super::bag::decompressed_limit`] of its compressed size.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::bag::{MessageStore, RawMessage, TopicInfo};
use super::cdr::Encoding;
use super::mcap_records::{
    self, MAGIC, RECORD_PREFIX, Record, RecordError, RecordReader, Statistics,
};
use crate::io::ReadError;

/// A channel as startrack needs it: its topic, encoding and schema (type) name.
#[derive(Debug, Clone)]
struct Channel {
    id: u16,
    topic: String,
    message_encoding: String,
    type_name: String,
}

/// Schemas and channels seen so far (in the summary, or in the stream before their messages).
#[derive(Default)]
struct Definitions {
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, Channel>,
}

impl Definitions {
    /// Adds a Schema or Channel record; a channel must name a schema defined before it (or 0).
    fn add(&mut self, record: &Record) -> Result<Option<u16>, String> {
        match *record {
            Record::Schema { id, name } => {
                self.schemas.entry(id).or_insert_with(|| name.to_string());
                Ok(None)
            }
            Record::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
            } => {
                let type_name = match schema_id {
                    0 => String::new(),
                    s => self.schemas.get(&s).cloned().ok_or_else(|| {
                        format!(
                            "Channel record: channel {id} names schema {s}, which no Schema \
                             record before it defines"
                        )
                    })?,
                };
                let new = !self.channels.contains_key(&id);
                self.channels.entry(id).or_insert_with(|| Channel {
                    id,
                    topic: topic.to_string(),
                    message_encoding: message_encoding.to_string(),
                    type_name,
                });
                Ok(new.then_some(id))
            }
            _ => Ok(None),
        }
    }
}

fn encoding_of(message_encoding: &str) -> Option<Encoding> {
    match message_encoding {
        "cdr" => Some(Encoding::Cdr),
        "ros1" => Some(Encoding::Ros1),
        _ => None,
    }
}

fn record_error(path: &Path, e: RecordError) -> ReadError {
    match e {
        RecordError::Io { at, source } if source.kind() == std::io::ErrorKind::UnexpectedEof => {
            ReadError::malformed(
                path,
                format!("byte {at}"),
                "the file ends inside this record",
            )
        }
        RecordError::Io { source, .. } => ReadError::io(path, source),
        RecordError::Malformed { at, what } => {
            ReadError::malformed(path, format!("byte {at}"), what)
        }
    }
}

/// A field error in the record at file offset `record_at`: names the field's own offset.
fn field_error(path: &Path, record_at: u64, e: mcap_records::FieldError) -> ReadError {
    let field = record_at + RECORD_PREFIX + e.at as u64;
    ReadError::malformed(
        path,
        format!("byte {field} (record at byte {record_at})"),
        e.what,
    )
}

/// The summary section, when the file ends with a footer that points to one.
struct Summary {
    channels: Vec<Channel>,
    stats: Option<Statistics>,
}

/// Reads the footer and the summary section it points to. `Ok(None)` when the file does not end
/// with the magic (cut short: its messages are still read) or has no summary; a summary that is
/// there but damaged is an error.
fn read_summary(path: &Path, file_len: u64) -> Result<Option<Summary>, ReadError> {
    let footer_len = RECORD_PREFIX + 20;
    let min_len = 2 * MAGIC.len() as u64 + footer_len;
    if file_len < min_len {
        return Ok(None);
    }
    let mut file = File::open(path).map_err(|e| ReadError::io(path, e))?;
    let footer_at = file_len - MAGIC.len() as u64 - footer_len;
    let mut tail = [0u8; 37];
    file.seek(SeekFrom::Start(footer_at))
        .and_then(|_| file.read_exact(&mut tail))
        .map_err(|e| ReadError::io(path, e))?;
    if &tail[29..] != MAGIC {
        return Ok(None);
    }
    let at = |pos: u64| format!("byte {pos}");
    let bad = |pos: u64, what: String| ReadError::malformed(path, at(pos), what);
    let (summary_start, summary_offset_start) = match mcap_records::split_record(&tail[..29], 0) {
        Ok(Some((0x02, body))) => match mcap_records::parse(0x02, body) {
            Ok(Record::Footer {
                summary_start,
                summary_offset_start,
            }) => (summary_start, summary_offset_start),
            Ok(_) => unreachable!("opcode 0x02 parses as a footer"),
            Err(e) => return Err(field_error(path, footer_at, e)),
        },
        Ok(_) => {
            return Err(bad(
                footer_at,
                format!(
                    "expected the Footer record (opcode 0x02, length 20) before the closing magic, \
                     found opcode {:#04x}",
                    tail[0]
                ),
            ));
        }
        Err(e) => return Err(bad(footer_at, e)),
    };
    if summary_start == 0 {
        return Ok(None);
    }
    // The summary offset section (SummaryOffset records) is read and validated with the rest.
    let end = footer_at;
    let offsets_inside =
        summary_offset_start == 0 || (summary_start..=footer_at).contains(&summary_offset_start);
    if summary_start < MAGIC.len() as u64 || summary_start > end || !offsets_inside {
        return Err(bad(
            footer_at,
            format!(
                "Footer record: summary section at {summary_start} (offsets at \
                 {summary_offset_start}) is not within the file's records (bytes {}..{footer_at})",
                MAGIC.len()
            ),
        ));
    }
    file.seek(SeekFrom::Start(summary_start))
        .map_err(|e| ReadError::io(path, e))?;
    let mut records = RecordReader::new(BufReader::new(file), summary_start, end);
    let mut defs = Definitions::default();
    let mut order = Vec::new();
    let mut stats = None;
    loop {
        let (op, pos, body) = match records.next_record() {
            Ok(Some(r)) => (r.op, r.at, r.body),
            Ok(None) => break,
            Err(e) => return Err(record_error(path, e)),
        };
        let record = mcap_records::parse(op, body).map_err(|e| field_error(path, pos, e))?;
        match record {
            Record::Statistics(s) => stats = Some(s),
            Record::Message { .. } | Record::Chunk(_) | Record::DataEnd | Record::Footer { .. } => {
                return Err(bad(
                    pos,
                    format!(
                        "a {} record in the summary section (expected schemas, channels, \
                         statistics and indexes)",
                        mcap_records::record_name(op)
                    ),
                ));
            }
            other => order.extend(defs.add(&other).map_err(|e| bad(pos, e))?),
        }
    }
    let channels = order
        .into_iter()
        .filter_map(|id| defs.channels.remove(&id))
        .collect();
    Ok(Some(Summary { channels, stats }))
}

/// The data section read record by record, chunks decompressed one at a time.
struct Stream {
    path: PathBuf,
    records: RecordReader<BufReader<File>>,
    defs: Definitions,
    /// The current chunk's decompressed records, the next record's offset in them, and the file
    /// offset of the chunk.
    chunk: Vec<u8>,
    chunk_pos: usize,
    chunk_at: u64,
    ended: bool,
}

/// What [`Stream::next`] found.
enum Event {
    /// A channel seen for the first time (its id).
    Channel(u16),
    /// A message: channel, log time; its data was copied into the caller's buffer.
    Message(u16, u64),
}

impl Stream {
    fn open(path: &Path, file_len: u64) -> Result<Self, ReadError> {
        let mut file = BufReader::new(File::open(path).map_err(|e| ReadError::io(path, e))?);
        let mut magic = [0u8; 8];
        file.read_exact(&mut magic)
            .ok()
            .filter(|_| &magic == MAGIC)
            .ok_or_else(|| {
                ReadError::malformed(path, "byte 0", "not an MCAP file (no MCAP magic)")
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            records: RecordReader::new(file, MAGIC.len() as u64, file_len),
            defs: Definitions::default(),
            chunk: Vec::new(),
            chunk_pos: 0,
            chunk_at: 0,
            ended: false,
        })
    }

    fn bad(&self, at: String, what: String) -> ReadError {
        ReadError::malformed(&self.path, at, what)
    }

    /// The next channel or message, `None` after the Footer record. A message's data is copied
    /// into `data`.
    fn next(&mut self, data: &mut Vec<u8>) -> Result<Option<Event>, ReadError> {
        loop {
            if self.ended {
                return Ok(None);
            }
            if self.chunk_pos < self.chunk.len() {
                let pos = self.chunk_pos;
                let at = || {
                    format!(
                        "chunk at byte {}, byte {pos} of its {} decompressed bytes",
                        self.chunk_at,
                        self.chunk.len()
                    )
                };
                let (op, body) = mcap_records::split_record(&self.chunk, pos)
                    .map_err(|e| self.bad(at(), e))?
                    .expect("bytes are left in the chunk");
                self.chunk_pos = pos + RECORD_PREFIX as usize + body.len();
                let record = mcap_records::parse(op, body).map_err(|e| {
                    let field = pos + RECORD_PREFIX as usize + e.at;
                    self.bad(
                        format!(
                            "chunk at byte {}, byte {field} of its decompressed records \
                             (record at {pos})",
                            self.chunk_at
                        ),
                        e.what,
                    )
                })?;
                match record {
                    Record::Schema { .. } | Record::Channel { .. } | Record::Message { .. } => {}
                    _ => {
                        return Err(self.bad(
                            at(),
                            format!(
                                "a {} record inside a chunk (expected Schema, Channel or Message)",
                                mcap_records::record_name(op)
                            ),
                        ));
                    }
                }
                if let Some(event) = Self::event(&mut self.defs, &record, data)
                    .map_err(|e| ReadError::malformed(&self.path, at(), e))?
                {
                    return Ok(Some(event));
                }
                continue;
            }
            let (op, pos, body) = match self.records.next_record() {
                Ok(Some(r)) => (r.op, r.at, r.body),
                Ok(None) => {
                    self.ended = true;
                    return Err(self.bad(
                        format!("byte {}", self.records.end),
                        "the file ends without a Footer record (cut short?)".into(),
                    ));
                }
                Err(e) => {
                    self.ended = true;
                    return Err(record_error(&self.path, e));
                }
            };
            let at = format!("byte {pos}");
            let record =
                mcap_records::parse(op, body).map_err(|e| field_error(&self.path, pos, e))?;
            match record {
                Record::Chunk(chunk) => {
                    mcap_records::decompress(&chunk, &mut self.chunk)
                        .map_err(|e| ReadError::malformed(&self.path, at, e))?;
                    self.chunk_pos = 0;
                    self.chunk_at = pos;
                }
                // The summary after DataEnd is read too, so that a file cut there is an error.
                Record::Footer { .. } => {
                    self.ended = true;
                    return Ok(None);
                }
                other => {
                    if let Some(event) = Self::event(&mut self.defs, &other, data)
                        .map_err(|e| ReadError::malformed(&self.path, at, e))?
                    {
                        return Ok(Some(event));
                    }
                }
            }
        }
    }

    fn event(
        defs: &mut Definitions,
        record: &Record,
        data: &mut Vec<u8>,
    ) -> Result<Option<Event>, String> {
        if let Record::Message {
            channel_id,
            log_time,
            data: bytes,
        } = *record
        {
            if !defs.channels.contains_key(&channel_id) {
                return Err(format!(
                    "Message record: channel {channel_id} is not defined by a Channel record \
                     before it"
                ));
            }
            data.clear();
            data.extend_from_slice(bytes);
            return Ok(Some(Event::Message(channel_id, log_time)));
        }
        Ok(defs.add(record)?.map(Event::Channel))
    }
}

/// Topics by name from channels (several channels may share a topic).
#[derive(Default)]
struct TopicTable {
    topics: Vec<TopicInfo>,
    channel_topic: HashMap<u16, usize>,
}

impl TopicTable {
    fn add_channel(&mut self, channel: &Channel, count: Option<u64>) {
        if self.channel_topic.contains_key(&channel.id) {
            return;
        }
        let i = match self.topics.iter().position(|t| t.name == channel.topic) {
            Some(i) => {
                let t = &mut self.topics[i];
                t.message_count = match (t.message_count, count) {
                    (Some(a), Some(b)) => Some(a + b),
                    _ => None,
                };
                i
            }
            None => {
                self.topics.push(TopicInfo {
                    name: channel.topic.clone(),
                    type_name: channel.type_name.clone(),
                    encoding: encoding_of(&channel.message_encoding),
                    message_count: count,
                });
                self.topics.len() - 1
            }
        };
        self.channel_topic.insert(channel.id, i);
    }
}

/// What a streaming pass over the messages found.
struct CountPass {
    /// Channels in the order they first appeared.
    channels: Vec<Channel>,
    counts: HashMap<u16, u64>,
    span_ns: Option<(u64, u64)>,
    /// Empty, or why the pass stopped early.
    ended: String,
}

fn count_pass(path: &Path, file_len: u64) -> Result<CountPass, ReadError> {
    let mut stream = Stream::open(path, file_len)?;
    let mut pass = CountPass {
        channels: Vec::new(),
        counts: HashMap::new(),
        span_ns: None,
        ended: String::new(),
    };
    let mut data = Vec::new();
    loop {
        match stream.next(&mut data) {
            Ok(None) => break,
            Ok(Some(Event::Channel(id))) => pass.channels.push(stream.defs.channels[&id].clone()),
            Ok(Some(Event::Message(channel, t))) => {
                *pass.counts.entry(channel).or_default() += 1;
                pass.span_ns = Some(pass.span_ns.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            }
            Err(e) => {
                pass.ended = format!("; the file ends early or is damaged: {e}");
                break;
            }
        }
    }
    Ok(pass)
}

/// An MCAP file read in file order.
pub struct McapStore {
    path: PathBuf,
    topics: Vec<TopicInfo>,
    /// Channel id → topic index.
    channel_topic: HashMap<u16, usize>,
    span_ns: Option<(u64, u64)>,
    index_note: String,
    stream: Stream,
    messages_read: u64,
}

impl McapStore {
    /// Opens an MCAP file: its summary, or a first pass over its messages when it has none.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let file_len = std::fs::metadata(path)
            .map_err(|e| ReadError::io(path, e))?
            .len();
        let stream = Stream::open(path, file_len)?;
        let mut table = TopicTable::default();
        let mut span_ns = None;
        let index_note;
        match read_summary(path, file_len)? {
            Some(summary) if !summary.channels.is_empty() => match &summary.stats {
                Some(s) => {
                    let counts: HashMap<u16, u64> =
                        s.channel_message_counts.iter().copied().collect();
                    for c in &summary.channels {
                        table.add_channel(c, Some(counts.get(&c.id).copied().unwrap_or(0)));
                    }
                    if s.message_count > 0 {
                        span_ns = Some((s.message_start_time, s.message_end_time));
                    }
                    index_note = "summary section".to_string();
                }
                None => {
                    let pass = count_pass(path, file_len)?;
                    for c in &summary.channels {
                        table.add_channel(c, Some(pass.counts.get(&c.id).copied().unwrap_or(0)));
                    }
                    span_ns = pass.span_ns;
                    index_note = format!(
                        "summary section without statistics: counted by reading the messages{}",
                        pass.ended
                    );
                }
            },
            other => {
                // No usable summary: one streaming pass for channels, counts and times.
                let why = match other {
                    Some(_) => "a summary without channels",
                    None => "no summary",
                };
                let pass = count_pass(path, file_len)?;
                for c in &pass.channels {
                    table.add_channel(c, pass.counts.get(&c.id).copied());
                }
                span_ns = pass.span_ns;
                index_note = format!("{why}: counted by reading the messages{}", pass.ended);
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            topics: table.topics,
            channel_topic: table.channel_topic,
            span_ns,
            index_note,
            stream,
            messages_read: 0,
        })
    }
}

impl MessageStore for McapStore {
    fn path(&self) -> &Path {
        &self.path
    }

    fn format(&self) -> String {
        "rosbag2 MCAP".into()
    }

    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    fn time_span_ns(&self) -> Option<(u64, u64)> {
        self.span_ns
    }

    fn details(&self) -> Vec<(String, String)> {
        vec![("index".into(), self.index_note.clone())]
    }

    fn next_message(&mut self, wanted: &[bool], msg: &mut RawMessage) -> Result<bool, ReadError> {
        loop {
            let (channel, log_time) = match self.stream.next(&mut msg.data)? {
                None => return Ok(false),
                Some(Event::Channel(_)) => continue,
                Some(Event::Message(c, t)) => (c, t),
            };
            self.messages_read += 1;
            let Some(&topic) = self.channel_topic.get(&channel) else {
                return Err(ReadError::malformed(
                    &self.path,
                    format!("message {}", self.messages_read),
                    format!("channel {channel} is not in the file's summary"),
                ));
            };
            if !wanted.get(topic).copied().unwrap_or(false) {
                continue;
            }
            msg.topic = topic;
            msg.log_time_ns = log_time;
            msg.at = format!("message {} (log time {log_time} ns)", self.messages_read);
            return Ok(true);
        }
    }
}
