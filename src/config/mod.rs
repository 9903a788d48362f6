//! Configuration: one TOML table per stage, presets for the paper's two sensors, validation.
//!
//! Every field has a documented default; [`Config::preset`] gives the paper's values (section 3.1 of
//! Shuai et al. 2024 for the detector, `docs/tracker.md` for the tracker). Unknown keys are errors that
//! name the key (`#[serde(deny_unknown_fields)]`), and [`Config::validate`] checks ranges once at load.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

mod tracker;

pub use tracker::{
    BandSource, ContourConfig, ContourEstimator, GpMean, KernelDerivative, ManagerConfig, Motion,
    PriorShape, SensorNoise, ShapeKnowledge, StopTest, TrackerConfig, TrackerPreset, Unmoved,
};

/// The sensors with a preset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sensor {
    /// Blickfeld Cube 1 MEMS LiDAR (x right, y forward, z up).
    Cube1,
    /// Intel RealSense D435i depth camera (optical frame: x right, y down, z forward).
    D435i,
}

impl Sensor {
    /// Both sensors, in the order the demo reports them.
    pub const ALL: [Sensor; 2] = [Sensor::Cube1, Sensor::D435i];

    /// The preset's name (`cube1`, `d435i`).
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Cube1 => "cube1",
            Sensor::D435i => "d435i",
        }
    }
}

impl std::str::FromStr for Sensor {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "cube1" => Ok(Sensor::Cube1),
            "d435i" => Ok(Sensor::D435i),
            other => Err(ConfigError::Invalid {
                key: "sensor".into(),
                message: format!("unknown sensor `{other}`: expected `cube1` or `d435i`"),
            }),
        }
    }
}

impl std::fmt::Display for Sensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A configuration error, naming the key or file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("reading config {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file is not TOML, or a key has the wrong type or is unknown; `line` is the file's line
    /// (1-based) the error is at, with its text, when the error points into the file.
    #[error("config {}{}: {message}", path.display(), line_suffix(*.line, text))]
    Parse {
        path: PathBuf,
        line: Option<usize>,
        text: String,
        message: String,
    },
    /// The file's `[sensor] kind` is not the sensor asked for.
    #[error(
        "config {}: [sensor] kind = \"{file}\" but the sensor is {requested}: remove the key or pass \
         --sensor {file}",
        path.display()
    )]
    SensorMismatch {
        path: PathBuf,
        file: Sensor,
        requested: Sensor,
    },
    #[error("config key `{key}`: {message}")]
    Invalid { key: String, message: String },
}

/// An optional number in a file: a TOML number, or the string `"none"` (TOML has no null), so
/// that a key whose default is none can be unset and a printed configuration reads back the same.
mod number_or_none {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(value: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match value {
            Some(v) => s.serialize_f64(*v),
            None => s.serialize_str("none"),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum NumberOrNone {
            Number(f64),
            Text(String),
        }
        match NumberOrNone::deserialize(d)? {
            NumberOrNone::Number(v) => Ok(Some(v)),
            NumberOrNone::Text(t) if t == "none" => Ok(None),
            NumberOrNone::Text(t) => Err(serde::de::Error::custom(format!(
                "expected a number or \"none\", got \"{t}\""
            ))),
        }
    }
}

/// The prior features in a file: seven numbers, or the string `"urdf"` (computed from the robot
/// description when the detector is built).
mod features_or_urdf {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(value: &Option<[f64; 7]>, s: S) -> Result<S::Ok, S::Error> {
        match value {
            Some(v) => v.serialize(s),
            None => s.serialize_str("urdf"),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 7]>, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum FeaturesOrUrdf {
            Numbers([f64; 7]),
            Text(String),
        }
        match FeaturesOrUrdf::deserialize(d)? {
            FeaturesOrUrdf::Numbers(v) => Ok(Some(v)),
            FeaturesOrUrdf::Text(t) if t == "urdf" => Ok(None),
            FeaturesOrUrdf::Text(t) => Err(serde::de::Error::custom(format!(
                "expected seven numbers or \"urdf\", got \"{t}\""
            ))),
        }
    }
}

/// `, line N (`text`)` for an error message, or nothing without a line.
fn line_suffix(line: Option<usize>, text: &str) -> String {
    match line {
        Some(n) if text.is_empty() => format!(", line {n}"),
        Some(n) => format!(", line {n} (`{text}`)"),
        None => String::new(),
    }
}

/// A validation error naming `key`.
fn invalid(key: &str, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key: key.to_string(),
        message: message.into(),
    }
}

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub sensor: SensorConfig,
    #[serde(default)]
    pub ground: GroundConfig,
    pub area: AreaConfig,
    #[serde(default)]
    pub cluster: ClusterConfig,
    #[serde(default)]
    pub target: TargetConfig,
    #[serde(default)]
    pub tracker: TrackerConfig,
}

