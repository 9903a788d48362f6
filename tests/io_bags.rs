//! Recordings: the real third-party bags and recordings in `tests/data/realdata`, synthetic bags of
//! every storage (MCAP, SQLite, ROS 1 with each chunk compression), depth images, the MCAP writer's
//! round trips, streaming, and a mutation test (truncations and seeded byte flips) over the real files.
//!
//! ROS 1 message counts were determined independently with Python `rosbags` 0.10
//! (`rosbags.rosbag1.Reader`, counting `messages()` by topic), run once as test tooling.

use std::collections::BTreeMap;
use std::io::Write;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use startrack::internals::io::bag::{MessageStore, RawMessage};
use startrack::internals::io::cdr::{Decoder, Encoder};
use startrack::internals::io::open_bag;
use startrack::io::{McapRecorder, OdometryData, Recorder};
use startrack::io::{OpenOptions, ReadError};
use startrack::{Frame, PointCloud};

/// A vendored third-party recording (origins and licences: `tests/data/README.md`).
fn realdata(rel: &str) -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/realdata")).join(rel)
}

fn topic_table(store: &dyn MessageStore) -> BTreeMap<String, (String, Option<u64>)> {
    store
        .topics()
        .iter()
        .map(|t| (t.name.clone(), (t.type_name.clone(), t.message_count)))
        .collect()
}

/// Topic name → (type, message_count) from a rosbag2 metadata.yaml's `topics_with_message_count`
/// list (entries in either key order).
fn metadata_counts(yaml: &Path) -> BTreeMap<String, (String, u64)> {
    let text = std::fs::read_to_string(yaml).unwrap();
    let indent = |l: &str| l.len() - l.trim_start().len();
    let mut lines = text
        .lines()
        .skip_while(|l| !l.trim().starts_with("topics_with_message_count:"));
    let section = indent(lines.next().expect("topics_with_message_count"));
    let mut out = BTreeMap::new();
    let mut entry: (Option<String>, Option<String>, Option<u64>) = (None, None, None);
    let mut item_indent = None;
    let mut flush = |e: &mut (Option<String>, Option<String>, Option<u64>)| {
        if let (Some(n), Some(t), Some(c)) = (e.0.take(), e.1.take(), e.2.take()) {
            out.insert(n, (t, c));
        }
    };
    for line in lines {
        if line.trim().is_empty() {
            continue;
        }
        let ind = indent(line);
        let t = line.trim_start();
        if ind <= section && !t.starts_with("- ") {
            break;
        }
        if t.starts_with("- ") && *item_indent.get_or_insert(ind) == ind {
            flush(&mut entry);
        }
        let t = t.trim_start_matches("- ");
        if let Some(v) = t.strip_prefix("message_count:") {
            entry.2 = Some(v.trim().parse().unwrap());
        } else if let Some(v) = t.strip_prefix("name:") {
            entry.0 = Some(v.trim().to_string());
        } else if let Some(v) = t.strip_prefix("type:") {
            entry.1 = Some(v.trim().to_string());
        }
    }
    flush(&mut entry);
    out
}

fn all_messages(store: &mut dyn MessageStore) -> Result<BTreeMap<String, u64>, ReadError> {
    let wanted = vec![true; store.topics().len()];
    let mut msg = RawMessage::default();
    let mut counts = BTreeMap::new();
    while store.next_message(&wanted, &mut msg)? {
        *counts
            .entry(store.topics()[msg.topic].name.clone())
            .or_insert(0) += 1;
    }
    Ok(counts)
}

fn read_all(path: &Path, options: &OpenOptions) -> Result<Vec<Frame>, ReadError> {
    let source = startrack::io::open(path, options)?;
    source.collect()
}

// ---------------------------------------------------------------------------------------------
// Real files

#[test]
fn talker_bags_list_their_topics_and_counts() {
    for dir in ["rosbag2/talker_mcap", "rosbag2/talker_sqlite3"] {
        let dir = realdata(dir);
        let expected = metadata_counts(&dir.join("metadata.yaml"));
        assert_eq!(expected["/topic"], ("std_msgs/msg/String".into(), 10));
        assert_eq!(expected["/rosout"], ("rcl_interfaces/msg/Log".into(), 10));
        let mut store = open_bag(&dir).unwrap().unwrap();
        let table = topic_table(store.as_ref());
        for (name, (ty, n)) in &expected {
            assert_eq!(
                table[name],
                (ty.clone(), Some(*n)),
                "{} {name}",
                dir.display()
            );
        }
        assert_eq!(table.len(), expected.len());
        // The messages streamed agree with the index.
        let counts = all_messages(store.as_mut()).unwrap();
        assert_eq!(counts["/topic"], 10);
        assert_eq!(counts["/rosout"], 10);
        assert!(!counts.contains_key("/parameter_events"));
    }
}

#[test]
fn a_bag_without_clouds_says_which_topics_it_has() {
    let dir = realdata("rosbag2/talker_mcap");
    let mut source = startrack::io::open(&dir, &OpenOptions::default()).unwrap();
    let describe = source.describe();
    let topics: Vec<&String> = describe
        .iter()
        .filter(|(k, _)| k == "topic")
        .map(|(_, v)| v)
        .collect();
    assert!(topics.contains(&&"/topic std_msgs/msg/String 10 messages".to_string()));
    let err = source.next().unwrap().unwrap_err().to_string();
    assert!(err.contains("talker.mcap"), "{err}");
    assert!(err.contains("no PointCloud2"), "{err}");
    assert!(err.contains("/topic (std_msgs/msg/String)"), "{err}");
    assert!(err.contains("/rosout (rcl_interfaces/msg/Log)"), "{err}");
    assert!(source.next().is_none());
    // A named topic that is not a cloud is refused by name.
    let options = OpenOptions {
        topic: Some("/topic".into()),
        ..Default::default()
    };
    let err = read_all(&realdata("rosbag2/talker_sqlite3"), &options).unwrap_err();
    assert!(
        err.to_string().contains("`/topic` (std_msgs/msg/String)"),
        "{err}"
    );
    let options = OpenOptions {
        topic: Some("/nope".into()),
        ..Default::default()
    };
    let err = read_all(&realdata("ros1/example.bag"), &options).unwrap_err();
    assert!(err.to_string().contains("no topic `/nope`"), "{err}");
}

#[test]
fn rosbags_rs_bags_have_94_topics_of_2_and_a_3_point_cloud() {
    for (dir, file) in [
        ("rosbags-rs/test_bag_mcap", "test_bag_mcap.mcap"),
        ("rosbags-rs/test_bag_sqlite3", "test_bag_sqlite3.db3"),
    ] {
        let dir = realdata(dir);
        let expected = metadata_counts(&dir.join("metadata.yaml"));
        assert_eq!(expected.len(), 94);
        for input in [dir.clone(), dir.join(file)] {
            let mut store = open_bag(&input).unwrap().unwrap();
            let table = topic_table(store.as_ref());
            assert_eq!(table.len(), 94, "{}", input.display());
            for (name, (ty, n)) in &expected {
                assert_eq!(*n, 2);
                assert_eq!(table[name], (ty.clone(), Some(2)), "{name}");
            }
            let counts = all_messages(store.as_mut()).unwrap();
            assert_eq!(counts.len(), 94);
            assert!(counts.values().all(|&n| n == 2));

            let frames = read_all(&input, &OpenOptions::default()).unwrap();
            assert_eq!(frames.len(), 2);
            for f in &frames {
                // Unorganized (height 1): the zero points are real points and are kept.
                assert_eq!(f.cloud.points, vec![[0.0f32; 3]; 3]);
                assert_eq!(f.cloud.organized, None);
                assert!(f.stamp_s > 1.749e9 && f.stamp_s < 1.75e9, "{}", f.stamp_s);
            }
            assert!(frames[1].stamp_s > frames[0].stamp_s);
            let source = startrack::io::open(&input, &OpenOptions::default()).unwrap();
            let d: BTreeMap<String, String> = source
                .describe()
                .into_iter()
                .filter(|(k, _)| k != "topic")
                .collect();
            assert_eq!(d["topic read"], "/test/sensor_msgs/point_cloud2");
            assert_eq!(d["frames"], "2");
            assert_eq!(
                d["point fields"],
                "x:FLOAT32@0 y:FLOAT32@4 z:FLOAT32@8 (point_step 12)"
            );
            assert!(d["time span"].contains("(18.700 s)"), "{}", d["time span"]);
        }
    }
}

