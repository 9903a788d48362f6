//! Bags of ROS messages (rosbag2 MCAP and SQLite, ROS 1): topic choice and frame decoding, shared by
//! every bag storage.
//!
//! Takes a [`MessageStore`] (a storage that lists its topics and streams raw messages in file order)
//! and the `--topic` option; gives a [`FrameSource`] of the chosen topic's frames, decoded one message
//! at a time: `sensor_msgs/PointCloud2` ([`super::pointcloud2`]) or a depth `sensor_msgs/Image` with its
//! `sensor_msgs/CameraInfo` (`io::depth`). Stamps come from the message header, or from the bag's
//! receive time when the header stamp is zero; `describe()` says which. Without `--topic`, the
//! suitable topics are the PointCloud2 ones and the Image topics named `*depth*` that have a
//! CameraInfo topic (in the same namespace, else the bag's only one); exactly one must exist. When
//! no topic can be read the source still describes the bag, and its first `next()` is the error.

use std::collections::VecDeque;
use std::path::Path;

use super::cdr::{DecodeError, Encoding};
use super::msgs;
use super::pointcloud2::PointCloud2;
use super::realsense::{self, Extrinsics};
use crate::cloud::{Frame, PointCloud};
use crate::io::depth::{CameraModel, DepthImage};
use crate::io::{FrameSource, OpenOptions, ReadError};

/// One topic (ROS 1: one connection merged by topic name) of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    pub name: String,
    /// The type as the bag spells it (`sensor_msgs/msg/PointCloud2` or `sensor_msgs/PointCloud2`).
    pub type_name: String,
    /// The message encoding; `None` when it is neither CDR nor ROS 1 (the topic is listed, not read).
    pub encoding: Option<Encoding>,
    /// Messages on the topic, when the storage's index says.
    pub message_count: Option<u64>,
}

impl TopicInfo {
    /// The type without the ROS 2 `/msg/` part: `sensor_msgs/PointCloud2`.
    pub fn short_type(&self) -> String {
        self.type_name.replacen("/msg/", "/", 1)
    }
}

/// A message read from a store: its topic (index into [`MessageStore::topics`]), the bag's receive
/// time, and its serialized bytes (a buffer reused from message to message).
#[derive(Debug, Default, Clone)]
pub struct RawMessage {
    pub topic: usize,
    pub log_time_ns: u64,
    /// Where the message is, for errors: `message 17`, `chunk at byte 4096, record 3`.
    pub at: String,
    pub data: Vec<u8>,
}

/// A bag storage read in file order; `Send`, as the frame sources built on it are.
pub trait MessageStore: Send {
    /// The file being read.
    fn path(&self) -> &Path;
    /// `rosbag2 (MCAP)`, `ROS 1 bag v2.0`, ...
    fn format(&self) -> String;
    /// Every topic of the bag.
    fn topics(&self) -> &[TopicInfo];
    /// First and last receive time (ns), when known without reading the messages.
    fn time_span_ns(&self) -> Option<(u64, u64)>;
    /// Further `key: value` lines for `describe()` (compression, chunks, ...).
    fn details(&self) -> Vec<(String, String)> {
        Vec::new()
    }
    /// Reads the next message whose topic is marked in `wanted` into `msg`; `false` at the end.
    fn next_message(&mut self, wanted: &[bool], msg: &mut RawMessage) -> Result<bool, ReadError>;
}

/// What the chosen topic holds.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Cloud {
        topic: usize,
    },
    Depth {
        image: usize,
        info: usize,
        /// librealsense's `Depth Units` option topic and the stream's extrinsics topic.
        units: Option<usize>,
        tf: Option<usize>,
    },
    /// No topic can be read; `pending` says why.
    Unusable,
}