/// What the sensor delivers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Which sensor the preset describes.
    pub kind: Sensor,
    /// Frame rate, used for stamps when a recording has none.
    pub rate_hz: f64,
    /// The sensor's forward axis in its own frame (+z for the camera, +y for the Cube); the floor
    /// frame's x is this axis projected onto the floor.
    pub forward_axis: [f64; 3],
}

/// Ground plane: initialisation band and RANSAC (paper Algorithm 1, initialisation), and per-frame
/// ground removal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundConfig {
    /// Initial plane `[a, b, c, d]` in the sensor frame (normalised on use).
    pub initial_plane: [f64; 4],
    /// γ0: points within this distance of the initial plane feed RANSAC, in metres.
    pub init_band_m: f64,
    /// γ1: RANSAC inlier distance, in metres.
    pub inlier_m: f64,
    /// α: voxel size for downsampling before RANSAC, in metres.
    pub voxel_m: f64,
    /// MAX_ITER: RANSAC hypotheses.
    pub max_iterations: usize,
    /// n: points per RANSAC hypothesis (a least-squares plane through them).
    pub sample_size: usize,
    /// Seed of the RANSAC sampler.
    pub seed: u64,
    /// γ2: points within this distance of the fitted plane are ground, in metres.
    pub remove_m: f64,
    /// Least-squares refits of the RANSAC winner on its inliers (γ1), each on the previous fit's
    /// inliers (default 1: the paper refits once). More refits pull a plane tilted by clutter in the
    /// band back onto the dominant floor.
    pub refit_iterations: usize,
    /// Points farther than this above the fitted plane are dropped with the ground, before
    /// clustering, in metres (default none: the paper keeps them). Set above the robot's height, it
    /// cuts table tops and chair seats off their legs, which then no longer join the robot's cluster;
    /// a cluster cut by it (points just above the cap over its centre) is not the robot. With
    /// `target.limits = "robot"` (the presets) a number here overrides the cap derived from the
    /// robot's height and the sensor's noise (`detect::limits`), and none means the derived cap.
    /// `"none"` in a file unsets it.
    #[serde(with = "number_or_none")]
    pub max_height_m: Option<f64>,
    /// With a height cap, points up to this far above it mark the objects it cut, in metres (default
    /// none: k·σ of the sensor's noise, `detect::limits`). `"none"` in a file unsets it.
    #[serde(with = "number_or_none")]
    pub cut_band_m: Option<f64>,
    /// A candidate is a cut object when a marking point lies within this of its box centre,
    /// horizontally, in metres (default none: half the robot footprint's inner radius,
    /// `detect::limits`). `"none"` in a file unsets it.
    #[serde(with = "number_or_none")]
    pub cut_radius_m: Option<f64>,
}

impl Default for GroundConfig {
    fn default() -> Self {
        Self {
            initial_plane: [0.0, 0.0, 1.0, 1.0],
            init_band_m: 1.0,
            inlier_m: 0.02,
            voxel_m: 0.1,
            max_iterations: 100,
            sample_size: 10,
            seed: 0,
            remove_m: 0.02,
            refit_iterations: 1,
            max_height_m: None,
            cut_band_m: None,
            cut_radius_m: None,
        }
    }
}

/// The operation area: an axis-aligned box in the sensor frame (inclusive bounds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AreaConfig {
    /// Lower corner `[x, y, z]`, in metres.
    pub min_m: [f64; 3],
    /// Upper corner `[x, y, z]`, in metres.
    pub max_m: [f64; 3],
}

/// DBSCAN parameters (m_c).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClusterConfig {
    /// Neighbourhood radius, in metres; with `eps = "range"` the least eps, where the sensor's
    /// spacing needs no more.
    pub eps_m: f64,
    /// A core point has at least this many neighbours within eps, itself included.
    pub min_points: usize,
    /// How eps is chosen: `fixed` (the default, the paper: `eps_m` everywhere) or `range` (each
    /// point's eps from its range: the eps at which a surface facing the sensor there has twice
    /// `min_points` returns within it, given the sensor's angular spacing and range noise, and never
    /// below `eps_m`; a pair of points are neighbours within the larger of their two eps;
    /// `detect::range_eps`, measured in `docs/presets.md`, "Clustering by range").
    pub eps: EpsMode,
}

/// How DBSCAN's eps is chosen (`cluster.eps`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EpsMode {
    /// `cluster.eps_m` for every point (the paper).
    #[default]
    Fixed,
    /// From each point's range, the sensor's spacing and noise there (`detect::range_eps`), at
    /// least `cluster.eps_m`.
    Range,
}