/// Counts by topic from Python `rosbags` (see the file header); the same for all three bags.
const ROS1_COUNTS: [(&str, &str, u64); 9] = [
    ("/rosout", "rosgraph_msgs/Log", 10),
    ("/tf", "tf/tfMessage", 2688),
    ("/tf_static", "tf2_msgs/TFMessage", 1),
    ("/turtle1/cmd_vel", "geometry_msgs/Twist", 357),
    ("/turtle1/color_sensor", "turtlesim/Color", 1351),
    ("/turtle1/pose", "turtlesim/Pose", 1344),
    ("/turtle2/cmd_vel", "geometry_msgs/Twist", 208),
    ("/turtle2/color_sensor", "turtlesim/Color", 1344),
    ("/turtle2/pose", "turtlesim/Pose", 1344),
];

#[test]
fn ros1_bags_index_and_scan_agree_with_an_independent_reader() {
    for file in ["example.bag", "example-lz4.bag", "example-bz2.bag"] {
        let path = realdata(&format!("ros1/{file}"));
        let mut store = open_bag(&path).unwrap().unwrap();
        let table = topic_table(store.as_ref());
        assert_eq!(table.len(), ROS1_COUNTS.len(), "{file}");
        for (name, ty, n) in ROS1_COUNTS {
            assert_eq!(table[name], (ty.to_string(), Some(n)), "{file} {name}");
        }
        // rosbags reports end_time one nanosecond past the last message (…199).
        let span = store.time_span_ns().unwrap();
        assert_eq!(span, (1_396_293_887_844_783_943, 1_396_293_909_544_870_199));
        let streamed = all_messages(store.as_mut()).unwrap();
        let scanned = startrack::internals::io::ros1bag::count_by_scan(&path).unwrap();
        for (name, _, n) in ROS1_COUNTS {
            assert_eq!(streamed[name], n, "{file} {name}");
        }
        let expected: Vec<(String, String, u64)> = ROS1_COUNTS
            .iter()
            .map(|(a, b, n)| (a.to_string(), b.to_string(), *n))
            .collect();
        assert_eq!(scanned, expected, "{file}");
    }
}

#[test]
fn ros1_compressions_give_identical_messages() {
    let read = |file: &str| {
        let mut store = open_bag(&realdata(&format!("ros1/{file}")))
            .unwrap()
            .unwrap();
        let wanted = vec![true; store.topics().len()];
        let mut msg = RawMessage::default();
        let mut all = Vec::new();
        while store.next_message(&wanted, &mut msg).unwrap() {
            all.push((
                store.topics()[msg.topic].name.clone(),
                msg.log_time_ns,
                msg.data.clone(),
            ));
        }
        all
    };
    // The compressed copies were rechunked, so messages of equal time may come in another order.
    let sorted = |mut v: Vec<(String, u64, Vec<u8>)>| {
        v.sort();
        v
    };
    let plain = sorted(read("example.bag"));
    assert_eq!(plain.len(), 8647);
    assert!(
        sorted(read("example-lz4.bag")) == plain,
        "lz4 messages differ"
    );
    assert!(
        sorted(read("example-bz2.bag")) == plain,
        "bz2 messages differ"
    );
}

#[test]
fn bfpc_frames_are_consistent_and_the_gap_is_reported() {
    let path = realdata("blickfeld/dump.bfpc");
    let mut source = startrack::internals::io::bfpc::BfpcSource::open(&path).unwrap();
    let mut ids = Vec::new();
    let mut stamps = Vec::new();
    let mut checked = 0usize;
    let mut far = 0usize;
    while let Some(frame) = source.next_detailed() {
        let f = frame.unwrap();
        ids.push(f.id);
        stamps.push(f.start_time_ns);
        assert!(
            (11_000..12_312).contains(&f.points.len()),
            "frame {} has {} returns",
            f.id,
            f.points.len()
        );
        if let Some(n) = f.stated_returns {
            assert_eq!(n as usize, f.points.len());
        }
        assert_eq!(f.returns.len(), f.points.len());
        for r in &f.returns {
            let (az, el, range) = (
                f64::from(r.azimuth_rad),
                f64::from(r.elevation_rad),
                f64::from(r.range_m),
            );
            let expect = [
                range * el.cos() * az.sin(),
                range * el.cos() * az.cos(),
                range * el.sin(),
            ];
            for k in 0..3 {
                assert!(
                    (f64::from(r.xyz_m[k]) - expect[k]).abs() < 1e-3 * range.max(1.0),
                    "frame {} return {:?} vs {:?}",
                    f.id,
                    r,
                    expect
                );
            }
            assert!(range >= 1.3, "range {range}");
            far += usize::from(range > 37.0);
            checked += 1;
        }
    }
    assert_eq!(ids.len(), 10);
    // 116 412 returns, ranges 1.34 .. 36.8 m except 8 sparse far returns (up to 222 m).
    assert_eq!(checked, 116_412);
    assert_eq!(far, 8);
    assert_eq!(source.missing_frames(), &[(558_029, 558_029)]);
    assert_eq!(source.missing_frame_count(), 1);
    // One gap of two periods (244 ms), the others one period (122.17 ms).
    let periods: Vec<f64> = stamps
        .windows(2)
        .map(|w| (w[1] - w[0]) as f64 * 1e-6)
        .collect();
    let long = periods.iter().filter(|&&p| p > 200.0).count();
    assert_eq!(long, 1);
    for p in periods.iter().filter(|&&p| p < 200.0) {
        assert!((p - 122.17).abs() < 2.0, "period {p} ms");
    }
    // The FrameSource gives the same frames with their stamps; describe reports the gap.
    let source = startrack::io::open(&path, &OpenOptions::default()).unwrap();
    let d: BTreeMap<String, String> = source.describe().into_iter().collect();
    assert_eq!(d["frames"], "10");
    assert_eq!(d["missing frames"], "1 (ids 558029)");
    let frames = read_all(&path, &OpenOptions::default()).unwrap();
    assert_eq!(frames.len(), 10);
    assert!((frames[0].stamp_s - stamps[0] as f64 * 1e-9).abs() < 1e-6);
    let mean = frames.iter().map(|f| f.cloud.len()).sum::<usize>() as f64 / 10.0;
    assert!((11_500.0..11_800.0).contains(&mean), "mean {mean}");
    // Every return has its pulse's time from the stamp (the frame start): the Cube fires one pulse
    // after another, so the times never go back, from 0 to 121.2 ms, within the frame period.
    for f in &frames {
        let t = f
            .cloud
            .times
            .as_ref()
            .expect("every point of the recording has start_offset_ns");
        assert_eq!(t.len(), f.cloud.len());
        assert!(t.windows(2).all(|w| w[0] <= w[1]), "times go back");
        let (first, last) = (t[0], t[t.len() - 1]);
        assert!((0.0..0.001).contains(&first), "first {first}");
        assert!((0.118..0.12217).contains(&last), "last {last}");
    }
}

// ---------------------------------------------------------------------------------------------
// The MCAP writer

