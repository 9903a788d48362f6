//! One received frame through `serve`: the `sensor_msgs/msg/PointCloud2` bytes decoded, detected and
//! tracked by the library's [`Pipeline`] (the same loop `startrack track` runs), and the frame's
//! tracks encoded for publication. No network here: the transport hands bytes in and takes bytes
//! out.

use crate::cloud::{Frame, PointCloud};
use crate::config::Config;
use crate::io::ros::cdr::{DecodeError, Encoder, Encoding};
use crate::io::ros::pointcloud2::PointCloud2;
use crate::pipeline::{FrameOutput, Pipeline, PipelineError};
use crate::robot::RobotModel;
use crate::track::TrackError;

use super::messages::encode_tracks;

/// Why a received frame was not processed.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The payload is not a PointCloud2 startrack can read.
    #[error("frame {sequence}: decoding sensor_msgs/msg/PointCloud2: {source}")]
    Decode {
        sequence: u64,
        #[source]
        source: DecodeError,
    },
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

/// Detection and tracking of received PointCloud2 messages.
#[derive(Debug)]
pub struct Server {
    pipeline: Pipeline,
    frame_id: String,
    several: bool,
    cloud: PointCloud,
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
            cloud: PointCloud::default(),
            encoder: Encoder::new(),
            received: 0,
        })
    }

    /// Decodes one PointCloud2 message. The frame's stamp is the header's, as it is: a zero stamp
    /// is the time zero of a simulated or replayed run, not "unstamped" (a receive time in its place
    /// would put that first frame after all the others).
    pub fn decode(&mut self, payload: &[u8]) -> Result<Frame, ServeError> {
        self.received += 1;
        let sequence = self.received;
        let decode = |source| ServeError::Decode { sequence, source };
        let m = PointCloud2::parse(payload, Encoding::Cdr).map_err(decode)?;
        let mut cloud = std::mem::take(&mut self.cloud);
        m.decode_into(&mut cloud).map_err(decode)?;
        Ok(Frame {
            stamp_s: m.stamp_ns as f64 / 1e9,
            cloud,
        })
    }

    /// Detects and tracks a decoded frame.
    pub fn step(&mut self, frame: Frame) -> Result<FrameOutput, ServeError> {
        let result = self.pipeline.step(&frame, &mut ());
        // Keep the cloud's allocation for the next frame.
        self.cloud = frame.cloud;
        Ok(result?)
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
    pub fn process(&mut self, frame: Frame) -> Result<Published, ServeError> {
        let output = self.step(frame)?;
        let messages = self.encode(&output);
        Ok(Published { output, messages })
    }

    /// Frames the pipeline has processed.
    pub fn frames(&self) -> usize {
        self.pipeline.frames()
    }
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
            let live = server.process(decoded).unwrap();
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