impl<'de> Deserialize<'de> for EpsMode {
    /// `"fixed"` or `"range"`; a number (the radius, whose key is `eps_m`) or another word is an
    /// error that says so.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Text {
            Word(String),
            Number(f64),
        }
        match Text::deserialize(d)? {
            Text::Word(w) if w == "fixed" => Ok(Self::Fixed),
            Text::Word(w) if w == "range" => Ok(Self::Range),
            Text::Word(w) => Err(serde::de::Error::custom(format!(
                "expected `fixed` or `range`, got \"{w}\""
            ))),
            Text::Number(v) => Err(serde::de::Error::custom(format!(
                "expected `fixed` or `range`, got the number {v}: the radius in metres is `eps_m`"
            ))),
        }
    }
}

impl Default for ClusterConfig {
    fn default() -> Self {
        Self {
            eps_m: 0.03,
            min_points: 30,
            eps: EpsMode::Fixed,
        }
    }
}

/// The robot prior and the detection cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetConfig {
    /// f_p: prior features [l1, l2, l3, var(l), l1·l2, l1·l3, l2·l3], or none (`"urdf"` in a file,
    /// the presets): the features of the robot description's box, computed when the detector is
    /// built (`detect::features::prior_features`). Ignored when `urdf` is set. Default: the paper's
    /// [0.39, 0.33, 0.21, 0.005, 0.13, 0.08, 0.07].
    #[serde(with = "features_or_urdf")]
    pub features: Option<[f64; 7]>,
    /// w_f: feature weights of the cost J = Σ w_i |f_i − f_p,i|.
    pub weights: [f64; 7],
    /// γ3: the robot is the lowest-cost cluster with J ≤ this.
    pub max_cost: f64,
    /// The robot description: a URDF whose collision primitives give the prior features (instead of
    /// `features`) and, with `limits = "robot"`, the detector's limits. Unset: the shipped TurtleBot 4
    /// (`assets/turtlebot4.urdf`, `RobotModel::turtlebot4`).
    pub urdf: Option<PathBuf>,
    /// Where the height cap, the minimum candidate length and the cut-object test come from:
    /// `config` (the paper's default: `ground.max_height_m` and `min_length_m` as given) or `robot`
    /// (the presets: derived when the detector is built from the robot description and the sensor's
    /// noise, each formula in `detect::limits`; a number in `ground.max_height_m`, or a
    /// `min_length_m` above 0, overrides the derived value).
    pub limits: LimitSource,
    /// Score candidates also against the robot as the sensor sees it from where the candidate
    /// stands (`detect::views`: the cluster the detector would make of the robot's collision
    /// primitives at the candidate's range and each of 12 headings, sampled at the sensor's
    /// resolution, with its noise, γ2, the cap and DBSCAN; a candidate's three box edges must match a
    /// view's within the sensor's noise and sampling); the cost is the lesser of that and the
    /// whole-robot prior's. Needs the prior from the robot description (`features = "urdf"`);
    /// default false (the paper: the whole robot's box), true in the presets; the measurements are
    /// in `docs/presets.md`.
    pub views: bool,
    /// Clusters with fewer points are not candidates (default 1: the paper keeps every cluster).
    pub min_points: usize,
    /// Clusters whose longest box edge l1 is shorter than this are not candidates, in metres
    /// (default 0: the paper keeps every cluster). With `limits = "robot"`, 0 means the length
    /// derived from the robot's footprint and height (`detect::limits`), a positive value overrides it.
    pub min_length_m: f64,
    /// How many robots the tracker reports per frame (default 1: the paper's one robot). With N > 1
    /// the N best confirmed tracks are reported, each with its id, one tracks.csv row each
    /// (docs/tracker.md, "Several robots").
    pub max_robots: usize,
}

/// Where the detector's limits come from (`target.limits`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitSource {
    /// `ground.max_height_m` and `target.min_length_m` as configured (the paper: none and 0).
    #[default]
    Config,
    /// Derived from the robot description and the sensor's noise (`detect::limits`), the configured
    /// values overriding where set.
    Robot,
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            features: Some([0.39, 0.33, 0.21, 0.005, 0.13, 0.08, 0.07]),
            weights: [0.5, 0.5, 0.5, 100.0, 2.0, 1.0, 1.0],
            max_cost: 1.0,
            urdf: None,
            limits: LimitSource::Config,
            views: false,
            min_points: 1,
            min_length_m: 0.0,
            max_robots: 1,
        }
    }
}

