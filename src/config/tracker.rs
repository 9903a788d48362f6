//! Tracker configuration: every parameter of the GP star-convex tracker (`docs/tracker.md`), its
//! variants and presets, the track life cycle and the contour extraction.
//!
//! Defaults are the `paper` preset: Shuai et al. 2024 section 3.2 (σ_c 0.05, σ_m 0.1 m, N 10,
//! σ_f 0.01, σ_r 0.005, σ_n 0.001, l π/6, η 0.001) and the *(choice)* values of `docs/tracker.md`. The
//! `reference` preset follows the public MATLAB code (zero-mean GP, its kernel derivative, one EKF step).

use serde::{Deserialize, Serialize};

use super::{ConfigError, invalid};

/// The GP mean the extent is modelled around (`docs/tracker.md`, "Variants and presets").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GpMean {
    /// m(θ) = the prior contour from the robot's dimensions; the extent decays towards it.
    Prior,
    /// m(θ) = 0, as the reference code: the extent decays towards zero.
    Zero,
}

/// Which derivative of the kernel the Jacobian uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelDerivative {
    /// The exact ∂k/∂θ (no σ_r² term).
    Exact,
    /// The reference code's −sin(θ − θ')/l² · k(θ, θ'), σ_r² included.
    Reference,
}

/// The iterated EKF's stopping test on the step δ = xⁱ⁺¹ − xⁱ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopTest {
    /// ‖δ‖₂ < tolerance.
    StepNorm,
    /// δᵀ (P⁻)⁻¹ δ < tolerance (unit-free).
    Mahalanobis,
}

/// Where the prior extent (the initial radii, and m(θ) with `gp_mean = prior`) comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PriorShape {
    /// The robot description's footprint (default): a circle of its radius when the footprint is
    /// round (its outer radius within 5 % of its inner one: the TurtleBot 4's, as `robot_circle`),
    /// else the rectangle of its bounds (as `robot_rectangle`; the box AMR's 0.60 × 0.40 m).
    Robot,
    /// A circle of the robot description's footprint radius (TurtleBot 4: 0.171 m).
    RobotCircle,
    /// A rectangle of the robot description's bounds in x (length) and y (width).
    RobotRectangle,
    /// A circle of `prior_radius_m`.
    Circle,
    /// A rectangle `prior_length_m` × `prior_width_m` (length along the body x axis).
    Rectangle,
}

/// What the tracker knows of the robot's shape (`docs/tracker.md`, "Known and learnt shape").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKnowledge {
    /// The shape is the robot description's: `prior_shape`, `test_angles`, `sigma_f_m` and
    /// `sigma_r_m` as configured (the paper's, or the presets' trusted prior).
    #[default]
    Known,
    /// The shape is unknown and learnt from the points: the prior is a circle of the description's
    /// mean footprint radius, the extent prior spans the radii a footprint between the
    /// description's inner and outer radius can have, and N resolves the length scale
    /// (`track::Model::new` derives all three; the four keys above are not read). ψ starts from the
    /// points' principal axis where the footprint is not round, and the body angles are turned by
    /// quarter turns to the first motion.
    Learn,
}

/// The named tracker presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackerPreset {
    /// The paper's model made exact: prior mean, exact derivative, up to 10 Gauss–Newton iterations.
    Paper,
    /// As the public reference implementation: zero mean, its kernel derivative, one EKF step.
    Reference,
}

impl TrackerPreset {
    /// The preset's name (`paper`, `reference`).
    pub fn name(self) -> &'static str {
        match self {
            TrackerPreset::Paper => "paper",
            TrackerPreset::Reference => "reference",
        }
    }

    /// The configuration of this preset.
    pub fn config(self) -> TrackerConfig {
        match self {
            TrackerPreset::Paper => TrackerConfig::default(),
            TrackerPreset::Reference => TrackerConfig {
                gp_mean: GpMean::Zero,
                kernel_derivative: KernelDerivative::Reference,
                max_iterations: 1,
                ..TrackerConfig::default()
            },
        }
    }
}

impl std::str::FromStr for TrackerPreset {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "paper" => Ok(TrackerPreset::Paper),
            "reference" => Ok(TrackerPreset::Reference),
            other => Err(invalid(
                "tracker.preset",
                format!("unknown preset `{other}`: expected `paper` or `reference`"),
            )),
        }
    }
}

