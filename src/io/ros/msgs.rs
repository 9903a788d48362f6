//! The ROS 2 messages startrack writes, shared by the recorders and the readers: their type names,
//! their `ros2msg` definitions (dependencies separated by `=` lines, as rosbag2 writes them) and
//! their CDR encoders; and the topics startrack writes them on.

use super::bag::TopicInfo;
use super::cdr::Encoder;

/// A message type: its full name and its `ros2msg` definition with dependencies.
#[derive(Debug, Clone, Copy)]
pub struct MessageType {
    /// `sensor_msgs/msg/PointCloud2`.
    pub name: &'static str,
    /// The definition text, built on demand.
    pub definition: fn() -> String,
}

impl MessageType {
    /// The name without `/msg/` (`sensor_msgs/PointCloud2`), as ROS 1 and ROS 2 bags both match.
    pub fn short_name(&self) -> String {
        self.name.replacen("/msg/", "/", 1)
    }

    /// Whether a bag's topic carries this type (ROS 1 or ROS 2 spelling).
    pub fn is_type_of(&self, topic: &TopicInfo) -> bool {
        topic.short_type() == self.short_name()
    }
}

/// `sensor_msgs/msg/PointCloud2`.
pub const POINTCLOUD2: MessageType = MessageType {
    name: "sensor_msgs/msg/PointCloud2",
    definition: pointcloud2_def,
};

/// `nav_msgs/msg/Odometry`.
pub const ODOMETRY: MessageType = MessageType {
    name: "nav_msgs/msg/Odometry",
    definition: odometry_def,
};

/// `geometry_msgs/msg/PolygonStamped`.
pub const POLYGON_STAMPED: MessageType = MessageType {
    name: "geometry_msgs/msg/PolygonStamped",
    definition: polygon_stamped_def,
};

/// `sensor_msgs/msg/Image`.
pub const IMAGE: MessageType = MessageType {
    name: "sensor_msgs/msg/Image",
    definition: image_def,
};

/// `sensor_msgs/msg/CameraInfo`.
pub const CAMERA_INFO: MessageType = MessageType {
    name: "sensor_msgs/msg/CameraInfo",
    definition: camera_info_def,
};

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
    /// A depth camera's images, `sensor_msgs/msg/Image` (the RealSense ROS driver's name).
    pub const DEPTH_IMAGE: &str = "/camera/depth/image_rect_raw";
    /// The depth camera's `sensor_msgs/msg/CameraInfo`.
    pub const CAMERA_INFO: &str = "/camera/depth/camera_info";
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

/// The `ros2msg` definition of `sensor_msgs/msg/Image` with its dependencies.
pub fn image_def() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n\
         uint32 step\nuint8[] data\n{SEP}{HEADER_DEF}{SEP}{TIME_DEF}"
    )
}

/// The `ros2msg` definition of `sensor_msgs/msg/CameraInfo` with its dependencies.
pub fn camera_info_def() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n\
         float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\n\
         RegionOfInterest roi\n{SEP}{HEADER_DEF}{SEP}{TIME_DEF}\
         {SEP}MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\n\
         uint32 width\nbool do_rectify\n"
    )
}

/// Encodes a `sensor_msgs/msg/Image` (CDR) of 16-bit depth into `e`: encoding `16UC1`
/// (millimetres, REP 118), little endian, rows of `width` pixels; 0 is an invalid pixel.
pub fn encode_depth_image(
    e: &mut Encoder,
    stamp_s: f64,
    frame_id: &str,
    width: u32,
    depth_mm: &[u16],
) {
    let height = if width == 0 {
        0
    } else {
        depth_mm.len() / width as usize
    };
    e.reset();
    e.reserve(depth_mm.len() * 2 + 96);
    e.header(stamp_s, frame_id);
    e.u32(u32::try_from(height).expect("an image of fewer than 4 billion rows"));
    e.u32(width);
    e.string("16UC1");
    e.u8(0);
    e.u32(width * 2);
    e.sequence_len(height * width as usize * 2);
    for d in &depth_mm[..height * width as usize] {
        e.raw(&d.to_le_bytes());
    }
}

/// Encodes a `sensor_msgs/msg/CameraInfo` (CDR) into `e` for a rectified pinhole camera of this
/// size and intrinsics: K = [fx 0 cx; 0 fy cy; 0 0 1], P = [K | 0], R = I, no distortion.
pub fn encode_camera_info(
    e: &mut Encoder,
    stamp_s: f64,
    frame_id: &str,
    (width, height): (u32, u32),
    [fx, fy, cx, cy]: [f64; 4],
) {
    e.reset();
    e.header(stamp_s, frame_id);
    e.u32(height);
    e.u32(width);
    e.string("plumb_bob");
    e.sequence_len(5);
    for _ in 0..5 {
        e.f64(0.0);
    }
    for v in [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0] {
        e.f64(v);
    }
    for v in [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] {
        e.f64(v);
    }
    for v in [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0] {
        e.f64(v);
    }
    e.u32(0);
    e.u32(0);
    for _ in 0..4 {
        e.u32(0);
    }
    e.bool(false);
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
