//! Poses of a robot from a recording or a CSV file: a time series of 2-D poses, for odometry as ground
//! truth (docs/recordings.md, "Odometry as ground truth").
//!
//! Takes a path and a [`PoseQuery`] (the topic, or for `/tf` the parent and child frames); gives the
//! poses (stamp, x, y, yaw) sorted by stamp. From any bag startrack reads (rosbag2 MCAP or SQLite,
//! compressed or not, ROS 1 `.bag`): `nav_msgs/Odometry`, `geometry_msgs/PoseStamped`,
//! `geometry_msgs/PoseWithCovarianceStamped` (ROS 2 CDR or ROS 1 serialisation) and
//! `tf2_msgs/TFMessage` (the transforms from one named frame to another, not chained). Yaw is the
//! rotation about z of the orientation quaternion; the stamp is the header's, or the bag's receive
//! time where the header stamp is zero. From a CSV: a header naming `stamp_s`, `x_m`, `y_m` and
//! optionally `heading_rad` (any order, other columns ignored, so the simulator's truth.csv reads too).
//! Messages are streamed; what is kept is 32 bytes per pose, never more poses than messages read.

use std::path::{Path, PathBuf};

use super::ReadError;
use super::ros::bag::{MessageStore, RawMessage, TopicInfo};
use super::ros::cdr::{DecodeError, Decoder, Encoding};

/// One pose in its own frame (the odometry frame for `/odom`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    pub stamp_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    /// `None` when the source has no orientation (a CSV without `heading_rad`).
    pub heading_rad: Option<f64>,
}

/// What to read from a recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoseQuery {
    /// The topic (`/odom`); for a CSV file, must be `None`.
    pub topic: Option<String>,
    /// For `tf2_msgs/TFMessage` topics: the transform's parent frame (`header.frame_id`) and child
    /// frame (`child_frame_id`), both required there. For `nav_msgs/Odometry` topics `child_frame`
    /// alone picks the messages of one body (`child_frame_id`), required when the topic has several.
    pub frame: Option<String>,
    pub child_frame: Option<String>,
}

/// The poses read and where they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSeries {
    /// Sorted by stamp.
    pub poses: Vec<Pose2>,
    /// `topic /odom (nav_msgs/msg/Odometry) of FILE`, `FILE (CSV)`.
    pub source: String,
    /// The frame the poses are in (the header's `frame_id` of the first message), when known.
    pub frame_id: Option<String>,
    /// Poses whose stamp came from the bag's receive time (header stamp zero).
    pub receive_stamps: usize,
}

/// A pose source that cannot be read, naming the file and the topic, line or message.
#[derive(Debug, thiserror::Error)]
pub enum PoseError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error(
        "{path}: not a recording startrack reads (rosbag2, .mcap, .db3, ROS 1 .bag) nor a .csv"
    )]
    NotARecording { path: PathBuf },
    #[error("{path}: a recording needs --truth-topic (pose topics: {candidates})")]
    NoTopicGiven { path: PathBuf, candidates: String },
    #[error("{path}: no topic `{topic}` (pose topics: {candidates}; {count} topics in all)")]
    NoSuchTopic {
        path: PathBuf,
        topic: String,
        candidates: String,
        count: usize,
    },
    #[error(
        "{path}: topic `{topic}` is {type_name}; expected nav_msgs/Odometry, geometry_msgs/PoseStamped, geometry_msgs/PoseWithCovarianceStamped or tf2_msgs/TFMessage"
    )]
    WrongType {
        path: PathBuf,
        topic: String,
        type_name: String,
    },
    #[error("{path}: topic `{topic}`: {what}")]
    Topic {
        path: PathBuf,
        topic: String,
        what: String,
    },
    #[error("{path}: {at}: {what}")]
    Malformed {
        path: PathBuf,
        at: String,
        what: String,
    },
}

/// The message types read, by their short names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PoseType {
    Odometry,
    PoseStamped,
    PoseWithCovarianceStamped,
    Tf,
}