/// The motion model of the centre (`docs/tracker.md`, "Motion model").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    /// The paper's: constant velocity for the centre, ψ turning at ω, independent of it.
    #[default]
    ConstantVelocity,
    /// The velocity turns at the yaw rate ω as ψ does (a wheeled robot drives where it faces): arcs
    /// are predicted without lag, and ω is observed through the velocity even for a round robot.
    CoordinatedTurn,
}

/// Which track is reported while no confirmed track has moved `moved_m` (`docs/tracker.md`, "Track
/// management", step 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Unmoved {
    /// Only when it is unambiguous: the confirmed tracks that have not moved are reported only
    /// when there are no more of them than robots left to report. The robot beside a static
    /// look-alike is reported once it moves, and nothing before (shape alone cannot tell them).
    #[default]
    Alone,
    /// The unmoved tracks with the lowest mean cost fill the report: a static look-alike that
    /// scores better than the robot is reported until the robot moves.
    LowestCost,
}

/// Where the contour's height band comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BandSource {
    /// The robot description's outermost band: the heights where its cross-section is its whole
    /// footprint (`RobotModel::outer_band_m`; TurtleBot 4: the bumper, 0.005–0.095 m).
    #[default]
    Robot,
    /// `min_height_m` to `max_height_m` as configured.
    Config,
}

/// How one azimuth bin's points become one contour point (`docs/tracker.md`, "Contour
/// measurements").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContourEstimator {
    /// The mean of the bin's first-surface points within 3 σ of their median range, σ from
    /// `tracker.noise` (or the bin's own spread): an unbiased estimate of the surface.
    #[default]
    Surface,
    /// The point nearest the sensor (the first tracker notes): under range noise it is the bin's
    /// most negative noise sample, biased towards the sensor by about 2 σ with tens of points.
    Nearest,
}

/// Contour extraction from a detected 3D cluster (`docs/tracker.md`, "Contour measurements").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContourConfig {
    /// Where the height band comes from: `robot` (default) or `config`.
    pub band: BandSource,
    /// Lowest floor-frame height kept with `band = "config"`, in metres.
    pub min_height_m: f64,
    /// Highest floor-frame height kept with `band = "config"`, in metres.
    pub max_height_m: f64,
    /// Width of a sensor-azimuth bin (about the floor-frame origin), in radians; each occupied bin
    /// gives one contour point.
    pub azimuth_bin_rad: f64,
    /// How a bin's points become its contour point: `surface` (default) or `nearest`.
    pub estimator: ContourEstimator,
    /// Occupied bins left out at each end of the arc, the robot's silhouette, where a camera's
    /// flying pixels and a LiDAR's pulses half on the robot lie behind the edge (default 1; kept
    /// when fewer than 2 × this + 3 bins are occupied).
    pub silhouette_bins: usize,
    /// At most this many points per frame (evenly subsampled in azimuth order).
    pub max_points: usize,
    /// Radial gate: a point is kept when |‖z − c‖ − r(θ)| ≤ `gate_m` + `gate_std_factor` × position
    /// std of the current estimate, in metres.
    pub gate_m: f64,
    /// See `gate_m`; widens the gate while the position is uncertain.
    pub gate_std_factor: f64,
    /// Points that carry their own time ([`crate::PointCloud::times`], a scanning LiDAR's pulses)
    /// are moved to where the robot was at the frame's stamp, by the track's predicted motion,
    /// before they are binned (default true; `docs/tracker.md`, "Points taken over a scan"). No
    /// effect on clouds without times, nor on a track's first frame.
    pub deskew: bool,
}

impl Default for ContourConfig {
    fn default() -> Self {
        Self {
            band: BandSource::Robot,
            min_height_m: 0.02,
            max_height_m: 0.09,
            azimuth_bin_rad: 0.005,
            estimator: ContourEstimator::Surface,
            silhouette_bins: 1,
            max_points: 40,
            gate_m: 0.1,
            gate_std_factor: 3.0,
            deskew: true,
        }
    }
}

