//! What `serve` publishes, as CDR: each track as `nav_msgs/msg/Odometry`, its contour as
//! `geometry_msgs/msg/PolygonStamped` and the once-a-second [`Status`] as JSON in a
//! `std_msgs/msg/String`; and the decoders a subscriber reads them back with.
//!
//! Takes a frame's [`TrackOutput`]s (floor frame); gives the messages' bytes, encoded by the same
//! encoders `track --mcap` writes with (`io::ros::msgs`), so a live track and a recorded one are
//! the same message.

use crate::cloud::PointCloud;
use crate::io::ros::cdr::{DecodeError, Decoder, Encoder};
use crate::io::ros::msgs::{OdometryData, encode_odometry, encode_polygon};
use crate::track::{TrackOutput, TrackStatus};

/// The child frame of a track's Odometry: `robot` when one robot is tracked, the track id when
/// several are.
pub fn child_frame(track: &TrackOutput, several: bool) -> String {
    match (several, track.track_id) {
        (true, Some(id)) => id.to_string(),
        _ => "robot".to_string(),
    }
}

/// A track's state as Odometry: position, the reported heading, velocity, yaw rate and the
/// position covariance; `None` when the frame has no track.
pub fn track_odometry(track: &TrackOutput, child_frame_id: String) -> Option<OdometryData> {
    if track.status == TrackStatus::None {
        return None;
    }
    let e = track.estimate.as_ref()?;
    let (p, v, cov) = (e.position(), e.velocity(), e.pos_cov());
    Some(OdometryData {
        x_m: p.x,
        y_m: p.y,
        heading_rad: track.heading_rad.unwrap_or_else(|| e.psi()),
        vx_mps: v.x,
        vy_mps: v.y,
        yaw_rate_rps: e.yaw_rate(),
        position_cov_m2: Some([[cov[(0, 0)], cov[(0, 1)]], [cov[(1, 0)], cov[(1, 1)]]]),
        child_frame_id,
    })
}

/// A track's star-convex contour as a polygon: the radius at each of the estimate's test angles,
/// from its orientation (`None` when the frame has no track).
pub fn track_polygon(track: &TrackOutput) -> Option<Vec<[f64; 2]>> {
    if track.status == TrackStatus::None {
        return None;
    }
    let e = track.estimate.as_ref()?;
    let (p, radii) = (e.position(), e.radii());
    let n = radii.len() as f64;
    Some(
        radii
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let a = e.psi() + std::f64::consts::TAU * i as f64 / n;
                [p.x + r * a.cos(), p.y + r * a.sin()]
            })
            .collect(),
    )
}

/// The Odometry and PolygonStamped bytes of every track a frame reports (none without a track).
pub fn encode_tracks(
    tracks: &[&TrackOutput],
    stamp_s: f64,
    frame_id: &str,
    several: bool,
    e: &mut Encoder,
) -> Vec<(Vec<u8>, Vec<u8>)> {
    let mut out = Vec::with_capacity(tracks.len());
    for t in tracks {
        let (Some(odom), Some(polygon)) =
            (track_odometry(t, child_frame(t, several)), track_polygon(t))
        else {
            continue;
        };
        encode_odometry(e, stamp_s, frame_id, &odom);
        let odom_bytes = e.as_bytes().to_vec();
        encode_polygon(e, stamp_s, frame_id, &polygon);
        out.push((odom_bytes, e.as_bytes().to_vec()));
    }
    out
}

/// A cloud as `sensor_msgs/msg/PointCloud2` CDR bytes (x y z FLOAT32, plus `label` when the cloud
/// has labels; unorganized), as `replay` publishes frames.
pub fn encode_cloud(stamp_s: f64, frame_id: &str, cloud: &PointCloud) -> Vec<u8> {
    let mut e = Encoder::new();
    crate::io::ros::pointcloud2::encode_cdr(&mut e, stamp_s, frame_id, cloud);
    e.as_bytes().to_vec()
}

/// A 16-bit depth image (millimetres, 0 invalid, rows of `width` pixels) as
/// `sensor_msgs/msg/Image` CDR bytes, encoding `16UC1`.
pub fn encode_depth_image(stamp_s: f64, frame_id: &str, width: u32, depth_mm: &[u16]) -> Vec<u8> {
    let mut e = Encoder::new();
    crate::io::ros::msgs::encode_depth_image(&mut e, stamp_s, frame_id, width, depth_mm);
    e.as_bytes().to_vec()
}

