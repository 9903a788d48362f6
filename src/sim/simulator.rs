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
use crate::runfiles::{PersonRow, TruthRow};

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
        let model = scenario.robot.built(scenario.seed)?;
        check_apart(scenario, &model)?;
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

    /// Frame `i` and robot 0's ground truth (the only robot of a single-robot scenario).
    pub fn frame(&self, i: usize) -> (Frame, TruthRow) {
        let (frame, mut truth) = self.frame_all(i);
        (frame, truth.swap_remove(0))
    }

    /// Frame `i` and every robot's ground truth, by robot id. All robots are cast into the one
    /// frame, so they hide one another; each robot's `visible_points` counts its own points.
    pub fn frame_all(&self, i: usize) -> (Frame, Vec<TruthRow>) {
        let stamp_s = self.stamp_s(i);
        let robots = self.scenario.robots();
        let mut cloud = match &self.sensor {
            SensorSim::Stereo(s) => {
                let posed: Vec<_> = robots
                    .iter()
                    .map(|traj| self.shape.pose(&traj.state_at(stamp_s).pose))
                    .collect();
                let people: Vec<_> = self
                    .scenario
                    .people
                    .iter()
                    .filter_map(|p| p.posed(stamp_s))
                    .collect();
                s.frame(i as u64, &posed, &people, &self.key)
            }
            SensorSim::Lidar(l) => {
                let (period, _) = self.timing();
                l.frame(
                    i as u64,
                    i as f64 * period,
                    &self.shape,
                    &robots,
                    &self.scenario.people,
                    &self.key,
                )
            }
        };
        // Robot k's points were labelled 1 + k: count them, then label every robot point 1.
        let mut visible = vec![0usize; robots.len()];
        if let Some(labels) = &mut cloud.labels {
            for l in labels.iter_mut().filter(|l| **l > 0) {
                if let Some(v) = visible.get_mut(usize::from(*l) - 1) {
                    *v += 1;
                }
                *l = 1;
            }
        }
        let truth = (0..robots.len())
            .map(|k| self.truth_of(k, i, stamp_s, visible[k]))
            .collect();
        (Frame { stamp_s, cloud }, truth)
    }

    /// Robot 0's state at `stamp_s` in the floor frame.
    pub fn truth(&self, frame: usize, stamp_s: f64, visible_points: usize) -> TruthRow {
        self.truth_of(0, frame, stamp_s, visible_points)
    }

    /// Robot `k`'s state at `stamp_s` in the floor frame (`k` below the number of robots).
    pub fn truth_of(
        &self,
        k: usize,
        frame: usize,
        stamp_s: f64,
        visible_points: usize,
    ) -> TruthRow {
        let s = self.scenario.robots()[k].state_at(stamp_s);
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
            robot_id: k as u32,
        }
    }

    /// Where each person of the scenario who is in the room at frame `frame` stands, in the floor
    /// frame (by person index).
    pub fn people_at(&self, frame: usize) -> Vec<PersonRow> {
        let stamp_s = self.stamp_s(frame);
        let r = self.floor_from_world.rotation;
        self.scenario
            .people
            .iter()
            .enumerate()
            .filter_map(|(k, person)| {
                let pose = person.pose_at(stamp_s)?;
                let c =
                    self.floor_from_world * Point3::new(pose.centre_m[0], pose.centre_m[1], 0.0);
                let h = r * Vector3::new(pose.heading_rad.cos(), pose.heading_rad.sin(), 0.0);
                Some(PersonRow {
                    frame,
                    stamp_s,
                    person_id: k as u32,
                    x_m: c.x,
                    y_m: c.y,
                    heading_rad: h.y.atan2(h.x),
                })
            })
            .collect()
    }
}

/// Robots must never overlap: their centres stay more than twice the footprint radius apart
/// (sampled every 10 ms over the run).
fn check_apart(scenario: &Scenario, model: &crate::robot::RobotModel) -> Result<(), SimError> {
    let robots = scenario.robots();
    let apart_m = 2.0 * model.footprint_radius_m();
    for i in 0..robots.len() {
        for j in i + 1..robots.len() {
            let (d, t) = super::closest_approach(robots[i], robots[j], scenario.duration_s);
            if d <= apart_m {
                return Err(SimError::Invalid {
                    key: "other_robots".into(),
                    message: format!(
                        "robots {i} and {j} overlap at {t:.2} s: centres {d:.3} m apart, the footprints need more than {apart_m:.3} m"
                    ),
                });
            }
        }
    }
    Ok(())
}
