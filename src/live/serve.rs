//! One received frame through `serve`: a `sensor_msgs/msg/PointCloud2`, or a depth
//! `sensor_msgs/msg/Image` with its `sensor_msgs/msg/CameraInfo`, decoded into the server's one
//! frame buffer (reused from frame to frame), detected and tracked by the library's [`Pipeline`]
//! (the same loop `startrack track` runs), and the frame's tracks encoded for publication. No
//! network here: the transport hands bytes in and takes bytes out.
//!
//! Depth images go through the deprojection the recording readers use (`io::depth`), so a live
//! depth stream gives the clouds `track` makes of the same images.

use crate::cloud::{Frame, PointCloud};
use crate::config::Config;
use crate::io::depth::{CameraModel, DepthImage};
use crate::io::ros::cdr::{DecodeError, Encoder, Encoding};
use crate::io::ros::pointcloud2::PointCloud2;
use crate::pipeline::{FrameOutput, Pipeline, PipelineError};
use crate::robot::RobotModel;
use crate::track::TrackError;

use super::messages::encode_tracks;

/// Why a received frame was not processed.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The payload is not a message of `message`'s type that startrack can read.
    #[error("frame {sequence}: decoding {message}: {source}")]
    Decode {
        sequence: u64,
        message: &'static str,
        #[source]
        source: DecodeError,
    },
    /// A depth image and a camera info of different stamps were given as a pair.
    #[error(
        "frame {sequence}: the depth image is stamped {image_ns} ns, its CameraInfo {info_ns} ns"
    )]
    Unpaired {
        sequence: u64,
        image_ns: i64,
        info_ns: i64,
    },
    /// [`Server::step`] without a newly decoded frame.
    #[error("no decoded frame to process")]
    NoFrame,
    /// The pipeline refused the frame.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
}

/// The frame's messages for publication, in the order of its reported tracks.
#[derive(Debug)]
pub struct Published {
    /// The pipeline's result for the frame.
    pub output: FrameOutput,
    /// Per track with an estimate: its `nav_msgs/msg/Odometry` and `geometry_msgs/msg/PolygonStamped`
    /// CDR bytes.
    pub messages: Vec<(Vec<u8>, Vec<u8>)>,
}

/// Detection and tracking of received point clouds or depth images.
#[derive(Debug)]
pub struct Server {
    pipeline: Pipeline,
    frame_id: String,
    several: bool,
    /// The last decoded frame; its buffers are reused by the next decode.
    frame: Frame,
    /// Whether `frame` holds a decoded frame not yet stepped.
    decoded: bool,
    /// The depth camera of the last CameraInfo, kept while the intrinsics stay the same (its rays
    /// are computed once).
    camera: Option<CameraModel>,
    encoder: Encoder,
    received: u64,
}

impl Server {
    /// A server with `config` for `robot`, naming `frame_id` (the floor frame) in its headers.
    pub fn new(config: &Config, robot: &RobotModel, frame_id: &str) -> Result<Self, TrackError> {
        Ok(Self {
            pipeline: Pipeline::new(config, robot)?,
            frame_id: frame_id.to_string(),
            several: config.target.max_robots > 1,
            frame: Frame {
                stamp_s: 0.0,
                cloud: PointCloud::default(),
            },
            decoded: false,
            camera: None,
            encoder: Encoder::new(),
            received: 0,
        })
    }

    /// Decodes one PointCloud2 message into the frame buffer. The frame's stamp is the header's,
    /// as it is: a zero stamp is the time zero of a simulated or replayed run, not "unstamped" (a
    /// receive time in its place would put that first frame after all the others).
    pub fn decode(&mut self, payload: &[u8]) -> Result<&Frame, ServeError> {
        let sequence = self.next_sequence();
        let decode = |source| ServeError::Decode {
            sequence,
            message: "sensor_msgs/msg/PointCloud2",
            source,
        };
        let m = PointCloud2::parse(payload, Encoding::Cdr).map_err(decode)?;
        m.decode_into(&mut self.frame.cloud).map_err(decode)?;
        self.frame.stamp_s = m.stamp_ns as f64 / 1e9;
        self.decoded = true;
        Ok(&self.frame)
    }

