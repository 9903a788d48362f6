//! Configuration: one TOML table per stage, presets for the paper's two sensors, validation.
//!
//! Every field has a documented default; [`Config::preset`] gives the paper's values (section 3.1 of
//! Shuai et al. 2024 for the detector, `GP_EOT.md` for the tracker). Unknown keys are errors that name
//! the key (`#[serde(deny_unknown_fields)]`), and [`Config::validate`] checks ranges once at load.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::track::TrackerConfig;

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
    #[error("config {path}: {source}")]
    Parse {
        path: PathBuf,
        source: Box<toml::de::Error>,
    },
    #[error("config key `{key}`: {message}")]
    Invalid { key: String, message: String },
}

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
    /// Neighbourhood radius, in metres.
    pub eps_m: f64,
    /// A core point has at least this many neighbours within `eps_m`, itself included.
    pub min_points: usize,
}

impl Default for ClusterConfig {
    fn default() -> Self {
        Self {
            eps_m: 0.03,
            min_points: 30,
        }
    }
}

/// The robot prior and the detection cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetConfig {
    /// f_p: prior features [l1, l2, l3, var(l), l1·l2, l1·l3, l2·l3] (ignored when `urdf` is set).
    pub features: [f64; 7],
    /// w_f: feature weights of the cost J = Σ w_i |f_i − f_p,i|.
    pub weights: [f64; 7],
    /// γ3: the robot is the lowest-cost cluster with J ≤ this.
    pub max_cost: f64,
    /// A URDF whose collision primitives give the prior features instead of `features`.
    pub urdf: Option<PathBuf>,
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            features: [0.39, 0.33, 0.21, 0.005, 0.13, 0.08, 0.07],
            weights: [0.5, 0.5, 0.5, 100.0, 2.0, 1.0, 1.0],
            max_cost: 1.0,
            urdf: None,
        }
    }
}

impl Config {
    /// The preset for a sensor, with the paper's values.
    pub fn preset(sensor: Sensor) -> Self {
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
    /// The file may set any subset of keys: its tables are merged over the preset's.
    pub fn load(sensor: Sensor, file: Option<&Path>) -> Result<Self, ConfigError> {
        let config = match file {
            None => Self::preset(sensor),
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
                    path: path.to_path_buf(),
                    source,
                })?;
                Self::preset_with_overrides(sensor, &text).map_err(|e| match e {
                    ConfigError::Parse { source, .. } => ConfigError::Parse {
                        path: path.to_path_buf(),
                        source,
                    },
                    other => other,
                })?
            }
        };
        config.validate()?;
        Ok(config)
    }

    /// The preset for `sensor` with the keys of `toml_text` merged over it (not yet validated).
    pub fn preset_with_overrides(sensor: Sensor, toml_text: &str) -> Result<Self, ConfigError> {
        let parse_err = |source: toml::de::Error| ConfigError::Parse {
            path: PathBuf::from("<text>"),
            source: Box::new(source),
        };
        let overrides: toml::Table = toml::from_str(toml_text).map_err(parse_err)?;
        // A file naming another sensor starts from that sensor's preset.
        let base_sensor = match overrides
            .get("sensor")
            .and_then(|s| s.get("kind"))
            .and_then(|k| k.as_str())
        {
            Some(kind) => kind.parse()?,
            None => sensor,
        };
        let base = toml::Table::try_from(Self::preset(base_sensor))
            .expect("a preset always serialises to a TOML table");
        let mut merged = base;
        merge_tables(&mut merged, overrides);
        let text = toml::to_string(&merged).expect("a merged TOML table always serialises");
        toml::from_str(&text).map_err(parse_err)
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
        if g.sample_size < 3 {
            return Err(invalid(
                "ground.sample_size",
                "a plane needs at least 3 points",
            ));
        }
        for i in 0..3 {
            let (lo, hi) = (self.area.min_m[i], self.area.max_m[i]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(invalid(
                    "area",
                    format!("min_m[{i}] = {lo} must be below max_m[{i}] = {hi}"),
                ));
            }
        }
        positive("cluster.eps_m", self.cluster.eps_m)?;
        if self.cluster.min_points == 0 {
            return Err(invalid("cluster.min_points", "must be at least 1"));
        }
        let t = &self.target;
        if t.urdf.is_none() && !t.features.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(invalid(
                "target.features",
                "must be finite and non-negative",
            ));
        }
        if !t.weights.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(invalid("target.weights", "must be finite and non-negative"));
        }
        positive("target.max_cost", t.max_cost)?;
        self.tracker.validate()?;
        Ok(())
    }

    /// This configuration as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a Config always serialises to TOML")
    }
}

fn merge_tables(base: &mut toml::Table, overrides: toml::Table) {
    for (key, value) in overrides {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

/// A validation error for a key of a nested section, for other modules' `validate()`.
pub fn invalid_key(key: &str, message: impl Into<String>) -> ConfigError {
    invalid(key, message)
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
    fn overrides_merge_over_the_preset() {
        let c = Config::preset_with_overrides(Sensor::D435i, "[cluster]\neps_m = 0.05\n").unwrap();
        assert_eq!(c.cluster.eps_m, 0.05);
        assert_eq!(c.cluster.min_points, 30);
        assert_eq!(c.sensor.kind, Sensor::D435i);
    }

    #[test]
    fn unknown_keys_are_named() {
        let err = Config::preset_with_overrides(Sensor::D435i, "[cluster]\neps = 0.05\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("eps"), "{err}");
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
