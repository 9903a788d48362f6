//! The detector of paper Algorithm 1: the ground plane once, then per frame crop → ground removal →
//! DBSCAN → PCA box per cluster → features → cost; the lowest-cost cluster with J ≤ γ3 is the robot.
//!
//! Takes a [`Config`] and the recording's first cloud (or a known plane); gives, per frame, a
//! [`FrameDetection`]: the robot [`Detection`] if any, every cluster as a [`Candidate`] sorted by cost,
//! and the point counts of each stage. The robot description is `target.urdf`, else the shipped
//! TurtleBot 4; the prior features are those of its collision primitives' box
//! ([`features::prior_features`](super::features::prior_features)) unless `target.features` gives
//! numbers and no URDF is set. All per-frame buffers are owned by the [`Detector`] and reused.
//!
//! Beyond the paper, each switchable in the config (defaults are the paper's; the presets set what
//! was measured to help): a height cap drops points above the robot's height with the ground, and a
//! cluster with points just above that cap over its centre (a taller object's stub) is not the robot;
//! `target.min_points` and a minimum length drop small clusters from the candidates. With
//! `target.limits = "robot"` (the presets) the cap, the cut test and the minimum length are derived
//! from the robot description and the sensor's noise ([`Limits`], formulas in
//! [`super::limits`]). Choosing among the candidates with the help of tracks is the track manager's
//! job (`crate::track::TrackManager`): every candidate is returned with its points
//! ([`Detector::candidate_points`]).

use std::path::PathBuf;

use nalgebra::Vector3;

use super::crop::Area;
use super::dbscan::{Dbscan, DbscanError, RangeEps};
use super::features::{box_features, cost, prior_features};
use super::ground::{GroundError, fit_ground_plane, height_above};
use super::limits::Limits;
use super::obb::fit_box;
use super::silhouette::Silhouette;
use super::stack::{FloorBox, Stacker};
use super::views::{
    RANGE_STEP_M, ViewSetup, ViewTable, edge_tolerance_m, fill_cell_rad, fill_excess,
};
use super::{Candidate, Detection};
use crate::cloud::PointCloud;
use crate::config::{Config, Sensor};
use crate::geometry::{FloorFrame, Plane};
use crate::robot::{RobotError, RobotModel};

mod trace;
pub use trace::StageTrace;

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
    /// The collision primitives of the shipped TurtleBot 4 (`RobotModel::turtlebot4`): no
    /// `target.urdf` and `target.features = "urdf"`.
    Shipped,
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
    /// The prior of a configuration: from `target.urdf` when set, else the numbers of
    /// `target.features`, else (`"urdf"`) the shipped TurtleBot 4's.
    pub fn from_config(config: &Config) -> Result<Self, RobotError> {
        Ok(Self::of(config, &robot_of(config)?))
    }

    /// The prior of `config` whose robot description is `robot` (what [`robot_of`] gives).
    fn of(config: &Config, robot: &RobotModel) -> Self {
        match (&config.target.urdf, config.target.features) {
            (Some(path), _) => Self {
                features: prior_features(robot),
                source: PriorSource::Urdf(path.clone()),
                meshes: robot.meshes.clone(),
            },
            (None, Some(features)) => Self {
                features,
                source: PriorSource::Config,
                meshes: Vec::new(),
            },
            (None, None) => Self {
                features: prior_features(robot),
                source: PriorSource::Shipped,
                meshes: Vec::new(),
            },
        }
    }
}

/// The robot description of a configuration: `target.urdf` when set, else the shipped TurtleBot 4.
pub fn robot_of(config: &Config) -> Result<RobotModel, RobotError> {
    match &config.target.urdf {
        Some(path) => RobotModel::from_urdf_file(path),
        None => Ok(RobotModel::turtlebot4()),
    }
}

/// Point counts of one frame's stages.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DetectStats {
    pub input_points: usize,
    /// Inside the operation area.
    pub after_crop: usize,
    /// Inside the area, farther than γ2 from the ground plane and not above `ground.max_height_m`.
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

