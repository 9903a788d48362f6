//! A rosbag2-compatible MCAP writer: point clouds, odometry and contour polygons, frame by frame.
//!
//! Takes clouds ([`PointCloud`]), track or truth states ([`OdometryData`]) and contours (floor-frame
//! polygons) with their stamps; gives an `.mcap` file that `ros2 bag play FILE.mcap`, Foxglove and
//! startrack's own reader accept: profile `ros2`, schema encoding `ros2msg` with the message definition
//! text (dependencies separated by `=` lines, as rosbag2 writes them), message encoding `cdr`
//! (little endian, [`super::cdr::Encoder`]). Messages: `sensor_msgs/msg/PointCloud2`,
//! `nav_msgs/msg/Odometry`, `geometry_msgs/msg/PolygonStamped`. Chunks are zstd-compressed by default.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::cdr::Encoder;
use super::pointcloud2;
use crate::cloud::PointCloud;

/// Topic names startrack writes (docs/design.md, "Files the tool writes": `simulate --format mcap`
/// and `track --mcap`).
pub mod topics {
    /// The simulator's truth, `nav_msgs/msg/Odometry`.
    pub const TRUTH: &str = "/truth";
    /// Each track's state, `nav_msgs/msg/Odometry`.
    pub const TRACK: &str = "/startrack/track";
    /// Each track's contour, `geometry_msgs/msg/PolygonStamped`.
    pub const CONTOUR: &str = "/startrack/contour";
    /// The points, `sensor_msgs/msg/PointCloud2` in the sensor frame.
    pub const POINTS: &str = "/points";
}

/// A writing error, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: writing MCAP: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
}

/// A planar pose and velocity for `nav_msgs/msg/Odometry`.
#[derive(Debug, Clone, PartialEq)]
pub struct OdometryData {
    /// Position in the header frame (the floor frame), metres.
    pub x_m: f64,
    pub y_m: f64,
    /// Heading: the body x axis from the frame's x axis, counter-clockwise.
    pub heading_rad: f64,
    /// Velocity in the header frame; written rotated into the child (body) frame, as ROS requires.
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub yaw_rate_rps: f64,
    /// Position covariance [[pxx, pxy], [pxy, pyy]] in m²; when `None` the covariances are zero.
    pub position_cov_m2: Option<[[f64; 2]; 2]>,
    /// `child_frame_id` (the body frame).
    pub child_frame_id: String,
}

impl Default for OdometryData {
    /// At rest at the origin, heading 0, no covariance, child frame `base_link`.
    fn default() -> Self {
        Self {
            x_m: 0.0,
            y_m: 0.0,
            heading_rad: 0.0,
            vx_mps: 0.0,
            vy_mps: 0.0,
            yaw_rate_rps: 0.0,
            position_cov_m2: None,
            child_frame_id: "base_link".into(),
        }
    }
}

const SEP: &str =
    "================================================================================\n";

const HEADER_DEF: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const TIME_DEF: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// The `ros2msg` definition of `sensor_msgs/msg/PointCloud2` with its dependencies.
pub fn pointcloud2_def() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nPointField[] fields\nbool is_bigendian\n\
         uint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n\
         {SEP}{HEADER_DEF}{SEP}{TIME_DEF}{SEP}MSG: sensor_msgs/PointField\n\
         uint8 INT8 = 1\nuint8 UINT8 = 2\nuint8 INT16 = 3\nuint8 UINT16 = 4\nuint8 INT32 = 5\n\
         uint8 UINT32 = 6\nuint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\n\
         string name\nuint32 offset\nuint8 datatype\nuint32 count\n"
    )
}

/// The `ros2msg` definition of `nav_msgs/msg/Odometry` with its dependencies.
pub fn odometry_def() -> String {
    format!(
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n\
         geometry_msgs/TwistWithCovariance twist\n\
         {SEP}{HEADER_DEF}{SEP}{TIME_DEF}\
         {SEP}MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n\
         {SEP}MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n\
         {SEP}MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n\
         {SEP}MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n\
         {SEP}MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n\
         {SEP}MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular\n\
         {SEP}MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
    )
}

/// The `ros2msg` definition of `geometry_msgs/msg/PolygonStamped` with its dependencies.
pub fn polygon_stamped_def() -> String {
    format!(
        "std_msgs/Header header\nPolygon polygon\n{SEP}{HEADER_DEF}{SEP}{TIME_DEF}\
         {SEP}MSG: geometry_msgs/Polygon\nPoint32[] points\n\
         {SEP}MSG: geometry_msgs/Point32\nfloat32 x\nfloat32 y\nfloat32 z\n"
    )
}

/// Writes an MCAP recording message by message.
///
/// ```no_run
/// use startrack::io::mcap_write::{McapRecorder, OdometryData};
/// let mut rec = McapRecorder::create(std::path::Path::new("run.mcap"))?;
/// let cloud = startrack::PointCloud::from_points(vec![[0.0, 1.0, 0.0]]);
/// rec.write_cloud("/points", "lidar", 0.1, &cloud)?;
/// rec.write_odometry("/truth", "floor", 0.1, &OdometryData::default())?;
/// rec.finish()?;
/// # Ok::<(), startrack::io::mcap_write::WriteError>(())
/// ```
pub struct McapRecorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    sequence: u32,
    encoder: Encoder,
}

