//! MCAP files (rosbag2's default storage since ROS 2 Iron) as a [`MessageStore`].
//!
//! Takes an `.mcap` file; gives its topics (from the summary section, or from a first streaming pass
//! when the file has no summary or ends early) and streams its messages in file order with the `mcap`
//! crate's blocking [`mcap::io::MessageReader`]: memory scales with the largest chunk, not the file.
//! Chunks compressed with zstd or lz4 are read. Every record length is bounded by
//! the file size (or the largest chunk's decompressed size from the summary, itself at most
//! [`super::bag::decompressed_limit`]), so a hostile length cannot allocate more.

use std::cell::Cell;
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use mcap::sans_io::{LinearReaderOptions, SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use super::bag::{MessageStore, RawMessage, TopicInfo, decompressed_limit};
use super::cdr::Encoding;
use crate::io::ReadError;

/// A reader that counts the bytes it has passed on, for error positions.
struct Counting<R> {
    inner: R,
    pos: Rc<Cell<u64>>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.pos.set(self.pos.get() + n as u64);
        Ok(n)
    }
}

type Reader = mcap::io::MessageReader<Counting<BufReader<File>>>;

/// An MCAP file read in file order.
pub struct McapStore {
    path: PathBuf,
    topics: Vec<TopicInfo>,
    /// Channel id → topic index.
    channel_topic: HashMap<u16, usize>,
    span_ns: Option<(u64, u64)>,
    index_note: String,
    reader: Reader,
    pos: Rc<Cell<u64>>,
    messages_read: u64,
}

fn encoding_of(message_encoding: &str) -> Option<Encoding> {
    match message_encoding {
        "cdr" => Some(Encoding::Cdr),
        "ros1" => Some(Encoding::Ros1),
        _ => None,
    }
}

fn reader_options(record_limit: u64) -> LinearReaderOptions {
    LinearReaderOptions::default()
        .with_validate_chunk_crcs(true)
        .with_record_length_limit(usize::try_from(record_limit).unwrap_or(usize::MAX))
}

/// The longest record the file can hold: the file size, or the largest chunk's decompressed size
/// when the summary lists its chunks (at most [`decompressed_limit`]); without a summary, the
/// decompressed limit.
fn record_limit(file_len: u64, summary: Option<&mcap::Summary>) -> u64 {
    match summary {
        Some(s) if !s.chunk_indexes.is_empty() => s
            .chunk_indexes
            .iter()
            .map(|c| c.uncompressed_size)
            .max()
            .unwrap_or(0)
            .max(file_len)
            .min(decompressed_limit(file_len)),
        Some(_) => file_len,
        None => decompressed_limit(file_len),
    }
}

/// Topics by name from channels (several channels may share a topic).
#[derive(Default)]
struct TopicTable {
    topics: Vec<TopicInfo>,
    channel_topic: HashMap<u16, usize>,
}

impl TopicTable {
    fn add_channel(&mut self, channel: &mcap::Channel, count: Option<u64>) {
        if self.channel_topic.contains_key(&channel.id) {
            return;
        }
        let type_name = channel
            .schema
            .as_ref()
            .map_or_else(String::new, |s| s.name.clone());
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
                    type_name,
                    encoding: encoding_of(&channel.message_encoding),
                    message_count: count,
                });
                self.topics.len() - 1
            }
        };
        self.channel_topic.insert(channel.id, i);
    }
}

fn mcap_error(path: &Path, at: String, e: mcap::McapError) -> ReadError {
    match e {
        mcap::McapError::Io(io) => ReadError::io(path, io),
        other => ReadError::malformed(path, at, other.to_string()),
    }
}

fn open_reader(path: &Path, record_limit: u64) -> Result<(Reader, Rc<Cell<u64>>), ReadError> {
    let file = File::open(path).map_err(|e| ReadError::io(path, e))?;
    let pos = Rc::new(Cell::new(0));
    let counting = Counting {
        inner: BufReader::new(file),
        pos: Rc::clone(&pos),
    };
    Ok((
        mcap::io::MessageReader::new_with_options(counting, reader_options(record_limit)),
        pos,
    ))
}