/// Frames of one topic of a bag.
pub struct BagSource {
    store: Box<dyn MessageStore>,
    kind: Kind,
    wanted: Vec<bool>,
    msg: RawMessage,
    /// Messages read at open to learn where stamps come from (the first frame message, and for a
    /// librealsense stream at most one more image read past to its extrinsics); returned first.
    ahead: VecDeque<RawMessage>,
    /// An error met while reading ahead, returned once the messages before it are.
    deferred: Option<ReadError>,
    camera: Option<CameraModel>,
    /// Metres per 16-bit depth step, once the bag's `Depth Units` option has been read.
    depth_unit_m: Option<f64>,
    extrinsics: Option<Extrinsics>,
    images_before_depth_units: u64,
    frames: u64,
    header_stamps: u64,
    receive_stamps: u64,
    images_before_camera_info: u64,
    dropped_points: u64,
    fields: Option<String>,
    /// Where the first message's point times come from (`PointCloud2::times_summary`).
    times: Option<String>,
    first_stamp_zero: bool,
    /// An error to return from the first `next()`, and its text for `describe()`.
    pending: Option<ReadError>,
    unusable: Option<String>,
    done: bool,
}

fn is_pointcloud2(t: &TopicInfo) -> bool {
    msgs::POINTCLOUD2.is_type_of(t)
}

/// A message of `store` that does not decode: the error names the file, the message's place and
/// topic, and the byte inside the message where decoding failed.
pub(super) fn message_error(
    store: &dyn MessageStore,
    msg: &RawMessage,
    e: DecodeError,
) -> ReadError {
    ReadError::malformed(
        store.path(),
        format!(
            "{} ({}), message byte {}",
            msg.at,
            store.topics()[msg.topic].name,
            e.at
        ),
        e.what,
    )
}

pub(super) fn is_image(t: &TopicInfo) -> bool {
    msgs::IMAGE.is_type_of(t)
}

fn is_camera_info(t: &TopicInfo) -> bool {
    msgs::CAMERA_INFO.is_type_of(t)
}

fn namespace(topic: &str) -> &str {
    topic.rsplit_once('/').map_or("", |(ns, _)| ns)
}

/// The CameraInfo topic for an Image topic: the stream's `info/camera_info` in librealsense's layout,
/// else the one in the same namespace, else the only one.
pub(super) fn camera_info_for(topics: &[TopicInfo], image: usize) -> Option<usize> {
    if let Some(info) = realsense::stream_of(topics, image).and_then(|s| s.camera_info) {
        return Some(info);
    }
    let ns = namespace(&topics[image].name);
    let infos: Vec<usize> = (0..topics.len())
        .filter(|&i| is_camera_info(&topics[i]))
        .collect();
    infos
        .iter()
        .copied()
        .find(|&i| namespace(&topics[i].name) == ns)
        .or_else(|| (infos.len() == 1).then(|| infos[0]))
}

/// The depth topic kind of an Image topic, with librealsense's option and extrinsics topics.
fn depth_kind(topics: &[TopicInfo], image: usize) -> Option<Kind> {
    let info = camera_info_for(topics, image)?;
    let stream = realsense::stream_of(topics, image);
    Some(Kind::Depth {
        image,
        info,
        units: stream.as_ref().and_then(|s| s.depth_units),
        tf: stream.as_ref().and_then(|s| s.extrinsics),
    })
}