fn test_cloud(i: usize, n: usize) -> PointCloud {
    let points: Vec<[f32; 3]> = (0..n)
        .map(|k| {
            let t = (i * 1000 + k) as f32;
            [t * 0.001, -t * 0.002, (k % 7) as f32 * 0.5]
        })
        .collect();
    let labels = (0..n).map(|k| (k % 3 == 0) as u8).collect();
    PointCloud {
        points,
        labels: Some(labels),
        organized: None,
        times: None,
    }
}

#[test]
fn mcap_writer_round_trips_through_mcap_crate_and_reader() {
    let dir = tempfile::tempdir().unwrap();
    for compression in [
        None,
        Some(mcap::Compression::Zstd),
        Some(mcap::Compression::Lz4),
    ] {
        let path = dir.path().join(format!("run_{compression:?}.mcap"));
        let mut rec = McapRecorder::create_with(&path, compression).unwrap();
        for i in 0..5 {
            let stamp = 100.0 + i as f64 * 0.25;
            rec.write_cloud("/points", "lidar", stamp, &test_cloud(i, 50 + i))
                .unwrap();
            let odom = OdometryData {
                x_m: 1.0 + i as f64,
                y_m: -2.0,
                heading_rad: std::f64::consts::FRAC_PI_2,
                vx_mps: 0.0,
                vy_mps: 0.3,
                yaw_rate_rps: 0.1,
                position_cov_m2: Some([[0.04, 0.01], [0.01, 0.09]]),
                child_frame_id: "robot".into(),
            };
            rec.write_odometry("/truth", "floor", stamp, &odom).unwrap();
            rec.write_polygon(
                "/contour",
                "floor",
                stamp,
                &[[0.0, 0.0], [1.0, 0.0], [0.5, 2.0]],
            )
            .unwrap();
        }
        rec.finish().unwrap();

        // With the mcap crate.
        let bytes = std::fs::read(&path).unwrap();
        let mut seen: BTreeMap<String, usize> = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "ros2msg");
            assert_eq!(m.channel.message_encoding, "cdr");
            *seen.entry(m.channel.topic.clone()).or_default() += 1;
            match m.channel.topic.as_str() {
                "/points" => {
                    assert_eq!(schema.name, "sensor_msgs/msg/PointCloud2");
                    let text = std::str::from_utf8(&schema.data).unwrap();
                    assert!(text.starts_with("std_msgs/Header header\n"));
                    assert!(text.contains("MSG: sensor_msgs/PointField\n"));
                }
                "/truth" => {
                    assert_eq!(schema.name, "nav_msgs/msg/Odometry");
                    let mut d = Decoder::cdr(&m.data).unwrap();
                    let (stamp_ns, frame) = d.header().unwrap();
                    assert_eq!(frame, "floor");
                    assert_eq!(stamp_ns as u64, m.log_time);
                    assert_eq!(d.string().unwrap(), "robot");
                    let pose: Vec<f64> = (0..7).map(|_| d.f64().unwrap()).collect();
                    assert_eq!(pose[1], -2.0);
                    assert!((pose[5] - (0.5f64).sqrt()).abs() < 1e-12); // qz = sin(pi/4)
                    assert!((pose[6] - (0.5f64).sqrt()).abs() < 1e-12);
                    let cov: Vec<f64> = (0..36).map(|_| d.f64().unwrap()).collect();
                    assert_eq!(
                        (cov[0], cov[1], cov[6], cov[7], cov[14]),
                        (0.04, 0.01, 0.01, 0.09, 0.0)
                    );
                    let twist: Vec<f64> = (0..6).map(|_| d.f64().unwrap()).collect();
                    // World (0, 0.3) seen from a body heading +90°: forward 0.3.
                    assert!((twist[0] - 0.3).abs() < 1e-12 && twist[1].abs() < 1e-12);
                    assert_eq!(twist[5], 0.1);
                    for _ in 0..36 {
                        d.f64().unwrap();
                    }
                    assert_eq!(d.remaining(), 0);
                }
                "/contour" => {
                    assert_eq!(schema.name, "geometry_msgs/msg/PolygonStamped");
                    let mut d = Decoder::cdr(&m.data).unwrap();
                    d.header().unwrap();
                    assert_eq!(d.sequence_len(12).unwrap(), 3);
                    let p: Vec<f32> = (0..9).map(|_| d.f32().unwrap()).collect();
                    assert_eq!(p, vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5, 2.0, 0.0]);
                }
                other => panic!("unexpected topic {other}"),
            }
        }
        assert_eq!(seen.values().copied().collect::<Vec<_>>(), vec![5, 5, 5]);

        // With startrack's reader: the same points, labels and stamps.
        let frames = read_all(&path, &OpenOptions::default()).unwrap();
        assert_eq!(frames.len(), 5);
        for (i, f) in frames.iter().enumerate() {
            assert_eq!(f.cloud, test_cloud(i, 50 + i));
            assert!((f.stamp_s - (100.0 + i as f64 * 0.25)).abs() < 1e-9);
        }
        let store = open_bag(&path).unwrap().unwrap();
        let t = topic_table(store.as_ref());
        assert_eq!(
            t["/points"],
            ("sensor_msgs/msg/PointCloud2".into(), Some(5))
        );
        assert_eq!(t["/truth"], ("nav_msgs/msg/Odometry".into(), Some(5)));
    }
}

#[test]
fn several_cloud_topics_need_a_choice() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.mcap");
    let mut rec = McapRecorder::create(&path).unwrap();
    rec.write_cloud("/a", "lidar", 1.0, &test_cloud(0, 3))
        .unwrap();
    rec.write_cloud("/b", "lidar", 1.0, &test_cloud(1, 4))
        .unwrap();
    rec.finish().unwrap();
    let err = read_all(&path, &OpenOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("several suitable topics") && err.contains("/a, /b"),
        "{err}"
    );
    let options = OpenOptions {
        topic: Some("/b".into()),
        ..Default::default()
    };
    let frames = read_all(&path, &options).unwrap();
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].cloud.len(), 4);
}

#[test]
fn frames_stream_one_at_a_time_from_a_long_bag() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.mcap");
    let frames = 400;
    let mut rec = McapRecorder::create(&path).unwrap();
    for i in 0..frames {
        rec.write_cloud("/points", "lidar", i as f64 * 0.1, &test_cloud(i, 2000))
            .unwrap();
    }
    rec.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    // Cut the file in the middle: the frames before the cut arrive, then an error naming the file.
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let mut source = startrack::io::open(&cut, &OpenOptions::default()).unwrap();
    let mut good = 0;
    let err = loop {
        match source.next() {
            Some(Ok(f)) => {
                assert_eq!(f.cloud, test_cloud(good, 2000));
                good += 1;
            }
            Some(Err(e)) => break e,
            None => panic!("a truncated file must end with an error"),
        }
    };
    assert!(
        good >= frames / 4 && good < frames,
        "{good} frames before the cut"
    );
    let msg = err.to_string();
    assert!(msg.contains("cut.mcap"), "{msg}");
    assert!(source.next().is_none());
    // The whole file: all frames, the first one available before the rest are read.
    let mut source = startrack::io::open(&path, &OpenOptions::default()).unwrap();
    let first = source.next().unwrap().unwrap();
    assert_eq!(first.cloud, test_cloud(0, 2000));
    assert_eq!(source.count(), frames - 1);
}

// ---------------------------------------------------------------------------------------------
// Synthetic bags of other storages and message kinds

