//! MCAP files whose inner lengths lie: the schema encoding of the real rosbags-rs bag set to
//! 4,278,190,087 bytes (under a 256 MB address-space cap, through the binary), and a lie in a field
//! of every record type of a file written by the `mcap` crate. Each must be a one-line error naming
//! the file, the byte, the record and the field, before anything of the claimed size is allocated.
//!
//! The record layouts below are the MCAP specification's (format version 0), written out here
//! independently of `src/io/ros/mcap_records.rs` so that the test finds each field itself.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use startrack::internals::io::bag::RawMessage;
use startrack::internals::io::open_bag;
use startrack::io::ReadError;

fn realdata(rel: &str) -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/realdata")).join(rel)
}

const RS_MCAP: &str = "rosbags-rs/test_bag_mcap/test_bag_mcap.mcap";

/// Opens the bag and reads all its messages; the first error, if any.
fn read_bag(path: &Path) -> Result<u64, ReadError> {
    let mut store = open_bag(path)?.expect("an MCAP file is a bag");
    let wanted = vec![true; store.topics().len()];
    let mut msg = RawMessage::default();
    let mut n = 0;
    while store.next_message(&wanted, &mut msg)? {
        n += 1;
    }
    Ok(n)
}

/// The real bag with the four bytes at 109,621 set to `ff ff ff 7f`: the last byte of the length
/// prefix (at 109,618) of a summary Schema's `encoding`, `ros2msg`, and its first three letters, so
/// that the length reads `07 00 00 ff`, 4,278,190,087.
fn lying_rosbags_rs_bag(dir: &Path) -> PathBuf {
    let mut bytes = std::fs::read(realdata(RS_MCAP)).unwrap();
    assert_eq!(bytes.len(), 150_413);
    assert_eq!(&bytes[109_618..109_629], b"\x07\0\0\0ros2msg");
    bytes[109_621..109_625].copy_from_slice(&[0xff, 0xff, 0xff, 0x7f]);
    let path = dir.join("lying.mcap");
    std::fs::write(&path, &bytes).unwrap();
    path
}

#[test]
fn the_lying_schema_encoding_is_an_error_naming_byte_record_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = lying_rosbags_rs_bag(dir.path());
    let e = read_bag(&path).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{}: byte 109618 (record at byte 109560): Schema record, field `encoding`: length \
             4278190087 exceeds the 979 bytes left in the record",
            path.display()
        )
    );
    // The unmodified file reads completely.
    assert_eq!(read_bag(&realdata(RS_MCAP)).unwrap(), 188);
}

#[test]
fn the_lying_bag_is_a_one_line_error_from_info_under_256_mb() {
    let dir = tempfile::tempdir().unwrap();
    let path = lying_rosbags_rs_bag(dir.path());
    // `ulimit -v` caps the address space of the shell and what it execs: 256 MiB, single-threaded.
    let out = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 262144 && exec \"$0\" info \"$1\"")
        .arg(env!("CARGO_BIN_EXE_startrack"))
        .arg(&path)
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("sh runs");
    let stderr = String::from_utf8_lossy(&out.stderr).trim_end().to_string();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("lying.mcap: byte 109618")
            && stderr.contains("Schema record, field `encoding`: length 4278190087"),
        "{stderr}"
    );
    // The same cap leaves room for reading the honest file.
    let out = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 262144 && exec \"$0\" info \"$1\"")
        .arg(env!("CARGO_BIN_EXE_startrack"))
        .arg(realdata(RS_MCAP))
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("rosbag2 MCAP"), "{stdout}");
}

/// A field of a record body, as the specification lays it out.
#[derive(Clone, Copy, PartialEq)]
enum F {
    U8,
    U16,
    U32,
    U64,
    /// `uint32` length, then that many bytes: strings, byte arrays, maps and arrays.
    Len32,
    /// `uint64` length, then that many bytes.
    Len64,
    /// The rest of the record.
    Rest,
}