fn pose_type(t: &TopicInfo) -> Option<PoseType> {
    match t.short_type().as_str() {
        "nav_msgs/Odometry" => Some(PoseType::Odometry),
        "geometry_msgs/PoseStamped" => Some(PoseType::PoseStamped),
        "geometry_msgs/PoseWithCovarianceStamped" => Some(PoseType::PoseWithCovarianceStamped),
        "tf2_msgs/TFMessage" => Some(PoseType::Tf),
        _ => None,
    }
}

/// The bag's pose topics on one line: at most 8, then a count of the rest.
fn candidates(topics: &[TopicInfo]) -> String {
    let found: Vec<String> = topics
        .iter()
        .filter(|t| pose_type(t).is_some())
        .map(|t| format!("{} ({})", t.name, t.short_type()))
        .collect();
    if found.is_empty() {
        return "none".into();
    }
    let mut text = found[..found.len().min(8)].join(", ");
    if found.len() > 8 {
        text.push_str(&format!(", and {} more", found.len() - 8));
    }
    text
}

/// Whether `path` opens as a bag (rosbag2 or ROS 1) that [`read_poses`] could read topics from.
pub fn is_recording(path: &Path) -> bool {
    super::ros::open_bag(path).ok().flatten().is_some()
}

/// Reads the poses at `path`: a `.csv` file, else a recording's topic `query.topic`.
pub fn read_poses(path: &Path, query: &PoseQuery) -> Result<PoseSeries, PoseError> {
    let is_csv = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if is_csv {
        if let Some(topic) = &query.topic {
            return Err(PoseError::Topic {
                path: path.to_path_buf(),
                topic: topic.clone(),
                what: "a CSV file has no topics".into(),
            });
        }
        let file = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
        return read_csv(file, path);
    }
    let store = super::ros::open_bag(path)?.ok_or_else(|| PoseError::NotARecording {
        path: path.to_path_buf(),
    })?;
    read_store(store, query)
}

/// Reads the poses of `query.topic` from an open bag.
pub fn read_store(
    mut store: Box<dyn MessageStore>,
    query: &PoseQuery,
) -> Result<PoseSeries, PoseError> {
    let path = store.path().to_path_buf();
    let topics = store.topics();
    let Some(name) = &query.topic else {
        return Err(PoseError::NoTopicGiven {
            path,
            candidates: candidates(topics),
        });
    };
    let Some(index) = topics.iter().position(|t| &t.name == name) else {
        return Err(PoseError::NoSuchTopic {
            path,
            topic: name.clone(),
            candidates: candidates(topics),
            count: topics.len(),
        });
    };
    let topic = &topics[index];
    let topic_error = |what: String| PoseError::Topic {
        path: path.clone(),
        topic: name.clone(),
        what,
    };
    let kind = pose_type(topic).ok_or_else(|| PoseError::WrongType {
        path: path.clone(),
        topic: name.clone(),
        type_name: topic.type_name.clone(),
    })?;
    let encoding = topic.encoding.ok_or_else(|| {
        topic_error("its message encoding is neither cdr nor ros1 (not read)".into())
    })?;
    let tf_frames = match (kind, &query.frame, &query.child_frame) {
        (PoseType::Tf, Some(f), Some(c)) => Some((f.clone(), c.clone())),
        (PoseType::Tf, _, _) => {
            return Err(topic_error(
                "a tf2_msgs/TFMessage topic needs --truth-frame and --truth-child-frame".into(),
            ));
        }
        (_, None, None) => None,
        (PoseType::Odometry, None, Some(_)) => None,
        _ => {
            return Err(topic_error(format!(
                "--truth-frame/--truth-child-frame apply to tf2_msgs/TFMessage topics (and \
                 --truth-child-frame alone to nav_msgs/Odometry), not {}",
                topic.type_name
            )));
        }
    };
    // An Odometry topic may carry several bodies (the simulator's /truth with several robots), told
    // apart by child_frame_id: one is chosen, and mixing them is an error.
    let odometry_child = (kind == PoseType::Odometry)
        .then(|| query.child_frame.clone())
        .flatten();
    let mut children: std::collections::BTreeSet<String> = std::collections::BTreeSet::new();
    let source = format!("topic {name} ({}) of {}", topic.type_name, path.display());
    let mut wanted = vec![false; topics.len()];
    wanted[index] = true;
    let mut msg = RawMessage::default();
    let mut series = PoseSeries {
        poses: Vec::new(),
        source,
        frame_id: None,
        receive_stamps: 0,
    };
    let mut messages = 0usize;
    while store.next_message(&wanted, &mut msg)? {
        messages += 1;
        let malformed = |e: DecodeError| PoseError::Malformed {
            path: store.path().to_path_buf(),
            at: format!("{} ({name}), message byte {}", msg.at, e.at),
            what: e.what,
        };
        let mut d = Decoder::new(&msg.data, encoding).map_err(malformed)?;
        let found = match &tf_frames {
            None => {
                let (pose, child) = decode_pose(&mut d, kind).map_err(malformed)?;
                match (&odometry_child, child) {
                    (Some(want), Some(child)) if *want != child => None,
                    (_, child) => {
                        if children.len() < 64 {
                            children.extend(child);
                        }
                        Some(pose)
                    }
                }
            }
            Some((parent, child)) => decode_tf(&mut d, parent, child).map_err(malformed)?,
        };
        let Some((stamp_ns, frame_id, x, y, yaw)) = found else {
            continue;
        };
        let stamp_s = if stamp_ns != 0 {
            stamp_ns as f64 / 1e9
        } else {
            series.receive_stamps += 1;
            msg.log_time_ns as f64 / 1e9
        };
        if series.frame_id.is_none() {
            series.frame_id = Some(frame_id);
        }
        series.poses.push(Pose2 {
            stamp_s,
            x_m: x,
            y_m: y,
            heading_rad: Some(yaw),
        });
    }
    if series.poses.is_empty() {
        let what = match (&tf_frames, &odometry_child) {
            (Some((p, c)), _) => format!("no transform from `{p}` to `{c}` in {messages} messages"),
            (None, Some(c)) => {
                format!("no Odometry with child_frame_id `{c}` in {messages} messages")
            }
            (None, None) => "no messages".into(),
        };
        return Err(topic_error(what));
    }
    if odometry_child.is_none() && children.len() > 1 {
        let list: Vec<&str> = children.iter().map(String::as_str).collect();
        return Err(topic_error(format!(
            "its Odometry messages are of {} bodies (child_frame_id {}): choose one with \
             --truth-child-frame",
            list.len(),
            list.join(", ")
        )));
    }
    series.poses.sort_by(|a, b| a.stamp_s.total_cmp(&b.stamp_s));
    Ok(series)
}