/// The sensor's noise model, from which every contour point gets its own covariance
/// (`docs/tracker.md`, "Measurement noise"). Written as a table with a `model` key:
/// `[tracker.noise] model = "stereo"`, `focal_px = 425.0`, ...
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(
    tag = "model",
    rename_all = "snake_case",
    deny_unknown_fields,
    try_from = "NoiseTable"
)]
pub enum SensorNoise {
    /// No sensor term: a point's covariance is σ_m² I alone (the paper).
    #[default]
    None,
    /// Active stereo (RealSense D4xx): depth error σ_z = z² s / (f B) along the ray, z the depth
    /// along `depth_axis`; across the ray the pixel footprint, z / f.
    Stereo {
        /// Focal length f, in pixels (D435i at 848×480: 425).
        focal_px: f64,
        /// Baseline B, in metres (D435i: 0.05).
        baseline_m: f64,
        /// Sub-pixel disparity accuracy s, in pixels (D435i: 0.08).
        subpixel_px: f64,
        /// The optical axis in the sensor frame (the optical frame's z: [0, 0, 1]).
        depth_axis: [f64; 3],
    },
    /// A scanning LiDAR: range error σ along the ray, the angular step across it.
    Lidar {
        /// Range noise std, in metres (Blickfeld Cube 1: 0.015).
        range_sigma_m: f64,
        /// Angle between neighbouring pulses, in radians (Cube 1: 0.21°).
        angular_step_rad: f64,
    },
}

/// `[tracker.noise]` as written: a plain table, so that a value of the wrong type is reported at its
/// key (an internally tagged enum would lose the position), then checked into a [`SensorNoise`].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NoiseTable {
    model: String,
    focal_px: Option<f64>,
    baseline_m: Option<f64>,
    subpixel_px: Option<f64>,
    depth_axis: Option<[f64; 3]>,
    range_sigma_m: Option<f64>,
    angular_step_rad: Option<f64>,
}

impl TryFrom<NoiseTable> for SensorNoise {
    type Error = String;

    fn try_from(t: NoiseTable) -> Result<Self, String> {
        let need = |v: Option<f64>, key: &str| {
            v.ok_or_else(|| format!("tracker.noise.{key}: model \"{}\" needs it", t.model))
        };
        let stereo = [
            ("focal_px", t.focal_px.is_some()),
            ("baseline_m", t.baseline_m.is_some()),
            ("subpixel_px", t.subpixel_px.is_some()),
            ("depth_axis", t.depth_axis.is_some()),
        ];
        let lidar = [
            ("range_sigma_m", t.range_sigma_m.is_some()),
            ("angular_step_rad", t.angular_step_rad.is_some()),
        ];
        let foreign = |keys: &[(&str, bool)]| {
            keys.iter().find(|(_, set)| *set).map(|(k, _)| {
                format!(
                    "tracker.noise.{k}: not a key of model \"{}\" (stereo: focal_px, baseline_m, \
                     subpixel_px, depth_axis; lidar: range_sigma_m, angular_step_rad)",
                    t.model
                )
            })
        };
        match t.model.as_str() {
            "none" => match foreign(&stereo).or_else(|| foreign(&lidar)) {
                Some(e) => Err(e),
                None => Ok(SensorNoise::None),
            },
            "stereo" => match foreign(&lidar) {
                Some(e) => Err(e),
                None => Ok(SensorNoise::Stereo {
                    focal_px: need(t.focal_px, "focal_px")?,
                    baseline_m: need(t.baseline_m, "baseline_m")?,
                    subpixel_px: need(t.subpixel_px, "subpixel_px")?,
                    depth_axis: t
                        .depth_axis
                        .ok_or("tracker.noise.depth_axis: model \"stereo\" needs it")?,
                }),
            },
            "lidar" => match foreign(&stereo) {
                Some(e) => Err(e),
                None => Ok(SensorNoise::Lidar {
                    range_sigma_m: need(t.range_sigma_m, "range_sigma_m")?,
                    angular_step_rad: need(t.angular_step_rad, "angular_step_rad")?,
                }),
            },
            other => Err(format!(
                "tracker.noise.model: expected \"none\", \"stereo\" or \"lidar\", got \"{other}\""
            )),
        }
    }
}