impl Config {
    /// The preset for a sensor: the paper's values ([`Config::paper`]) with the changes measured on the
    /// simulated default scene, one line each here; `docs/presets.md` holds each measurement and the
    /// command that repeats it.
    pub fn preset(sensor: Sensor) -> Self {
        let mut c = Self::paper(sensor);
        // Prior from the robot description (the shipped TurtleBot 4 unless `target.urdf`), not the
        // paper's hand-measured f_p, which scores clutter fragments as low as the robot.
        c.target.features = None;
        // Height cap, minimum length and cut test from the robot and the sensor (`detect::limits`).
        c.target.limits = LimitSource::Robot;
        // RANSAC n = 3, MAX_ITER = 1000 (paper 10, 100): k hypotheses of n points draw a sample of
        // floor alone with probability 1 − (1 − wⁿ)^k, w the floor's share of the band's voxels. On
        // random rooms w is 0.47–0.91 for the Cube and 0.23–0.39 for the D435i in the first frame;
        // the paper's 10 of 100 succeed 5 % of the time at w = 0.47 and the fit tilts through
        // clutter (1.5–4.8° in 7 of 20 rooms), while 3 of 1000 succeed with 0.9997 down to w = 0.2
        // (docs/presets.md, "Rooms nobody tuned on").
        c.ground.sample_size = 3;
        c.ground.max_iterations = 1000;
        // Candidates are also scored against the robot as this sensor sees it from their range
        // (`detect::views`): a camera sees a 0.6 m robot's front only, which the whole-robot box
        // scores above γ3 (docs/presets.md, "The robot as the sensor sees it").
        c.target.views = true;
        // The velocity turns with the yaw rate (a wheeled robot drives where it faces), and the
        // yaw rate may change as fast as a turn starts: from 0 to v / r = 0.2 / 0.35 rad/s within
        // τ = 0.5 s, σ_ψ = Δω / √τ ≈ 0.8 rad s^-3/2 (docs/presets.md, "Motion").
        c.tracker.motion = Motion::CoordinatedTurn;
        c.tracker.sigma_psi = 0.8;
        // The robot description's shape is trusted to 2 mm (σ_f, paper 0.01 m; σ_r 1 mm, paper
        // 5 mm): with the paper's 1 cm a one-sided view lets the extent absorb transients and the
        // centre drifts with it (docs/presets.md, "The extent prior").
        c.tracker.sigma_f_m = 0.002;
        c.tracker.sigma_r_m = 0.001;
        match sensor {
            Sensor::Cube1 => {
                // DBSCAN 0.06 m / 8: 0.03 m / 30 finds no core point in the Cube's sparse returns.
                c.cluster.eps_m = 0.06;
                c.cluster.min_points = 8;
                // γ2 0.05 m: floor points of rays grazing the floor (σ 1.5 cm) chain clusters.
                c.ground.remove_m = 0.05;
                // σ_m 0.01 m beside the per-point sensor noise below: what the model leaves out
                // once each pulse is moved to the stamp (`tracker.contour.deskew`); the value at
                // which the Cube's runs are consistent (docs/presets.md, "Measurement noise").
                c.tracker.sigma_m_m = 0.01;
                // Per-point noise from the Cube 1's range σ and pulse spacing (docs/sensors.md).
                c.tracker.noise = SensorNoise::Lidar {
                    range_sigma_m: 0.015,
                    angular_step_rad: 0.21_f64.to_radians(),
                };
            }
            Sensor::D435i => {
                // σ_m 5 mm beside the per-point stereo noise below: the extent model's error, the
                // smallest at which the error stops growing (docs/presets.md, "Measurement noise").
                c.tracker.sigma_m_m = 0.005;
                // Per-point noise from the D435i's stereo model at 848×480 (docs/sensors.md).
                c.tracker.noise = SensorNoise::Stereo {
                    focal_px: 425.0,
                    baseline_m: 0.05,
                    subpixel_px: 0.08,
                    depth_axis: [0.0, 0.0, 1.0],
                };
            }
        }
        c
    }