/// (stamp ns, frame_id, x, y, yaw) of one pose message.
type Decoded = (i64, String, f64, f64, f64);

/// A `std_msgs/Header`, then for Odometry the child frame (returned), then a `geometry_msgs/Pose`.
fn decode_pose(d: &mut Decoder, kind: PoseType) -> Result<(Decoded, Option<String>), DecodeError> {
    let (stamp_ns, frame_id) = d.header()?;
    let frame_id = frame_id.to_string();
    let child = if kind == PoseType::Odometry {
        Some(d.string()?.to_string())
    } else {
        None
    };
    let (x, y, yaw) = planar(d)?;
    Ok(((stamp_ns, frame_id, x, y, yaw), child))
}

/// The first transform of a `tf2_msgs/TFMessage` from `parent` to `child`, if any.
fn decode_tf(d: &mut Decoder, parent: &str, child: &str) -> Result<Option<Decoded>, DecodeError> {
    // A TransformStamped takes at least 4 (seq, ROS 1) + 8 + 4 + 4 + 7 × 8 bytes.
    let n = d.sequence_len(68)?;
    let mut found = None;
    for _ in 0..n {
        let (stamp_ns, frame_id) = d.header()?;
        let child_id = d.string()?;
        let (x, y, yaw) = planar(d)?;
        // tf frame names are written with and without a leading `/` (ROS 1 habit).
        let same = |a: &str, b: &str| a.trim_start_matches('/') == b.trim_start_matches('/');
        if found.is_none() && same(frame_id, parent) && same(child_id, child) {
            found = Some((stamp_ns, frame_id.to_string(), x, y, yaw));
        }
    }
    Ok(found)
}