    /// Decodes a depth `sensor_msgs/msg/Image` (16UC1 or mono16 in millimetres, 32FC1 in metres)
    /// with the `sensor_msgs/msg/CameraInfo` of the same stamp into the frame buffer: the
    /// organized cloud in the camera's optical frame, invalid pixels dropped, as `track` reads a
    /// recorded depth stream.
    pub fn decode_depth(&mut self, image: &[u8], camera_info: &[u8]) -> Result<&Frame, ServeError> {
        let sequence = self.next_sequence();
        let decode = |message| {
            move |source| ServeError::Decode {
                sequence,
                message,
                source,
            }
        };
        let img =
            DepthImage::parse(image, Encoding::Cdr).map_err(decode("sensor_msgs/msg/Image"))?;
        let info_ns = super::pairing::header_stamp_ns(camera_info)
            .map_err(decode("sensor_msgs/msg/CameraInfo"))?;
        let camera = CameraModel::parse_camera_info(camera_info, Encoding::Cdr)
            .map_err(decode("sensor_msgs/msg/CameraInfo"))?;
        if img.stamp_ns != info_ns {
            return Err(ServeError::Unpaired {
                sequence,
                image_ns: img.stamp_ns,
                info_ns,
            });
        }
        let camera = match &mut self.camera {
            Some(c) if same_intrinsics(c, &camera) => c,
            slot => slot.insert(camera),
        };
        camera
            .deproject(&img, &mut self.frame.cloud)
            .map_err(decode("sensor_msgs/msg/Image"))?;
        self.frame.stamp_s = img.stamp_ns as f64 / 1e9;
        self.decoded = true;
        Ok(&self.frame)
    }

    fn next_sequence(&mut self) -> u64 {
        self.received += 1;
        self.decoded = false;
        self.received
    }

    /// Detects and tracks the frame decoded last ([`ServeError::NoFrame`] when there is none, or
    /// it has been stepped already).
    pub fn step(&mut self) -> Result<FrameOutput, ServeError> {
        if !std::mem::take(&mut self.decoded) {
            return Err(ServeError::NoFrame);
        }
        Ok(self.pipeline.step(&self.frame, &mut ())?)
    }

    /// The frame's tracks as messages, for publication.
    pub fn encode(&mut self, output: &FrameOutput) -> Vec<(Vec<u8>, Vec<u8>)> {
        encode_tracks(
            &output.track_rows(),
            output.stamp_s,
            &self.frame_id,
            self.several,
            &mut self.encoder,
        )
    }

    /// [`step`](Self::step) and [`encode`](Self::encode).
    pub fn process(&mut self) -> Result<Published, ServeError> {
        let output = self.step()?;
        let messages = self.encode(&output);
        Ok(Published { output, messages })
    }

    /// Frames the pipeline has processed.
    pub fn frames(&self) -> usize {
        self.pipeline.frames()
    }
}