impl McapRecorder {
    /// Creates `path` with zstd-compressed chunks.
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        Self::create_with(path, Some(mcap::Compression::Zstd))
    }

    /// Creates `path` with this chunk compression (`None`: uncompressed chunks).
    pub fn create_with(
        path: &Path,
        compression: Option<mcap::Compression>,
    ) -> Result<Self, WriteError> {
        let file = File::create(path).map_err(|source| WriteError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("startrack ", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .create(BufWriter::new(file))
            .map_err(|source| WriteError::Mcap {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: 0,
            encoder: Encoder::new(),
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> WriteError {
        WriteError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn channel(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &dyn Fn() -> String,
    ) -> Result<u16, WriteError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema = match self.schemas.get(type_name) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(type_name, "ros2msg", definition().as_bytes())
                    .map_err(|e| self.mcap_err(e))?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
        let id = self
            .writer
            .add_channel(schema, topic, "cdr", &metadata)
            .map_err(|e| self.mcap_err(e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write_encoded(&mut self, channel: u16, stamp_s: f64) -> Result<(), WriteError> {
        let time_ns = stamp_ns(stamp_s);
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer
            .write_to_known_channel(&header, self.encoder.as_bytes())
            .map_err(|source| WriteError::Mcap {
                path: self.path.clone(),
                source,
            })
    }

    /// Writes `cloud` as a `sensor_msgs/msg/PointCloud2` on `topic` (x y z FLOAT32, plus `label`
    /// UINT8 when the cloud has labels), unorganized, in `frame_id`.
    pub fn write_cloud(
        &mut self,
        topic: &str,
        frame_id: &str,
        stamp_s: f64,
        cloud: &PointCloud,
    ) -> Result<(), WriteError> {
        let ch = self.channel(topic, "sensor_msgs/msg/PointCloud2", &pointcloud2_def)?;
        pointcloud2::encode_cdr(&mut self.encoder, stamp_s, frame_id, cloud);
        self.write_encoded(ch, stamp_s)
    }

    /// Writes a `nav_msgs/msg/Odometry` on `topic`: pose (x, y, 0) with the heading as a yaw
    /// quaternion, twist (body-frame vx, vy, yaw rate) and the position covariance when given.
    pub fn write_odometry(
        &mut self,
        topic: &str,
        frame_id: &str,
        stamp_s: f64,
        odom: &OdometryData,
    ) -> Result<(), WriteError> {
        let ch = self.channel(topic, "nav_msgs/msg/Odometry", &odometry_def)?;
        encode_odometry(&mut self.encoder, stamp_s, frame_id, odom);
        self.write_encoded(ch, stamp_s)
    }

    /// Writes a `geometry_msgs/msg/PolygonStamped` on `topic`: the polygon's (x, y) vertices at z = 0.
    pub fn write_polygon(
        &mut self,
        topic: &str,
        frame_id: &str,
        stamp_s: f64,
        polygon_m: &[[f64; 2]],
    ) -> Result<(), WriteError> {
        let ch = self.channel(
            topic,
            "geometry_msgs/msg/PolygonStamped",
            &polygon_stamped_def,
        )?;
        encode_polygon(&mut self.encoder, stamp_s, frame_id, polygon_m);
        self.write_encoded(ch, stamp_s)
    }

    /// Writes a message serialized elsewhere (CDR bytes) on `topic` at receive time `log_time_ns`,
    /// for types this recorder has no encoder for; `definition` is the schema text (may be empty).
    pub fn write_serialized(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &str,
        log_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), WriteError> {
        let ch = self.channel(topic, type_name, &|| definition.to_string())?;
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, cdr)
            .map_err(|source| WriteError::Mcap {
                path: self.path.clone(),
                source,
            })
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<(), WriteError> {
        self.writer.finish().map_err(|e| self.mcap_err(e))?;
        let path = self.path.clone();
        let inner = self.writer.into_inner();
        inner
            .into_inner()
            .map_err(|e| WriteError::Io {
                path: path.clone(),
                source: e.into_error(),
            })?
            .sync_all()
            .map_err(|source| WriteError::Io { path, source })
    }
}

/// Encodes a `geometry_msgs/msg/PolygonStamped` (CDR) into `e`: the vertices at z = 0.
pub fn encode_polygon(e: &mut Encoder, stamp_s: f64, frame_id: &str, polygon_m: &[[f64; 2]]) {
    e.reset();
    e.header(stamp_s, frame_id);
    e.sequence_len(polygon_m.len());
    for p in polygon_m {
        e.f32(p[0] as f32);
        e.f32(p[1] as f32);
        e.f32(0.0);
    }
}

/// The log time of a stamp in ns (0 for stamps before the epoch).
pub fn stamp_ns(stamp_s: f64) -> u64 {
    let (sec, nsec) = super::cdr::split_stamp(stamp_s);
    (i64::from(sec) * 1_000_000_000 + i64::from(nsec)).max(0) as u64
}

/// Encodes a `nav_msgs/msg/Odometry` (CDR) into `e`.
pub fn encode_odometry(e: &mut Encoder, stamp_s: f64, frame_id: &str, odom: &OdometryData) {
    e.reset();
    e.header(stamp_s, frame_id);
    e.string(&odom.child_frame_id);
    let (s, c) = (odom.heading_rad / 2.0).sin_cos();
    for v in [odom.x_m, odom.y_m, 0.0, 0.0, 0.0, s, c] {
        e.f64(v);
    }
    let mut cov = [0.0f64; 36];
    if let Some(p) = odom.position_cov_m2 {
        cov[0] = p[0][0];
        cov[1] = p[0][1];
        cov[6] = p[1][0];
        cov[7] = p[1][1];
    }
    for v in cov {
        e.f64(v);
    }
    let (sh, ch) = odom.heading_rad.sin_cos();
    let vx_body = ch * odom.vx_mps + sh * odom.vy_mps;
    let vy_body = -sh * odom.vx_mps + ch * odom.vy_mps;
    for v in [vx_body, vy_body, 0.0, 0.0, 0.0, odom.yaw_rate_rps] {
        e.f64(v);
    }
    for _ in 0..36 {
        e.f64(0.0);
    }
}