/// Position (x, y) and yaw of a `geometry_msgs/Pose` (Point, Quaternion) or `Transform` (Vector3,
/// Quaternion): the same seven doubles.
fn planar(d: &mut Decoder) -> Result<(f64, f64, f64), DecodeError> {
    let at = d.position();
    let mut v = [0.0f64; 7];
    for x in &mut v {
        *x = d.f64()?;
    }
    let [x, y, _z, qx, qy, qz, qw] = v;
    let norm2 = qx * qx + qy * qy + qz * qz + qw * qw;
    if !(v.iter().all(|c| c.is_finite()) && norm2 > 1e-12) {
        return Err(DecodeError {
            at,
            what: format!(
                "pose is not finite or its quaternion is zero: position ({x}, {y}), \
                 quaternion ({qx}, {qy}, {qz}, {qw})"
            ),
        });
    }
    // Rotation about z of the quaternion (ZYX yaw); scale-free, so an unnormalised one reads too.
    let yaw = (2.0 * (qw * qz + qx * qy)).atan2(norm2 - 2.0 * (qy * qy + qz * qz));
    Ok((x, y, yaw))
}

/// Reads a pose CSV (`stamp_s,x_m,y_m[,heading_rad]`, header required) from any reader.
pub fn read_csv<R: std::io::Read>(reader: R, path: &Path) -> Result<PoseSeries, PoseError> {
    let malformed = |at: String, what: String| PoseError::Malformed {
        path: path.to_path_buf(),
        at,
        what,
    };
    let mut r = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(reader);
    let header = r
        .headers()
        .map_err(|e| malformed("line 1".into(), format!("not CSV: {e}")))?
        .clone();
    let column = |name: &str| header.iter().position(|h| h == name);
    let (Some(cs), Some(cx), Some(cy)) = (column("stamp_s"), column("x_m"), column("y_m")) else {
        return Err(malformed(
            "line 1".into(),
            format!(
                "header `{}` does not name stamp_s, x_m and y_m (expected \
                 stamp_s,x_m,y_m[,heading_rad])",
                header.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    };
    let ch = column("heading_rad");
    let mut poses = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        let line = r.position().line();
        match r.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => return Err(malformed(format!("line {line}"), format!("not CSV: {e}"))),
        }
        let line = record.position().map_or(line, |p| p.line());
        let field = |c: usize, name: &str| -> Result<f64, PoseError> {
            let text = record.get(c).unwrap_or("");
            text.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    malformed(
                        format!("line {line}, column {name}"),
                        format!("`{text}` is not a finite number"),
                    )
                })
        };
        let heading_rad = match ch {
            Some(c) if !record.get(c).unwrap_or("").is_empty() => Some(field(c, "heading_rad")?),
            _ => None,
        };
        poses.push(Pose2 {
            stamp_s: field(cs, "stamp_s")?,
            x_m: field(cx, "x_m")?,
            y_m: field(cy, "y_m")?,
            heading_rad,
        });
    }
    if poses.is_empty() {
        return Err(malformed(
            "line 2".into(),
            "no poses after the header".into(),
        ));
    }
    poses.sort_by(|a, b| a.stamp_s.total_cmp(&b.stamp_s));
    Ok(PoseSeries {
        poses,
        source: format!("{} (CSV)", path.display()),
        frame_id: None,
        receive_stamps: 0,
    })
}

