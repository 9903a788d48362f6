//! zstd-compressed rosbag2 bags (`--compression-mode file|message`, `.mcap` and `.db3` storage)
//! written by the tests as twins of uncompressed bags from our own writers: read frame for frame
//! equal to the uncompressed twin; file mode keeps at most one decompressed copy at a time and none
//! afterwards; damaged and hostile files (truncations, byte flips, zstd bombs) are one-line errors
//! naming the file (or the no-usable-topic summary and its list), never panics.

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use startrack::internals::io::bag::RawMessage;
use startrack::internals::io::compressed::{compress_file, compress_message, temp_prefix};
use startrack::internals::io::open_bag;
use startrack::io::Db3Recorder;
use startrack::io::OpenOptions;
use startrack::io::{McapRecorder, OdometryData, Recorder};
use startrack::{Frame, PointCloud};

fn cloud(i: usize) -> PointCloud {
    let n = 50 + 7 * i;
    PointCloud::from_points(
        (0..n)
            .map(|k| [i as f32 + k as f32 * 0.01, -(k as f32), 0.5 * k as f32])
            .collect(),
    )
}

/// An uncompressed bag of `frames` clouds on /points and odometry on /odom, stamps from 3 s.
fn write_plain(path: &Path, frames: std::ops::Range<usize>) {
    let odom = OdometryData::default();
    if path.extension().unwrap() == "mcap" {
        let mut w = McapRecorder::create_with(path, None).unwrap();
        for i in frames {
            let t = 3.0 + 0.1 * i as f64;
            w.write_cloud("/points", "lidar", t, &cloud(i)).unwrap();
            w.write_odometry("/odom", "odom", t, &odom).unwrap();
        }
        w.finish().unwrap();
    } else {
        let mut w = Db3Recorder::create(path).unwrap();
        for i in frames {
            let t = 3.0 + 0.1 * i as f64;
            w.write_cloud("/points", "lidar", t, &cloud(i)).unwrap();
            w.write_odometry("/odom", "odom", t, &odom).unwrap();
        }
        w.finish().unwrap();
    }
}

/// `src`'s messages rewritten into `dst` with each message's bytes zstd-compressed (message mode).
fn write_message_compressed(src: &Path, dst: &Path) {
    let mut store = open_bag(src).unwrap().unwrap();
    let wanted = vec![true; store.topics().len()];
    let mut msg = RawMessage::default();
    let mut mcap = (dst.extension().unwrap() == "mcap").then(|| McapRecorder::create(dst).unwrap());
    let mut db3 = (dst.extension().unwrap() == "db3").then(|| Db3Recorder::create(dst).unwrap());
    while store.next_message(&wanted, &mut msg).unwrap() {
        let t = store.topics()[msg.topic].clone();
        let packed = compress_message(&msg.data).unwrap();
        if let Some(w) = mcap.as_mut() {
            w.write_serialized(&t.name, &t.type_name, "", msg.log_time_ns, &packed)
                .unwrap();
        }
        if let Some(w) = db3.as_mut() {
            w.write_serialized(&t.name, &t.type_name, "", msg.log_time_ns, &packed)
                .unwrap();
        }
    }
    if let Some(w) = mcap {
        w.finish().unwrap();
    }
    if let Some(w) = db3 {
        w.finish().unwrap();
    }
}

fn metadata(dir: &Path, storage: &str, mode: &str, files: &[&str]) {
    let list: String = files.iter().map(|f| format!("    - {f}\n")).collect();
    std::fs::write(
        dir.join("metadata.yaml"),
        format!(
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: {storage}\n  \
             relative_file_paths:\n{list}  compression_format: zstd\n  compression_mode: {mode}\n"
        ),
    )
    .unwrap();
}

fn read_all(path: &Path) -> Result<Vec<Frame>, startrack::io::ReadError> {
    startrack::io::open(path, &OpenOptions::default())?.collect()
}

fn our_temp_files() -> Vec<PathBuf> {
    std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(&temp_prefix()))
        })
        .collect()
}

#[test]
fn message_mode_bags_read_like_their_uncompressed_twins() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["mcap", "db3"] {
        let plain = dir.path().join(format!("plain.{ext}"));
        write_plain(&plain, 0..12);
        let expected = read_all(&plain).unwrap();
        assert_eq!(expected.len(), 12);
        let bag = dir.path().join(format!("msg_{ext}"));
        std::fs::create_dir(&bag).unwrap();
        let name = format!("msg_0.{ext}");
        write_message_compressed(&plain, &bag.join(&name));
        metadata(
            &bag,
            if ext == "db3" { "sqlite3" } else { "mcap" },
            "MESSAGE",
            &[&name],
        );
        let source = startrack::io::open(&bag, &OpenOptions::default()).unwrap();
        let d: Vec<(String, String)> = source.describe();
        assert!(
            d.iter()
                .any(|(k, v)| k == "format" && v.ends_with("zstd per message")),
            "{d:?}"
        );
        let frames: Vec<Frame> = source.map(|f| f.unwrap()).collect();
        assert_eq!(frames, expected, "{ext}");
        // Without the metadata the bytes are not a cloud: an error naming the message, not a panic.
        std::fs::remove_file(bag.join("metadata.yaml")).unwrap();
        let err = read_all(&bag).unwrap_err().to_string();
        assert!(err.contains(&name) && err.contains("message"), "{err}");
    }
}

