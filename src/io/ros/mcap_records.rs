//! MCAP records, framed, parsed and validated here rather than by the `mcap` crate.
//!
//! Takes the bytes of an MCAP file (the record layout of the MCAP specification, format version 0:
//! `opcode: u8`, `length: u64`, body); gives each record's fields, every length-prefixed string,
//! byte array, map and array checked against the bytes left in its record *before* anything is
//! allocated. The `mcap` crate's readers allocate whatever an inner length claims (a schema encoding
//! of 4 GiB in a 150 kB file aborts the process), so startrack reads MCAP with this module and uses
//! the crate only to write. A chunk's decompressed size is bounded by [`decompressed_limit`] of its
//! compressed size, and decompression stops there whatever the header says. Errors are one line:
//! the record, the field, and what was expected.

use std::io::Read;

use super::bag::{MAX_EXPANSION, decompressed_limit};

/// The magic that opens and closes an MCAP file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Opcode and length before every record body.
pub const RECORD_PREFIX: u64 = 9;

/// The name of a record type, as the MCAP specification spells it.
pub fn record_name(op: u8) -> &'static str {
    match op {
        0x01 => "Header",
        0x02 => "Footer",
        0x03 => "Schema",
        0x04 => "Channel",
        0x05 => "Message",
        0x06 => "Chunk",
        0x07 => "MessageIndex",
        0x08 => "ChunkIndex",
        0x09 => "Attachment",
        0x0A => "AttachmentIndex",
        0x0B => "Statistics",
        0x0C => "Metadata",
        0x0D => "MetadataIndex",
        0x0E => "SummaryOffset",
        0x0F => "DataEnd",
        _ => "unknown",
    }
}

/// A chunk: its declared decompressed size and checksum, compression and compressed records.
#[derive(Debug, Clone, Copy)]
pub struct Chunk<'a> {
    pub uncompressed_size: u64,
    pub uncompressed_crc: u32,
    pub compression: &'a str,
    pub records: &'a [u8],
}

/// The summary's statistics that startrack uses.
#[derive(Debug, Clone, Default)]
pub struct Statistics {
    pub message_count: u64,
    pub message_start_time: u64,
    pub message_end_time: u64,
    /// Channel id → messages, in file order.
    pub channel_message_counts: Vec<(u16, u64)>,
}

/// One parsed record; the kinds startrack does not use are validated and reported as `Other`.
#[derive(Debug, Clone)]
pub enum Record<'a> {
    Schema {
        id: u16,
        name: &'a str,
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: &'a str,
        message_encoding: &'a str,
    },
    Message {
        channel_id: u16,
        log_time: u64,
        data: &'a [u8],
    },
    Chunk(Chunk<'a>),
    Statistics(Statistics),
    DataEnd,
    Footer {
        summary_start: u64,
        summary_offset_start: u64,
    },
    /// A valid record of another kind (or of an opcode this version does not know).
    Other,
}

/// A field that does not fit or parse: its offset in the record body, and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// Offset of the field (its length prefix, for a prefixed field) from the start of the body.
    pub at: usize,
    pub what: String,
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.what)
    }
}

/// The fields of one record body, read front to back.
struct Fields<'a> {
    record: &'static str,
    body: &'a [u8],
    pos: usize,
}

impl<'a> Fields<'a> {
    fn left(&self) -> usize {
        self.body.len() - self.pos
    }

    fn err(&self, at: usize, field: &str, what: String) -> FieldError {
        FieldError {
            at,
            what: format!("{} record, field `{field}`: {what}", self.record),
        }
    }

    fn take(&mut self, field: &str, n: u64) -> Result<&'a [u8], FieldError> {
        let left = self.left();
        if n > left as u64 {
            return Err(self.err(
                self.pos,
                field,
                format!("needs {n} bytes, {left} left in the record"),
            ));
        }
        let n = n as usize;
        let s = &self.body[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, field: &str) -> Result<[u8; N], FieldError> {
        let s = self.take(field, N as u64)?;
        Ok(s.try_into().expect("take returned N bytes"))
    }

