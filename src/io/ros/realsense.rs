//! librealsense's topic layout inside a bag: the RealSense Viewer's and `rs-record`'s `.bag` files.
//!
//! Takes a bag's topic list; gives its depth streams, each with the topics that describe it. The
//! layout follows librealsense `doc/record-and-playback.md` ("RealSense file format", file version
//! 2 and later): every stream lives under `/device_<d>/sensor_<s>/<StreamType>_<k>/`, with its
//! frames on `image/data` (`sensor_msgs/Image`), its intrinsics on `info/camera_info`
//! (`sensor_msgs/CameraInfo`) and its extrinsics on `tf/<group>` (`geometry_msgs/Transform`); the
//! sensor's options are `std_msgs/Float32` values on `/device_<d>/sensor_<s>/option/<name>/value`,
//! among them `Depth Units` (metres per 16-bit depth step; `Depth_Units` in files written by newer
//! librealsense, `src/media/ros/ros_file_format.h`). A bag converted to rosbag2 keeps the
//! topic names, so the same rules read both. Colour, infrared, metadata and IMU topics are not
//! depth streams and are left alone. See `docs/recordings.md` for the layout in full.

use super::bag::TopicInfo;
use super::cdr::{DecodeError, Decoder, Encoding};

/// One librealsense stream that carries images: its topics as indices into the bag's topic list.
#[derive(Debug, Clone, PartialEq)]
pub struct Stream {
    /// `/device_0/sensor_0/Depth_0`.
    pub prefix: String,
    /// `Depth`, `Color`, `Infrared`, ...
    pub stream_type: String,
    /// `.../image/data`.
    pub image: usize,
    /// `.../info/camera_info`, when the bag has it.
    pub camera_info: Option<usize>,
    /// The sensor's `option/Depth Units/value`, when the bag has it.
    pub depth_units: Option<usize>,
    /// The first `.../tf/<group>` topic (group 0 when present), when the bag has one.
    pub extrinsics: Option<usize>,
}

/// The stream extrinsics of a `tf/<group>` topic: the stream's pose in the group's reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extrinsics {
    pub translation_m: [f64; 3],
    /// Quaternion (x, y, z, w).
    pub rotation_xyzw: [f64; 4],
}

/// Splits `/device_<d>/sensor_<s>/<Type>_<k>/image/data` into (sensor prefix, stream prefix, type).
fn split_image_topic(name: &str) -> Option<(&str, &str, &str)> {
    let stream = name.strip_suffix("/image/data")?;
    let (sensor, stream_dir) = stream.rsplit_once('/')?;
    let (device, sensor_dir) = sensor.rsplit_once('/')?;
    let device_dir = device.strip_prefix('/')?;
    let numbered = |s: &str, prefix: &str| {
        s.strip_prefix(prefix)
            .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
    };
    if !numbered(device_dir, "device_") || !numbered(sensor_dir, "sensor_") {
        return None;
    }
    let (stream_type, index) = stream_dir.rsplit_once('_')?;
    if stream_type.is_empty() || index.is_empty() || !index.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((sensor, stream, stream_type))
}

fn short_type_is(t: &TopicInfo, short: &str) -> bool {
    t.short_type() == short
}

/// The stream whose `image/data` topic is `topics[image]`, `None` when that topic is not in the
/// librealsense layout.
pub fn stream_of(topics: &[TopicInfo], image: usize) -> Option<Stream> {
    let (sensor, prefix, stream_type) = split_image_topic(&topics.get(image)?.name)?;
    let find = |name: &str, ty: &str| {
        topics
            .iter()
            .position(|t| t.name == name && short_type_is(t, ty))
    };
    let tf_prefix = format!("{prefix}/tf/");
    let mut tfs: Vec<(usize, &str)> = topics
        .iter()
        .enumerate()
        .filter_map(|(i, t)| {
            t.name
                .strip_prefix(&tf_prefix)
                .filter(|_| short_type_is(t, "geometry_msgs/Transform"))
                .map(|group| (i, group))
        })
        .collect();
    // Group 0 first (the reference the D400 streams are given against), then by name.
    tfs.sort_by_key(|&(_, g)| (g != "0", g.to_string()));
    Some(Stream {
        prefix: prefix.to_string(),
        stream_type: stream_type.to_string(),
        image,
        camera_info: find(
            &format!("{prefix}/info/camera_info"),
            "sensor_msgs/CameraInfo",
        ),
        // Older librealsense wrote the option name with its space, newer with `_` for the space.
        depth_units: find(
            &format!("{sensor}/option/Depth Units/value"),
            "std_msgs/Float32",
        )
        .or_else(|| {
            find(
                &format!("{sensor}/option/Depth_Units/value"),
                "std_msgs/Float32",
            )
        }),
        extrinsics: tfs.first().map(|&(i, _)| i),
    })
}

/// Whether `topics[image]` is the `image/data` topic of a librealsense depth stream.
pub fn is_depth_stream(topics: &[TopicInfo], image: usize) -> bool {
    topics
        .get(image)
        .and_then(|t| split_image_topic(&t.name))
        .is_some_and(|(_, _, ty)| ty == "Depth")
}

/// The `image/data` topic of the stream named by its prefix (`/device_0/sensor_0/Depth_0`, with or
/// without a trailing `/`), so `--topic` can name a stream as librealsense does.
pub fn image_topic_of_prefix(topics: &[TopicInfo], prefix: &str) -> Option<usize> {
    let want = format!("{}/image/data", prefix.trim_end_matches('/'));
    topics
        .iter()
        .position(|t| t.name == want && split_image_topic(&t.name).is_some())
}