/// A rectified pinhole camera of `size` (width, height) and intrinsics `[fx, fy, cx, cy]` as
/// `sensor_msgs/msg/CameraInfo` CDR bytes.
pub fn encode_camera_info(
    stamp_s: f64,
    frame_id: &str,
    size: (u32, u32),
    intrinsics: [f64; 4],
) -> Vec<u8> {
    let mut e = Encoder::new();
    crate::io::ros::msgs::encode_camera_info(&mut e, stamp_s, frame_id, size, intrinsics);
    e.as_bytes().to_vec()
}

/// Encodes a `std_msgs/msg/String`.
pub fn encode_string(e: &mut Encoder, text: &str) {
    e.reset();
    e.string(text);
}

/// Decodes a `std_msgs/msg/String`.
pub fn decode_string(bytes: &[u8]) -> Result<String, DecodeError> {
    Ok(Decoder::cdr(bytes)?.string()?.to_string())
}

/// A [`Status`] as its `std_msgs/msg/String` CDR bytes (the JSON text).
pub fn encode_status(status: &Status) -> Vec<u8> {
    let json = serde_json::to_string(status).expect("the status is plain numbers");
    let mut e = Encoder::new();
    encode_string(&mut e, &json);
    e.as_bytes().to_vec()
}

/// A decoded `nav_msgs/msg/Odometry`, in the planar terms startrack writes it in.
#[derive(Debug, Clone, PartialEq)]
pub struct OdometryMessage {
    /// Header stamp, ns since the epoch.
    pub stamp_ns: i64,
    pub frame_id: String,
    pub child_frame_id: String,
    /// Position, metres.
    pub position_m: [f64; 3],
    /// Orientation quaternion (x, y, z, w).
    pub orientation: [f64; 4],
    /// Pose covariance, row-major 6 × 6.
    pub pose_covariance: [f64; 36],
    /// Twist in the child frame: linear (m/s) then angular (rad/s).
    pub twist: [f64; 6],
}

impl OdometryMessage {
    /// Reads one message.
    pub fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut d = Decoder::cdr(bytes)?;
        let (stamp_ns, frame_id) = d.header()?;
        let frame_id = frame_id.to_string();
        let child_frame_id = d.string()?.to_string();
        let mut position_m = [0.0; 3];
        for v in &mut position_m {
            *v = d.f64()?;
        }
        let mut orientation = [0.0; 4];
        for v in &mut orientation {
            *v = d.f64()?;
        }
        let mut pose_covariance = [0.0; 36];
        for v in &mut pose_covariance {
            *v = d.f64()?;
        }
        let mut twist = [0.0; 6];
        for v in &mut twist {
            *v = d.f64()?;
        }
        for _ in 0..36 {
            d.f64()?;
        }
        Ok(Self {
            stamp_ns,
            frame_id,
            child_frame_id,
            position_m,
            orientation,
            pose_covariance,
            twist,
        })
    }

    /// The heading, from a yaw-only quaternion.
    pub fn heading_rad(&self) -> f64 {
        let [x, y, z, w] = self.orientation;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }
}

/// A decoded `geometry_msgs/msg/PolygonStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct PolygonMessage {
    /// Header stamp, ns since the epoch.
    pub stamp_ns: i64,
    pub frame_id: String,
    /// The vertices (x, y, z), metres.
    pub points_m: Vec<[f32; 3]>,
}

impl PolygonMessage {
    /// Reads one message.
    pub fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut d = Decoder::cdr(bytes)?;
        let (stamp_ns, frame_id) = d.header()?;
        let frame_id = frame_id.to_string();
        let n = d.sequence_len(12)?;
        let mut points_m = Vec::with_capacity(n);
        for _ in 0..n {
            points_m.push([d.f32()?, d.f32()?, d.f32()?]);
        }
        Ok(Self {
            stamp_ns,
            frame_id,
            points_m,
        })
    }
}

