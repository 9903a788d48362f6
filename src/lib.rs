//! startrack finds and tracks a mobile robot in 3D point clouds from a LiDAR or a depth camera.
//!
//! The pipeline (see `docs/design.md`): recordings or the simulator give [`Frame`]s in the sensor frame;
//! [`detect`] fits the ground plane once and finds the robot in every frame (paper Algorithm 1);
//! [`track`] runs the GP star-convex extended object tracker with an iterated EKF in the floor frame;
//! [`Pipeline`] drives both frame by frame;
//! [`eval`] measures the result against ground truth and [`plot`] draws it.

pub mod cloud;
pub mod config;
pub mod detect;
pub mod eval;
pub mod experiment;
pub mod geometry;
pub mod io;
pub mod pipeline;
pub mod plot;
pub mod raycast;
pub mod robot;
pub mod sim;
pub mod track;

pub use cloud::{Frame, PointCloud};
pub use config::{Config, Sensor};
pub use detect::Detection;
pub use geometry::{FloorFrame, Plane};
pub use pipeline::Pipeline;
pub use robot::RobotModel;

/// The README's code blocks, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