/// The view table of a detector (`target.views`): the robot rendered at the fitted sensor height with
/// the detector's own steps, for ranges from the sensor's foot out to the operation area's farthest
/// corner plus the robot's reach.
fn view_table(
    config: &Config,
    robot: &RobotModel,
    floor: &FloorFrame,
    limits: &Limits,
    range_eps: Option<&RangeEps>,
) -> ViewTable {
    let far_m = super::limits::area_corners(config)
        .iter()
        .map(|c| {
            let q = floor.to_floor(c);
            q.x.hypot(q.y)
        })
        .fold(0.0, f64::max);
    let reach_m = robot.footprint_radius_m();
    let setup = ViewSetup {
        sensor: config.sensor.kind,
        sensor_height_m: floor.sensor_height_m,
        remove_m: config.ground.remove_m,
        max_height_m: limits.max_height_m.unwrap_or(f64::INFINITY),
        eps_m: config.cluster.eps_m,
        min_points: config.cluster.min_points,
        min_candidate_points: config.target.min_points,
        stack_span_m: limits.stack_span_m,
    };
    // With eps by range, each view clusters with the eps at the sensor's range to the robot's
    // middle (the distance; for a pitched camera its depth is a little less, and eps a little
    // larger than the detector's there).
    let mid_drop_m = floor.sensor_height_m - 0.5 * robot.height_m();
    let eps_of =
        |range_m: f64| range_eps.map_or(setup.eps_m, |t| t.eps_at(range_m.hypot(mid_drop_m)));
    ViewTable::with_eps(
        robot,
        &setup,
        RANGE_STEP_M,
        far_m.min(MAX_VIEW_RANGE_M) + reach_m,
        &eps_of,
    )
}

/// The fill excess and fill ratio of a candidate's `points` at horizontal range `range_m` against
/// the returns of the whole `frame` (`super::silhouette`, [`fill_excess`]): 0 and `None` where the
/// table has no fill at that range or the outline is not measured.
fn see_through(
    silhouette: &mut Silhouette,
    table: &ViewTable,
    sensor: Sensor,
    points: &[[f32; 3]],
    frame: &[[f32; 3]],
    up: &Vector3<f64>,
    range_m: f64,
) -> (f64, Option<f64>) {
    let Some(view_fill) = table.min_fill(range_m) else {
        return (0.0, None);
    };
    let cell = fill_cell_rad(sensor, range_m);
    let margin = edge_tolerance_m(sensor, range_m);
    match silhouette.fill_frame(points, frame, up, cell, margin) {
        Some(f) => (fill_excess(&f, view_fill), f.ratio()),
        None => (0.0, None),
    }
}

/// The farthest range the view table covers, in metres: beyond both sensors' working ranges
/// (`src/sim/random.rs`, `RangeLimits`), and a bound on the table's size for a huge area.
const MAX_VIEW_RANGE_M: f64 = 12.0;

/// The grid cell of a floor-frame point, for cells of `size` metres.
fn grid_cell(q: &[f64; 2], size: f64) -> [i64; 2] {
    [(q[0] / size).floor() as i64, (q[1] / size).floor() as i64]
}

/// The heuristic detector of paper Algorithm 1, with its fitted ground plane and reusable buffers.
#[derive(Debug)]
pub struct Detector {
    sensor: Sensor,
    plane: Plane,
    floor: FloorFrame,
    prior: Prior,
    /// The robot as the sensor sees it at each range (`target.views`).
    views: Option<ViewTable>,
    area: Area,
    remove_m: f64,
    /// The resolved height cap, cut test and minimum length.
    limits: Limits,
    /// `limits.max_height_m`, infinite without a cap.
    max_height_m: f64,
    weights: [f64; 7],
    max_cost: f64,
    min_points: usize,
    dbscan: Dbscan,
    kept: Vec<[f32; 3]>,
    /// The times of `kept` ([`crate::PointCloud::times`]), when the frame has them (else empty).
    kept_times: Vec<f32>,
    /// Floor-frame (x, y) of the points just above the height cap (within `limits.cut_band_m`).
    cut_xy: Vec<[f64; 2]>,
    /// `cut_xy` on a grid of `limits.continue_radius_m` cells, sorted by cell, for the continuation
    /// test (`continues_above_cap`).
    cut_cells: Vec<([i64; 2], [f64; 2])>,
    /// The candidates' points, one after the other in candidate order (`candidate_ranges`).
    cluster_points: Vec<[f32; 3]>,
    /// The times of `cluster_points`, when the frame has them (else empty).
    cluster_times: Vec<f32>,
    candidate_ranges: Vec<std::ops::Range<usize>>,
    /// The grid of the free-space test (`super::silhouette`).
    silhouette: Silhouette,
    /// ε, the gap below which stacked clusters' boxes count as touching (`super::stack`).
    dbscan_eps_m: f64,
    /// Each DBSCAN cluster's box in the floor frame, and their grouping (`super::stack`).
    floor_boxes: Vec<FloorBox>,
    stacker: Stacker,
}

