//! A recording's depth stream as its raw messages: each `sensor_msgs/msg/Image` of the depth topic
//! and each `sensor_msgs/msg/CameraInfo` of its camera, in file order, with their header stamps.
//! `startrack replay --camera-info` publishes them as they are recorded, so `serve` decodes the
//! images a camera driver would send rather than clouds made of them.
//!
//! Takes a rosbag2 recording (MCAP or SQLite, CDR messages); the depth topic is chosen as the
//! frame readers choose it (`--topic`, else the only Image named `*depth*` with a CameraInfo).

use std::path::Path;

use super::bag::{MessageStore, RawMessage, camera_info_for, is_image, message_error};
use super::cdr::{Decoder, Encoding};
use crate::io::ReadError;

/// Which of the pair a message is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthMessageKind {
    Image,
    CameraInfo,
}

/// One message of the stream.
#[derive(Debug, Clone, Copy)]
pub struct DepthMessage<'a> {
    pub kind: DepthMessageKind,
    /// The header stamp, ns since the epoch.
    pub stamp_ns: i64,
    /// The CDR bytes, as recorded.
    pub cdr: &'a [u8],
}

/// The depth images and camera infos of a recording, in file order.
pub struct DepthMessages {
    store: Box<dyn MessageStore>,
    wanted: Vec<bool>,
    image: usize,
    info: usize,
    msg: RawMessage,
}

/// Opens the depth stream of the recording at `path`: `topic` names its Image topic, else the
/// only `sensor_msgs/msg/Image` topic named `*depth*` that has a CameraInfo topic.
pub fn open_depth_messages(path: &Path, topic: Option<&str>) -> Result<DepthMessages, ReadError> {
    let input = |what: String| ReadError::Input {
        path: path.to_path_buf(),
        what,
    };
    let store = super::open_bag(path)?.ok_or_else(|| {
        input("not a rosbag2 recording (depth images are replayed from a bag)".to_string())
    })?;
    let topics = store.topics();
    let image = match topic {
        Some(name) => topics
            .iter()
            .position(|t| t.name == name && is_image(t))
            .ok_or_else(|| input(format!("no sensor_msgs/msg/Image topic `{name}`")))?,
        None => {
            let candidates: Vec<usize> = (0..topics.len())
                .filter(|&i| {
                    is_image(&topics[i])
                        && topics[i].name.contains("depth")
                        && camera_info_for(topics, i).is_some()
                })
                .collect();
            match candidates.as_slice() {
                [i] => *i,
                [] => {
                    return Err(input(
                        "no depth image topic (a sensor_msgs/msg/Image named *depth* with a \
                         sensor_msgs/msg/CameraInfo topic)"
                            .to_string(),
                    ));
                }
                several => {
                    let names: Vec<&str> =
                        several.iter().map(|&i| topics[i].name.as_str()).collect();
                    return Err(input(format!(
                        "several depth image topics ({}): choose one with --topic",
                        names.join(", ")
                    )));
                }
            }
        }
    };
    let info = camera_info_for(topics, image).ok_or_else(|| {
        input(format!(
            "no sensor_msgs/msg/CameraInfo topic for {}",
            topics[image].name
        ))
    })?;
    for t in [image, info] {
        if topics[t].encoding != Some(Encoding::Cdr) {
            return Err(ReadError::Unsupported {
                path: path.to_path_buf(),
                what: format!(
                    "topic {} is not CDR: depth messages are replayed as recorded, and only \
                     ROS 2 (CDR) messages can be",
                    topics[t].name
                ),
            });
        }
    }
    let mut wanted = vec![false; topics.len()];
    wanted[image] = true;
    wanted[info] = true;
    Ok(DepthMessages {
        store,
        wanted,
        image,
        info,
        msg: RawMessage::default(),
    })
}

impl DepthMessages {
    /// The Image topic's name.
    pub fn image_topic(&self) -> &str {
        &self.store.topics()[self.image].name
    }

    /// The CameraInfo topic's name.
    pub fn camera_info_topic(&self) -> &str {
        &self.store.topics()[self.info].name
    }

    /// The next message: which one it is, its header stamp (ns) and its CDR bytes; `None` at the
    /// end.
    pub fn next_message(&mut self) -> Result<Option<DepthMessage<'_>>, ReadError> {
        if !self.store.next_message(&self.wanted, &mut self.msg)? {
            return Ok(None);
        }
        let kind = if self.msg.topic == self.image {
            DepthMessageKind::Image
        } else {
            debug_assert_eq!(self.msg.topic, self.info);
            DepthMessageKind::CameraInfo
        };
        let stamp_ns = Decoder::new(&self.msg.data, Encoding::Cdr)
            .and_then(|mut d| d.header().map(|(stamp, _)| stamp))
            .map_err(|e| message_error(self.store.as_ref(), &self.msg, e))?;
        Ok(Some(DepthMessage {
            kind,
            stamp_ns,
            cdr: &self.msg.data,
        }))
    }
}