fn layout(op: u8) -> &'static [(&'static str, F)] {
    use F::*;
    match op {
        0x01 => &[("profile", Len32), ("library", Len32)],
        0x02 => &[
            ("summary_start", U64),
            ("summary_offset_start", U64),
            ("summary_crc", U32),
        ],
        0x03 => &[
            ("id", U16),
            ("name", Len32),
            ("encoding", Len32),
            ("data", Len32),
        ],
        0x04 => &[
            ("id", U16),
            ("schema_id", U16),
            ("topic", Len32),
            ("message_encoding", Len32),
            ("metadata", Len32),
        ],
        0x05 => &[
            ("channel_id", U16),
            ("sequence", U32),
            ("log_time", U64),
            ("publish_time", U64),
            ("data", Rest),
        ],
        0x06 => &[
            ("message_start_time", U64),
            ("message_end_time", U64),
            ("uncompressed_size", U64),
            ("uncompressed_crc", U32),
            ("compression", Len32),
            ("records", Len64),
        ],
        0x07 => &[("channel_id", U16), ("records", Len32)],
        0x08 => &[
            ("message_start_time", U64),
            ("message_end_time", U64),
            ("chunk_start_offset", U64),
            ("chunk_length", U64),
            ("message_index_offsets", Len32),
            ("message_index_length", U64),
            ("compression", Len32),
            ("compressed_size", U64),
            ("uncompressed_size", U64),
        ],
        0x09 => &[
            ("log_time", U64),
            ("create_time", U64),
            ("name", Len32),
            ("media_type", Len32),
            ("data", Len64),
            ("crc", U32),
        ],
        0x0A => &[
            ("offset", U64),
            ("length", U64),
            ("log_time", U64),
            ("create_time", U64),
            ("data_size", U64),
            ("name", Len32),
            ("media_type", Len32),
        ],
        0x0B => &[
            ("message_count", U64),
            ("schema_count", U16),
            ("channel_count", U32),
            ("attachment_count", U32),
            ("metadata_count", U32),
            ("chunk_count", U32),
            ("message_start_time", U64),
            ("message_end_time", U64),
            ("channel_message_counts", Len32),
        ],
        0x0C => &[("name", Len32), ("metadata", Len32)],
        0x0D => &[("offset", U64), ("length", U64), ("name", Len32)],
        0x0E => &[
            ("group_opcode", U8),
            ("group_start", U64),
            ("group_length", U64),
        ],
        0x0F => &[("data_section_crc", U32)],
        _ => panic!("opcode {op:#04x} is not in the specification"),
    }
}

const NAMES: [&str; 15] = [
    "Header",
    "Footer",
    "Schema",
    "Channel",
    "Message",
    "Chunk",
    "MessageIndex",
    "ChunkIndex",
    "Attachment",
    "AttachmentIndex",
    "Statistics",
    "Metadata",
    "MetadataIndex",
    "SummaryOffset",
    "DataEnd",
];

/// A record found in the file: opcode, offset of its length field, offset and length of its body.
struct Found {
    op: u8,
    len_at: usize,
    body_at: usize,
    body_len: usize,
}

/// Every record of an MCAP file (uncompressed chunks included), in file order.
fn records(bytes: &[u8]) -> Vec<Found> {
    let mut out = Vec::new();
    let walk = |start: usize, end: usize, out: &mut Vec<Found>| {
        let mut pos = start;
        while pos < end {
            let op = bytes[pos];
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
            out.push(Found {
                op,
                len_at: pos + 1,
                body_at: pos + 9,
                body_len: len,
            });
            pos += 9 + len;
        }
        assert_eq!(pos, end);
    };
    walk(8, bytes.len() - 8, &mut out);
    let chunks: Vec<(usize, usize)> = out
        .iter()
        .filter(|r| r.op == 0x06)
        .map(|r| {
            let at = field_offset(bytes, r, "records") + 8;
            (at, r.body_at + r.body_len)
        })
        .collect();
    for (start, end) in chunks {
        walk(start, end, &mut out);
    }
    out
}

/// The offset of `field` (its length prefix, for a prefixed field) in the file.
fn field_offset(bytes: &[u8], r: &Found, field: &str) -> usize {
    let mut pos = r.body_at;
    for &(name, kind) in layout(r.op) {
        if name == field {
            return pos;
        }
        pos += match kind {
            F::U8 => 1,
            F::U16 => 2,
            F::U32 => 4,
            F::U64 => 8,
            F::Len32 => 4 + u32::from_le_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize,
            F::Len64 => 8 + u64::from_le_bytes(bytes[pos..pos + 8].try_into().unwrap()) as usize,
            F::Rest => unreachable!("nothing follows the rest"),
        };
    }
    panic!("no field {field}")
}