/// The value of a `std_msgs/Float32` `Depth Units` message: metres per depth step.
pub fn parse_depth_units(bytes: &[u8], encoding: Encoding) -> Result<f64, DecodeError> {
    let mut d = Decoder::new(bytes, encoding)?;
    let at = d.position();
    let v = f64::from(d.f32()?);
    // A depth step between a micrometre and a metre; anything else is not a depth scale.
    if !(1e-6..=1.0).contains(&v) {
        return Err(DecodeError {
            at,
            what: format!("Depth Units {v} is not a depth scale in metres (1e-6 ..= 1)"),
        });
    }
    Ok(v)
}

/// A `geometry_msgs/Transform`: translation (x, y, z), rotation (x, y, z, w).
pub fn parse_extrinsics(bytes: &[u8], encoding: Encoding) -> Result<Extrinsics, DecodeError> {
    let mut d = Decoder::new(bytes, encoding)?;
    let mut v = [0.0; 7];
    for x in &mut v {
        *x = d.f64()?;
    }
    Ok(Extrinsics {
        translation_m: [v[0], v[1], v[2]],
        rotation_xyzw: [v[3], v[4], v[5], v[6]],
    })
}

impl std::fmt::Display for Extrinsics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [x, y, z] = self.translation_m;
        let [qx, qy, qz, qw] = self.rotation_xyzw;
        write!(
            f,
            "translation {x:.6} {y:.6} {z:.6} m, rotation xyzw {qx:.6} {qy:.6} {qz:.6} {qw:.6}"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ros::cdr::Encoder;

    fn topic(name: &str, ty: &str) -> TopicInfo {
        TopicInfo {
            name: name.into(),
            type_name: ty.into(),
            encoding: Some(Encoding::Ros1),
            message_count: Some(1),
        }
    }

    #[test]
    fn names_outside_the_layout_are_not_streams() {
        for name in [
            "",
            "/image/data",
            "/camera/depth/image/data",
            "/device_/sensor_0/Depth_0/image/data",
            "/device_0/sensor_x/Depth_0/image/data",
            "/device_0/sensor_0/Depth/image/data",
            "/device_0/sensor_0/Depth_0/image/metadata",
            "device_0/sensor_0/Depth_0/image/data",
        ] {
            assert_eq!(split_image_topic(name), None, "{name}");
        }
        assert_eq!(
            split_image_topic("/device_0/sensor_12/Infrared_2/image/data"),
            Some((
                "/device_0/sensor_12",
                "/device_0/sensor_12/Infrared_2",
                "Infrared"
            ))
        );
    }

    #[test]
    fn a_depth_stream_finds_its_info_units_and_group_0_extrinsics() {
        let topics = vec![
            topic("/device_0/sensor_0/Depth_0/tf/1", "geometry_msgs/Transform"),
            topic("/device_0/sensor_0/Depth_0/tf/0", "geometry_msgs/Transform"),
            topic("/device_0/sensor_0/Depth_0/image/data", "sensor_msgs/Image"),
            topic(
                "/device_0/sensor_0/Depth_0/info/camera_info",
                "sensor_msgs/CameraInfo",
            ),
            topic(
                "/device_0/sensor_0/option/Depth Units/value",
                "std_msgs/Float32",
            ),
            topic(
                "/device_0/sensor_1/Color_0/image/data",
                "sensor_msgs/msg/Image",
            ),
            topic("/device_1/sensor_0/Depth_0/image/data", "sensor_msgs/Image"),
            topic(
                "/device_1/sensor_0/option/Depth_Units/value",
                "std_msgs/msg/Float32",
            ),
        ];
        let s = stream_of(&topics, 2).unwrap();
        assert_eq!(s.prefix, "/device_0/sensor_0/Depth_0");
        assert_eq!(s.stream_type, "Depth");
        assert_eq!(
            (s.camera_info, s.depth_units, s.extrinsics),
            (Some(3), Some(4), Some(1))
        );
        assert!(is_depth_stream(&topics, 2));
        assert!(!is_depth_stream(&topics, 5));
        let colour = stream_of(&topics, 5).unwrap();
        assert_eq!((colour.camera_info, colour.depth_units), (None, None));
        assert_eq!(stream_of(&topics, 6).unwrap().depth_units, Some(7));
        assert_eq!(
            image_topic_of_prefix(&topics, "/device_0/sensor_0/Depth_0/"),
            Some(2)
        );
        assert_eq!(image_topic_of_prefix(&topics, "/device_0/sensor_0"), None);
    }

    #[test]
    fn depth_units_out_of_range_and_short_messages_are_errors() {
        let float32 = |v: f32| {
            let mut e = Encoder::new();
            e.f32(v);
            e.as_bytes().to_vec()
        };
        assert_eq!(
            parse_depth_units(&float32(0.001), Encoding::Cdr).unwrap(),
            f64::from(0.001f32)
        );
        for bad in [0.0, -0.001, 2.0, f32::NAN] {
            let e = parse_depth_units(&float32(bad), Encoding::Cdr).unwrap_err();
            assert!(e.what.contains("not a depth scale"), "{e}");
        }
        assert!(parse_depth_units(&[0, 1, 0, 0, 1], Encoding::Cdr).is_err());
        assert!(parse_extrinsics(&[0; 55], Encoding::Ros1).is_err());
        let mut raw = Vec::new();
        for v in [0.1f64, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
            raw.extend_from_slice(&v.to_le_bytes());
        }
        let x = parse_extrinsics(&raw, Encoding::Ros1).unwrap();
        assert_eq!(x.translation_m, [0.1, 0.0, 0.0]);
        assert_eq!(x.rotation_xyzw, [0.0, 0.0, 0.0, 1.0]);
    }
}