/// Whether two cameras deproject alike (size, intrinsics and depth unit).
fn same_intrinsics(a: &CameraModel, b: &CameraModel) -> bool {
    (a.width, a.height, a.fx, a.fy, a.cx, a.cy, a.depth_unit_m)
        == (b.width, b.height, b.fx, b.fy, b.cx, b.cy, b.depth_unit_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Sensor;
    use crate::io::ros::pointcloud2::encode_cdr;
    use crate::live::messages::OdometryMessage;
    use crate::sim::{self, Scenario, Trajectory};

    #[test]
    fn garbage_and_empty_payloads_are_errors_naming_the_frame() {
        let config = Config::preset(Sensor::Cube1);
        let mut s = Server::new(&config, &RobotModel::turtlebot4(), "floor").unwrap();
        let e = s.decode(&[]).unwrap_err();
        assert!(e.to_string().starts_with("frame 1: decoding"), "{e}");
        let e = s.decode(&[0, 1, 0, 0, 1]).unwrap_err();
        assert!(e.to_string().starts_with("frame 2: decoding"), "{e}");
    }

    /// A tiny depth stream as a camera driver sends it: per frame the CameraInfo and the 16UC1
    /// image, stamped alike.
    fn depth_messages(frames: usize) -> Vec<(f64, Vec<u8>, Vec<u8>)> {
        use crate::io::ros::msgs::{encode_camera_info, encode_depth_image};
        let mut e = Encoder::new();
        (0..frames)
            .map(|i| {
                let stamp_s = 0.1 * i as f64;
                let depth: Vec<u16> = (0..12u16).map(|p| (p * 250 + i as u16) % 3000).collect();
                encode_camera_info(&mut e, stamp_s, "cam", (4, 3), [3.0, 3.5, 1.5, 1.0]);
                let info = e.as_bytes().to_vec();
                encode_depth_image(&mut e, stamp_s, "cam", 4, &depth);
                (stamp_s, e.as_bytes().to_vec(), info)
            })
            .collect()
    }

    #[test]
    fn depth_frames_are_the_recording_readers() {
        use crate::io::{McapRecorder, OpenOptions, Recorder};
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("depth.mcap");
        let messages = depth_messages(3);
        let mut rec = McapRecorder::create(&path).unwrap();
        for (stamp_s, image, info) in &messages {
            let t = crate::io::ros::msgs::stamp_ns(*stamp_s);
            rec.write_serialized(
                "/camera/depth/camera_info",
                "sensor_msgs/msg/CameraInfo",
                "",
                t,
                info,
            )
            .unwrap();
            rec.write_serialized(
                "/camera/depth/image_rect_raw",
                "sensor_msgs/msg/Image",
                "",
                t,
                image,
            )
            .unwrap();
        }
        rec.finish().unwrap();
        let offline: Vec<Frame> = crate::io::open(&path, &OpenOptions::default())
            .unwrap()
            .map(|f| f.unwrap())
            .collect();
        assert_eq!(offline.len(), 3);
        let config = Config::preset(Sensor::D435i);
        let mut s = Server::new(&config, &RobotModel::turtlebot4(), "floor").unwrap();
        for ((_, image, info), want) in messages.iter().zip(&offline) {
            let got = s.decode_depth(image, info).unwrap();
            assert_eq!(got.stamp_s, want.stamp_s);
            assert_eq!(got.cloud, want.cloud);
            assert_eq!(got.cloud.organized, Some((4, 3)));
            assert!(got.cloud.len() >= 9, "{} points", got.cloud.len());
        }
        assert!(s.step().is_ok());
        assert!(matches!(s.step(), Err(ServeError::NoFrame)));
    }

    #[test]
    fn unsupported_encodings_and_unpaired_stamps_are_errors() {
        let config = Config::preset(Sensor::D435i);
        let mut s = Server::new(&config, &RobotModel::turtlebot4(), "floor").unwrap();
        let messages = depth_messages(2);
        let (_, image0, info0) = &messages[0];
        let (_, _, info1) = &messages[1];
        let e = s.decode_depth(image0, info1).unwrap_err();
        assert!(
            matches!(
                e,
                ServeError::Unpaired {
                    sequence: 1,
                    image_ns: 0,
                    info_ns: 100_000_000
                }
            ),
            "{e}"
        );
        // The same image as bgra8: the encoding is named, with the ones that work.
        let mut rgb = image0.clone();
        let at = rgb.windows(5).position(|w| w == b"16UC1").unwrap();
        rgb[at..at + 5].copy_from_slice(b"bgra8");
        let e = s.decode_depth(&rgb, info0).unwrap_err().to_string();
        assert!(
            e.contains("sensor_msgs/msg/Image")
                && e.contains("`bgra8`")
                && e.contains("16UC1, mono16, 32FC1"),
            "{e}"
        );
        let e = s
            .decode_depth(image0, &[0, 1, 0, 0])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("frame 3: decoding sensor_msgs/msg/CameraInfo"),
            "{e}"
        );
        assert!(matches!(s.step(), Err(ServeError::NoFrame)));
        assert!(s.decode_depth(image0, info0).is_ok());
    }

    #[test]
    fn served_tracks_are_the_pipelines() {
        let scenario = Scenario {
            duration_s: 1.5,
            ..Scenario::preset(Sensor::Cube1, Trajectory::straight())
        };
        let config = Config::preset(Sensor::Cube1);
        let robot = RobotModel::turtlebot4();
        let mut server = Server::new(&config, &robot, "floor").unwrap();
        let mut offline = Pipeline::new(&config, &robot).unwrap();
        let mut e = Encoder::new();
        let mut published = 0;
        for (frame, _truth) in sim::run(&scenario).unwrap() {
            // The stamps as a recording stores them, whole nanoseconds.
            let frame = Frame {
                stamp_s: (frame.stamp_s * 1e9).round() / 1e9,
                ..frame
            };
            encode_cdr(&mut e, frame.stamp_s, "lidar", &frame.cloud);
            let decoded = server.decode(e.as_bytes()).unwrap();
            assert_eq!(decoded.stamp_s, frame.stamp_s);
            assert_eq!(decoded.cloud, frame.cloud);
            let live = server.process().unwrap();
            let want = offline.step(&frame, &mut ()).unwrap();
            let rows: Vec<_> = want
                .track_rows()
                .into_iter()
                .filter(|t| t.estimate.is_some())
                .collect();
            assert_eq!(live.messages.len(), rows.len());
            for ((odom, _), t) in live.messages.iter().zip(rows) {
                let m = OdometryMessage::decode(odom).unwrap();
                let p = t.estimate.as_ref().unwrap().position();
                assert_eq!(m.frame_id, "floor");
                assert_eq!(m.position_m[0], p.x);
                assert_eq!(m.position_m[1], p.y);
                assert_eq!(m.stamp_ns as f64 / 1e9, frame.stamp_s);
                published += 1;
            }
        }
        assert!(published >= 3, "only {published} tracks published");
        assert_eq!(server.frames(), offline.frames());
    }
}