/// An MCAP file with every record type: chunked, uncompressed (so that the test can reach into
/// the chunks), an attachment and a metadata record; the chunks' CRCs zeroed (no check) so that a
/// patched record inside a chunk reaches the record parser.
fn every_record_type(chunked: bool) -> Vec<u8> {
    let mut cursor = std::io::Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .use_chunks(chunked)
        .create(&mut cursor)
        .unwrap();
    let schema = w
        .add_schema("std_msgs/msg/String", "ros2msg", b"string data")
        .unwrap();
    let meta = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
    let channel = w.add_channel(schema, "/chatter", "cdr", &meta).unwrap();
    for i in 0..3u64 {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: i,
            publish_time: i,
        };
        w.write_to_known_channel(&header, &[0, 1, 0, 0, 2, 0, 0, 0, b'x', 0])
            .unwrap();
    }
    w.attach(&mcap::Attachment {
        log_time: 1,
        create_time: 1,
        name: "calibration.yaml".into(),
        media_type: "text/yaml".into(),
        data: std::borrow::Cow::Borrowed(b"k: v"),
    })
    .unwrap();
    w.write_metadata(&mcap::records::Metadata {
        name: "run".into(),
        metadata: BTreeMap::from([("robot".to_string(), "turtlebot4".to_string())]),
    })
    .unwrap();
    w.finish().unwrap();
    drop(w);
    let mut bytes = cursor.into_inner();
    for r in records(&bytes) {
        if r.op == 0x06 {
            let at = field_offset(&bytes, &r, "uncompressed_crc");
            bytes[at..at + 4].fill(0);
        }
    }
    bytes
}

#[test]
fn a_lie_in_every_record_type_is_an_error_naming_record_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lie.mcap");
    let mut seen = std::collections::BTreeSet::new();
    let mut cases = 0;
    for chunked in [true, false] {
        let good = every_record_type(chunked);
        std::fs::write(&path, &good).unwrap();
        assert_eq!(read_bag(&path).unwrap(), 3, "the unmodified file");
        for r in records(&good) {
            let name = NAMES[usize::from(r.op) - 1];
            seen.insert(name);
            // Lies: each length prefix set beyond the record (the issue's `ff ff ff 7f`, or 2^62);
            // for records without one, a record length too short for its fixed fields.
            let mut lies: Vec<(String, Vec<u8>)> = Vec::new();
            for &(field, kind) in layout(r.op) {
                let at = field_offset(&good, &r, field);
                let mut b = good.clone();
                match kind {
                    F::Len32 => b[at..at + 4].copy_from_slice(&[0xff, 0xff, 0xff, 0x7f]),
                    F::Len64 => b[at..at + 8].copy_from_slice(&(1u64 << 62).to_le_bytes()),
                    _ => continue,
                }
                lies.push((format!("{name} record, field `{field}`: length"), b));
            }
            if lies.is_empty() {
                let mut b = good.clone();
                b[r.len_at..r.len_at + 8].fill(0);
                let first = layout(r.op)[0].0;
                lies.push((format!("{name} record, field `{first}`: needs"), b));
            }
            if r.op == 0x06 {
                let at = field_offset(&good, &r, "uncompressed_size");
                let mut b = good.clone();
                b[at..at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
                lies.push((
                    "Chunk record, field `uncompressed_size`: 1099511627776 bytes".into(),
                    b,
                ));
            }
            for (expected, bytes) in lies {
                std::fs::write(&path, &bytes).unwrap();
                let e = read_bag(&path)
                    .map(|n| format!("no error, {n} messages"))
                    .unwrap_or_else(|e| e.to_string());
                // A place in the file, or in a chunk's decompressed records and the chunk's place.
                let placed =
                    e.contains("lie.mcap: byte ") || e.contains("lie.mcap: chunk at byte ");
                assert!(
                    e.contains(&expected) && placed,
                    "record at {}: expected `{expected}`, got: {e}",
                    r.body_at - 9
                );
                assert_eq!(e.lines().count(), 1, "{e}");
                cases += 1;
            }
        }
    }
    assert_eq!(seen.len(), 15, "record types written: {seen:?}");
    assert!(cases >= 40, "{cases} cases");
}
