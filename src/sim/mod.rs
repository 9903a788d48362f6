//! The simulator: a Cube 1 LiDAR or a D435i camera watching a TurtleBot 4 drive through a cluttered
//! room, with exact ground truth (the paper's experiment, simulated).
//!
//! A [`Scenario`] (sensor kind and pose, sensor model, robot, [`Trajectory`], duration, seed,
//! [`Scene`]) becomes a [`Simulator`], which casts the static scene once and then makes each frame by
//! recasting only the rays that can reach the robot. [`run`] streams `(Frame, TruthRow)` pairs in
//! memory; `startrack simulate` writes them to files. Frames are in the sensor frame (label 1 = robot),
//! truth in the floor frame (docs/design.md, "Frames and units"). Noise is keyed by (seed, frame, ray),
//! so the output does not depend on the thread count. A scenario's `people` ([`Person`]) walk
//! through the room as moving clutter: cast with the robots, labelled 0, not in the truth.
//!
//! ```
//! use startrack::sim::{self, Scenario, Trajectory};
//! use startrack::Sensor;
//!
//! let scenario = Scenario { duration_s: 0.5, ..Scenario::preset(Sensor::Cube1, Trajectory::straight()) };
//! let frames: Vec<_> = sim::run(&scenario).unwrap().collect();
//! assert_eq!(frames.len(), 2); // 4.4 Hz, stamped at the middle of each 0.227 s scan
//! assert!(frames[0].1.visible_points > 50);
//! ```

mod as_built;
mod crossing;
pub(crate) mod lidar;
pub(crate) mod noise;
mod person;
mod pose;
mod random;
pub(crate) mod robot;
mod scenario;
pub(crate) mod scene;
mod simulator;
pub(crate) mod stereo;
pub(crate) mod trajectory;
mod walker;

use std::path::PathBuf;

pub use as_built::AsBuilt;
pub use crossing::{
    Crossing, MAX_APPROACH_M, MIN_APPROACH_M, MIN_CROSSING_ANGLE_DEG, closest_approach,
    crossing_paths, crossings, whole_robot_range_m, with_crossing_robots,
};
pub use lidar::LidarModel;
pub use person::{Person, PersonPose};
pub use pose::SensorPose;
pub use random::{MIN_VISIBLE_AREA_M2, RandomScene, RangeLimits, random_scene, scene_config};
pub use scenario::{RobotSpec, Scenario, SensorSetup};
pub use scene::{Object, Room, Scene, SceneError};
pub use simulator::Simulator;
pub use stereo::{Resolution, StereoModel};
pub use trajectory::{Segment, Trajectory, TrajectoryError, WaypointPath};
pub use walker::{PERSON_APPROACH_M, person_approach, with_person};

use crate::cloud::Frame;
use crate::runfiles::TruthRow;

/// A scenario that cannot be simulated, naming the file or key.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("reading scenario {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("scenario {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("scenario key `{key}`: {message}")]
    Invalid { key: String, message: String },
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
}

/// Simulates `scenario`: every frame with its ground truth (robot 0's, the only one of a
/// single-robot scenario), in order.
///
/// The static scene is cast before this returns; each `next()` makes one frame.
pub fn run(scenario: &Scenario) -> Result<impl Iterator<Item = (Frame, TruthRow)>, SimError> {
    let sim = Simulator::new(scenario)?;
    Ok((0..sim.frame_count()).map(move |i| sim.frame(i)))
}

/// [`run`] with every robot's truth: per frame one [`TruthRow`] per robot, by robot id.
pub fn run_all(
    scenario: &Scenario,
) -> Result<impl Iterator<Item = (Frame, Vec<TruthRow>)>, SimError> {
    let sim = Simulator::new(scenario)?;
    Ok((0..sim.frame_count()).map(move |i| sim.frame_all(i)))
}