    fn u8(&mut self, field: &str) -> Result<u8, FieldError> {
        Ok(self.array::<1>(field)?[0])
    }

    fn u16(&mut self, field: &str) -> Result<u16, FieldError> {
        Ok(u16::from_le_bytes(self.array(field)?))
    }

    fn u32(&mut self, field: &str) -> Result<u32, FieldError> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    fn u64(&mut self, field: &str) -> Result<u64, FieldError> {
        Ok(u64::from_le_bytes(self.array(field)?))
    }

    /// A length prefix (at `at`), checked against the bytes after it before anything is read.
    fn prefixed(&mut self, field: &str, at: usize, len: u64) -> Result<&'a [u8], FieldError> {
        let left = self.left();
        if len > left as u64 {
            return Err(self.err(
                at,
                field,
                format!("length {len} exceeds the {left} bytes left in the record"),
            ));
        }
        self.take(field, len)
    }

    fn bytes32(&mut self, field: &str) -> Result<&'a [u8], FieldError> {
        let at = self.pos;
        let len = self.u32(field)?;
        self.prefixed(field, at, u64::from(len))
    }

    fn bytes64(&mut self, field: &str) -> Result<&'a [u8], FieldError> {
        let at = self.pos;
        let len = self.u64(field)?;
        self.prefixed(field, at, len)
    }

    fn string(&mut self, field: &str) -> Result<&'a str, FieldError> {
        let at = self.pos;
        let bytes = self.bytes32(field)?;
        std::str::from_utf8(bytes).map_err(|e| self.err(at, field, format!("not UTF-8 ({e})")))
    }

    /// A `Map<string, string>`: its byte length, then pairs that must fill it exactly.
    fn string_map(&mut self, field: &str) -> Result<(), FieldError> {
        let start = self.pos + 4;
        let mut inner = Fields {
            record: self.record,
            body: self.bytes32(field)?,
            pos: 0,
        };
        let shift = |mut e: FieldError| {
            e.at += start;
            e
        };
        while inner.left() > 0 {
            inner.string(&format!("{field} key")).map_err(shift)?;
            inner.string(&format!("{field} value")).map_err(shift)?;
        }
        Ok(())
    }

    /// A map or array of fixed-size entries: its byte length must be a multiple of the entry size.
    fn fixed_entries(&mut self, field: &str, entry: usize) -> Result<&'a [u8], FieldError> {
        let at = self.pos;
        let bytes = self.bytes32(field)?;
        if bytes.len() % entry != 0 {
            return Err(self.err(
                at,
                field,
                format!(
                    "{} bytes is not a whole number of {entry}-byte entries",
                    bytes.len()
                ),
            ));
        }
        Ok(bytes)
    }

    fn rest(&mut self) -> &'a [u8] {
        let s = &self.body[self.pos..];
        self.pos = self.body.len();
        s
    }
}