/// A CDR PointCloud2, organized `width`×`height`, x y z FLOAT32 at 0, 4, 8, point_step 16.
fn organized_cloud_cdr(
    stamp_s: f64,
    width: u32,
    height: u32,
    points: &[[f32; 3]],
    dense: bool,
) -> Vec<u8> {
    let mut e = Encoder::new();
    e.header(stamp_s, "camera_depth_optical_frame");
    e.u32(height);
    e.u32(width);
    e.sequence_len(3);
    for (name, off) in [("x", 0), ("y", 4), ("z", 8)] {
        e.string(name);
        e.u32(off);
        e.u8(7);
        e.u32(1);
    }
    e.bool(false);
    e.u32(16);
    e.u32(16 * width);
    e.sequence_len(points.len() * 16);
    for p in points {
        for c in p {
            e.raw(&c.to_le_bytes());
        }
        e.raw(&[0; 4]);
    }
    e.bool(dense);
    e.as_bytes().to_vec()
}

#[test]
fn sqlite_bag_with_organized_cloud_and_receive_time_fallback() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cam.db3");
    {
        let conn = rusqlite::Connection::open(&path).unwrap();
        conn.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, \
             serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, \
             timestamp INTEGER NOT NULL, data BLOB NOT NULL);
             CREATE INDEX timestamp_idx ON messages (timestamp ASC);
             INSERT INTO topics VALUES (1, '/camera/depth/color/points', 'sensor_msgs/msg/PointCloud2', 'cdr', '');
             INSERT INTO topics VALUES (2, '/chatter', 'std_msgs/msg/String', 'cdr', '');",
        )
        .unwrap();
        let pts = [
            [0.0f32, 0.0, 0.0],
            [1.0, 2.0, 3.0],
            [f32::NAN, 1.0, 1.0],
            [4.0, 5.0, 6.0],
        ];
        // Inserted out of time order: read back in timestamp order.
        for (id, ts, stamp) in [
            (1, 3_000_000_000i64, 0.0),
            (2, 1_000_000_000, 0.5),
            (3, 2_000_000_000, 0.0),
        ] {
            let data = organized_cloud_cdr(stamp, 2, 2, &pts, false);
            conn.execute(
                "INSERT INTO messages VALUES (?1, 1, ?2, ?3)",
                rusqlite::params![id, ts, data],
            )
            .unwrap();
        }
        conn.execute(
            "INSERT INTO messages VALUES (4, 2, 1500000000, x'00010000')",
            [],
        )
        .unwrap();
    }
    let source = startrack::io::open(&path, &OpenOptions::default()).unwrap();
    let d: BTreeMap<String, String> = source
        .describe()
        .into_iter()
        .filter(|(k, _)| k != "topic")
        .collect();
    assert_eq!(d["frames"], "3");
    assert!(
        d["stamps"].starts_with("message header stamp"),
        "{}",
        d["stamps"]
    );
    let mut source = source;
    let frames: Vec<Frame> = source.by_ref().map(|f| f.unwrap()).collect();
    let stamps: Vec<f64> = frames.iter().map(|f| f.stamp_s).collect();
    assert_eq!(stamps, vec![0.5, 2.0, 3.0]);
    for f in &frames {
        assert_eq!(f.cloud.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        assert_eq!(f.cloud.organized, Some((2, 2)));
    }
    let d: BTreeMap<String, String> = source.describe().into_iter().collect();
    assert_eq!(
        d["stamps"],
        "message header stamp for 1 frames, bag receive time for 2 (header stamp zero)"
    );
}

/// ROS 1 serialization of a PointCloud2 with x y z FLOAT64 (point_step 24) and an intensity.
fn ros1_cloud(seq: u32, secs: u32, points: &[[f64; 3]]) -> Vec<u8> {
    let mut b = Vec::new();
    let s = |b: &mut Vec<u8>, t: &str| {
        b.extend_from_slice(&(t.len() as u32).to_le_bytes());
        b.extend_from_slice(t.as_bytes());
    };
    for v in [seq, secs, 250_000_000] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    s(&mut b, "lidar");
    b.extend_from_slice(&1u32.to_le_bytes());
    b.extend_from_slice(&(points.len() as u32).to_le_bytes());
    b.extend_from_slice(&4u32.to_le_bytes());
    for (name, off, ty) in [
        ("x", 0u32, 8u8),
        ("y", 8, 8),
        ("z", 16, 8),
        ("intensity", 24, 7),
    ] {
        s(&mut b, name);
        b.extend_from_slice(&off.to_le_bytes());
        b.push(ty);
        b.extend_from_slice(&1u32.to_le_bytes());
    }
    b.push(0);
    b.extend_from_slice(&28u32.to_le_bytes());
    b.extend_from_slice(&(28 * points.len() as u32).to_le_bytes());
    b.extend_from_slice(&(28 * points.len() as u32).to_le_bytes());
    for p in points {
        for c in p {
            b.extend_from_slice(&c.to_le_bytes());
        }
        b.extend_from_slice(&9.5f32.to_le_bytes());
    }
    b.push(1);
    b
}

fn ros1_record(fields: &[(&str, &[u8])], data: &[u8]) -> Vec<u8> {
    let mut h = Vec::new();
    for (k, v) in fields {
        h.extend_from_slice(&((k.len() + 1 + v.len()) as u32).to_le_bytes());
        h.extend_from_slice(k.as_bytes());
        h.push(b'=');
        h.extend_from_slice(v);
    }
    let mut r = Vec::new();
    r.extend_from_slice(&(h.len() as u32).to_le_bytes());
    r.extend_from_slice(&h);
    r.extend_from_slice(&(data.len() as u32).to_le_bytes());
    r.extend_from_slice(data);
    r
}

fn ros1_time(secs: u32, nsecs: u32) -> [u8; 8] {
    let mut t = [0u8; 8];
    t[..4].copy_from_slice(&secs.to_le_bytes());
    t[4..].copy_from_slice(&nsecs.to_le_bytes());
    t
}

/// A ROS 1 bag v2.0 with one PointCloud2 connection, `per_chunk` messages in each of `chunks` chunks
/// compressed with `compression`, indexed when `indexed`.
fn ros1_bag(compression: &str, chunks: u32, per_chunk: u32, indexed: bool) -> Vec<u8> {
    let conn_data = ros1_record(
        &[
            ("topic", b"/points"),
            ("type", b"sensor_msgs/PointCloud2"),
            ("md5sum", b"1158d486dd51d683ce2f1be655c3c181"),
            ("message_definition", b"..."),
        ],
        &[],
    );
    // A connection record's data is a header block (without the record's length prefixes).
    let conn_fields = &conn_data[4..conn_data.len() - 4];
    let conn_record = ros1_record(
        &[
            ("op", &[7]),
            ("conn", &0u32.to_le_bytes()),
            ("topic", b"/points"),
        ],
        conn_fields,
    );
    let mut bag = b"#ROSBAG V2.0\n".to_vec();
    let header_at = bag.len();
    bag.extend(ros1_record(
        &[
            ("op", &[3]),
            ("index_pos", &0u64.to_le_bytes()),
            ("conn_count", &1u32.to_le_bytes()),
            ("chunk_count", &chunks.to_le_bytes()),
        ],
        &[b' '; 4000],
    ));
    let mut infos = Vec::new();
    for c in 0..chunks {
        let mut records = conn_record.clone();
        for k in 0..per_chunk {
            let i = c * per_chunk + k;
            records.extend(ros1_record(
                &[
                    ("op", &[2]),
                    ("conn", &0u32.to_le_bytes()),
                    ("time", &ros1_time(1000 + i, 0)),
                ],
                &ros1_cloud(
                    i,
                    500 + i,
                    &[[f64::from(i), 1.0, -2.0], [0.5, f64::NAN, 0.0]],
                ),
            ));
        }
        let body = match compression {
            "none" => records.clone(),
            "lz4" => {
                let mut enc = lz4_flex::frame::FrameEncoder::new(Vec::new());
                enc.write_all(&records).unwrap();
                enc.finish().unwrap()
            }
            "bz2" => {
                let mut enc =
                    bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::default());
                enc.write_all(&records).unwrap();
                enc.finish().unwrap()
            }
            _ => unreachable!(),
        };
        let chunk_pos = bag.len() as u64;
        bag.extend(ros1_record(
            &[
                ("op", &[5]),
                ("compression", compression.as_bytes()),
                ("size", &(records.len() as u32).to_le_bytes()),
            ],
            &body,
        ));
        infos.push((chunk_pos, c * per_chunk));
    }
    if indexed {
        let index_pos = bag.len() as u64;
        bag.extend(&conn_record);
        for (pos, first) in infos {
            let mut pairs = 0u32.to_le_bytes().to_vec();
            pairs.extend_from_slice(&per_chunk.to_le_bytes());
            bag.extend(ros1_record(
                &[
                    ("op", &[6]),
                    ("ver", &1u32.to_le_bytes()),
                    ("chunk_pos", &pos.to_le_bytes()),
                    ("start_time", &ros1_time(1000 + first, 0)),
                    ("end_time", &ros1_time(1000 + first + per_chunk - 1, 0)),
                    ("count", &1u32.to_le_bytes()),
                ],
                &pairs,
            ));
        }
        // Patch index_pos in the bag header (after its length, the op field, the name).
        let h = &bag[header_at..];
        let at = h
            .windows(10)
            .position(|w| w == b"index_pos=")
            .expect("index_pos field")
            + header_at
            + 10;
        bag[at..at + 8].copy_from_slice(&index_pos.to_le_bytes());
    }
    bag
}