/// Tracker parameters; `Default` is the `paper` preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// σ_c: constant-velocity process noise of the centre, in m s^-3/2 (paper 0.05).
    pub sigma_c: f64,
    /// σ_ψ: process noise of ψ, in rad s^-3/2 *(choice, 0.01)*: how fast the yaw rate ω may change.
    pub sigma_psi: f64,
    /// The motion model: `constant_velocity` (the paper) or `coordinated_turn`.
    pub motion: Motion,
    /// σ_m: std of a contour point's noise beyond the sensor's, in metres (paper "σ_r = 0.1 m",
    /// its whole point noise): the extent model's error, added to each point's sensor covariance.
    pub sigma_m_m: f64,
    /// The sensor's noise model, giving each contour point its own covariance (default `none`).
    pub noise: SensorNoise,
    /// What is known of the shape: `known` (default) or `learn` (derive N, σ_f, σ_r and a circle
    /// prior from the robot description for a shape learnt from the points).
    pub shape: ShapeKnowledge,
    /// N: number of test angles θ_i = 2π i / N.
    pub test_angles: usize,
    /// σ_f: GP kernel amplitude, in metres (paper 0.01).
    pub sigma_f_m: f64,
    /// σ_r: prior std of a common radius offset, in metres (paper 0.005).
    pub sigma_r_m: f64,
    /// σ_n: GP nugget on the diagonal of K(Θ,Θ) in every inverse, in metres (paper 0.001).
    pub sigma_n_m: f64,
    /// l: GP length scale, in radians (paper π/6).
    pub length_scale_rad: f64,
    /// η: extent forgetting factor, in 1/s (paper 0.001).
    pub forgetting_per_s: f64,
    /// The GP mean: `prior` (paper preset) or `zero` (reference).
    pub gp_mean: GpMean,
    /// The kernel derivative in the Jacobian: `exact` (paper preset) or `reference`.
    pub kernel_derivative: KernelDerivative,
    /// Gauss–Newton iterations at most (1 = a plain EKF step).
    pub max_iterations: usize,
    /// Tolerance of the stopping test.
    pub tolerance: f64,
    /// The stopping test: `step_norm` or `mahalanobis`.
    pub stop: StopTest,
    /// Where the prior extent comes from.
    pub prior_shape: PriorShape,
    /// Radius for `prior_shape = "circle"`, in metres.
    pub prior_radius_m: f64,
    /// Length (body x) for `prior_shape = "rectangle"`, in metres.
    pub prior_length_m: f64,
    /// Width (body y) for `prior_shape = "rectangle"`, in metres.
    pub prior_width_m: f64,
    /// Initial std of the centre, in metres *(choice)*.
    pub initial_position_std_m: f64,
    /// Initial std of ψ, in radians *(choice)*.
    pub initial_psi_std_rad: f64,
    /// Initial std of each velocity component, in m/s (a TurtleBot 4 drives ≤ 0.3 m/s).
    pub initial_velocity_std_mps: f64,
    /// Initial std of the yaw rate ω, in rad/s *(choice)*.
    pub initial_yaw_rate_std_rps: f64,
    /// Heading is reported from the velocity when the speed is at least this, in m/s; else ψ.
    pub heading_min_speed_mps: f64,
    /// A track ends after this long without a detection, in seconds.
    pub max_coast_s: f64,
    /// A track ends when its position std sqrt((pxx + pyy)/2) passes this, in metres.
    pub max_position_std_m: f64,
    /// Contour extraction.
    pub contour: ContourConfig,
    /// Track management: confirmation, association, deletion, which track is the robot.
    pub manager: ManagerConfig,
}