/// Parses and validates one record body. Fields a later format version appends are ignored, as the
/// specification asks; a field that does not fit in the body is an error naming it.
pub fn parse(op: u8, body: &[u8]) -> Result<Record<'_>, FieldError> {
    let mut f = Fields {
        record: record_name(op),
        body,
        pos: 0,
    };
    let record = match op {
        0x01 => {
            f.string("profile")?;
            f.string("library")?;
            Record::Other
        }
        0x02 => {
            let summary_start = f.u64("summary_start")?;
            let summary_offset_start = f.u64("summary_offset_start")?;
            f.u32("summary_crc")?;
            Record::Footer {
                summary_start,
                summary_offset_start,
            }
        }
        0x03 => {
            let id = f.u16("id")?;
            let name = f.string("name")?;
            f.string("encoding")?;
            f.bytes32("data")?;
            Record::Schema { id, name }
        }
        0x04 => {
            let id = f.u16("id")?;
            let schema_id = f.u16("schema_id")?;
            let topic = f.string("topic")?;
            let message_encoding = f.string("message_encoding")?;
            f.string_map("metadata")?;
            Record::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
            }
        }
        0x05 => {
            let channel_id = f.u16("channel_id")?;
            f.u32("sequence")?;
            let log_time = f.u64("log_time")?;
            f.u64("publish_time")?;
            Record::Message {
                channel_id,
                log_time,
                data: f.rest(),
            }
        }
        0x06 => {
            f.u64("message_start_time")?;
            f.u64("message_end_time")?;
            let uncompressed_size = f.u64("uncompressed_size")?;
            let uncompressed_crc = f.u32("uncompressed_crc")?;
            let compression = f.string("compression")?;
            let records = f.bytes64("records")?;
            Record::Chunk(Chunk {
                uncompressed_size,
                uncompressed_crc,
                compression,
                records,
            })
        }
        0x07 => {
            f.u16("channel_id")?;
            f.fixed_entries("records", 16)?;
            Record::Other
        }
        0x08 => {
            for field in [
                "message_start_time",
                "message_end_time",
                "chunk_start_offset",
                "chunk_length",
            ] {
                f.u64(field)?;
            }
            f.fixed_entries("message_index_offsets", 10)?;
            f.u64("message_index_length")?;
            f.string("compression")?;
            f.u64("compressed_size")?;
            f.u64("uncompressed_size")?;
            Record::Other
        }
        0x09 => {
            f.u64("log_time")?;
            f.u64("create_time")?;
            f.string("name")?;
            f.string("media_type")?;
            f.bytes64("data")?;
            f.u32("crc")?;
            Record::Other
        }
        0x0A => {
            for field in ["offset", "length", "log_time", "create_time", "data_size"] {
                f.u64(field)?;
            }
            f.string("name")?;
            f.string("media_type")?;
            Record::Other
        }
        0x0B => {
            let message_count = f.u64("message_count")?;
            f.u16("schema_count")?;
            for field in [
                "channel_count",
                "attachment_count",
                "metadata_count",
                "chunk_count",
            ] {
                f.u32(field)?;
            }
            let message_start_time = f.u64("message_start_time")?;
            let message_end_time = f.u64("message_end_time")?;
            let counts = f.fixed_entries("channel_message_counts", 10)?;
            let channel_message_counts = counts
                .chunks_exact(10)
                .map(|e| {
                    (
                        u16::from_le_bytes([e[0], e[1]]),
                        u64::from_le_bytes(e[2..].try_into().expect("8 bytes")),
                    )
                })
                .collect();
            Record::Statistics(Statistics {
                message_count,
                message_start_time,
                message_end_time,
                channel_message_counts,
            })
        }
        0x0C => {
            f.string("name")?;
            f.string_map("metadata")?;
            Record::Other
        }
        0x0D => {
            f.u64("offset")?;
            f.u64("length")?;
            f.string("name")?;
            Record::Other
        }
        0x0E => {
            f.u8("group_opcode")?;
            f.u64("group_start")?;
            f.u64("group_length")?;
            Record::Other
        }
        0x0F => {
            f.u32("data_section_crc")?;
            Record::DataEnd
        }
        _ => Record::Other,
    };
    Ok(record)
}