impl BagSource {
    /// Chooses the topic (`options.topic`, else the only suitable one).
    fn select(store: &dyn MessageStore, options: &OpenOptions) -> Result<Kind, ReadError> {
        let path = store.path().to_path_buf();
        let topics = store.topics();
        let input_error = |what: String| ReadError::Input {
            path: path.clone(),
            what,
        };
        let kind_of = |i: usize, explicit: bool| -> Option<Kind> {
            let t = &topics[i];
            if is_pointcloud2(t) {
                Some(Kind::Cloud { topic: i })
            } else if is_image(t)
                && (explicit || t.name.contains("depth") || realsense::is_depth_stream(topics, i))
            {
                depth_kind(topics, i)
            } else {
                None
            }
        };
        if let Some(name) = &options.topic {
            let i = topics
                .iter()
                .position(|t| &t.name == name)
                .or_else(|| realsense::image_topic_of_prefix(topics, name))
                .ok_or_else(|| {
                    input_error(super::topic_list::summary(
                        &format!("no topic `{name}`"),
                        topics,
                    ))
                })?;
            let kind = kind_of(i, true).ok_or_else(|| {
                input_error(format!(
                    "topic `{name}` ({}) is neither sensor_msgs PointCloud2 nor an Image with a \
                     CameraInfo topic",
                    topics[i].type_name
                ))
            })?;
            Self::check_encoding(store, kind)?;
            Ok(kind)
        } else {
            let suitable: Vec<Kind> = (0..topics.len())
                .filter_map(|i| kind_of(i, false))
                .collect();
            match suitable.as_slice() {
                [k] => {
                    Self::check_encoding(store, *k)?;
                    Ok(*k)
                }
                [] => Err(input_error(super::topic_list::summary(
                    "no PointCloud2 or depth Image topic (wanted: sensor_msgs/PointCloud2, or a \
                     sensor_msgs/Image named *depth* or a librealsense Depth_N stream, with a \
                     CameraInfo)",
                    topics,
                ))),
                several => {
                    let names: Vec<&str> = several
                        .iter()
                        .map(|k| match *k {
                            Kind::Cloud { topic } => topics[topic].name.as_str(),
                            Kind::Depth { image, .. } => topics[image].name.as_str(),
                            Kind::Unusable => "",
                        })
                        .collect();
                    Err(input_error(super::topic_list::several(&names)))
                }
            }
        }
    }

    fn wanted_of(kind: Kind, n: usize) -> Vec<bool> {
        let mut wanted = vec![false; n];
        match kind {
            Kind::Cloud { topic } => wanted[topic] = true,
            Kind::Depth {
                image,
                info,
                units,
                tf,
            } => {
                for t in [Some(image), Some(info), units, tf].into_iter().flatten() {
                    wanted[t] = true;
                }
            }
            Kind::Unusable => {}
        }
        wanted
    }

    fn check_encoding(store: &dyn MessageStore, kind: Kind) -> Result<(), ReadError> {
        let wanted = Self::wanted_of(kind, store.topics().len());
        for (i, t) in store.topics().iter().enumerate() {
            if wanted[i] && t.encoding.is_none() {
                return Err(ReadError::Unsupported {
                    path: store.path().to_path_buf(),
                    what: format!(
                        "topic {} has a message encoding other than cdr/ros1",
                        t.name
                    ),
                });
            }
        }
        Ok(())
    }

    /// Opens the chosen topic and reads its first message. When no topic can be read (none or
    /// several suitable, a bad first message), the source still describes the bag and its first
    /// `next()` returns that error.
    pub fn open(store: Box<dyn MessageStore>, options: &OpenOptions) -> Self {
        let (kind, pending) = match Self::select(store.as_ref(), options) {
            Ok(k) => (k, None),
            Err(e) => (Kind::Unusable, Some(e)),
        };
        let wanted = Self::wanted_of(kind, store.topics().len());
        let mut source = Self {
            store,
            kind,
            wanted,
            msg: RawMessage::default(),
            ahead: VecDeque::new(),
            deferred: None,
            camera: None,
            depth_unit_m: None,
            extrinsics: None,
            images_before_depth_units: 0,
            frames: 0,
            header_stamps: 0,
            receive_stamps: 0,
            images_before_camera_info: 0,
            dropped_points: 0,
            fields: None,
            times: None,
            first_stamp_zero: false,
            unusable: pending.as_ref().map(first_line),
            pending,
            done: false,
        };
        if source.pending.is_none()
            && let Err(e) = source.peek_first()
        {
            source.unusable = Some(first_line(&e));
            source.pending = Some(e);
        }
        source
    }