/// `serve`'s status, published once a second on `/startrack/status` as JSON in a
/// `std_msgs/msg/String` (docs/live.md, "Status"). Counts are since `serve` started; the latency
/// figures cover the frames processed since the previous status.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Status {
    /// Seconds since `serve` started.
    pub uptime_s: f64,
    /// Frames received.
    pub frames_in: u64,
    /// Frames detected and tracked.
    pub frames_processed: u64,
    /// Frames replaced in the latest-only slot before they were processed.
    pub frames_dropped: u64,
    /// Frames that could not be decoded or that the pipeline refused (a stamp before the
    /// previous frame's).
    pub frames_rejected: u64,
    /// Frames waiting to be processed.
    pub queued: u64,
    /// Depth input: images pushed out of the pairing queue before their CameraInfo came (never
    /// frames, so not in `frames_in`); 0 for a point-cloud input.
    #[serde(default)]
    pub images_unpaired: u64,
    /// Receive → publish latency since the previous status, milliseconds: median and maximum
    /// (`null` without frames).
    pub latency_ms_median: Option<f64>,
    pub latency_ms_max: Option<f64>,
    /// The stamp of the last frame processed, seconds (`null` before the first).
    pub last_stamp_s: Option<f64>,
    /// Tracks reported on the last frame processed.
    pub tracks: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn string_round_trip_and_errors() {
        let mut e = Encoder::new();
        encode_string(&mut e, "{\"a\": 1}");
        assert_eq!(decode_string(e.as_bytes()).unwrap(), "{\"a\": 1}");
        encode_string(&mut e, "");
        assert_eq!(decode_string(e.as_bytes()).unwrap(), "");
        assert!(decode_string(&[]).is_err());
        assert!(decode_string(&[0, 1, 0, 0, 9, 0, 0, 0]).is_err());
    }

    #[test]
    fn odometry_round_trip() {
        let odom = OdometryData {
            x_m: 1.25,
            y_m: -0.5,
            heading_rad: 0.75,
            vx_mps: 0.3,
            vy_mps: 0.1,
            yaw_rate_rps: -0.2,
            position_cov_m2: Some([[0.01, 0.002], [0.002, 0.03]]),
            child_frame_id: "7".into(),
        };
        let mut e = Encoder::new();
        encode_odometry(&mut e, 12.5, "floor", &odom);
        let m = OdometryMessage::decode(e.as_bytes()).unwrap();
        assert_eq!(m.stamp_ns, 12_500_000_000);
        assert_eq!(m.frame_id, "floor");
        assert_eq!(m.child_frame_id, "7");
        assert_eq!(m.position_m, [1.25, -0.5, 0.0]);
        assert!((m.heading_rad() - 0.75).abs() < 1e-12);
        assert_eq!(m.pose_covariance[1], 0.002);
        assert_eq!(m.pose_covariance[7], 0.03);
        // The twist is in the body frame: its norm is the speed, its yaw rate unchanged.
        assert!((m.twist[0].hypot(m.twist[1]) - 0.3f64.hypot(0.1)).abs() < 1e-12);
        assert_eq!(m.twist[5], -0.2);
        assert!(OdometryMessage::decode(&e.as_bytes()[..100]).is_err());
    }

    #[test]
    fn polygon_round_trip() {
        let mut e = Encoder::new();
        encode_polygon(&mut e, 1.0, "floor", &[[1.0, 2.0], [3.0, -4.5]]);
        let m = PolygonMessage::decode(e.as_bytes()).unwrap();
        assert_eq!(m.stamp_ns, 1_000_000_000);
        assert_eq!(m.points_m, [[1.0, 2.0, 0.0], [3.0, -4.5, 0.0]]);
        encode_polygon(&mut e, 1.0, "floor", &[]);
        assert!(
            PolygonMessage::decode(e.as_bytes())
                .unwrap()
                .points_m
                .is_empty()
        );
    }

    #[test]
    fn status_json_names_its_fields() {
        let s = Status {
            frames_in: 3,
            latency_ms_median: Some(1.5),
            ..Status::default()
        };
        let json = serde_json::to_string(&s).unwrap();
        assert!(json.contains("\"frames_in\":3"), "{json}");
        assert!(json.contains("\"latency_ms_max\":null"), "{json}");
        let back: Status = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
    }
}
