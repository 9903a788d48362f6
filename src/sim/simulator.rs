//! The simulator proper: one sensor watching the robot drive its trajectory, frame by frame, with the
//! ground truth of every frame.
//!
//! Takes a validated [`Scenario`], casts the static scene once, and gives for frame `i` the sensor's
//! [`Frame`] (sensor frame, label 1 = robot) and its [`TruthRow`] in the floor frame of docs/design.md —
//! built with `geometry::FloorFrame::new` from the floor plane in the sensor frame and the preset's
//! forward axis, exactly as the detector builds it from its fitted plane. `frame` takes `&self` and
//! depends only on `(scenario, i)`, so frames can be made in any order on any number of threads.

use nalgebra::{Isometry3, Point3, Vector3};

use super::SimError;
use super::lidar::LidarSim;
use super::noise::NoiseKey;
use super::pose::forward_axis;
use super::robot::RobotShape;
use super::scenario::Scenario;
use super::stereo::StereoSim;
use crate::cloud::Frame;
use crate::config::Sensor;
use crate::geometry::FloorFrame;
use crate::runfiles::TruthRow;

/// The sensor being simulated, with its static scene cast.
#[derive(Debug, Clone)]
enum SensorSim {
    Stereo(Box<StereoSim>),
    Lidar(LidarSim),
}

/// A ready-to-run scenario.
#[derive(Debug, Clone)]
pub struct Simulator {
    scenario: Scenario,
    shape: RobotShape,
    floor: FloorFrame,
    floor_from_world: Isometry3<f64>,
    sensor: SensorSim,
    key: NoiseKey,
}

impl Simulator {
    /// Validates the scenario, loads the robot and casts the static scene.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        scenario.validate()?;
        let kind = scenario.sensor.kind;
        let pose = &scenario.sensor.pose;
        let world_from_sensor = pose.world_from_sensor(kind);
        let floor =
            FloorFrame::new(&pose.floor_in_sensor(kind), &forward_axis(kind)).ok_or_else(|| {
                SimError::Invalid {
                    key: "sensor.pose".into(),
                    message: "the sensor's forward axis is vertical: no floor frame".into(),
                }
            })?;
        let model = scenario.robot.model()?;
        let scene = scenario.scene.primitives();
        let sensor = match kind {
            Sensor::D435i => SensorSim::Stereo(Box::new(StereoSim::new(
                scenario.stereo.clone(),
                world_from_sensor,
                &scene,
            ))),
            Sensor::Cube1 => SensorSim::Lidar(LidarSim::new(
                scenario.lidar.clone(),
                world_from_sensor,
                &scene,
            )),
        };
        Ok(Self {
            scenario: scenario.clone(),
            shape: RobotShape::new(&model),
            floor,
            floor_from_world: floor.floor_from_sensor * world_from_sensor.inverse(),
            sensor,
            key: NoiseKey {
                seed: scenario.seed,
            },
        })
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The floor frame truth is given in (the one the detector derives from the true floor plane).
    pub fn floor_frame(&self) -> &FloorFrame {
        &self.floor
    }

    /// Frame period and the stamp offset of frame 0 (half the scan for the Cube).
    fn timing(&self) -> (f64, f64) {
        match &self.sensor {
            SensorSim::Stereo(s) => (1.0 / s.model().rate_hz, 0.0),
            SensorSim::Lidar(l) => (1.0 / l.model().rate_hz, l.model().scan_s() / 2.0),
        }
    }

    /// The number of frames: those stamped at or before `duration_s`.
    pub fn frame_count(&self) -> usize {
        let (period, offset) = self.timing();
        let span = self.scenario.duration_s - offset;
        if span < 0.0 {
            0
        } else {
            (span / period + 1e-9).floor() as usize + 1
        }
    }

    /// Frame `i`'s stamp: its capture time (the middle of the scan for the Cube).
    pub fn stamp_s(&self, i: usize) -> f64 {
        let (period, offset) = self.timing();
        i as f64 * period + offset
    }

    /// Frame `i` and its ground truth.
    pub fn frame(&self, i: usize) -> (Frame, TruthRow) {
        let stamp_s = self.stamp_s(i);
        let traj = &self.scenario.trajectory;
        let cloud = match &self.sensor {
            SensorSim::Stereo(s) => {
                let robot = self.shape.pose(&traj.state_at(stamp_s).pose);
                s.frame(i as u64, Some(&robot), &self.key)
            }
            SensorSim::Lidar(l) => {
                let (period, _) = self.timing();
                l.frame(
                    i as u64,
                    i as f64 * period,
                    Some((&self.shape, traj)),
                    &self.key,
                )
            }
        };
        let visible_points = cloud
            .labels
            .as_ref()
            .map_or(0, |l| l.iter().filter(|&&x| x == 1).count());
        let truth = self.truth(i, stamp_s, visible_points);
        (Frame { stamp_s, cloud }, truth)
    }

    /// The robot's state at `stamp_s` in the floor frame.
    pub fn truth(&self, frame: usize, stamp_s: f64, visible_points: usize) -> TruthRow {
        let s = self.scenario.trajectory.state_at(stamp_s);
        let p = self.floor_from_world * Point3::new(s.pose.x_m, s.pose.y_m, 0.0);
        let r = self.floor_from_world.rotation;
        let h = r * Vector3::new(s.pose.yaw_rad.cos(), s.pose.yaw_rad.sin(), 0.0);
        let v = r * Vector3::new(s.vx_mps, s.vy_mps, 0.0);
        TruthRow {
            frame,
            stamp_s,
            x_m: p.x,
            y_m: p.y,
            heading_rad: h.y.atan2(h.x),
            vx_mps: v.x,
            vy_mps: v.y,
            visible_points,
        }
    }
}