    /// Reads messages up to the first frame message, so `describe()` knows the stamps and fields.
    fn peek_first(&mut self) -> Result<(), ReadError> {
        loop {
            if !self.store.next_message(&self.wanted, &mut self.msg)? {
                self.done = true;
                return Ok(());
            }
            match self.kind {
                Kind::Cloud { .. } => break,
                Kind::Depth { image, .. } if self.msg.topic == image => break,
                Kind::Depth { .. } => self.update_stream_info()?,
                Kind::Unusable => return Ok(()),
            }
        }
        let (stamp_ns, fields, times) = self.first_message_facts()?;
        self.fields = Some(fields);
        self.times = times;
        self.first_stamp_zero = stamp_ns == 0;
        self.ahead.push_back(std::mem::take(&mut self.msg));
        if let Err(e) = self.read_extrinsics_ahead() {
            self.deferred = Some(e);
        }
        Ok(())
    }

    /// librealsense writes a stream's extrinsics just after its first frame: read on to them, holding
    /// at most one more image, so `describe()` shows them at open. Only once the first image can be
    /// decoded (camera and depth unit known), so reading ahead never changes which frames are read.
    fn read_extrinsics_ahead(&mut self) -> Result<(), ReadError> {
        let Kind::Depth {
            image,
            units,
            tf: Some(_),
            ..
        } = self.kind
        else {
            return Ok(());
        };
        if self.camera.is_none() || (units.is_some() && self.depth_unit_m.is_none()) {
            return Ok(());
        }
        while self.extrinsics.is_none() {
            if !self.store.next_message(&self.wanted, &mut self.msg)? {
                self.done = true;
                break;
            }
            if self.msg.topic == image {
                self.ahead.push_back(std::mem::take(&mut self.msg));
                break;
            }
            self.update_stream_info()?;
        }
        Ok(())
    }

    fn encoding(&self) -> Encoding {
        self.store.topics()[self.msg.topic]
            .encoding
            .expect("topics without an encoding are refused at open")
    }

    fn malformed(&self, e: DecodeError) -> ReadError {
        message_error(self.store.as_ref(), &self.msg, e)
    }

    /// The first message's stamp, its fields and where its point times come from.
    fn first_message_facts(&self) -> Result<(i64, String, Option<String>), ReadError> {
        let enc = self.encoding();
        match self.kind {
            Kind::Cloud { .. } => {
                let m = PointCloud2::parse(&self.msg.data, enc).map_err(|e| self.malformed(e))?;
                Ok((m.stamp_ns, m.fields_summary(), m.times_summary()))
            }
            Kind::Depth { .. } => {
                let m = DepthImage::parse(&self.msg.data, enc).map_err(|e| self.malformed(e))?;
                Ok((
                    m.stamp_ns,
                    format!("depth image {}x{} {}", m.width, m.height, m.encoding),
                    None,
                ))
            }
            Kind::Unusable => Ok((0, String::new(), None)),
        }
    }

    /// Takes in a message of a depth stream's other topics: its CameraInfo, librealsense's
    /// `Depth Units` option or the stream's extrinsics.
    fn update_stream_info(&mut self) -> Result<(), ReadError> {
        let enc = self.encoding();
        let Kind::Depth { units, tf, .. } = self.kind else {
            return Ok(());
        };
        if Some(self.msg.topic) == units {
            let unit =
                realsense::parse_depth_units(&self.msg.data, enc).map_err(|e| self.malformed(e))?;
            self.depth_unit_m = Some(unit);
            if let Some(cam) = self.camera.as_mut() {
                cam.depth_unit_m = unit;
            }
        } else if Some(self.msg.topic) == tf {
            let x =
                realsense::parse_extrinsics(&self.msg.data, enc).map_err(|e| self.malformed(e))?;
            self.extrinsics = Some(x);
        } else {
            let mut cam = CameraModel::parse_camera_info(&self.msg.data, enc)
                .map_err(|e| self.malformed(e))?;
            if let Some(unit) = self.depth_unit_m {
                cam.depth_unit_m = unit;
            }
            self.camera = Some(cam);
        }
        Ok(())
    }