/// Decodes one pose message (not a TFMessage) of type `type_name`, for callers holding one message.
pub fn decode_one(data: &[u8], encoding: Encoding, type_name: &str) -> Result<Pose2, DecodeError> {
    let kind = pose_type(&TopicInfo {
        name: String::new(),
        type_name: type_name.to_string(),
        encoding: Some(encoding),
        message_count: None,
    })
    .filter(|k| *k != PoseType::Tf)
    .ok_or_else(|| DecodeError {
        at: 0,
        what: format!("{type_name} is not a pose message type"),
    })?;
    let mut d = Decoder::new(data, encoding)?;
    let ((stamp_ns, _, x, y, yaw), _) = decode_pose(&mut d, kind)?;
    Ok(Pose2 {
        stamp_s: stamp_ns as f64 / 1e9,
        x_m: x,
        y_m: y,
        heading_rad: Some(yaw),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ros::cdr::Encoder;

    /// The ROS 1 form of a `nav_msgs/Odometry` message: header with
    /// `seq`, child frame, pose, zero covariances and twist.
    fn encode_ros1_odometry(
        seq: u32,
        stamp_s: f64,
        frame_id: &str,
        x: f64,
        y: f64,
        yaw: f64,
    ) -> Vec<u8> {
        let mut b = Vec::with_capacity(800);
        let (sec, nsec) = crate::io::ros::cdr::split_stamp(stamp_s);
        b.extend_from_slice(&seq.to_le_bytes());
        b.extend_from_slice(&(sec.max(0) as u32).to_le_bytes());
        b.extend_from_slice(&nsec.to_le_bytes());
        for s in [frame_id, "base_link"] {
            b.extend_from_slice(&(s.len() as u32).to_le_bytes());
            b.extend_from_slice(s.as_bytes());
        }
        let (s, c) = (yaw / 2.0).sin_cos();
        for v in [x, y, 0.0, 0.0, 0.0, s, c] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for _ in 0..(36 + 6 + 36) {
            b.extend_from_slice(&0f64.to_le_bytes());
        }
        b
    }

    fn cdr_pose_stamped(stamp_s: f64, x: f64, y: f64, yaw: f64, covariance: bool) -> Vec<u8> {
        let mut e = Encoder::new();
        e.header(stamp_s, "map");
        let (s, c) = (yaw / 2.0).sin_cos();
        for v in [x, y, 0.5, 0.0, 0.0, s, c] {
            e.f64(v);
        }
        if covariance {
            for _ in 0..36 {
                e.f64(0.0);
            }
        }
        e.as_bytes().to_vec()
    }

    #[test]
    fn pose_messages_decode_to_planar_poses() {
        let b = cdr_pose_stamped(12.5, 1.0, -2.0, 2.0, false);
        let p = decode_one(&b, Encoding::Cdr, "geometry_msgs/msg/PoseStamped").unwrap();
        assert_eq!((p.stamp_s, p.x_m, p.y_m), (12.5, 1.0, -2.0));
        assert!((p.heading_rad.unwrap() - 2.0).abs() < 1e-12);
        let b = cdr_pose_stamped(1.0, 0.0, 0.0, -3.0, true);
        let p = decode_one(&b, Encoding::Cdr, "geometry_msgs/PoseWithCovarianceStamped").unwrap();
        assert!((p.heading_rad.unwrap() + 3.0).abs() < 1e-12);
        let b = encode_ros1_odometry(4, 3.25, "odom", 0.5, 0.25, 1.0);
        let p = decode_one(&b, Encoding::Ros1, "nav_msgs/Odometry").unwrap();
        assert_eq!((p.stamp_s, p.x_m, p.y_m), (3.25, 0.5, 0.25));
        assert!((p.heading_rad.unwrap() - 1.0).abs() < 1e-12);
        // A truncated message and a zero quaternion are errors with the byte.
        assert!(decode_one(&b[..40], Encoding::Ros1, "nav_msgs/Odometry").is_err());
        let mut zero = cdr_pose_stamped(1.0, 0.0, 0.0, 0.0, false);
        let n = zero.len();
        zero[n - 8..].fill(0);
        let e = decode_one(&zero, Encoding::Cdr, "geometry_msgs/PoseStamped").unwrap_err();
        assert!(e.what.contains("quaternion"), "{e}");
    }

    #[test]
    fn csv_reads_by_header_with_optional_heading() {
        let p = Path::new("poses.csv");
        let s = read_csv(&b"x_m,stamp_s,y_m\n1,0.2,2\n3,0.1,4\n"[..], p).unwrap();
        assert_eq!(s.poses.len(), 2);
        assert_eq!(s.poses[0].stamp_s, 0.1);
        assert_eq!(s.poses[0].heading_rad, None);
        let e = read_csv(&b"t,x,y\n1,2,3\n"[..], p).unwrap_err().to_string();
        assert!(
            e.contains("poses.csv: line 1") && e.contains("stamp_s"),
            "{e}"
        );
        let e = read_csv(&b"stamp_s,x_m,y_m,heading_rad\n0,1,2,0\n1,1,nan,0\n"[..], p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3, column y_m"), "{e}");
        assert!(read_csv(&b"stamp_s,x_m,y_m\n"[..], p).is_err());
    }
}