#[test]
fn file_mode_bags_read_one_file_at_a_time_and_leave_no_copies() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["mcap", "db3"] {
        let plain = dir.path().join(format!("plain.{ext}"));
        write_plain(&plain, 0..12);
        let expected = read_all(&plain).unwrap();
        // A split bag: two storage files, each compressed whole.
        let bag = dir.path().join(format!("file_{ext}"));
        std::fs::create_dir(&bag).unwrap();
        let mut names = Vec::new();
        for (k, range) in [(0, 0..5), (1, 5..12)] {
            let p = bag.join(format!("run_{k}.{ext}"));
            write_plain(&p, range);
            let z = compress_file(&p).unwrap();
            assert!(!p.exists());
            names.push(z.file_name().unwrap().to_string_lossy().into_owned());
        }
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        metadata(
            &bag,
            if ext == "db3" { "sqlite3" } else { "mcap" },
            "FILE",
            &refs,
        );
        let mut source = startrack::io::open(&bag, &OpenOptions::default()).unwrap();
        let mut frames = Vec::new();
        for f in source.by_ref() {
            frames.push(f.unwrap());
            let copies = our_temp_files();
            assert!(copies.len() <= 1, "{copies:?}");
        }
        assert_eq!(frames, expected, "{ext}");
        drop(source);
        assert_eq!(our_temp_files(), Vec::<PathBuf>::new());
        // One compressed file given directly reads too.
        let one = read_all(&bag.join(&names[0])).unwrap();
        assert_eq!(one[..], expected[..5]);
    }
    // A zstd bomb: 64 MiB of zeros in a 2 kB file is past 1032 times its size.
    let bag = dir.path().join("bomb");
    std::fs::create_dir(&bag).unwrap();
    let zeros = bag.join("run_0.mcap");
    std::fs::write(&zeros, vec![0u8; 64 << 20]).unwrap();
    let z = compress_file(&zeros).unwrap();
    metadata(&bag, "mcap", "FILE", &["run_0.mcap.zstd"]);
    let err = read_all(&bag).unwrap_err().to_string();
    assert!(
        err.contains("run_0.mcap.zstd") && err.contains("decompresses to more than"),
        "{err}"
    );
    // Damaged copies: one-line errors naming the file, never panics, never a copy left behind.
    let plain = dir.path().join("plain.mcap");
    let twin = dir.path().join("damaged");
    std::fs::create_dir(&twin).unwrap();
    let p = twin.join("run_0.mcap");
    std::fs::copy(&plain, &p).unwrap();
    let z2 = compress_file(&p).unwrap();
    metadata(&twin, "mcap", "FILE", &["run_0.mcap.zstd"]);
    mutate(&z2, 21);
    drop(z);
    assert_eq!(our_temp_files(), Vec::<PathBuf>::new());
}

/// Truncations and seeded byte flips of `file`, each read through as a bag: no panic, and every
/// error is one line naming the file.
fn mutate(file: &Path, seed: u64) {
    let bytes = std::fs::read(file).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cases: Vec<Vec<u8>> = (0..16)
        .map(|k| bytes[..bytes.len() * k / 16].to_vec())
        .collect();
    cases.push(bytes[..bytes.len() - 1].to_vec());
    for m in 0..16 {
        let mut b = bytes.clone();
        for _ in 0..1 + m % 4 {
            let i = rng.random_range(0..b.len());
            b[i] ^= 1 << rng.random_range(0..8);
        }
        cases.push(b);
    }
    let bag = file.parent().unwrap();
    for (n, case) in cases.into_iter().enumerate() {
        std::fs::write(file, &case).unwrap();
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
            let mut errors = Vec::new();
            match startrack::io::open(bag, &OpenOptions::default()) {
                Ok(source) => errors.extend(source.filter_map(|f| f.err())),
                Err(e) => errors.push(e),
            }
            errors
        }));
        let errors = result.unwrap_or_else(|_| panic!("case {n}: panicked"));
        if n < 16 {
            assert!(
                !errors.is_empty(),
                "case {n}: a truncated file read without error"
            );
        }
        for e in errors {
            let e = e.to_string();
            let first = e.lines().next().unwrap_or("");
            assert!(first.contains(file.to_str().unwrap()), "case {n}: {e}");
            // One line, or (a flip in a type name) the summary line and its short list of topics.
            assert!(
                e.lines().count() == 1
                    || (first.contains("the bag has") && e.lines().count() <= 12),
                "case {n}: {e}"
            );
        }
    }
    std::fs::write(file, &bytes).unwrap();
}

#[test]
fn damaged_message_mode_bags_give_errors_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    for (ext, storage) in [("mcap", "mcap"), ("db3", "sqlite3")] {
        let plain = dir.path().join(format!("plain.{ext}"));
        write_plain(&plain, 0..6);
        let bag = dir.path().join(format!("msg_{ext}"));
        std::fs::create_dir(&bag).unwrap();
        let name = format!("msg_0.{ext}");
        write_message_compressed(&plain, &bag.join(&name));
        metadata(&bag, storage, "MESSAGE", &[&name]);
        mutate(&bag.join(&name), 31);
    }
    // A message that decompresses past its limit (1 MiB for a tiny message).
    let bag = dir.path().join("bomb");
    std::fs::create_dir(&bag).unwrap();
    let mut w = McapRecorder::create(&bag.join("b.mcap")).unwrap();
    let packed = compress_message(&vec![0u8; 8 << 20]).unwrap();
    w.write_serialized("/points", "sensor_msgs/msg/PointCloud2", "", 5, &packed)
        .unwrap();
    w.finish().unwrap();
    metadata(&bag, "mcap", "MESSAGE", &["b.mcap"]);
    let err = read_all(&bag).unwrap_err().to_string();
    assert!(
        err.contains("b.mcap") && err.contains("message 1") && err.contains("more than 1048576"),
        "{err}"
    );
}