#[test]
fn ros1_pointcloud2_in_every_chunk_compression() {
    let dir = tempfile::tempdir().unwrap();
    for compression in ["none", "lz4", "bz2"] {
        for indexed in [true, false] {
            let path = dir.path().join(format!("{compression}_{indexed}.bag"));
            std::fs::write(&path, ros1_bag(compression, 3, 4, indexed)).unwrap();
            let source = startrack::io::open(&path, &OpenOptions::default()).unwrap();
            let d: BTreeMap<String, String> = source.describe().into_iter().collect();
            assert_eq!(d["frames"], "12", "{compression} {indexed}");
            assert_eq!(
                d["point fields"],
                "x:FLOAT64@0 y:FLOAT64@8 z:FLOAT64@16 intensity:FLOAT32@24 (point_step 28)"
            );
            let frames: Vec<Frame> = source.map(|f| f.unwrap()).collect();
            assert_eq!(frames.len(), 12);
            for (i, f) in frames.iter().enumerate() {
                assert_eq!(f.cloud.points, vec![[i as f32, 1.0, -2.0]]);
                assert_eq!(f.stamp_s, 500.0 + i as f64 + 0.25);
            }
        }
    }
}

#[test]
fn depth_images_with_camera_info_from_a_bag() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("depth.mcap");
    let file = std::fs::File::create(&path).unwrap();
    let mut w = mcap::Writer::new(std::io::BufWriter::new(file)).unwrap();
    let img_schema = w
        .add_schema("sensor_msgs/msg/Image", "ros2msg", b"")
        .unwrap();
    let info_schema = w
        .add_schema("sensor_msgs/msg/CameraInfo", "ros2msg", b"")
        .unwrap();
    let img = w
        .add_channel(
            img_schema,
            "/camera/depth/image_rect_raw",
            "cdr",
            &BTreeMap::new(),
        )
        .unwrap();
    let color = w
        .add_channel(
            img_schema,
            "/camera/color/image_raw",
            "cdr",
            &BTreeMap::new(),
        )
        .unwrap();
    let info = w
        .add_channel(
            info_schema,
            "/camera/depth/camera_info",
            "cdr",
            &BTreeMap::new(),
        )
        .unwrap();
    let image = |stamp: f64, depth_mm: &[u16]| {
        let mut e = Encoder::new();
        e.header(stamp, "camera_depth_optical_frame");
        e.u32(2);
        e.u32(3);
        e.string("16UC1");
        e.u8(0);
        e.u32(6);
        e.sequence_len(12);
        for d in depth_mm {
            e.raw(&d.to_le_bytes());
        }
        e.as_bytes().to_vec()
    };
    let mut camera_info = Encoder::new();
    camera_info.header(0.0, "camera_depth_optical_frame");
    camera_info.u32(2);
    camera_info.u32(3);
    camera_info.string("plumb_bob");
    camera_info.sequence_len(5);
    for _ in 0..5 {
        camera_info.f64(0.0);
    }
    for k in [2.0, 0.0, 1.0, 0.0, 4.0, 0.5, 0.0, 0.0, 1.0] {
        camera_info.f64(k);
    }
    for _ in 0..21 {
        camera_info.f64(0.0);
    }
    camera_info.u32(0);
    camera_info.u32(0);
    for _ in 0..4 {
        camera_info.u32(0);
    }
    camera_info.bool(false);
    let msg = |ch: u16, t: u64, data: &[u8], w: &mut mcap::Writer<_>| {
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header, data).unwrap();
    };
    let depth = [1000u16, 0, 2000, 500, 500, 0];
    msg(img, 1, &image(1.0, &depth), &mut w); // before any camera info: skipped
    msg(info, 2, camera_info.as_bytes(), &mut w);
    msg(color, 3, &image(2.0, &depth), &mut w);
    msg(img, 4, &image(3.0, &depth), &mut w);
    w.finish().unwrap();
    drop(w);
    let source = startrack::io::open(&path, &OpenOptions::default()).unwrap();
    let mut source = source;
    let frames: Vec<Frame> = source.by_ref().map(|f| f.unwrap()).collect();
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].stamp_s, 3.0);
    assert_eq!(
        frames[0].cloud.points,
        vec![
            [-0.5, -0.125, 1.0],
            [1.0, -0.25, 2.0],
            [-0.25, 0.0625, 0.5],
            [0.0, 0.0625, 0.5]
        ]
    );
    assert_eq!(frames[0].cloud.organized, Some((3, 2)));
    let d: BTreeMap<String, String> = source
        .describe()
        .into_iter()
        .filter(|(k, _)| k != "topic")
        .collect();
    assert_eq!(d["topic read"], "/camera/depth/image_rect_raw");
    assert_eq!(d["camera info topic"], "/camera/depth/camera_info");
    assert_eq!(d["skipped"], "1 depth images before the first CameraInfo");
}

#[test]
fn depth_png_directory_deprojects_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (4u32, 3u32);
    for (i, scale) in [(0, 1u16), (1, 2)] {
        let file = std::fs::File::create(dir.path().join(format!("depth_{i:04}.png"))).unwrap();
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        let mut writer = enc.write_header().unwrap();
        let mut data = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let mm: u16 = if (u, v) == (1, 1) {
                    0
                } else {
                    (1000 + 250 * u as u16 + 100 * v as u16) * scale
                };
                data.extend_from_slice(&mm.to_be_bytes());
            }
        }
        writer.write_image_data(&data).unwrap();
    }
    std::fs::write(
        dir.path().join("camera_info.yaml"),
        "image_width: 4\nimage_height: 3\ncamera_name: depth\ncamera_matrix:\n  rows: 3\n  cols: 3\n  \
         data: [2.0, 0, 1.5, 0, 4.0, 1.0, 0, 0, 1]\ndistortion_model: plumb_bob\n\
         distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("timestamps.csv"),
        "file,stamp_s\ndepth_0000.png,10.5\ndepth_0001.png,10.6\n",
    )
    .unwrap();
    let source = startrack::io::open(dir.path(), &OpenOptions::default()).unwrap();
    let d: BTreeMap<String, String> = source.describe().into_iter().collect();
    assert_eq!(d["frames"], "2");
    assert_eq!(d["intrinsics"], "4x3 fx 2 fy 4 cx 1.5 cy 1");
    assert_eq!(d["time span"], "10.500000000 .. 10.600000000 s (0.100 s)");
    let frames = read_all(dir.path(), &OpenOptions::default()).unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[0].stamp_s, 10.5);
    assert_eq!(frames[1].stamp_s, 10.6);
    let c = &frames[0].cloud;
    assert_eq!(c.organized, Some((4, 3)));
    assert_eq!(c.len(), 11);
    // Pixel (u=0, v=0): z = 1.0, x = (0 - 1.5) / 2, y = (0 - 1) / 4.
    assert_eq!(c.points[0], [-0.75, -0.25, 1.0]);
    // Pixel (u=3, v=2): z = 1.95, x = 1.5 z / 2, y = 1 z / 4.
    let z = 1.95f64;
    assert_eq!(
        c.points[10],
        [(0.75 * z) as f32, (0.25 * z) as f32, z as f32]
    );
    assert_eq!(frames[1].cloud.points[0], [-1.5, -0.5, 2.0]);
}

