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
pub mod robot;
pub mod runfiles;
pub mod sim;
pub mod track;

pub use cloud::{Frame, PointCloud};
pub use config::{Config, Sensor};
pub use detect::Detection;
pub use geometry::{FloorFrame, Plane};
pub use pipeline::Pipeline;
pub use robot::RobotModel;
pub use track::TrackStatus;

/// The README's code blocks, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

/// Building blocks the integration tests, benches and examples reach into; not part of the API, and
/// free to change.
#[doc(hidden)]
pub mod internals {
    /// The readers' and writers' parts, by family (see `io`).
    pub mod io {
        pub use crate::io::files::{frames, pcd, ply};
        pub use crate::io::ros::{
            bag, cdr, compressed, db3_write, mcap_read, mcap_write, msgs, open_bag, pointcloud2,
            realsense, ros1bag, sqlite3, topic_list,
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
    /// Evaluation's geometry: contour and footprint polygons, IoU.
    pub mod eval {
        pub mod shape {
            pub use crate::eval::shape::*;
        }
    }
}