impl Detector {
    /// Fits the ground plane on `init_cloud` (paper Algorithm 1, initialisation) and resolves the prior
    /// and the limits.
    pub fn new(config: &Config, init_cloud: &PointCloud) -> Result<Self, DetectError> {
        let fit = fit_ground_plane(&init_cloud.points, &config.ground)?;
        Self::from_plane(config, fit.plane)
    }

    /// A detector for a known ground plane (in the sensor frame); the robot description
    /// (`target.urdf`, else the TurtleBot 4) gives the prior and, with `target.limits = "robot"`, the
    /// limits ([`Limits::from_config`]).
    pub fn from_plane(config: &Config, plane: Plane) -> Result<Self, DetectError> {
        let forward = Vector3::from(config.sensor.forward_axis);
        let floor = FloorFrame::new(&plane, &forward).ok_or(DetectError::FloorFrame {
            plane: plane.coefficients(),
            forward_axis: config.sensor.forward_axis,
        })?;
        let robot = robot_of(config)?;
        let prior = Prior::of(config, &robot);
        let limits = Limits::from_config(config, &robot);
        let range_eps = super::range_eps::range_eps(config)?;
        let views = (config.target.views && prior.source != PriorSource::Config)
            .then(|| view_table(config, &robot, &floor, &limits, range_eps.as_ref()));
        let dbscan = match range_eps {
            Some(table) => Dbscan::with_range_eps(table, config.cluster.min_points)?,
            None => Dbscan::new(config.cluster.eps_m, config.cluster.min_points)?,
        };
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
            sensor: config.sensor.kind,
            plane: plane.facing_origin(),
            floor,
            prior,
            views,
            area,
            remove_m: config.ground.remove_m,
            limits,
            max_height_m: limits.max_height_m.unwrap_or(f64::INFINITY),
            weights: config.target.weights,
            max_cost: config.target.max_cost,
            min_points: config.target.min_points,
            dbscan,
            kept: Vec::new(),
            kept_times: Vec::new(),
            cut_xy: Vec::new(),
            cut_cells: Vec::new(),
            cluster_points: Vec::new(),
            cluster_times: Vec::new(),
            silhouette: Silhouette::default(),
            candidate_ranges: Vec::new(),
            dbscan_eps_m: config.cluster.eps_m,
            floor_boxes: Vec::new(),
            stacker: Stacker::default(),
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

    /// The height cap, cut test and minimum candidate length in use.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Finds the robot in one cloud (paper Algorithm 1, detection): every cluster (or stack of
    /// clusters, `super::stack`) that passes the size filters is a candidate, scored and sorted by
    /// cost; the robot is the lowest-cost one with J ≤ γ3 that the height cap did not cut.
    pub fn detect(&mut self, cloud: &PointCloud) -> FrameDetection {
        let mut stats = self.crop(cloud);
        // Cannot fail: the kept points lie in the area, whose extent `from_plane` checked.
        stats.clusters = self.dbscan.cluster(&self.kept).unwrap_or(0);
        let scored = self.score(stats.clusters, &cloud.points);
        let detection = self.select(&scored);
        FrameDetection {
            detection,
            candidates: scored,
            stats,
        }
    }

    /// Crop, ground removal (γ2) and the height cap ([`Limits::max_height_m`]) in one pass: fills
    /// `kept` with the points to cluster and `cut_xy` with those just above the cap.
    fn crop(&mut self, cloud: &PointCloud) -> DetectStats {
        let mut stats = DetectStats {
            input_points: cloud.len(),
            ..DetectStats::default()
        };
        self.kept.clear();
        self.kept_times.clear();
        self.cut_xy.clear();
        let times = cloud
            .times
            .as_deref()
            .filter(|t| t.len() == cloud.points.len());
        for (i, p) in cloud.points.iter().enumerate() {
            if self.area.contains(p) {
                stats.after_crop += 1;
                let h = height_above(&self.plane, p);
                if h.abs() > self.remove_m && h <= self.max_height_m {
                    self.kept.push(*p);
                    if let Some(t) = times {
                        self.kept_times.push(t[i]);
                    }
                } else if h > self.max_height_m && h <= self.max_height_m + self.limits.cut_band_m {
                    let q = self.floor.point_to_floor(p);
                    self.cut_xy.push([q.x, q.y]);
                }
            }
        }
        stats.after_ground = self.kept.len();
        let cell = self.limits.continue_radius_m;
        self.cut_cells.clear();
        self.cut_cells
            .extend(self.cut_xy.iter().map(|q| (grid_cell(q, cell), *q)));
        self.cut_cells.sort_unstable_by_key(|(c, _)| *c);
        stats
    }

    /// The PCA box, features and cost of each group of the `clusters` DBSCAN clusters (clusters
    /// stacked over one footprint are one group, `super::stack`) that passes the size filters
    /// (`target.min_points`, the minimum length), sorted by cost; their points go to
    /// `candidate_points`, in the same order (`candidate_ranges`). With `target.views`, a candidate
    /// the cost would offer (J ≤ γ3) also pays its fill excess against the whole `frame`'s returns
    /// (`super::silhouette`): see-through where the robot's views are solid.
    fn score(&mut self, clusters: usize, frame: &[[f32; 3]]) -> Vec<Candidate> {
        let mut scored: Vec<(Candidate, std::ops::Range<usize>)> = Vec::with_capacity(clusters);
        self.cluster_points.clear();
        self.cluster_times.clear();
        self.silhouette.new_frame();
        self.group_stacked(clusters);
        let has_times = !self.kept_times.is_empty();
        for g in 0..self.stacker.len() {
            let start = self.cluster_points.len();
            let (kept, times) = (&self.kept, &self.kept_times);
            for &k in self.stacker.members(g) {
                let members = self.dbscan.members(k);
                self.cluster_points
                    .extend(members.iter().map(|&i| kept[i as usize]));
                if has_times {
                    self.cluster_times
                        .extend(members.iter().map(|&i| times[i as usize]));
                }
            }
            let points = &self.cluster_points[start..];
            let accepted = (points.len() >= self.min_points)
                .then(|| fit_box(points))
                .flatten()
                .filter(|obb| obb.edges_m[0] >= self.limits.min_length_m);
            let Some(obb) = accepted else {
                self.cluster_points.truncate(start);
                self.cluster_times.truncate(start);
                continue;
            };
            let features = box_features(obb.edges_m);
            let center_floor = self.floor.to_floor(&obb.center);
            let mut cost = self.cost_of(&features, &center_floor);
            let mut fill = None;
            // The free-space test, for candidates the cost alone would offer.
            if let Some(table) = &self.views
                && cost <= self.max_cost
            {
                let up = self.floor.floor_from_sensor.rotation.inverse() * Vector3::z();
                let range_m = center_floor.x.hypot(center_floor.y);
                let (excess, ratio) = see_through(
                    &mut self.silhouette,
                    table,
                    self.sensor,
                    points,
                    frame,
                    &up,
                    range_m,
                );
                cost += excess;
                fill = ratio;
            }
            let tol_m = edge_tolerance_m(self.sensor, center_floor.x.hypot(center_floor.y));
            let part = (0..3).all(|i| obb.edges_m[i] <= self.prior.features[i] + tol_m);
            let candidate = Candidate {
                obb,
                points: points.len(),
                features,
                cost,
                center_floor,
                cut: self.is_cut(&center_floor) || self.continues_above_cap(points),
                fill,
                part,
            };
            scored.push((candidate, start..self.cluster_points.len()));
        }
        scored.sort_by(|a, b| a.0.cost.total_cmp(&b.0.cost));
        self.candidate_ranges.clear();
        self.candidate_ranges
            .extend(scored.iter().map(|(_, r)| r.clone()));
        scored.into_iter().map(|(c, _)| c).collect()
    }

    /// Groups the `clusters` DBSCAN found into candidates (`super::stack`): clusters stacked over
    /// one footprint are one group with [`Limits::stack_span_m`], else each cluster is its own.
    fn group_stacked(&mut self, clusters: usize) {
        self.floor_boxes.clear();
        let span_m = self.limits.stack_span_m.unwrap_or(f64::NEG_INFINITY);
        for k in 0..clusters {
            let mut b = FloorBox::EMPTY;
            if span_m.is_finite() {
                for &i in self.dbscan.members(k) {
                    let q = self.floor.point_to_floor(&self.kept[i as usize]);
                    b.add([q.x, q.y, q.z]);
                }
            }
            self.floor_boxes.push(b);
        }
        self.stacker
            .group(&self.floor_boxes, span_m, self.dbscan_eps_m);
    }

    /// A cluster with points just above the cap within the cut radius of its centre is the stub of a
    /// taller object (a pillar cut at the cap looks like the robot), not the robot.
    fn is_cut(&self, center_floor: &Vector3<f64>) -> bool {
        let (x, y) = (center_floor.x, center_floor.y);
        let r = self.limits.cut_radius_m;
        self.cut_xy.iter().any(|q| (q[0] - x).hypot(q[1] - y) <= r)
    }

    /// A cluster whose top is mostly a taller object cut by the cap is not the robot: most of its
    /// points within `limits.cut_band_m` below the cap have points just above the cap within
    /// `limits.continue_radius_m` of them, horizontally (a box joined to a table leg: only the leg
    /// reaches the cap, and it continues). The robot's own top (its plate, up to its height) does not
    /// continue, so the robot joined to a leg beside it is kept.
    fn continues_above_cap(&self, points: &[[f32; 3]]) -> bool {
        if self.cut_cells.is_empty() {
            return false;
        }
        let (r, below) = (
            self.limits.continue_radius_m,
            self.max_height_m - self.limits.cut_band_m,
        );
        let (mut top, mut continuing) = (0usize, 0usize);
        for p in points
            .iter()
            .filter(|p| height_above(&self.plane, p) >= below)
        {
            top += 1;
            let q = self.floor.point_to_floor(p);
            let [cx, cy] = grid_cell(&[q.x, q.y], r);
            let near = (-1..=1).any(|dx| {
                let key = [cx + dx, cy - 1];
                let start = self.cut_cells.partition_point(|(c, _)| *c < key);
                self.cut_cells[start..]
                    .iter()
                    .take_while(|(c, _)| c[0] == cx + dx && c[1] <= cy + 1)
                    .any(|(_, m)| (m[0] - q.x).hypot(m[1] - q.y) <= r)
            });
            continuing += usize::from(near);
        }
        2 * continuing > top
    }

    /// J of a cluster's features: against the whole-robot prior, and with `target.views` the lesser
    /// of that and the cost against the robot as the sensor sees it from the cluster's range
    /// ([`ViewTable::cost`]). The whole-robot cost stays for what the views leave out: a robot cut
    /// by the edge of the field of view or partly hidden shows a part of itself that no view of the
    /// whole robot has, and the paper's cost often still takes it.
    fn cost_of(&self, features: &[f64; 7], center_floor: &Vector3<f64>) -> f64 {
        let whole = cost(features, &self.prior.features, &self.weights);
        self.views
            .as_ref()
            .and_then(|t| {
                t.cost(
                    features,
                    center_floor.x.hypot(center_floor.y),
                    &self.weights,
                )
            })
            .map_or(whole, |v| v.min(whole))
    }

    /// The bytes reserved by the per-frame buffers (DBSCAN's included): constant from frame to frame
    /// once they have grown to the largest frame, so a long recording runs in bounded memory.
    pub fn reserved_bytes(&self) -> usize {
        use crate::detect::heap_bytes as bytes;
        self.dbscan.reserved_bytes()
            + bytes(&self.kept)
            + bytes(&self.kept_times)
            + bytes(&self.cut_xy)
            + bytes(&self.cut_cells)
            + bytes(&self.cluster_points)
            + bytes(&self.cluster_times)
            + bytes(&self.candidate_ranges)
            + bytes(&self.floor_boxes)
            + self.stacker.reserved_bytes()
            + self.silhouette.reserved_bytes()
    }

    /// The points (sensor frame) of candidate `i` of the last frame's [`FrameDetection::candidates`];
    /// valid until the next frame.
    ///
    /// # Panics
    /// When `i` is not an index into the last frame's candidates.
    pub fn candidate_points(&self, i: usize) -> &[[f32; 3]] {
        &self.cluster_points[self.candidate_ranges[i].clone()]
    }

    /// The times of [`Detector::candidate_points`] ([`crate::PointCloud::times`]), when the last frame had
    /// them; valid until the next frame.
    ///
    /// # Panics
    /// When `i` is not an index into the last frame's candidates.
    pub fn candidate_times(&self, i: usize) -> Option<&[f32]> {
        let range = self.candidate_ranges[i].clone();
        (!self.cluster_times.is_empty()).then(|| &self.cluster_times[range])
    }

    /// The robot among the `scored` candidates: the lowest cost with J ≤ γ3 that is not a cut
    /// object.
    fn select(&self, scored: &[Candidate]) -> Option<Detection> {
        let i = scored.iter().position(|c| c.may_be_robot(self.max_cost))?;
        let best = &scored[i];
        Some(Detection {
            points: self.candidate_points(i).to_vec(),
            times: self.candidate_times(i).map(<[f32]>::to_vec),
            robot: best.clone(),
            others: scored
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, c)| c.clone())
                .collect(),
        })
    }
}