/// Track management (`docs/tracker.md`, "Track management"): every candidate the detector accepts
/// is offered; tracks are tentative until `confirm_hits` of their last `confirm_frames` frames had
/// a candidate, then confirmed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ManagerConfig {
    /// M of M-of-N confirmation: associated frames needed among the last `confirm_frames`.
    pub confirm_hits: usize,
    /// N of M-of-N confirmation; a tentative track that cannot reach M within N frames dies.
    pub confirm_frames: usize,
    /// Mahalanobis gate on the predicted centre: d² ≤ this (χ² with 2 degrees of freedom; 9.21 is
    /// the 99 % quantile).
    pub gate_chi2: f64,
    /// Std of a candidate's box centre about where the track expects it, in metres: its centre
    /// plus the view offset of its last update (the box of a one-sided view sits on the side seen;
    /// `docs/tracker.md`, "Track management", step 2). It covers the offset's change as the robot
    /// turns against the sensor's ray, and the noise. Default 0.1, chosen when the offset was not
    /// yet subtracted (half the TurtleBot 4's 0.171 m radius plus noise), so now on the wide side.
    pub centre_std_m: f64,
    /// The association cost of a pair is d² + `cost_weight` × J: between two candidates in the
    /// gate, the better-scoring one goes to the track (a fragment of the robot, J ≈ 1.4, beside the
    /// whole robot, J ≈ 0.2, is not taken over it). Default 4: a cost difference of 1 weighs as much
    /// as 2 standard deviations of distance.
    pub cost_weight: f64,
    /// The robot's top speed, in m/s (TurtleBot 4: 0.31). A candidate farther from a track's last
    /// associated position than `max_speed_mps` × the time since plus `speed_margin_m` is not
    /// associated with it, and a track whose estimated speed passes 1.5 × this is re-initialised.
    pub max_speed_mps: f64,
    /// See `max_speed_mps`: the slack for the centre's estimation noise and the view offset's
    /// change, in metres (the candidate's box centre less the track's view offset is compared).
    pub speed_margin_m: f64,
    /// A confirmed track that has had no candidate for this long while another confirmed track has
    /// is dropped (it was clutter, or the robot left it), in seconds.
    pub replace_after_s: f64,
    /// A track has moved once its centre has been this far from where it started, in metres; the
    /// reported robot is the confirmed track with the most associated frames since it moved.
    pub moved_m: f64,
    /// Before any track of the run has moved `moved_m`, a confirmed track whose centre is this far
    /// from where it started, by more than the 99.9 % χ² gate of its start and current position
    /// covariances, is *starting to move*; when it is the only robot-like object in view doing so,
    /// it is reported (`docs/tracker.md`, "Track management", step 6), in metres. 0 turns it off.
    pub start_moved_m: f64,
    /// Which unmoved tracks are reported: `alone` (the default) or `lowest_cost`.
    pub unmoved: Unmoved,
    /// At most this many tracks at once (tentative ones included); further candidates start none.
    pub max_tracks: usize,
    /// Offer parts of the robot to confirmed tracks: a candidate that costs more than γ3 but fits
    /// inside the robot (hidden in part, or cut by the field of view) may update a confirmed track
    /// whose gate it lies in when its contour agrees (`docs/tracker.md`, "Parts of the robot").
    /// Off: the paper's detector, only candidates with J ≤ γ3 reach the tracker.
    pub parts: bool,
}

impl Default for ManagerConfig {
    fn default() -> Self {
        Self {
            confirm_hits: 3,
            confirm_frames: 4,
            gate_chi2: 9.21,
            centre_std_m: 0.1,
            cost_weight: 4.0,
            max_speed_mps: 0.31,
            speed_margin_m: 0.15,
            replace_after_s: 1.0,
            moved_m: 0.2,
            start_moved_m: 0.05,
            unmoved: Unmoved::Alone,
            max_tracks: 16,
            parts: true,
        }
    }
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            sigma_c: 0.05,
            sigma_psi: 0.01,
            motion: Motion::ConstantVelocity,
            sigma_m_m: 0.1,
            noise: SensorNoise::None,
            shape: ShapeKnowledge::Known,
            test_angles: 10,
            sigma_f_m: 0.01,
            sigma_r_m: 0.005,
            sigma_n_m: 0.001,
            length_scale_rad: std::f64::consts::PI / 6.0,
            forgetting_per_s: 0.001,
            gp_mean: GpMean::Prior,
            kernel_derivative: KernelDerivative::Exact,
            max_iterations: 10,
            tolerance: 1e-6,
            stop: StopTest::StepNorm,
            prior_shape: PriorShape::Robot,
            prior_radius_m: 0.17,
            prior_length_m: 0.34,
            prior_width_m: 0.34,
            initial_position_std_m: 0.1,
            initial_psi_std_rad: 0.1,
            initial_velocity_std_mps: 0.3,
            initial_yaw_rate_std_rps: 0.1,
            heading_min_speed_mps: 0.05,
            max_coast_s: 2.0,
            max_position_std_m: 0.5,
            contour: ContourConfig::default(),
            manager: ManagerConfig::default(),
        }
    }
}

impl TrackerConfig {
    /// N, the number of test angles the tracker runs with: `test_angles` for a known shape; for a
    /// learnt one, the least multiple of 4 that is at least `test_angles` and puts the test angles
    /// at most half the length scale apart (N ≥ 4π/l: 24 at the paper's l = π/6), so that the
    /// GP can bend the contour at a corner between two test angles and a quarter turn of the
    /// body angles is a whole number of test angles.
    pub fn test_angle_count(&self) -> usize {
        match self.shape {
            ShapeKnowledge::Known => self.test_angles,
            ShapeKnowledge::Learn => {
                let resolve = (4.0 * std::f64::consts::PI / self.length_scale_rad - 1e-9).ceil();
                let n = if resolve.is_finite() && resolve > 0.0 {
                    (resolve as usize).max(self.test_angles)
                } else {
                    self.test_angles
                };
                n.div_ceil(4) * 4
            }
        }
    }

