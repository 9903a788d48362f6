//! The GP star-convex extended object tracker (paper section 3.2, `docs/tracker.md`).
//!
//! Takes contour points in the floor frame (from [`ContourExtractor::extract`] on a [`crate::detect::Detection`],
//! or from a user's own detector) with their stamps; gives an [`Estimate`] per frame: centre, ψ,
//! velocity, yaw rate and N contour radii with their covariance. [`model`] holds the state, the motion
//! model ([`predict`]) and the measurement model, [`gp`] the Gaussian process on the circle, [`iekf`]
//! the iterated EKF in information form ([`update`]), [`contour`] the measurement extraction, and
//! [`Tracker`] (the only type with state across frames) the track's life cycle.
//!
//! ```
//! use nalgebra::Vector2;
//! use startrack::{TrackStatus, Tracker, TrackerConfig};
//! let mut tracker = Tracker::new(&TrackerConfig::default(), &startrack::RobotModel::turtlebot4()).unwrap();
//! let points: Vec<Vector2<f64>> = (0..20)
//!     .map(|i| {
//!         let a = std::f64::consts::PI * (0.5 + i as f64 / 19.0);
//!         Vector2::new(2.0 + 0.17 * a.cos(), 0.17 * a.sin())
//!     })
//!     .collect();
//! let out = tracker.step(0, 0.0, Some(&points)).unwrap();
//! assert_eq!(out.status, TrackStatus::Tracking);
//! let out = tracker.step(1, 0.1, None).unwrap();
//! assert_eq!(out.status, TrackStatus::Coasting);
//! ```

mod assign;
pub mod contour;
pub mod gp;
pub mod iekf;
mod learnt;
mod manager;
pub mod model;
mod tracker;
mod view;

pub use assign::Assigner;
pub use contour::{Contour, ContourExtractor};
pub use iekf::{IekfOptions, Updated, update, update_with_noise};
pub use manager::{ManagedTrack, ManagerOutput, Offer, ReportedTrack, TrackManager, TrackStage};
pub use model::{Estimate, Model, predict};
pub use tracker::{TrackOutput, TrackStatus, Tracker};

use crate::config::ConfigError;

/// A tracker failure, as a value: numerical (a factorisation failed) or an invalid input.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    /// A matrix that must be positive definite is not (its Cholesky factorisation failed).
    #[error("{what} is not positive definite")]
    NotPositiveDefinite { what: &'static str },
    /// A computed quantity is NaN or infinite.
    #[error("{what} is not finite")]
    NonFinite { what: &'static str },
    /// Time went backwards between two frames.
    #[error("frame {frame}: stamp {stamp_s} s is before the previous frame's {previous_s} s")]
    TimeWentBackwards {
        frame: usize,
        stamp_s: f64,
        previous_s: f64,
    },
    /// A stamp is NaN or infinite.
    #[error("frame {frame}: stamp {stamp_s} is not a finite number of seconds")]
    InvalidStamp { frame: usize, stamp_s: f64 },
    /// A prediction interval is negative or not finite.
    #[error("prediction interval {dt_s} s is negative or not finite")]
    InvalidInterval { dt_s: f64 },
    /// An estimate's state does not have the model's dimension.
    #[error("estimate has {got} states, the model {expected}")]
    StateSize { expected: usize, got: usize },
    /// The prior extent from the robot description is unusable.
    #[error("prior extent radius {radius_m} m from the robot description is not positive")]
    InvalidPrior { radius_m: f64 },
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
}
