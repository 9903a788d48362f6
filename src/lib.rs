//! startrack finds and tracks a mobile robot in 3D point clouds from a LiDAR or a depth camera.
//!
//! It implements Shuai et al. 2024, *A comparison of extended object tracking with multi-modal
//! sensors in indoor environment*: a heuristic detector finds the robot's points in each cloud, an
//! extended object tracker estimates its centre, velocity and star-convex outline, and a simulator
//! with exact ground truth and an evaluator measure both (`docs/design.md` in the repository has the
//! whole design, `docs/tracker.md` the tracker's mathematics).
//!
//! # The pipeline
//!
//! ```text
//! io::open / sim::run ──> Frame ──> Detector ──> FrameDetection ──> TrackManager ──> TrackOutput
//!  (sensor frame)                   (ground plane,   (robot + candidates,  (GP-EOT tracks,     (floor
//!                                    DBSCAN, cost)    floor-frame boxes)    iterated EKF)       frame)
//! ```
//!
//! 1. **Frames in.** [`io::open`] streams the [`Frame`]s of a recording (rosbag2 MCAP or SQLite,
//!    ROS 1, Blickfeld `.bfpc`, depth images) or of a folder of PCD/PLY files; [`sim::run`] simulates
//!    them with their truth. A [`Frame`] is a stamp and a [`PointCloud`] in the sensor frame.
//! 2. **Configuration.** [`Config::preset`] gives the measured settings per [`Sensor`],
//!    [`Config::paper`] the paper's; [`RobotModel`] reads the robot's URDF (the TurtleBot 4 ships).
//! 3. **Detection.** [`Detector`] fits the ground [`Plane`] on the first cloud and then finds the
//!    robot in each cloud ([`Detection`], [`Candidate`]s) in the floor frame of [`FloorFrame`].
//! 4. **Tracking.** [`TrackManager`] keeps a track per candidate and reports the robot's
//!    [`TrackOutput`] with its [`Estimate`]; [`Tracker`] is the single-track filter for your own
//!    contour points.
//! 5. **The loop.** [`Pipeline`] drives both, one [`FrameOutput`] per frame; start here.
//! 6. **Files out and evaluation.** [`runfiles`] writes and reads the run's CSV and JSON files,
//!    [`eval`] scores them against the truth ([`eval::evaluate`], [`eval::Metrics`]), [`plot`] draws
//!    them; [`experiment::run_simulated`] does all of it in memory for one simulated scenario.
//!
//! # Where to start
//!
//! ```
//! use startrack::{Config, Pipeline, RobotModel, Sensor, sim};
//!
//! let config = Config::preset(Sensor::Cube1);
//! let robot = RobotModel::turtlebot4();
//! let scenario = sim::Scenario {
//!     duration_s: 2.0,
//!     ..sim::Scenario::preset(Sensor::Cube1, sim::Trajectory::straight())
//! };
//! let mut pipeline = Pipeline::new(&config, &robot)?;
//! for (frame, _truth) in sim::run(&scenario)? {
//!     let out = pipeline.step(&frame, &mut ())?;
//!     println!("frame {}: robot found: {}", out.index, out.robot.is_some());
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! For a recording, replace the simulator with `startrack::io::open(path, &Default::default())?`.

mod cloud;
mod config;
mod detect;
mod geometry;
mod pipeline;
mod raycast;
mod robot;
mod track;

pub mod eval;
pub mod experiment;
pub mod fusion;
pub mod io;
pub mod live;
pub mod plot;
pub mod runfiles;
pub mod sim;

