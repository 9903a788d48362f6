//! One recorder interface over the rosbag2 storages startrack writes, MCAP ([`McapRecorder`]) and
//! SQLite `.db3` ([`Db3Recorder`]): a storage provides topic registration and the writing of one
//! message's CDR bytes; the messages ([`super::msgs`]) are encoded here, once, for both.
//!
//! [`McapRecorder`]: super::mcap_write::McapRecorder
//! [`Db3Recorder`]: super::db3_write::Db3Recorder

use super::cdr::Encoder;
use super::msgs::{self, MessageType, OdometryData, stamp_ns};
use super::pointcloud2;
use crate::cloud::PointCloud;

/// Writes a rosbag2 recording message by message.
///
/// ```no_run
/// use startrack::io::{McapRecorder, OdometryData, Recorder};
/// let mut rec = McapRecorder::create(std::path::Path::new("run.mcap"))?;
/// let cloud = startrack::PointCloud::from_points(vec![[0.0, 1.0, 0.0]]);
/// rec.write_cloud("/points", "lidar", 0.1, &cloud)?;
/// rec.write_odometry("/truth", "floor", 0.1, &OdometryData::default())?;
/// rec.finish()?;
/// # Ok::<(), startrack::io::McapWriteError>(())
/// ```
pub trait Recorder {
    /// A writing error, naming the file.
    type Error;
    /// The storage's handle of a registered topic.
    type TopicId: Copy;

    /// The id of `topic` carrying `type_name`, registering the topic (and, once per type, its
    /// `ros2msg` definition) on first use.
    fn topic(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &dyn Fn() -> String,
    ) -> Result<Self::TopicId, Self::Error>;

    /// Writes one message's CDR bytes on `topic` at receive time `time_ns`.
    fn write_bytes(
        &mut self,
        topic: Self::TopicId,
        time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), Self::Error>;

    /// The recorder's reusable encoder.
    fn encoder(&mut self) -> &mut Encoder;

    /// Completes the file (summary, commit) and closes it.
    fn finish(self) -> Result<(), Self::Error>
    where
        Self: Sized;

    /// Writes `cloud` as a `sensor_msgs/msg/PointCloud2` on `topic` (x y z FLOAT32, plus `label`
    /// UINT8 when the cloud has labels), unorganized, in `frame_id`.
    fn write_cloud(
        &mut self,
        topic: &str,
        frame_id: &str,
        stamp_s: f64,
        cloud: &PointCloud,
    ) -> Result<(), Self::Error> {
        write_encoded(self, topic, &msgs::POINTCLOUD2, stamp_s, |e| {
            pointcloud2::encode_cdr(e, stamp_s, frame_id, cloud);
        })
    }

    /// Writes a `nav_msgs/msg/Odometry` on `topic`: pose (x, y, 0) with the heading as a yaw
    /// quaternion, twist (body-frame vx, vy, yaw rate) and the position covariance when given.
    fn write_odometry(
        &mut self,
        topic: &str,
        frame_id: &str,
        stamp_s: f64,
        odom: &OdometryData,
    ) -> Result<(), Self::Error> {
        write_encoded(self, topic, &msgs::ODOMETRY, stamp_s, |e| {
            msgs::encode_odometry(e, stamp_s, frame_id, odom);
        })
    }

    /// Writes a `geometry_msgs/msg/PolygonStamped` on `topic`: the polygon's (x, y) vertices at z = 0.
    fn write_polygon(
        &mut self,
        topic: &str,
        frame_id: &str,
        stamp_s: f64,
        polygon_m: &[[f64; 2]],
    ) -> Result<(), Self::Error> {
        write_encoded(self, topic, &msgs::POLYGON_STAMPED, stamp_s, |e| {
            msgs::encode_polygon(e, stamp_s, frame_id, polygon_m);
        })
    }

    /// Writes a 16-bit depth image (millimetres, 0 invalid) as a `sensor_msgs/msg/Image` on
    /// `topic`, rows of `width` pixels, encoding `16UC1`.
    fn write_depth_image(
        &mut self,
        topic: &str,
        frame_id: &str,
        stamp_s: f64,
        width: u32,
        depth_mm: &[u16],
    ) -> Result<(), Self::Error> {
        write_encoded(self, topic, &msgs::IMAGE, stamp_s, |e| {
            msgs::encode_depth_image(e, stamp_s, frame_id, width, depth_mm);
        })
    }

    /// Writes a `sensor_msgs/msg/CameraInfo` on `topic`: a rectified pinhole camera of `size`
    /// (width, height) with intrinsics `[fx, fy, cx, cy]`, pixels.
    fn write_camera_info(
        &mut self,
        topic: &str,
        frame_id: &str,
        stamp_s: f64,
        size: (u32, u32),
        intrinsics: [f64; 4],
    ) -> Result<(), Self::Error> {
        write_encoded(self, topic, &msgs::CAMERA_INFO, stamp_s, |e| {
            msgs::encode_camera_info(e, stamp_s, frame_id, size, intrinsics);
        })
    }

    /// Writes a message serialized elsewhere (CDR bytes) on `topic` at receive time `log_time_ns`,
    /// for types this recorder has no encoder for; `definition` is the schema text (may be empty).
    fn write_serialized(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &str,
        log_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), Self::Error> {
        let id = self.topic(topic, type_name, &|| definition.to_string())?;
        self.write_bytes(id, log_time_ns, cdr)
    }
}

/// Encodes one message with the recorder's encoder and writes it at the stamp's time.
fn write_encoded<R: Recorder + ?Sized>(
    recorder: &mut R,
    topic: &str,
    message: &MessageType,
    stamp_s: f64,
    encode: impl FnOnce(&mut Encoder),
) -> Result<(), R::Error> {
    let id = recorder.topic(topic, message.name, &message.definition)?;
    let mut encoder = std::mem::take(recorder.encoder());
    encode(&mut encoder);
    let result = recorder.write_bytes(id, stamp_ns(stamp_s), encoder.as_bytes());
    *recorder.encoder() = encoder;
    result
}