    /// The paper's settings for a sensor (section 3.1 of Shuai et al. 2024, the tracker's `paper`
    /// preset): what [`Config::preset`] starts from. A config file gets it back key by key (each
    /// changed key's comment in [`Config::preset`] gives the paper's value).
    pub fn paper(sensor: Sensor) -> Self {
        match sensor {
            Sensor::Cube1 => Self {
                sensor: SensorConfig {
                    kind: Sensor::Cube1,
                    rate_hz: 4.4,
                    forward_axis: [0.0, 1.0, 0.0],
                },
                ground: GroundConfig {
                    initial_plane: [0.0, 0.0, 1.0, 1.0],
                    ..GroundConfig::default()
                },
                area: AreaConfig {
                    min_m: [-4.0, 0.0, -4.0],
                    max_m: [4.0, 2.7, 2.0],
                },
                cluster: ClusterConfig::default(),
                target: TargetConfig::default(),
                tracker: TrackerConfig::default(),
            },
            Sensor::D435i => Self {
                sensor: SensorConfig {
                    kind: Sensor::D435i,
                    rate_hz: 30.0,
                    forward_axis: [0.0, 0.0, 1.0],
                },
                ground: GroundConfig {
                    initial_plane: [0.0, 1.0, 0.0, -0.5],
                    ..GroundConfig::default()
                },
                area: AreaConfig {
                    min_m: [-4.0, -2.0, 0.0],
                    max_m: [4.0, 1.0, 2.5],
                },
                cluster: ClusterConfig::default(),
                target: TargetConfig::default(),
                tracker: TrackerConfig::default(),
            },
        }
    }

    /// The preset for `sensor`, overridden by the keys of a TOML file when one is given, validated.
    ///
    /// The file may set any subset of keys: its tables are merged over the preset's. Its
    /// `[sensor] kind`, when given, must be `sensor`. A relative `target.urdf` is taken from the
    /// file's folder. Errors name the file and the line of the key.
    pub fn load(sensor: Sensor, file: Option<&Path>) -> Result<Self, ConfigError> {
        let config = Self::load_over(Self::preset(sensor), file)?;
        match file {
            Some(path) if config.sensor.kind != sensor => Err(ConfigError::SensorMismatch {
                path: path.to_path_buf(),
                file: config.sensor.kind,
                requested: sensor,
            }),
            _ => Ok(config),
        }
    }

    /// `base` overridden by the keys of a TOML file when one is given, validated: as
    /// [`Config::load`] for a base other than a sensor preset.
    pub fn load_over(base: Self, file: Option<&Path>) -> Result<Self, ConfigError> {
        let config = match file {
            None => base,
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
                    path: path.to_path_buf(),
                    source,
                })?;
                let mut config = base.merged_with(&text, path)?;
                if let Some(urdf) = &mut config.target.urdf {
                    *urdf = relative_to_file(urdf, path);
                }
                config
            }
        };
        config.validate()?;
        Ok(config)
    }

    /// The preset for `sensor` with the keys of `toml_text` merged over it (not yet validated).
    pub fn preset_with_overrides(sensor: Sensor, toml_text: &str) -> Result<Self, ConfigError> {
        Self::preset(sensor).merged_with(toml_text, Path::new("<text>"))
    }

    /// This configuration with the keys of `text` (the file `path`) merged over it, keeping the
    /// file's spans so that an error points at the file's line (not yet validated).
    fn merged_with(&self, text: &str, path: &Path) -> Result<Self, ConfigError> {
        let error_at = |start: Option<usize>, message: String| {
            let line = start
                .filter(|&start| start <= text.len())
                .map(|start| line_at(text, start));
            // The key's dotted path, found from the position in the file.
            let key = start.and_then(|start| {
                let table = toml::de::DeTable::parse(text).ok()?;
                key_at(table.get_ref(), start, "")
            });
            ConfigError::Parse {
                path: path.to_path_buf(),
                line: line.map(|(n, _)| n),
                text: line.map(|(_, t)| t.to_string()).unwrap_or_default(),
                message: match key {
                    Some(key) => format!("key `{key}`: {message}"),
                    None => message,
                },
            }
        };
        let parse_error = |e: toml::de::Error| {
            error_at(e.span().map(|s| s.start), e.message().trim().to_string())
        };
        let overrides = toml::de::DeTable::parse(text).map_err(parse_error)?;
        let base_text = self.to_toml();
        let mut merged =
            toml::de::DeTable::parse(&base_text).expect("a Config always parses back from TOML");
        // Spans past the file's end: an error in a base value never names a line of the file.
        respan_table(merged.get_mut(), text.len() + 1);
        merge_tables(merged.get_mut(), overrides.into_inner())
            .map_err(|(start, message)| error_at(Some(start), message))?;
        Self::deserialize(toml::de::Deserializer::from(merged)).map_err(parse_error)
    }

    /// Checks every range once; the error names the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(key, format!("must be a positive number, got {v}")))
            }
        };
        positive("sensor.rate_hz", self.sensor.rate_hz)?;
        let f = self.sensor.forward_axis;
        if !f.iter().all(|v| v.is_finite()) || f.iter().map(|v| v * v).sum::<f64>() < 1e-12 {
            return Err(invalid(
                "sensor.forward_axis",
                "must be a finite non-zero vector",
            ));
        }
        let g = &self.ground;
        if crate::geometry::Plane::from_coefficients(g.initial_plane).is_none() {
            return Err(invalid(
                "ground.initial_plane",
                "must be finite with a non-zero normal [a, b, c]",
            ));
        }
        positive("ground.init_band_m", g.init_band_m)?;
        positive("ground.inlier_m", g.inlier_m)?;
        positive("ground.voxel_m", g.voxel_m)?;
        positive("ground.remove_m", g.remove_m)?;
        if g.max_iterations == 0 {
            return Err(invalid("ground.max_iterations", "must be at least 1"));
        }
        if let Some(h) = g.max_height_m
            && !(h.is_finite() && h > g.remove_m)
        {
            return Err(invalid(
                "ground.max_height_m",
                format!(
                    "must be a number above ground.remove_m = {}, got {h}",
                    g.remove_m
                ),
            ));
        }
        if let Some(b) = g.cut_band_m {
            positive("ground.cut_band_m", b)?;
        }
        if let Some(r) = g.cut_radius_m {
            positive("ground.cut_radius_m", r)?;
        }
        if g.refit_iterations == 0 {
            return Err(invalid("ground.refit_iterations", "must be at least 1"));
        }
        if g.sample_size < 3 {
            return Err(invalid(
                "ground.sample_size",
                "a plane needs at least 3 points",
            ));
        }
        for i in 0..3 {
            let (lo, hi) = (self.area.min_m[i], self.area.max_m[i]);
            let key = if lo.is_finite() {
                "area.max_m"
            } else {
                "area.min_m"
            };
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(invalid(
                    key,
                    format!("area.min_m[{i}] = {lo} must be below area.max_m[{i}] = {hi}"),
                ));
            }
        }
        positive("cluster.eps_m", self.cluster.eps_m)?;
        if self.cluster.min_points == 0 {
            return Err(invalid("cluster.min_points", "must be at least 1"));
        }
        let t = &self.target;
        if let Some(f) = &t.features
            && !f.iter().all(|v| v.is_finite() && *v >= 0.0)
        {
            return Err(invalid(
                "target.features",
                "must be finite and non-negative",
            ));
        }
        if !t.weights.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(invalid("target.weights", "must be finite and non-negative"));
        }
        positive("target.max_cost", t.max_cost)?;
        if !(t.min_length_m.is_finite() && t.min_length_m >= 0.0) {
            return Err(invalid(
                "target.min_length_m",
                format!("must be a non-negative number, got {}", t.min_length_m),
            ));
        }
        if t.min_points == 0 {
            return Err(invalid("target.min_points", "must be at least 1"));
        }
        if t.max_robots == 0 {
            return Err(invalid("target.max_robots", "must be at least 1"));
        }
        self.tracker.validate()?;
        Ok(())
    }

    /// This configuration as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a Config always serialises to TOML")
    }
}

