//! The heuristic detector of paper Algorithm 1: ground plane once per recording, then per frame crop,
//! ground removal, DBSCAN, a PCA box per cluster, and the lowest-cost cluster against the robot prior.
//!
//! Stages, one file each: [`ground`] (initial band, RANSAC, ground removal), [`voxel`], [`crop`],
//! [`dbscan`] (with [`range_eps`], its eps by range), [`obb`] (PCA box), [`features`] (features and cost), [`limits`] (the height cap, cut
//! test and minimum length from the robot description and the sensor's noise), and [`detector`],
//! which strings them together. `Pipeline::detect_only` (in `crate::pipeline`) runs it over a whole recording.

pub mod crop;
pub mod dbscan;
pub mod detector;
pub mod features;
pub mod ground;
pub mod limits;
pub mod obb;
pub mod range_eps;
pub mod silhouette;
pub mod stack;
pub mod views;
pub mod voxel;

use nalgebra::{Matrix3, Vector3};

pub use dbscan::{Dbscan, DbscanError, NOISE};
pub use detector::{
    DetectError, DetectStats, Detector, FrameDetection, Prior, PriorSource, StageTrace, robot_of,
};
pub use ground::{GroundError, GroundFit, fit_ground_plane, refine_plane};
pub use limits::Limits;
pub use obb::fit_box;

/// A PCA-aligned box, in the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedBox {
    /// Box centre (the middle of the extents along each axis, not the centroid).
    pub center: Vector3<f64>,
    /// Unit axes as columns, matching `edges_m`.
    pub axes: Matrix3<f64>,
    /// Edge lengths l1 ≥ l2 ≥ l3, in metres.
    pub edges_m: [f64; 3],
}

/// One DBSCAN cluster scored against the prior.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub obb: OrientedBox,
    /// Number of points in the cluster.
    pub points: usize,
    pub features: [f64; 7],
    /// J = Σ w_i |f_i − f_p,i| (with `target.views`: the least over the robot's views and its whole
    /// box, plus the edge and fill excesses, `views`).
    pub cost: f64,
    /// The box centre in the floor frame.
    pub center_floor: Vector3<f64>,
    /// Cut by the height cap ([`Limits::max_height_m`]): points just above the cap lie over its centre,
    /// so it is the stub of a taller object and never the robot.
    pub cut: bool,
    /// How solid it is as the sensor sees it (`silhouette`): measured, with `target.views`, for
    /// candidates with J ≤ γ3.
    pub fill: Option<f64>,
    /// Fits inside the robot: each box edge at most the robot's whole box's (the prior's, sorted
    /// alike) plus the sensor's edge tolerance at its range. A cluster that fits but costs more than
    /// γ3 may be the part of a robot hidden in part or cut by the field of view: the track manager
    /// lets it update a confirmed track only (`docs/tracker.md`, "Parts of the robot").
    pub part: bool,
}

impl Candidate {
    /// May this cluster be the robot: J ≤ γ3 (`max_cost`) and not cut by the height cap.
    pub fn may_be_robot(&self, max_cost: f64) -> bool {
        self.cost <= max_cost && !self.cut
    }

    /// May this cluster be part of a robot seen in part: it fits inside the robot, is not cut by
    /// the height cap, and costs more than γ3 (`max_cost`; one that costs less is offered whole).
    pub fn may_be_part(&self, max_cost: f64) -> bool {
        self.part && !self.cut && self.cost > max_cost
    }
}

/// The robot found in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The robot cluster's points, in the sensor frame.
    pub points: Vec<[f32; 3]>,
    /// Their times from the frame's stamp, when the cloud had them ([`crate::PointCloud::times`]).
    pub times: Option<Vec<f32>>,
    /// The robot cluster's box, features and cost.
    pub robot: Candidate,
    /// The other clusters, sorted by cost (for debugging).
    pub others: Vec<Candidate>,
}

/// The heap bytes a buffer holds (its capacity, not its length): the unit of the detector's
/// `reserved_bytes` reports, which the bounded-memory tests compare across frames.
pub(crate) fn heap_bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}