/// Decompresses a chunk's records into `out` (cleared first), checking the declared size against
/// [`decompressed_limit`] of the compressed size before starting and the checksum after.
pub fn decompress(chunk: &Chunk, out: &mut Vec<u8>) -> Result<(), String> {
    out.clear();
    let size = chunk.uncompressed_size;
    let compressed = chunk.records.len() as u64;
    let limit = decompressed_limit(compressed);
    if size > limit {
        return Err(format!(
            "Chunk record, field `uncompressed_size`: {size} bytes from {compressed} compressed \
             exceeds the limit of {limit} ({MAX_EXPANSION}× the compressed size, at least 1 MiB)"
        ));
    }
    let src = chunk.records;
    // One byte past the declared size, so that more data than declared is detected, never held.
    let bounded = size + 1;
    let result = match chunk.compression {
        "" => {
            out.extend_from_slice(src);
            Ok(())
        }
        "zstd" => zstd::stream::read::Decoder::new(src)
            .and_then(|d| d.take(bounded).read_to_end(out))
            .map(drop),
        "lz4" => lz4_flex::frame::FrameDecoder::new(src)
            .take(bounded)
            .read_to_end(out)
            .map(drop),
        other => {
            return Err(format!(
                "Chunk record, field `compression`: `{other}` (expected zstd, lz4 or none)"
            ));
        }
    };
    result.map_err(|e| format!("Chunk record: {} data is damaged: {e}", chunk.compression))?;
    if out.len() as u64 != size {
        return Err(format!(
            "Chunk record: records decompress to {}{} bytes, `uncompressed_size` says {size}",
            if out.len() as u64 > size {
                "more than "
            } else {
                ""
            },
            out.len().min(usize::try_from(size).unwrap_or(usize::MAX))
        ));
    }
    if chunk.uncompressed_crc != 0 {
        let crc = crc32fast::hash(out);
        if crc != chunk.uncompressed_crc {
            return Err(format!(
                "Chunk record: records have CRC-32 {crc:#010x}, `uncompressed_crc` says {:#010x}",
                chunk.uncompressed_crc
            ));
        }
    }
    Ok(())
}

/// Splits the next record off `bytes` at `pos`: its opcode and body. `None` at the end.
pub fn split_record(bytes: &[u8], pos: usize) -> Result<Option<(u8, &[u8])>, String> {
    let left = bytes.len() - pos;
    if left == 0 {
        return Ok(None);
    }
    if (left as u64) < RECORD_PREFIX {
        return Err(format!(
            "a record needs {RECORD_PREFIX} bytes of opcode and length, {left} left"
        ));
    }
    let op = bytes[pos];
    let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes"));
    let room = left as u64 - RECORD_PREFIX;
    if len > room {
        return Err(format!(
            "{} record (opcode {op:#04x}): length {len} exceeds the {room} bytes left",
            record_name(op)
        ));
    }
    let start = pos + RECORD_PREFIX as usize;
    Ok(Some((op, &bytes[start..start + len as usize])))
}

/// Reads records one at a time from a stream of `len` bytes, each body into a reused buffer
/// after its length was checked against the bytes left.
pub struct RecordReader<R> {
    src: R,
    /// Offset of the next record in the file.
    pub pos: u64,
    /// Offset where the records end (the file's length, or the end of a section).
    pub end: u64,
    body: Vec<u8>,
}

impl<R: Read> RecordReader<R> {
    /// Reads records from `src`, positioned at file offset `pos`, up to offset `end`.
    pub fn new(src: R, pos: u64, end: u64) -> Self {
        Self {
            src,
            pos,
            end,
            body: Vec::new(),
        }
    }

    /// The next record; `None` when exactly at `end`.
    pub fn next_record(&mut self) -> Result<Option<RawRecord<'_>>, RecordError> {
        let at = self.pos;
        let left = self.end.saturating_sub(at);
        if left == 0 {
            return Ok(None);
        }
        let malformed = |what: String| RecordError::Malformed { at, what };
        if left < RECORD_PREFIX {
            return Err(malformed(format!(
                "the file ends {left} bytes into a record's opcode and length"
            )));
        }
        let mut prefix = [0u8; RECORD_PREFIX as usize];
        self.src
            .read_exact(&mut prefix)
            .map_err(|source| RecordError::Io { at, source })?;
        let op = prefix[0];
        let len = u64::from_le_bytes(prefix[1..].try_into().expect("8 bytes"));
        let room = left - RECORD_PREFIX;
        if len > room {
            return Err(malformed(format!(
                "{} record (opcode {op:#04x}): length {len} exceeds the {room} bytes left in the file",
                record_name(op)
            )));
        }
        let n = usize::try_from(len).expect("bounded by the file's length");
        self.body.clear();
        self.body.resize(n, 0);
        self.src
            .read_exact(&mut self.body)
            .map_err(|source| RecordError::Io { at, source })?;
        self.pos = at + RECORD_PREFIX + len;
        Ok(Some(RawRecord {
            op,
            at,
            body: &self.body,
        }))
    }
}

