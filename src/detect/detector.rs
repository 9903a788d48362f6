//! The detector of paper Algorithm 1: the ground plane once, then per frame crop → ground removal →
//! DBSCAN → PCA box per cluster → features → cost; the lowest-cost cluster with J ≤ γ3 is the robot.
//!
//! Takes a [`Config`] and the recording's first cloud (or a known plane); gives, per frame, a
//! [`FrameDetection`]: the robot [`Detection`] if any, every cluster as a [`Candidate`] sorted by cost,
//! and the point counts of each stage. The prior features come from `target.urdf` (the union of the
//! URDF's collision primitives, [`RobotModel::prior_features`]) when set, else `target.features`.
//! All per-frame buffers are owned by the [`Detector`] and reused.

use std::path::PathBuf;

use nalgebra::Vector3;

use super::crop::Area;
use super::dbscan::{Dbscan, DbscanError};
use super::features::{box_features, cost};
use super::ground::{GroundError, fit_ground_plane, is_ground};
use super::obb::fit_box;
use super::{Candidate, Detection};
use crate::cloud::PointCloud;
use crate::config::Config;
use crate::geometry::{FloorFrame, Plane};
use crate::robot::{RobotError, RobotModel};

/// Why a detector cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error(transparent)]
    Ground(#[from] GroundError),
    #[error("robot prior (target.urdf): {0}")]
    Robot(#[from] RobotError),
    #[error("cluster parameters or area: {0}")]
    Cluster(#[from] DbscanError),
    /// No floor frame: the sensor lies on the fitted plane or looks along its normal.
    #[error(
        "no floor frame for the fitted plane {plane:?} and sensor.forward_axis {forward_axis:?}: the \
         sensor lies on the plane or its forward axis is perpendicular to it"
    )]
    FloorFrame {
        plane: [f64; 4],
        forward_axis: [f64; 3],
    },
}

/// Where the prior features came from.
#[derive(Debug, Clone, PartialEq)]
pub enum PriorSource {
    /// `target.features` of the configuration.
    Config,
    /// The collision primitives of this URDF (`target.urdf`).
    Urdf(PathBuf),
}

/// The robot prior the cost compares against.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    /// f_p: [l1, l2, l3, var, l1·l2, l1·l3, l2·l3].
    pub features: [f64; 7],
    pub source: PriorSource,
    /// Mesh collisions of the URDF that the prior leaves out (`link: filename`); empty for `Config`.
    pub meshes: Vec<String>,
}

impl Prior {
    /// The prior of a configuration: from `target.urdf` when set, else `target.features`.
    pub fn from_config(config: &Config) -> Result<Self, RobotError> {
        match &config.target.urdf {
            Some(path) => {
                let robot = RobotModel::from_urdf_file(path)?;
                Ok(Self {
                    features: robot.prior_features(),
                    source: PriorSource::Urdf(path.clone()),
                    meshes: robot.meshes,
                })
            }
            None => Ok(Self {
                features: config.target.features,
                source: PriorSource::Config,
                meshes: Vec::new(),
            }),
        }
    }
}

/// Point counts of one frame's stages.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DetectStats {
    pub input_points: usize,
    /// Inside the operation area.
    pub after_crop: usize,
    /// Inside the area and farther than γ2 from the ground plane.
    pub after_ground: usize,
    /// DBSCAN clusters.
    pub clusters: usize,
}

/// The detector's result for one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameDetection {
    /// The robot, when a cluster's cost is at most γ3.
    pub detection: Option<Detection>,
    /// Every cluster, sorted by cost (lowest first).
    pub candidates: Vec<Candidate>,
    pub stats: DetectStats,
}

/// The heuristic detector of paper Algorithm 1, with its fitted ground plane and reusable buffers.
#[derive(Debug)]
pub struct Detector {
    plane: Plane,
    floor: FloorFrame,
    prior: Prior,
    area: Area,
    remove_m: f64,
    weights: [f64; 7],
    max_cost: f64,
    dbscan: Dbscan,
    kept: Vec<[f32; 3]>,
    cluster_points: Vec<[f32; 3]>,
}