    fn stamp_s(&mut self, header_ns: i64) -> f64 {
        if header_ns != 0 {
            self.header_stamps += 1;
            header_ns as f64 / 1e9
        } else {
            self.receive_stamps += 1;
            self.msg.log_time_ns as f64 / 1e9
        }
    }

    /// Decodes the message in `self.msg` into a frame, `None` when it is not a frame (camera info,
    /// an image before any camera info).
    fn decode(&mut self) -> Result<Option<Frame>, ReadError> {
        if matches!(self.kind, Kind::Unusable) {
            return Ok(None);
        }
        let enc = self.encoding();
        let mut cloud = PointCloud::default();
        match self.kind {
            Kind::Cloud { .. } => {
                let m = PointCloud2::parse(&self.msg.data, enc).map_err(|e| self.malformed(e))?;
                let dropped = m.decode_into(&mut cloud).map_err(|e| self.malformed(e))?;
                self.dropped_points += dropped.non_finite + dropped.zero_invalid;
                let stamp_ns = m.stamp_ns;
                let stamp_s = self.stamp_s(stamp_ns);
                Ok(Some(Frame { stamp_s, cloud }))
            }
            Kind::Depth { image, units, .. } => {
                if self.msg.topic != image {
                    self.update_stream_info()?;
                    return Ok(None);
                }
                if self.camera.is_none() {
                    self.images_before_camera_info += 1;
                    return Ok(None);
                }
                // The bag says which unit its depth is in: an image before that is not guessed at.
                if units.is_some() && self.depth_unit_m.is_none() {
                    self.images_before_depth_units += 1;
                    return Ok(None);
                }
                let m = DepthImage::parse(&self.msg.data, enc).map_err(|e| self.malformed(e))?;
                let cam = self.camera.as_mut().expect("checked just above");
                let dropped = cam.deproject(&m, &mut cloud);
                let dropped = dropped.map_err(|e| self.malformed(e))?;
                self.dropped_points += dropped;
                let stamp_ns = m.stamp_ns;
                let stamp_s = self.stamp_s(stamp_ns);
                Ok(Some(Frame { stamp_s, cloud }))
            }
            Kind::Unusable => Ok(None),
        }
    }
}