// ---------------------------------------------------------------------------------------------
// Damaged files

/// Reads everything a damaged copy offers; returns the errors (Display) met. Panics propagate.
fn exercise(path: &Path) -> Vec<String> {
    let mut errors = Vec::new();
    match open_bag(path) {
        Ok(Some(mut store)) => {
            if let Err(e) = all_messages(store.as_mut()) {
                errors.push(e.to_string());
            }
        }
        Ok(None) => {}
        Err(e) => errors.push(e.to_string()),
    }
    match startrack::io::open(path, &OpenOptions::default()) {
        Ok(mut source) => {
            let _ = source.describe();
            for f in source.by_ref().take(100_000) {
                if let Err(e) = f {
                    errors.push(e.to_string());
                }
            }
            let _ = source.describe();
        }
        Err(e) => errors.push(e.to_string()),
    }
    errors
}

fn mutate_file(original: &Path, seed: u64) {
    let bytes = std::fs::read(original).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let name = original.file_name().unwrap();
    let copy = dir.path().join(name);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut lengths: Vec<usize> = (0..24).map(|k| bytes.len() * k / 24).collect();
    lengths.extend([1, 8, 13, 20, 64, 100, 4096, 4200, bytes.len() - 1]);
    lengths.extend((0..12).map(|_| rng.random_range(0..bytes.len())));
    let mut cases: Vec<(String, Vec<u8>)> = lengths
        .into_iter()
        .filter(|&n| n < bytes.len())
        .map(|n| (format!("truncated to {n}"), bytes[..n].to_vec()))
        .collect();
    for m in 0..24 {
        let mut b = bytes.clone();
        let flips = 1 + m % 6;
        let mut at = Vec::new();
        for _ in 0..flips {
            // Half the flips in the first 4 KiB (headers, lengths), half anywhere.
            let i = if m % 2 == 0 {
                rng.random_range(0..bytes.len().min(4096))
            } else {
                rng.random_range(0..bytes.len())
            };
            b[i] ^= 1 << rng.random_range(0..8);
            at.push(i);
        }
        cases.push((format!("bytes flipped at {at:?}"), b));
    }
    for (what, b) in cases {
        std::fs::write(&copy, &b).unwrap();
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| exercise(&copy)));
        let errors = result.unwrap_or_else(|_| panic!("{}: {what}: panicked", original.display()));
        if std::env::var_os("SHOW_ERRORS").is_some() {
            for e in &errors {
                println!("{what}: {e}");
            }
        }
        for e in &errors {
            assert!(
                e.contains(copy.to_str().unwrap()),
                "{}: {what}: error does not name the file: {e}",
                original.display()
            );
        }
        if what.starts_with("truncated") && name.to_str().unwrap().ends_with(".bag") {
            assert!(
                !errors.is_empty(),
                "{}: {what}: no error",
                original.display()
            );
        }
    }
}

#[test]
fn damaged_real_files_give_errors_never_panics() {
    let files = [
        "rosbag2/talker_mcap/talker.mcap",
        "rosbag2/talker_sqlite3/talker.db3",
        "rosbags-rs/test_bag_mcap/test_bag_mcap.mcap",
        "rosbags-rs/test_bag_sqlite3/test_bag_sqlite3.db3",
        "ros1/example.bag",
        "ros1/example-lz4.bag",
        "ros1/example-bz2.bag",
        "blickfeld/dump.bfpc",
    ];
    for (seed, f) in files.iter().enumerate() {
        mutate_file(&realdata(f), seed as u64);
    }
}

#[test]
fn truncated_recordings_end_with_an_error_naming_the_place() {
    let dir = tempfile::tempdir().unwrap();
    for f in ["blickfeld/dump.bfpc", "ros1/example-lz4.bag"] {
        let bytes = std::fs::read(realdata(f)).unwrap();
        let name = Path::new(f).file_name().unwrap();
        let copy = dir.path().join(name);
        std::fs::write(&copy, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let errors = exercise(&copy);
        assert!(!errors.is_empty(), "{f}");
        for e in errors.iter().filter(|e| !e.contains("no PointCloud2")) {
            assert!(
                e.contains("byte") || e.contains("message"),
                "{f}: error without a place: {e}"
            );
        }
    }
    // The bfpc reader yields the complete frames before the cut.
    let bytes = std::fs::read(realdata("blickfeld/dump.bfpc")).unwrap();
    let copy = dir.path().join("half.bfpc");
    std::fs::write(&copy, &bytes[..bytes.len() / 2]).unwrap();
    let mut source = startrack::io::open(&copy, &OpenOptions::default()).unwrap();
    let mut good = 0;
    let err = loop {
        match source.next() {
            Some(Ok(_)) => good += 1,
            Some(Err(e)) => break e,
            None => panic!("no error"),
        }
    };
    assert!((3..7).contains(&good), "{good}");
    assert!(err.to_string().contains("half.bfpc"));
}

#[test]
fn hostile_length_fields_are_refused_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    // ROS 1: a record header claiming 4 GiB.
    let mut bag = b"#ROSBAG V2.0\n".to_vec();
    bag.extend_from_slice(&0xffff_fff0u32.to_le_bytes());
    bag.extend_from_slice(&[0u8; 64]);
    let p = dir.path().join("hostile.bag");
    std::fs::write(&p, &bag).unwrap();
    let e = exercise(&p);
    assert!(
        e.iter().any(|e| e.contains("exceeds the 64 bytes left")),
        "{e:?}"
    );
    // ROS 1: a chunk whose stated size is 4 GiB.
    let mut bag = ros1_bag("lz4", 1, 1, false);
    let at = bag.windows(5).position(|w| w == b"size=").unwrap() + 5;
    bag[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    std::fs::write(&p, &bag).unwrap();
    let e = exercise(&p);
    assert!(
        e.iter()
            .any(|e| e.contains("decompresses to") || e.contains("exceeds the limit")),
        "{e:?}"
    );
    // bfpc: a message length of 2^40 inside a valid gzip stream.
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&[0x02, 0x08, 0x01, 0x80, 0x80, 0x80, 0x80, 0x80, 0x20])
        .unwrap();
    let p = dir.path().join("hostile.bfpc");
    std::fs::write(&p, gz.finish().unwrap()).unwrap();
    let e = exercise(&p);
    assert!(e.iter().any(|e| e.contains("exceeds the limit")), "{e:?}");
    // MCAP: a record claiming 2^40 bytes after the magic.
    let mut m = b"\x89MCAP0\r\n".to_vec();
    m.push(0x01);
    m.extend_from_slice(&(1u64 << 40).to_le_bytes());
    m.extend_from_slice(&[0u8; 32]);
    let p = dir.path().join("hostile.mcap");
    std::fs::write(&p, &m).unwrap();
    let e = exercise(&p);
    assert!(
        !e.is_empty() && e.iter().all(|e| e.contains("hostile.mcap")),
        "{e:?}"
    );
    assert!(e.iter().any(|e| e.contains("1099511627776")), "{e:?}");
    // PointCloud2: width × height far beyond the data.
    let mut e = Encoder::new();
    e.header(1.0, "x");
    e.u32(1 << 20);
    e.u32(1 << 20);
    e.sequence_len(3);
    for (name, off) in [("x", 0), ("y", 4), ("z", 8)] {
        e.string(name);
        e.u32(off);
        e.u8(7);
        e.u32(1);
    }
    e.bool(false);
    e.u32(12);
    e.u32(12 << 20);
    e.sequence_len(12);
    e.raw(&[0; 12]);
    e.bool(true);
    let msg = startrack::internals::io::pointcloud2::PointCloud2::parse(
        e.as_bytes(),
        startrack::internals::io::cdr::Encoding::Cdr,
    )
    .unwrap();
    let err = msg.decode_into(&mut PointCloud::default()).unwrap_err();
    assert!(err.what.contains("data holds 12 bytes"), "{err}");
}