/// A record as framed: opcode, file offset, body.
pub struct RawRecord<'a> {
    pub op: u8,
    pub at: u64,
    pub body: &'a [u8],
}

/// Why [`RecordReader::next_record`] failed, at the record starting at `at`.
#[derive(Debug)]
pub enum RecordError {
    Io { at: u64, source: std::io::Error },
    Malformed { at: u64, what: String },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    #[test]
    fn empty_and_short_bodies_name_the_first_missing_field() {
        assert!(matches!(parse(0x0F, &[0; 4]), Ok(Record::DataEnd)));
        let e = parse(0x0F, &[]).unwrap_err().what;
        assert!(
            e.contains("DataEnd record, field `data_section_crc`"),
            "{e}"
        );
        let e = parse(0x03, &[1, 0]).unwrap_err().what;
        assert!(e.contains("Schema record, field `name`"), "{e}");
        assert!(matches!(parse(0x80, &[]), Ok(Record::Other)));
    }

    #[test]
    fn a_lying_string_length_is_refused_before_allocating() {
        let mut body = vec![1, 0];
        body.extend(string("std_msgs/msg/String"));
        body.extend_from_slice(&0x7fff_ffffu32.to_le_bytes());
        body.extend_from_slice(b"ros2msg");
        let e = parse(0x03, &body).unwrap_err();
        assert_eq!(e.at, 2 + 4 + 19);
        assert_eq!(
            e.what,
            "Schema record, field `encoding`: length 2147483647 exceeds the 7 bytes left in the record"
        );
    }

    #[test]
    fn maps_must_be_whole_entries() {
        let mut body = vec![1, 0, 0, 0];
        body.extend(string("/t"));
        body.extend(string("cdr"));
        let mut map = string("k");
        map.extend_from_slice(&100u32.to_le_bytes());
        body.extend((map.len() as u32).to_le_bytes());
        body.extend(map);
        let e = parse(0x04, &body).unwrap_err();
        assert!(e.what.contains("field `metadata value`: length 100"), "{e}");
        assert_eq!(e.at, 4 + 6 + 7 + 4 + 5);
        let mut stats = vec![0u8; 8 + 2 + 16 + 16];
        stats.extend(3u32.to_le_bytes());
        stats.extend([0; 3]);
        let e = parse(0x0B, &stats).unwrap_err().what;
        assert!(e.contains("not a whole number of 10-byte entries"), "{e}");
    }

    #[test]
    fn chunks_decompress_within_the_declared_and_allowed_size() {
        let records = vec![7u8; 4096];
        let z = zstd::encode_all(&records[..], 3).unwrap();
        let mut out = Vec::new();
        let mut chunk = Chunk {
            uncompressed_size: 4096,
            uncompressed_crc: crc32fast::hash(&records),
            compression: "zstd",
            records: &z,
        };
        decompress(&chunk, &mut out).unwrap();
        assert_eq!(out, records);
        chunk.uncompressed_size = 100;
        let e = decompress(&chunk, &mut out).unwrap_err();
        assert!(e.contains("more than 100 bytes"), "{e}");
        assert!(out.len() <= 101);
        chunk.uncompressed_size = 1 << 40;
        let e = decompress(&chunk, &mut out).unwrap_err();
        assert!(e.contains("exceeds the limit"), "{e}");
        chunk.uncompressed_size = 4096;
        chunk.uncompressed_crc ^= 1;
        let e = decompress(&chunk, &mut out).unwrap_err();
        assert!(e.contains("CRC-32"), "{e}");
    }

    #[test]
    fn split_record_checks_the_length_against_the_bytes_left() {
        let mut b = vec![0x05];
        b.extend(100u64.to_le_bytes());
        b.extend([0; 10]);
        let e = split_record(&b, 0).unwrap_err();
        assert!(
            e.contains("Message record (opcode 0x05): length 100 exceeds the 10"),
            "{e}"
        );
        assert!(split_record(&b, b.len()).unwrap().is_none());
    }
}