    /// Checks every range once; the error names the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    &format!("tracker.{key}"),
                    format!("must be a positive number, got {v}"),
                ))
            }
        };
        let non_negative = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    &format!("tracker.{key}"),
                    format!("must be a non-negative number, got {v}"),
                ))
            }
        };
        non_negative("sigma_c", self.sigma_c)?;
        non_negative("sigma_psi", self.sigma_psi)?;
        positive("sigma_m_m", self.sigma_m_m)?;
        if self.test_angles < 3 {
            return Err(invalid(
                "tracker.test_angles",
                format!("must be at least 3, got {}", self.test_angles),
            ));
        }
        if self.shape == ShapeKnowledge::Learn && self.test_angle_count() > 360 {
            return Err(invalid(
                "tracker.length_scale_rad",
                format!(
                    "with shape = \"learn\" it sets N = 4π/l test angles; {} gives {} (at most 360)",
                    self.length_scale_rad,
                    self.test_angle_count()
                ),
            ));
        }
        positive("sigma_f_m", self.sigma_f_m)?;
        non_negative("sigma_r_m", self.sigma_r_m)?;
        positive("sigma_n_m", self.sigma_n_m)?;
        positive("length_scale_rad", self.length_scale_rad)?;
        non_negative("forgetting_per_s", self.forgetting_per_s)?;
        if self.max_iterations == 0 {
            return Err(invalid("tracker.max_iterations", "must be at least 1"));
        }
        non_negative("tolerance", self.tolerance)?;
        positive("prior_radius_m", self.prior_radius_m)?;
        positive("prior_length_m", self.prior_length_m)?;
        positive("prior_width_m", self.prior_width_m)?;
        positive("initial_position_std_m", self.initial_position_std_m)?;
        positive("initial_psi_std_rad", self.initial_psi_std_rad)?;
        positive("initial_velocity_std_mps", self.initial_velocity_std_mps)?;
        positive("initial_yaw_rate_std_rps", self.initial_yaw_rate_std_rps)?;
        non_negative("heading_min_speed_mps", self.heading_min_speed_mps)?;
        non_negative("max_coast_s", self.max_coast_s)?;
        positive("max_position_std_m", self.max_position_std_m)?;
        let c = &self.contour;
        let (lo, hi) = (c.min_height_m, c.max_height_m);
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(invalid(
                "tracker.contour.min_height_m",
                format!("must be finite and below max_height_m = {hi}, got {lo}"),
            ));
        }
        positive("contour.azimuth_bin_rad", c.azimuth_bin_rad)?;
        if c.max_points == 0 {
            return Err(invalid("tracker.contour.max_points", "must be at least 1"));
        }
        positive("contour.gate_m", c.gate_m)?;
        non_negative("contour.gate_std_factor", c.gate_std_factor)?;
        match self.noise {
            SensorNoise::None => {}
            SensorNoise::Stereo {
                focal_px,
                baseline_m,
                subpixel_px,
                depth_axis,
            } => {
                positive("noise.focal_px", focal_px)?;
                positive("noise.baseline_m", baseline_m)?;
                positive("noise.subpixel_px", subpixel_px)?;
                let norm = depth_axis.iter().map(|v| v * v).sum::<f64>().sqrt();
                if !(norm.is_finite() && norm > 1e-9) {
                    return Err(invalid(
                        "tracker.noise.depth_axis",
                        format!("must be a finite non-zero vector, got {depth_axis:?}"),
                    ));
                }
            }
            SensorNoise::Lidar {
                range_sigma_m,
                angular_step_rad,
            } => {
                positive("noise.range_sigma_m", range_sigma_m)?;
                positive("noise.angular_step_rad", angular_step_rad)?;
            }
        }
        let m = &self.manager;
        if m.confirm_hits == 0 || m.confirm_hits > m.confirm_frames || m.confirm_frames > 64 {
            return Err(invalid(
                "tracker.manager.confirm_hits",
                format!(
                    "must be at least 1 and at most confirm_frames = {} (itself at most 64), got {}",
                    m.confirm_frames, m.confirm_hits
                ),
            ));
        }
        positive("manager.gate_chi2", m.gate_chi2)?;
        positive("manager.centre_std_m", m.centre_std_m)?;
        non_negative("manager.cost_weight", m.cost_weight)?;
        positive("manager.max_speed_mps", m.max_speed_mps)?;
        non_negative("manager.speed_margin_m", m.speed_margin_m)?;
        non_negative("manager.replace_after_s", m.replace_after_s)?;
        non_negative("manager.moved_m", m.moved_m)?;
        non_negative("manager.start_moved_m", m.start_moved_m)?;
        if m.max_tracks == 0 {
            return Err(invalid("tracker.manager.max_tracks", "must be at least 1"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_differ_only_in_the_variant_keys() {
        let p = TrackerPreset::Paper.config();
        let r = TrackerPreset::Reference.config();
        assert_eq!(p, TrackerConfig::default());
        assert_eq!(p.gp_mean, GpMean::Prior);
        assert_eq!(r.gp_mean, GpMean::Zero);
        assert_eq!(r.kernel_derivative, KernelDerivative::Reference);
        assert_eq!(r.max_iterations, 1);
        let back = TrackerConfig {
            gp_mean: GpMean::Prior,
            kernel_derivative: KernelDerivative::Exact,
            max_iterations: 10,
            ..r
        };
        assert_eq!(back, p);
        p.validate().unwrap();
        assert_eq!(
            "reference".parse::<TrackerPreset>().unwrap(),
            TrackerPreset::Reference
        );
        assert!("papr".parse::<TrackerPreset>().is_err());
    }

    #[test]
    fn toml_round_trip_and_unknown_keys() {
        let c = TrackerConfig::default();
        let text = toml::to_string(&c).unwrap();
        let back: TrackerConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
        let partial: TrackerConfig = toml::from_str("stop = \"mahalanobis\"\n").unwrap();
        assert_eq!(partial.stop, StopTest::Mahalanobis);
        assert_eq!(partial.sigma_c, 0.05);
        let err = toml::from_str::<TrackerConfig>("sigma_q = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("sigma_q"), "{err}");
        let err = toml::from_str::<TrackerConfig>("[contour]\nbins = 3\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("bins"), "{err}");
        // The sensor noise: a tagged table, each model with its own keys.
        let stereo = TrackerConfig {
            noise: SensorNoise::Stereo {
                focal_px: 425.0,
                baseline_m: 0.05,
                subpixel_px: 0.08,
                depth_axis: [0.0, 0.0, 1.0],
            },
            ..TrackerConfig::default()
        };
        let text = toml::to_string(&stereo).unwrap();
        assert!(text.contains("model = \"stereo\""), "{text}");
        assert_eq!(toml::from_str::<TrackerConfig>(&text).unwrap(), stereo);
        for (text, key) in [
            (
                "[noise]\nmodel = \"stereo\"\nfocal_px = 425.0\n",
                "baseline_m",
            ),
            (
                "[noise]\nmodel = \"lidar\"\nrange_sigma_m = 0.01\nangular_step_rad = 0.004\nfocal_px = 1.0\n",
                "focal_px",
            ),
            ("[noise]\nmodel = \"sonar\"\n", "model"),
        ] {
            let err = toml::from_str::<TrackerConfig>(text)
                .unwrap_err()
                .to_string();
            assert!(err.contains(key), "{err}");
        }
    }

    #[test]
    fn invalid_values_name_the_key() {
        let cases: Vec<(TrackerConfig, &str)> = vec![
            (
                TrackerConfig {
                    sigma_m_m: 0.0,
                    ..Default::default()
                },
                "tracker.sigma_m_m",
            ),
            (
                TrackerConfig {
                    test_angles: 2,
                    ..Default::default()
                },
                "tracker.test_angles",
            ),
            (
                TrackerConfig {
                    max_iterations: 0,
                    ..Default::default()
                },
                "tracker.max_iterations",
            ),
            (
                TrackerConfig {
                    length_scale_rad: f64::NAN,
                    ..Default::default()
                },
                "tracker.length_scale_rad",
            ),
            (
                TrackerConfig {
                    contour: ContourConfig {
                        min_height_m: 0.2,
                        ..Default::default()
                    },
                    ..Default::default()
                },
                "tracker.contour.min_height_m",
            ),
        ];
        for (c, key) in cases {
            let err = c.validate().unwrap_err().to_string();
            assert!(err.contains(key), "{err}");
        }
    }
}