/// Merges `overrides` into `base`, key by key; tables merge recursively, anything else replaces.
/// An array replacing one of another length is refused (serde would drop the extra values): the
/// error is the offending value's position and what was expected.
fn merge_tables<'i>(
    base: &mut toml::de::DeTable<'i>,
    overrides: toml::de::DeTable<'i>,
) -> Result<(), (usize, String)> {
    use toml::de::DeValue;
    for (key, value) in overrides {
        match (base.get_mut(&key).map(|b| b.get_mut()), value.get_ref()) {
            (Some(DeValue::Table(b)), DeValue::Table(_)) => {
                if let DeValue::Table(o) = value.into_inner() {
                    merge_tables(b, o)?;
                }
            }
            (Some(DeValue::Array(b)), DeValue::Array(o)) if b.len() != o.len() => {
                return Err((
                    value.span().start,
                    format!("expected an array of {} values, got {}", b.len(), o.len()),
                ));
            }
            _ => {
                base.insert(key, value);
            }
        }
    }
    Ok(())
}

/// The dotted path of the key whose name or value holds byte `offset` of the file.
fn key_at(table: &toml::de::DeTable<'_>, offset: usize, prefix: &str) -> Option<String> {
    for (key, value) in table.iter() {
        let path = match prefix {
            "" => key.get_ref().to_string(),
            p => format!("{p}.{}", key.get_ref()),
        };
        if let toml::de::DeValue::Table(t) = value.get_ref()
            && let Some(inner) = key_at(t, offset, &path)
        {
            return Some(inner);
        }
        if key.span().contains(&offset) || value.span().contains(&offset) {
            return Some(path);
        }
    }
    None
}