impl Iterator for BagSource {
    type Item = Result<Frame, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(e) = self.pending.take() {
            self.done = true;
            return Some(Err(e));
        }
        loop {
            if let Some(m) = self.ahead.pop_front() {
                self.msg = m;
            } else if let Some(e) = self.deferred.take() {
                self.done = true;
                return Some(Err(e));
            } else {
                if self.done {
                    return None;
                }
                match self.store.next_message(&self.wanted, &mut self.msg) {
                    Ok(true) => {}
                    Ok(false) => {
                        self.done = true;
                        return None;
                    }
                    Err(e) => {
                        self.done = true;
                        return Some(Err(e));
                    }
                }
            }
            match self.decode() {
                Ok(Some(frame)) => {
                    self.frames += 1;
                    return Some(Ok(frame));
                }
                Ok(None) => {}
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

impl BagSource {
    /// The intrinsics, depth unit and extrinsics lines of a depth topic, as far as they are known
    /// from the messages read so far (at open: those before the first image).
    fn describe_depth(
        &self,
        units: Option<usize>,
        tf: Option<usize>,
        out: &mut Vec<(String, String)>,
    ) {
        let topics = self.store.topics();
        if let Some(c) = &self.camera {
            out.push((
                "intrinsics".into(),
                format!(
                    "{}x{} fx {} fy {} cx {} cy {}",
                    c.width,
                    c.height,
                    short(c.fx),
                    short(c.fy),
                    short(c.cx),
                    short(c.cy)
                ),
            ));
        }
        let unit = match (self.depth_unit_m, units) {
            // The option is a float32: show it as one (0.001, not 0.0010000000474974513).
            (Some(u), Some(t)) => format!("{} m per step (from {})", u as f32, topics[t].name),
            (None, Some(t)) => format!("not yet read (from {})", topics[t].name),
            (_, None) => "0.001 m per step for 16-bit images (the ROS convention)".into(),
        };
        out.push(("depth unit".into(), unit));
        if let Some(t) = tf {
            let value = self.extrinsics.map_or_else(
                || "not yet read".to_string(),
                |x| format!("{x} (reported; clouds stay in the depth optical frame)"),
            );
            out.push(("extrinsics".into(), format!("{}: {value}", topics[t].name)));
        }
    }
}

/// A pixel quantity to 1e-4 px, without trailing zeros (librealsense stores float32 intrinsics).
fn short(v: f64) -> String {
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The first line of an error's text: `describe()` lists every topic, so a list of candidates under
/// the summary would only repeat it.
fn first_line(e: &ReadError) -> String {
    let text = e.to_string();
    let first = text.lines().next().unwrap_or("");
    match first.strip_suffix(':') {
        Some(summary) if text.contains('\n') => format!("{summary} (listed above)"),
        _ => first.to_string(),
    }
}

impl FrameSource for BagSource {
    fn describe(&self) -> Vec<(String, String)> {
        let topics = self.store.topics();
        let mut out = vec![
            ("format".to_string(), self.store.format()),
            ("file".to_string(), self.store.path().display().to_string()),
        ];
        out.extend(self.store.details());
        for t in topics {
            let count = t
                .message_count
                .map_or_else(|| "? messages".to_string(), |n| format!("{n} messages"));
            out.push((
                "topic".into(),
                format!("{} {} {}", t.name, t.type_name, count),
            ));
        }
        if let Some((a, b)) = self.store.time_span_ns() {
            out.push((
                "time span".into(),
                format!(
                    "{:.9} .. {:.9} s ({:.3} s)",
                    a as f64 * 1e-9,
                    b as f64 * 1e-9,
                    b.saturating_sub(a) as f64 * 1e-9
                ),
            ));
        }
        let (chosen, frames) = match self.kind {
            Kind::Cloud { topic } => (topic, topics[topic].message_count),
            Kind::Depth {
                image,
                info,
                units,
                tf,
            } => {
                if realsense::stream_of(topics, image).is_some() {
                    out.push((
                        "layout".into(),
                        "librealsense (doc/record-and-playback.md), ROS topic names".into(),
                    ));
                }
                out.push(("camera info topic".into(), topics[info].name.clone()));
                self.describe_depth(units, tf, &mut out);
                (image, topics[image].message_count)
            }
            Kind::Unusable => {
                let why = self.unusable.as_deref().unwrap_or("no suitable topic");
                out.push(("topic read".into(), format!("none: {why}")));
                return out;
            }
        };
        out.push(("topic read".into(), topics[chosen].name.clone()));
        if let Some(why) = &self.unusable {
            out.push(("error".into(), why.clone()));
        }
        if let Some(n) = frames {
            out.push(("frames".into(), n.to_string()));
        }
        if let Some(f) = &self.fields {
            out.push(("point fields".into(), f.clone()));
        }
        if let Some(t) = &self.times {
            out.push(("point times".into(), t.clone()));
        }
        let stamps = if self.header_stamps + self.receive_stamps == 0 {
            if self.first_stamp_zero {
                "bag receive time (the first message's header stamp is zero)".to_string()
            } else {
                "message header stamp (bag receive time where a header stamp is zero)".to_string()
            }
        } else {
            format!(
                "message header stamp for {} frames, bag receive time for {} (header stamp zero)",
                self.header_stamps, self.receive_stamps
            )
        };
        out.push(("stamps".into(), stamps));
        if self.images_before_depth_units > 0 {
            out.push((
                "skipped".into(),
                format!(
                    "{} depth images before the first Depth Units value",
                    self.images_before_depth_units
                ),
            ));
        }
        if self.images_before_camera_info > 0 {
            out.push((
                "skipped".into(),
                format!(
                    "{} depth images before the first CameraInfo",
                    self.images_before_camera_info
                ),
            ));
        }
        if self.frames > 0 {
            out.push((
                "dropped points".into(),
                format!(
                    "{} invalid points in {} frames read",
                    self.dropped_points, self.frames
                ),
            ));
        }
        out
    }
}

/// Opens `store` as a [`BagSource`] boxed as a [`FrameSource`].
pub fn open_store(
    store: Box<dyn MessageStore>,
    options: &OpenOptions,
) -> Result<Box<dyn FrameSource>, ReadError> {
    Ok(Box::new(BagSource::open(store, options)))
}

/// The bounds of a hostile length: a record can be no longer than the file, or, once decompressed,
/// than [`MAX_EXPANSION`] times the file (capped at 4 GiB).
pub fn decompressed_limit(file_len: u64) -> u64 {
    file_len
        .saturating_mul(MAX_EXPANSION)
        .clamp(1 << 20, 4 << 30)
}

/// The largest decompressed / compressed ratio accepted: deflate's limit is ~1032, LZ4's ~255;
/// zstd can exceed it only on degenerate input (a recording of all-zero clouds).
pub const MAX_EXPANSION: u64 = 1032;

/// Several storage files of one split rosbag2 bag, read in order, their topics merged by name.
pub struct ChainStore {
    stores: Vec<Box<dyn MessageStore>>,
    topics: Vec<TopicInfo>,
    /// For each store, its topic index → the merged index.
    maps: Vec<Vec<usize>>,
    current: usize,
    local_wanted: Vec<bool>,
}

impl ChainStore {
    /// Chains `stores` (at least one).
    pub fn new(stores: Vec<Box<dyn MessageStore>>) -> Self {
        let mut topics: Vec<TopicInfo> = Vec::new();
        let mut maps = Vec::with_capacity(stores.len());
        for s in &stores {
            let mut map = Vec::with_capacity(s.topics().len());
            for t in s.topics() {
                let i = match topics.iter().position(|g| g.name == t.name) {
                    Some(i) => {
                        let g = &mut topics[i];
                        g.message_count = g.message_count.zip(t.message_count).map(|(a, b)| a + b);
                        i
                    }
                    None => {
                        topics.push(t.clone());
                        topics.len() - 1
                    }
                };
                map.push(i);
            }
            maps.push(map);
        }
        Self {
            stores,
            topics,
            maps,
            current: 0,
            local_wanted: Vec::new(),
        }
    }
}

impl MessageStore for ChainStore {
    fn path(&self) -> &Path {
        self.stores
            .get(self.current)
            .or(self.stores.last())
            .map_or(Path::new(""), |s| s.path())
    }

    fn format(&self) -> String {
        let first = self.stores.first().map_or_else(String::new, |s| s.format());
        format!("{first} ({} files)", self.stores.len())
    }

    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    fn time_span_ns(&self) -> Option<(u64, u64)> {
        self.stores
            .iter()
            .filter_map(|s| s.time_span_ns())
            .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))
    }

    fn details(&self) -> Vec<(String, String)> {
        self.stores
            .iter()
            .map(|s| ("storage file".to_string(), s.path().display().to_string()))
            .collect()
    }

    fn next_message(&mut self, wanted: &[bool], msg: &mut RawMessage) -> Result<bool, ReadError> {
        while self.current < self.stores.len() {
            let map = &self.maps[self.current];
            self.local_wanted.clear();
            self.local_wanted
                .extend(map.iter().map(|&g| wanted.get(g).copied().unwrap_or(false)));
            if self.stores[self.current].next_message(&self.local_wanted, msg)? {
                msg.topic = map[msg.topic];
                return Ok(true);
            }
            self.current += 1;
        }
        Ok(false)
    }
}