impl Detector {
    /// Fits the ground plane on `init_cloud` (paper Algorithm 1, initialisation) and resolves the prior.
    pub fn new(config: &Config, init_cloud: &PointCloud) -> Result<Self, DetectError> {
        let fit = fit_ground_plane(&init_cloud.points, &config.ground)?;
        Self::from_plane(config, fit.plane)
    }

    /// A detector for a known ground plane (in the sensor frame).
    pub fn from_plane(config: &Config, plane: Plane) -> Result<Self, DetectError> {
        let forward = Vector3::from(config.sensor.forward_axis);
        let floor = FloorFrame::new(&plane, &forward).ok_or(DetectError::FloorFrame {
            plane: plane.coefficients(),
            forward_axis: config.sensor.forward_axis,
        })?;
        let prior = Prior::from_config(config)?;
        let dbscan = Dbscan::new(config.cluster.eps_m, config.cluster.min_points)?;
        // Cropped points lie in the area, so DBSCAN accepts every frame when it accepts the area.
        let area = Area::from_config(&config.area);
        let extent_m = (0..3)
            .map(|i| area.max_m[i] - area.min_m[i])
            .fold(0.0, f64::max);
        if extent_m.is_nan() || extent_m > dbscan.max_extent_m() {
            return Err(DbscanError::TooLarge {
                extent_m,
                max_m: dbscan.max_extent_m(),
            }
            .into());
        }
        Ok(Self {
            plane: plane.facing_origin(),
            floor,
            prior,
            area,
            remove_m: config.ground.remove_m,
            weights: config.target.weights,
            max_cost: config.target.max_cost,
            dbscan,
            kept: Vec::new(),
            cluster_points: Vec::new(),
        })
    }

    /// The ground plane, in the sensor frame, its normal towards the sensor.
    pub fn plane(&self) -> &Plane {
        &self.plane
    }

    /// The floor frame of the ground plane.
    pub fn floor(&self) -> &FloorFrame {
        &self.floor
    }

    /// The prior features and where they came from (including any URDF meshes left out).
    pub fn prior(&self) -> &Prior {
        &self.prior
    }

    /// Finds the robot in one cloud (paper Algorithm 1, detection).
    pub fn detect(&mut self, cloud: &PointCloud) -> FrameDetection {
        let mut stats = DetectStats {
            input_points: cloud.len(),
            ..DetectStats::default()
        };
        // Crop and ground removal in one pass over the frame.
        self.kept.clear();
        for p in &cloud.points {
            if self.area.contains(p) {
                stats.after_crop += 1;
                if !is_ground(&self.plane, self.remove_m, p) {
                    self.kept.push(*p);
                }
            }
        }
        stats.after_ground = self.kept.len();
        // Cannot fail: the kept points lie in the area, whose extent `from_plane` checked.
        stats.clusters = self.dbscan.cluster(&self.kept).unwrap_or(0);

        let mut scored: Vec<(Candidate, usize)> = Vec::with_capacity(stats.clusters);
        for k in 0..stats.clusters {
            self.cluster_points.clear();
            let kept = &self.kept;
            self.cluster_points
                .extend(self.dbscan.members(k).iter().map(|&i| kept[i as usize]));
            let Some(obb) = fit_box(&self.cluster_points) else {
                continue;
            };
            let features = box_features(obb.edges_m);
            let cost = cost(&features, &self.prior.features, &self.weights);
            scored.push((
                Candidate {
                    obb,
                    points: self.cluster_points.len(),
                    features,
                    cost,
                    center_floor: self.floor.to_floor(&obb.center),
                },
                k,
            ));
        }
        scored.sort_by(|a, b| a.0.cost.total_cmp(&b.0.cost));
        let detection = match scored.first() {
            Some((best, k)) if best.cost <= self.max_cost => Some(Detection {
                points: self
                    .dbscan
                    .members(*k)
                    .iter()
                    .map(|&i| self.kept[i as usize])
                    .collect(),
                robot: best.clone(),
                others: scored[1..].iter().map(|(c, _)| c.clone()).collect(),
            }),
            _ => None,
        };
        FrameDetection {
            detection,
            candidates: scored.into_iter().map(|(c, _)| c).collect(),
            stats,
        }
    }
}