/// Sets every span in `table` to `at..at`.
fn respan_table(table: &mut toml::de::DeTable<'_>, at: usize) {
    use toml::de::DeValue;
    fn respan_value(value: &mut toml::Spanned<DeValue<'_>>, at: usize) {
        let inner = std::mem::replace(value, toml::Spanned::new(at..at, DeValue::Boolean(false)));
        let mut inner = inner.into_inner();
        match &mut inner {
            DeValue::Table(t) => respan_table(t, at),
            DeValue::Array(a) => a.iter_mut().for_each(|v| respan_value(v, at)),
            _ => {}
        }
        *value = toml::Spanned::new(at..at, inner);
    }
    for (_, value) in table.iter_mut() {
        respan_value(value, at);
    }
}

/// The 1-based line holding byte `offset` of `text`, and that line's text (trimmed).
fn line_at(text: &str, offset: usize) -> (usize, &str) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let line = text[..offset].matches('\n').count() + 1;
    (line, text[start..end].trim())
}

/// `path` taken from the folder of `file` when relative (made absolute, so that it keeps its meaning
/// when written into another folder's file); absolute paths are kept.
pub fn relative_to_file(path: &Path, file: &Path) -> PathBuf {
    if path.is_absolute() {
        return path.to_path_buf();
    }
    let joined = file.parent().unwrap_or(Path::new("")).join(path);
    std::path::absolute(&joined).unwrap_or(joined)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_round_trip_through_toml_and_validate() {
        for sensor in Sensor::ALL {
            let c = Config::preset(sensor);
            c.validate().unwrap();
            let back: Config = toml::from_str(&c.to_toml()).unwrap();
            assert_eq!(back, c);
        }
    }

    #[test]
    fn presets_carry_the_paper_values() {
        let cam = Config::preset(Sensor::D435i);
        assert_eq!(cam.ground.initial_plane, [0.0, 1.0, 0.0, -0.5]);
        assert_eq!(cam.area.min_m, [-4.0, -2.0, 0.0]);
        assert_eq!(cam.area.max_m, [4.0, 1.0, 2.5]);
        let cube = Config::preset(Sensor::Cube1);
        assert_eq!(cube.ground.initial_plane, [0.0, 0.0, 1.0, 1.0]);
        assert_eq!(cube.area.max_m, [4.0, 2.7, 2.0]);
        assert_eq!(cube.sensor.forward_axis, [0.0, 1.0, 0.0]);
        assert_eq!(cube.target.weights, [0.5, 0.5, 0.5, 100.0, 2.0, 1.0, 1.0]);
    }

    #[test]
    fn presets_change_only_the_measured_keys_of_the_paper() {
        for sensor in Sensor::ALL {
            let paper = Config::paper(sensor);
            paper.validate().unwrap();
            assert_eq!(paper.target, TargetConfig::default());
            assert_eq!(paper.cluster, ClusterConfig::default());
            assert_eq!(paper.ground.sample_size, 10);
            assert_eq!(paper.ground.remove_m, 0.02);
            let mut preset = Config::preset(sensor);
            // The limits and the prior come from the robot; γ3 is the paper's.
            assert_eq!(preset.target.limits, LimitSource::Robot);
            assert_eq!(preset.target.features, None);
            assert_eq!(preset.ground.max_height_m, None);
            assert_eq!(preset.target.min_length_m, 0.0);
            assert_eq!(preset.target.max_cost, 1.0);
            // The robot as the sensor sees it (`docs/presets.md`).
            assert!(preset.target.views);
            preset.target.views = false;
            // Undoing the documented changes gives the paper's configuration back.
            preset.target.features = paper.target.features;
            preset.target.limits = LimitSource::Config;
            preset.cluster = ClusterConfig::default();
            preset.ground.sample_size = 10;
            preset.ground.max_iterations = 100;
            preset.ground.remove_m = 0.02;
            // The tracker's measurement and motion model (`docs/presets.md`).
            assert!(preset.tracker.sigma_m_m <= 0.1);
            assert_ne!(preset.tracker.noise, SensorNoise::None);
            assert_eq!(paper.tracker.noise, SensorNoise::None);
            preset.tracker.sigma_m_m = 0.1;
            preset.tracker.noise = SensorNoise::None;
            preset.tracker.motion = Motion::ConstantVelocity;
            preset.tracker.sigma_psi = paper.tracker.sigma_psi;
            preset.tracker.sigma_f_m = paper.tracker.sigma_f_m;
            preset.tracker.sigma_r_m = paper.tracker.sigma_r_m;
            assert_eq!(preset, paper);
        }
        for sensor in Sensor::ALL {
            let ground = Config::preset(sensor).ground;
            assert_eq!((ground.sample_size, ground.max_iterations), (3, 1000));
        }
        assert_eq!(Config::preset(Sensor::Cube1).cluster.eps_m, 0.06);
    }

    #[test]
    fn new_target_and_ground_keys_are_validated_by_name() {
        type Change = fn(&mut Config);
        let cases: [(Change, &str); 5] = [
            (
                |c| c.ground.max_height_m = Some(0.01),
                "ground.max_height_m",
            ),
            (|c| c.target.min_length_m = f64::NAN, "target.min_length_m"),
            (|c| c.ground.refit_iterations = 0, "ground.refit_iterations"),
            (|c| c.ground.cut_band_m = Some(0.0), "ground.cut_band_m"),
            (
                |c| c.ground.cut_radius_m = Some(-0.1),
                "ground.cut_radius_m",
            ),
        ];
        for (change, key) in cases {
            let mut c = Config::preset(Sensor::Cube1);
            change(&mut c);
            let err = c.validate().unwrap_err().to_string();
            assert!(err.contains(key), "{err}");
        }
        // `target.selection` (the detector-side track gate) is gone: the track manager takes
        // every candidate. An old file naming it gets an error that names the key.
        let err =
            Config::preset_with_overrides(Sensor::Cube1, "[target]\nselection = \"near_track\"\n")
                .unwrap_err()
                .to_string();
        assert!(err.contains("selection"), "{err}");
    }

    #[test]
    fn features_are_numbers_or_urdf_and_errors_name_the_key() {
        let text = Config::preset(Sensor::Cube1).to_toml();
        assert!(text.contains("features = \"urdf\""), "{text}");
        assert!(text.contains("limits = \"robot\""), "{text}");
        let paper = Config::paper(Sensor::Cube1).to_toml();
        assert!(paper.contains("limits = \"config\""), "{paper}");
        let c = Config::preset_with_overrides(
            Sensor::Cube1,
            "[target]\nfeatures = [0.39, 0.33, 0.21, 0.005, 0.13, 0.08, 0.07]\n",
        )
        .unwrap();
        assert_eq!(
            c.target.features,
            Config::paper(Sensor::Cube1).target.features
        );
        let back = Config::preset_with_overrides(Sensor::Cube1, "[target]\nfeatures = \"urdf\"\n")
            .unwrap();
        assert_eq!(back.target.features, None);
        let err = Config::preset_with_overrides(Sensor::Cube1, "[target]\nfeatures = \"box\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("features") && err.contains("\"urdf\""),
            "{err}"
        );
        let err = Config::preset_with_overrides(Sensor::Cube1, "[target]\nlimits = \"scene\"\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("limits"), "{err}");
        let mut c = Config::preset(Sensor::Cube1);
        c.target.features = Some([0.3, 0.3, 0.3, -1.0, 0.1, 0.1, 0.1]);
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains("target.features"), "{err}");
    }

    #[test]
    fn overrides_merge_over_the_preset() {
        let c = Config::preset_with_overrides(Sensor::D435i, "[cluster]\neps_m = 0.05\n").unwrap();
        assert_eq!(c.cluster.eps_m, 0.05);
        assert_eq!(c.cluster.min_points, 30);
        assert_eq!(c.sensor.kind, Sensor::D435i);
    }

    #[test]
    fn cluster_eps_mode_reads_and_names_its_choices() {
        assert_eq!(Config::preset(Sensor::Cube1).cluster.eps, EpsMode::Fixed);
        let c =
            Config::preset_with_overrides(Sensor::Cube1, "[cluster]\neps = \"range\"\n").unwrap();
        assert_eq!(c.cluster.eps, EpsMode::Range);
        c.validate().unwrap();
        assert!(c.to_toml().contains("eps = \"range\""));
        let err = Config::preset_with_overrides(Sensor::Cube1, "[cluster]\neps = \"adaptive\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("cluster.eps") && err.contains("`fixed`") && err.contains("`range`"),
            "{err}"
        );
        // A radius where the mode goes points at the radius's key.
        let err = Config::preset_with_overrides(Sensor::Cube1, "[cluster]\neps = 0.05\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("cluster.eps") && err.contains("line 2") && err.contains("eps_m"),
            "{err}"
        );
    }

    #[test]
    fn unknown_keys_are_named() {
        let err = Config::preset_with_overrides(Sensor::D435i, "[cluster]\nepsilon = 0.05\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("epsilon"), "{err}");
    }

    #[test]
    fn invalid_values_name_the_key() {
        let mut c = Config::preset(Sensor::Cube1);
        c.cluster.eps_m = -1.0;
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains("cluster.eps_m"), "{err}");
        let mut c = Config::preset(Sensor::Cube1);
        c.area.min_m[1] = 5.0;
        assert!(c.validate().unwrap_err().to_string().contains("area"));
    }
}