fn read_summary(path: &Path, file_len: u64) -> Result<Option<mcap::Summary>, mcap::McapError> {
    let mut file = File::open(path)?;
    let limit = usize::try_from(file_len).unwrap_or(usize::MAX);
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(file_len)
            .with_record_length_limit(limit),
    );
    while let Some(event) = reader.next_event() {
        match event? {
            SummaryReadEvent::ReadRequest(n) => {
                let read = file.read(reader.insert(n))?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let to = match to {
                    SeekFrom::Start(p) => SeekFrom::Start(p.min(file_len)),
                    other => other,
                };
                reader.notify_seeked(file.seek(to)?);
            }
        }
    }
    Ok(reader.finish())
}

/// What a streaming pass over the messages found.
struct CountPass {
    channels: Vec<std::sync::Arc<mcap::Channel<'static>>>,
    counts: HashMap<u16, u64>,
    span_ns: Option<(u64, u64)>,
    /// Empty, or why the pass stopped early.
    ended: String,
}

fn count_pass(path: &Path, record_limit: u64) -> Result<CountPass, ReadError> {
    let (reader, _) = open_reader(path, record_limit)?;
    let mut pass = CountPass {
        channels: Vec::new(),
        counts: HashMap::new(),
        span_ns: None,
        ended: String::new(),
    };
    for m in reader {
        match m {
            Ok(m) => {
                if !pass.counts.contains_key(&m.channel.id) {
                    pass.channels.push(std::sync::Arc::clone(&m.channel));
                }
                *pass.counts.entry(m.channel.id).or_default() += 1;
                let t = m.log_time;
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

impl McapStore {
    /// Opens an MCAP file: its summary, or a first pass over its messages when it has none.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let file_len = std::fs::metadata(path)
            .map_err(|e| ReadError::io(path, e))?
            .len();
        let mut table = TopicTable::default();
        let mut span_ns = None;
        let index_note;
        let summary = read_summary(path, file_len);
        let limit = record_limit(file_len, summary.as_ref().ok().and_then(|s| s.as_ref()));
        match summary {
            Ok(Some(summary)) if !summary.channels.is_empty() => {
                let mut ids: Vec<&u16> = summary.channels.keys().collect();
                ids.sort();
                match &summary.stats {
                    Some(s) => {
                        for id in ids {
                            let count = s.channel_message_counts.get(id).copied().unwrap_or(0);
                            table.add_channel(&summary.channels[id], Some(count));
                        }
                        if s.message_count > 0 {
                            span_ns = Some((s.message_start_time, s.message_end_time));
                        }
                        index_note = "summary section".to_string();
                    }
                    None => {
                        let pass = count_pass(path, limit)?;
                        for id in ids {
                            let count = pass.counts.get(id).copied().unwrap_or(0);
                            table.add_channel(&summary.channels[id], Some(count));
                        }
                        span_ns = pass.span_ns;
                        index_note = format!(
                            "summary section without statistics: counted by reading the messages{}",
                            pass.ended
                        );
                    }
                }
            }
            other => {
                // No usable summary: one streaming pass for channels, counts and times.
                let why = match other {
                    Err(e) => format!("summary unreadable ({e})"),
                    _ => "no summary".to_string(),
                };
                let pass = count_pass(path, limit)?;
                for c in &pass.channels {
                    table.add_channel(c, pass.counts.get(&c.id).copied());
                }
                span_ns = pass.span_ns;
                index_note = format!("{why}: counted by reading the messages{}", pass.ended);
            }
        }
        let (reader, pos) = open_reader(path, limit)?;
        Ok(Self {
            path: path.to_path_buf(),
            topics: table.topics,
            channel_topic: table.channel_topic,
            span_ns,
            index_note,
            reader,
            pos,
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
            let Some(m) = self.reader.next() else {
                return Ok(false);
            };
            let at = || {
                format!(
                    "after message {}, near byte {}",
                    self.messages_read,
                    self.pos.get()
                )
            };
            let m = m.map_err(|e| mcap_error(&self.path, at(), e))?;
            self.messages_read += 1;
            let Some(&topic) = self.channel_topic.get(&m.channel.id) else {
                return Err(ReadError::malformed(
                    &self.path,
                    format!("message {}", self.messages_read),
                    format!("channel {} is not in the file's summary", m.channel.id),
                ));
            };
            if !wanted.get(topic).copied().unwrap_or(false) {
                continue;
            }
            msg.topic = topic;
            msg.log_time_ns = m.log_time;
            msg.at = format!(
                "message {} (log time {} ns)",
                self.messages_read, m.log_time
            );
            msg.data = m.data.into_owned();
            return Ok(true);
        }
    }
}