#[test]
fn db3_writer_round_trips_through_sqlite_and_reader() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.db3");
    let mut rec = startrack::io::Db3Recorder::create(&path).unwrap();
    for i in 0..4 {
        let stamp = 7.0 + i as f64 * 0.5;
        rec.write_cloud("/points", "lidar", stamp, &test_cloud(i, 20 + i))
            .unwrap();
        rec.write_odometry("/truth", "floor", stamp, &OdometryData::default())
            .unwrap();
        rec.write_polygon("/contour", "floor", stamp, &[[0.0, 1.0], [2.0, 3.0]])
            .unwrap();
    }
    rec.finish().unwrap();
    let conn = rusqlite::Connection::open(&path).unwrap();
    let n: i64 = conn
        .query_row("SELECT COUNT(*) FROM messages", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n, 12);
    let def: String = conn
        .query_row(
            "SELECT encoded_message_definition FROM message_definitions WHERE topic_type = 'nav_msgs/msg/Odometry'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert!(def.contains("MSG: geometry_msgs/PoseWithCovariance"));
    let frames = read_all(&path, &OpenOptions::default()).unwrap();
    assert_eq!(frames.len(), 4);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.cloud, test_cloud(i, 20 + i));
        assert_eq!(f.stamp_s, 7.0 + i as f64 * 0.5);
    }
    let store = open_bag(&path).unwrap().unwrap();
    let t = topic_table(store.as_ref());
    assert_eq!(
        t["/contour"],
        ("geometry_msgs/msg/PolygonStamped".into(), Some(4))
    );
}

#[test]
fn split_rosbag2_directories_read_their_files_in_order() {
    let dir = tempfile::tempdir().unwrap();
    for (k, name) in ["run_0.mcap", "run_1.mcap"].iter().enumerate() {
        let mut rec = McapRecorder::create(&dir.path().join(name)).unwrap();
        for i in 0..3 {
            let n = k * 3 + i;
            rec.write_cloud("/points", "lidar", n as f64, &test_cloud(n, 10))
                .unwrap();
        }
        rec.finish().unwrap();
    }
    std::fs::write(
        dir.path().join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  \
         relative_file_paths:\n    - run_0.mcap\n    - run_1.mcap\n  compression_format: \"\"\n  \
         compression_mode: \"\"\n",
    )
    .unwrap();
    let source = startrack::io::open(dir.path(), &OpenOptions::default()).unwrap();
    let d: BTreeMap<String, String> = source
        .describe()
        .into_iter()
        .filter(|(k, _)| k != "topic" && k != "storage file")
        .collect();
    assert_eq!(d["format"], "rosbag2 MCAP (2 files)");
    assert_eq!(d["frames"], "6");
    let frames: Vec<Frame> = source.map(|f| f.unwrap()).collect();
    assert_eq!(frames.len(), 6);
    for (n, f) in frames.iter().enumerate() {
        assert_eq!(f.stamp_s, n as f64);
        assert_eq!(f.cloud, test_cloud(n, 10));
    }
    // A listed file that is missing is an error naming it.
    std::fs::remove_file(dir.path().join("run_1.mcap")).unwrap();
    let err = read_all(dir.path(), &OpenOptions::default()).unwrap_err();
    assert!(err.to_string().contains("run_1.mcap"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// librealsense's layout: the real D435 `.bag`, and the same layout written as rosbag2

const RS_BAG: &str = "realsense/single_depth_color_640x480.bag";
const RS_DEPTH: &str = "/device_0/sensor_0/Depth_0/image/data";

fn describe_map(source: &dyn startrack::io::FrameSource) -> BTreeMap<String, String> {
    source
        .describe()
        .into_iter()
        .filter(|(k, _)| k != "topic" && k != "storage file")
        .collect()
}

#[test]
fn realsense_bag_reads_its_depth_stream_with_intrinsics_and_depth_unit() {
    let path = realdata(RS_BAG);
    let mut source = startrack::io::open(&path, &OpenOptions::default()).unwrap();
    let d = describe_map(source.as_ref());
    assert_eq!(d["topic read"], RS_DEPTH);
    assert_eq!(d["frames"], "2");
    assert_eq!(d["point fields"], "depth image 640x480 mono16");
    assert_eq!(
        d["intrinsics"],
        "640x480 fx 390.4315 fy 390.4315 cx 331.3879 cy 242.1873"
    );
    assert_eq!(
        d["depth unit"],
        "0.001 m per step (from /device_0/sensor_0/option/Depth Units/value)"
    );
    assert_eq!(
        d["camera info topic"],
        "/device_0/sensor_0/Depth_0/info/camera_info"
    );
    assert!(
        d["extrinsics"].starts_with("/device_0/sensor_0/Depth_0/tf/0: translation 0.000000"),
        "{}",
        d["extrinsics"]
    );
    let frames: Vec<Frame> = source.by_ref().map(|f| f.unwrap()).collect();
    assert_eq!(frames.len(), 2);
    // Stamped from the image header (the device clock, ms), not the bag's time from record start.
    assert!(
        (frames[0].stamp_s - 360.815089).abs() < 1e-6,
        "{}",
        frames[0].stamp_s
    );
    assert!(
        (frames[1].stamp_s - 360.981765).abs() < 1e-6,
        "{}",
        frames[1].stamp_s
    );
    for f in &frames {
        assert_eq!(f.cloud.organized, Some((640, 480)));
        assert!(
            (280_000..295_000).contains(&f.cloud.len()),
            "{}",
            f.cloud.len()
        );
        let (lo, hi) = f
            .cloud
            .points
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[2]), b.max(p[2])));
        assert!(
            (0.3..0.4).contains(&lo) && (3.0..3.5).contains(&hi),
            "{lo} {hi}"
        );
    }
    let d = describe_map(source.as_ref());
    assert_eq!(
        d["stamps"],
        "message header stamp for 2 frames, bag receive time for 0 (header stamp zero)"
    );
    // --topic names the stream as librealsense does, or its image topic.
    for topic in ["/device_0/sensor_0/Depth_0", RS_DEPTH] {
        let options = OpenOptions {
            topic: Some(topic.into()),
            ..Default::default()
        };
        let again = read_all(&path, &options).unwrap();
        assert_eq!(again.len(), 2, "{topic}");
        assert_eq!(again[1].cloud, frames[1].cloud, "{topic}");
    }
    // The colour stream is an image but not depth: refused by its encoding, naming file and message.
    let options = OpenOptions {
        topic: Some("/device_0/sensor_1/Color_0".into()),
        ..Default::default()
    };
    let err = read_all(&path, &options).unwrap_err().to_string();
    assert!(
        err.contains("single_depth_color_640x480.bag") && err.contains("not a depth encoding"),
        "{err}"
    );
}