pub use cloud::{Frame, PointCloud};
/// The configuration, one section per stage. Start from a preset and change what you measured; TOML
/// files (`startrack config --sensor S` prints one) merge over it.
///
/// ```
/// use startrack::{Config, Sensor};
///
/// let mut config = Config::preset(Sensor::D435i);
/// config.cluster.eps_m = 0.05;
/// config.validate()?;
/// assert_ne!(config, Config::paper(Sensor::D435i));
/// # Ok::<(), startrack::ConfigError>(())
/// ```
pub use config::Config;
pub use config::{
    AreaConfig, BandSource, ClusterConfig, ConfigError, ContourConfig, ContourEstimator, EpsMode,
    GpMean, GroundConfig, KernelDerivative, LimitSource, ManagerConfig, Motion, PriorShape, Sensor,
    SensorConfig, SensorNoise, ShapeKnowledge, StopTest, TargetConfig, TrackerConfig,
    TrackerPreset,
};
/// The detector of paper Algorithm 1: fitted on the first cloud, then one call per cloud.
///
/// ```
/// use startrack::{Config, Detector, Sensor, sim};
///
/// let scenario = sim::Scenario {
///     duration_s: 0.3,
///     ..sim::Scenario::preset(Sensor::Cube1, sim::Trajectory::straight())
/// };
/// let (frame, truth) = sim::run(&scenario)?.next().ok_or("no frame")?;
/// let mut detector = Detector::new(&Config::preset(Sensor::Cube1), &frame.cloud)?;
/// let found = detector.detect(&frame.cloud);
/// let robot = found.detection.ok_or("no robot")?.robot;
/// // The box centre, in the floor frame, lies within a few centimetres of the true centre.
/// let miss_m = (robot.center_floor.x - truth.x_m).hypot(robot.center_floor.y - truth.y_m);
/// assert!(miss_m < 0.25, "{miss_m}");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub use detect::Detector;
pub use detect::{
    Candidate, DetectError, DetectStats, Detection, FrameDetection, Limits, OrientedBox, Prior,
    PriorSource,
};
pub use geometry::{FloorFrame, Plane};
pub use pipeline::{FrameOutput, Pipeline, PipelineError, Stage, StageClock};
pub use robot::RobotError;
/// A robot description: the collision primitives of a URDF, the detector's prior and the tracker's
/// footprint.
///
/// ```
/// let robot = startrack::RobotModel::turtlebot4();
/// assert!(robot.height_m() > 0.3 && robot.footprint_radius_m() > 0.15);
/// let [l1, l2, l3] = robot.box_edges();
/// assert!(l1 >= l2 && l2 >= l3);
/// ```
pub use robot::RobotModel;
/// Several tracks at once, one per candidate: what [`Pipeline`] drives. Offer it the candidates a
/// [`Detector`] found; it associates, updates, confirms and reports the robot.
///
/// ```
/// use startrack::{Config, Detector, Offer, RobotModel, Sensor, TrackManager, sim};
///
/// let config = Config::preset(Sensor::Cube1);
/// let mut manager = TrackManager::new(&config.tracker, &RobotModel::turtlebot4())?;
/// let scenario = sim::Scenario {
///     duration_s: 2.0,
///     ..sim::Scenario::preset(Sensor::Cube1, sim::Trajectory::straight())
/// };
/// let mut detector: Option<Detector> = None;
/// let mut reported = 0;
/// for (i, (frame, _truth)) in sim::run(&scenario)?.enumerate() {
///     let detector = match &mut detector {
///         Some(d) => d,
///         None => detector.insert(Detector::new(&config, &frame.cloud)?),
///     };
///     let found = detector.detect(&frame.cloud);
///     let offers: Vec<Offer> = (0..found.candidates.len())
///         .filter(|&k| found.candidates[k].may_be_robot(config.target.max_cost))
///         .map(|k| {
///             let c = &found.candidates[k];
///             Offer {
///                 centre_m: [c.center_floor.x, c.center_floor.y],
///                 cost: c.cost,
///                 points: detector.candidate_points(k),
///                 times: detector.candidate_times(k),
///                 part: false,
///             }
///         })
///         .collect();
///     let out = manager.step(i, frame.stamp_s, &offers, detector.floor())?;
///     reported += usize::from(out.reported_id.is_some());
/// }
/// assert!(reported > 0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub use track::TrackManager;
/// One track, for your own contour points (floor frame, metres): what `startrack filter` runs.
///
/// ```
/// use nalgebra::Vector2;
/// use startrack::{RobotModel, TrackStatus, Tracker, TrackerConfig};
///
/// let mut tracker = Tracker::new(&TrackerConfig::default(), &RobotModel::turtlebot4())?;
/// let points: Vec<Vector2<f64>> = (0..20)
///     .map(|i| {
///         let a = std::f64::consts::PI * (0.5 + i as f64 / 19.0);
///         Vector2::new(2.0 + 0.17 * a.cos(), 0.17 * a.sin())
///     })
///     .collect();
/// let out = tracker.step(0, 0.0, Some(&points))?;
/// assert_eq!(out.status, TrackStatus::Tracking);
/// let out = tracker.step(1, 0.1, None)?;
/// assert_eq!(out.status, TrackStatus::Coasting);
/// # Ok::<(), startrack::TrackError>(())
/// ```
pub use track::Tracker;
pub use track::{
    Contour, Estimate, ManagedTrack, ManagerOutput, Model, Offer, TrackError, TrackOutput,
    TrackStage, TrackStatus,
};

/// The README's code blocks, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

/// Building blocks the integration tests, benches, examples and the binary reach into: not part of
/// the API, not documented, free to change. Each stage's module is re-exported whole here.
#[doc(hidden)]
pub mod internals {
    /// The configuration module (sections, presets, paths relative to a file).
    pub mod config {
        pub use crate::config::*;
    }
    /// The detector's stages: ground fit, voxel filter, crop, DBSCAN, boxes, features, limits.
    pub mod detect {
        pub use crate::detect::*;
    }
    /// The tracker's parts: GP, model, IEKF, contour, assignment.
    pub mod track {
        pub use crate::track::*;
    }
    /// Planes, floor frames, angles.
    pub mod geometry {
        pub use crate::geometry::*;
    }
    /// URDF primitives and the shipped robot.
    pub mod robot {
        pub use crate::robot::*;
    }
    /// The readers' and writers' parts, by family (see `io`).
    pub mod io {
        pub use crate::io::files::{frames, lzf, pcd, ply};
        pub use crate::io::ros::{
            bag, cdr, compressed, db3_write, mcap_read, mcap_records, mcap_write, msgs, open_bag,
            pointcloud2, realsense, ros1bag, sqlite3, topic_list,
        };
        /// Blickfeld `.bfpc` recordings.
        pub mod bfpc {
            pub use crate::io::blickfeld::*;
        }
        /// Depth images and folders of depth PNGs.
        pub mod depth {
            pub use crate::io::depth::*;
        }
    }
    /// Exact ray–primitive intersection (the simulator's, and the detector's views of the robot).
    pub mod raycast {
        pub use crate::raycast::*;
    }
    /// The simulator's parts: sensor models, noise, the robot's shape.
    pub mod sim {
        pub mod lidar {
            pub use crate::sim::lidar::*;
        }
        pub mod noise {
            pub use crate::sim::noise::*;
        }
        pub mod robot {
            pub use crate::sim::robot::*;
        }
        pub mod scene {
            pub use crate::sim::scene::*;
        }
        pub mod stereo {
            pub use crate::sim::stereo::*;
        }
        pub mod trajectory {
            pub use crate::sim::trajectory::*;
        }
    }
    /// Evaluation's geometry: contour and footprint polygons, IoU.
    pub mod eval {
        pub mod shape {
            pub use crate::eval::shape::*;
        }
    }
}