/// ROS 1 serialization of the librealsense message types → CDR, as `ros2 bag convert` would
/// (`None` for types the test leaves out).
fn ros1_to_cdr(type_name: &str, data: &[u8]) -> Option<Vec<u8>> {
    let mut d = Decoder::ros1(data);
    let mut e = Encoder::new();
    let header = |d: &mut Decoder, e: &mut Encoder| {
        d.u32().unwrap();
        let (sec, nsec) = (d.u32().unwrap(), d.u32().unwrap());
        e.i32(sec as i32);
        e.u32(nsec);
        e.string(d.string().unwrap());
    };
    match type_name {
        "sensor_msgs/Image" => {
            header(&mut d, &mut e);
            e.u32(d.u32().unwrap());
            e.u32(d.u32().unwrap());
            e.string(d.string().unwrap());
            e.u8(d.u8().unwrap());
            e.u32(d.u32().unwrap());
            let px = d.byte_sequence().unwrap();
            e.sequence_len(px.len());
            e.raw(px);
        }
        "sensor_msgs/CameraInfo" => {
            header(&mut d, &mut e);
            e.u32(d.u32().unwrap());
            e.u32(d.u32().unwrap());
            e.string(d.string().unwrap());
            let n = d.sequence_len(8).unwrap();
            e.sequence_len(n);
            for _ in 0..n + 9 + 9 + 12 {
                e.f64(d.f64().unwrap());
            }
            for _ in 0..6 {
                e.u32(d.u32().unwrap());
            }
            e.bool(d.u8().unwrap() != 0);
        }
        "std_msgs/Float32" => e.f32(d.f32().unwrap()),
        "geometry_msgs/Transform" => {
            for _ in 0..7 {
                e.f64(d.f64().unwrap());
            }
        }
        "std_msgs/String" => e.string(d.string().unwrap()),
        "diagnostic_msgs/KeyValue" => {
            e.string(d.string().unwrap());
            e.string(d.string().unwrap());
        }
        _ => return None,
    }
    assert_eq!(d.remaining(), 0, "{type_name}");
    Some(e.as_bytes().to_vec())
}

/// Writes the real librealsense bag's messages as a rosbag2 file (`.mcap` or `.db3` by extension),
/// topic names kept, types spelt the ROS 2 way; `depth_units` overrides the Depth Units value.
fn realsense_as_rosbag2(out: &Path, depth_units: Option<f32>) {
    let mut store = open_bag(&realdata(RS_BAG)).unwrap().unwrap();
    let mut mcap = (out.extension().unwrap() == "mcap").then(|| McapRecorder::create(out).unwrap());
    let mut db3 = (out.extension().unwrap() == "db3")
        .then(|| startrack::io::Db3Recorder::create(out).unwrap());
    let wanted = vec![true; store.topics().len()];
    let mut msg = RawMessage::default();
    while store.next_message(&wanted, &mut msg).unwrap() {
        let t = store.topics()[msg.topic].clone();
        let Some(mut cdr) = ros1_to_cdr(&t.type_name, &msg.data) else {
            continue;
        };
        if let (Some(u), true) = (depth_units, t.name.ends_with("Depth Units/value")) {
            cdr[4..8].copy_from_slice(&u.to_le_bytes());
        }
        let ros2_type = t.type_name.replacen('/', "/msg/", 1);
        if let Some(w) = mcap.as_mut() {
            w.write_serialized(&t.name, &ros2_type, "", msg.log_time_ns, &cdr)
                .unwrap();
        }
        if let Some(w) = db3.as_mut() {
            w.write_serialized(&t.name, &ros2_type, "", msg.log_time_ns, &cdr)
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

#[test]
fn librealsense_layout_as_rosbag2_reads_like_the_ros1_bag() {
    let dir = tempfile::tempdir().unwrap();
    let original = read_all(&realdata(RS_BAG), &OpenOptions::default()).unwrap();
    for name in ["rs.mcap", "rs.db3"] {
        let path = dir.path().join(name);
        realsense_as_rosbag2(&path, None);
        let source = startrack::io::open(&path, &OpenOptions::default()).unwrap();
        let d = describe_map(source.as_ref());
        assert_eq!(d["topic read"], RS_DEPTH, "{name}");
        assert_eq!(d["frames"], "2", "{name}");
        assert_eq!(
            d["intrinsics"],
            "640x480 fx 390.4315 fy 390.4315 cx 331.3879 cy 242.1873"
        );
        assert!(d["depth unit"].starts_with("0.001 m per step"), "{name}");
        let frames: Vec<Frame> = source.map(|f| f.unwrap()).collect();
        assert_eq!(frames, original, "{name}");
    }
    // The Depth Units option is applied: half the unit, half the coordinates (exact in binary).
    let path = dir.path().join("half.mcap");
    realsense_as_rosbag2(&path, Some(0.0005));
    let frames = read_all(&path, &OpenOptions::default()).unwrap();
    assert_eq!(frames.len(), 2);
    for (f, o) in frames.iter().zip(&original) {
        assert_eq!(f.stamp_s, o.stamp_s);
        assert_eq!(f.cloud.len(), o.cloud.len());
        for (p, q) in f.cloud.points.iter().zip(&o.cloud.points) {
            assert_eq!(*p, [q[0] / 2.0, q[1] / 2.0, q[2] / 2.0]);
        }
    }
}

#[test]
fn damaged_realsense_bags_give_errors_never_panics() {
    mutate_file(&realdata(RS_BAG), 11);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rs.mcap");
    realsense_as_rosbag2(&path, None);
    mutate_file(&path, 12);
    // A Depth Units value that is no depth scale is an error naming file, message and topic.
    let path = dir.path().join("bad_units.db3");
    realsense_as_rosbag2(&path, Some(-1.0));
    let err = read_all(&path, &OpenOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("bad_units.db3")
            && err.contains("message id")
            && err.contains("Depth Units/value")
            && err.contains("not a depth scale"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn a_bag_without_a_usable_topic_gets_a_short_readable_error() {
    // The rosbags-rs bag: 94 topics, its one cloud hidden by naming a topic that is not there.
    for (rel, options) in [
        (
            "rosbags-rs/test_bag_mcap",
            OpenOptions {
                topic: Some("/nope".into()),
                ..Default::default()
            },
        ),
        ("rosbag2/talker_sqlite3", OpenOptions::default()),
    ] {
        let err = read_all(&realdata(rel), &options).unwrap_err().to_string();
        let lines: Vec<&str> = err.lines().collect();
        assert!((2..=12).contains(&lines.len()), "{err}");
        assert!(lines.iter().all(|l| l.chars().count() <= 300), "{err}");
        assert!(lines[0].contains(" topics"), "{err}");
        assert!(lines[1..].iter().all(|l| l.starts_with("  ")), "{err}");
    }
    let err = read_all(
        &realdata("rosbags-rs/test_bag_sqlite3"),
        &OpenOptions {
            topic: Some("/nope".into()),
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.lines()
            .next()
            .unwrap()
            .ends_with("the bag has 94 topics:"),
        "{err}"
    );
    // The image and cloud topics are the likeliest candidates, so they are listed first.
    let first_two: Vec<&str> = err.lines().skip(1).take(2).collect();
    assert!(first_two[0].contains("(sensor_msgs/msg/Image)"), "{err}");
    assert!(
        first_two[1].contains("(sensor_msgs/msg/PointCloud2)"),
        "{err}"
    );
    assert!(
        err.ends_with("... and 84 more (`startrack info` lists them all)"),
        "{err}"
    );
}
