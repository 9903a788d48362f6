//! The sensors of a fused run and their extrinsics, as a small TOML file (docs/fusion.md).
//!
//! Takes the file's text; gives a validated [`FusionFile`]: per sensor its name, preset, optional
//! configuration overrides and input, and its extrinsics — where the sensor stands in the world,
//! either as a 6-DoF pose (`world_from_sensor`: translation and roll, pitch, yaw) or, as
//! `startrack calibrate` writes it, as the SE(2) pose of the sensor's floor frame in the world
//! (`world_from_floor`).
//!
//! ```toml
//! [[sensor]]
//! name = "cube1"
//! preset = "cube1"
//! input = "cube_run"                  # relative to this file; `--input cube1=PATH` overrides it
//! world_from_sensor = { translation_m = [0.0, 0.2, 1.0], rpy_deg = [-110.0, 0.0, -90.0] }
//!
//! [[sensor]]
//! name = "d435i"
//! preset = "d435i"
//! config = "d435i.toml"               # optional overrides of the preset
//! world_from_floor = { x_m = 0.0, y_m = -0.2, yaw_deg = 0.0 }
//! ```

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, Sensor};
use crate::eval::align::Se2;
use crate::geometry::FloorFrame;
use crate::track::TrackError;

/// Why a fused run cannot be set up.
#[derive(Debug, thiserror::Error)]
pub enum FusionError {
    /// A fused tracker needs at least one sensor.
    #[error("no sensors: a fused run needs at least one")]
    NoSensors,
    /// A frame names a sensor the tracker does not have.
    #[error("sensor {sensor} does not exist (the tracker has {sensors})")]
    UnknownSensor { sensor: usize, sensors: usize },
    /// A key has an invalid value.
    #[error("{key}: {message}")]
    Invalid { key: String, message: String },
    /// The fusion file cannot be read.
    #[error("reading {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The fusion file is not valid TOML for this schema.
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// A sensor's configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The tracker.
    #[error(transparent)]
    Track(TrackError),
}

/// A 6-DoF pose `p_world = R p_sensor + t`, R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's `rpy`, in degrees).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose6 {
    pub translation_m: [f64; 3],
    /// Roll, pitch, yaw about the world's fixed x, y, z axes, applied in that order.
    pub rpy_deg: [f64; 3],
}

impl Pose6 {
    /// The pose of a transform (angles in degrees).
    pub fn from_isometry(x: &Isometry3<f64>) -> Self {
        let (r, p, y) = x.rotation.euler_angles();
        let t = x.translation.vector;
        Self {
            translation_m: [t.x, t.y, t.z],
            rpy_deg: [r.to_degrees(), p.to_degrees(), y.to_degrees()],
        }
    }

    /// The transform.
    pub fn isometry(&self) -> Isometry3<f64> {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        let [x, yy, z] = self.translation_m;
        Isometry3::from_parts(
            Translation3::new(x, yy, z),
            UnitQuaternion::from_euler_angles(r, p, y),
        )
    }
}

/// A planar pose: the sensor's floor frame in the world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorPose {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_deg: f64,
}

impl FloorPose {
    /// The transform.
    pub fn se2(&self) -> Se2 {
        Se2 {
            yaw_rad: self.yaw_deg.to_radians(),
            t_m: [self.x_m, self.y_m],
        }
    }

    /// The pose of a transform.
    pub fn from_se2(x: &Se2) -> Self {
        Self {
            x_m: x.t_m[0],
            y_m: x.t_m[1],
            yaw_deg: x.yaw_rad.to_degrees(),
        }
    }
}

/// Where a sensor stands in the world: exactly one of its two forms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Extrinsics {
    /// The sensor's 6-DoF pose; its floor frame follows from the fitted ground plane.
    WorldFromSensor(Isometry3<f64>),
    /// The sensor's floor frame, directly (what `calibrate` writes).
    WorldFromFloor(Se2),
}

impl Extrinsics {
    /// The sensor's floor frame in the world, and the tilt (radians) between the fitted floor's
    /// normal and the world's z axis (0 for [`Extrinsics::WorldFromFloor`]).
    pub fn world_from_floor(&self, floor: &FloorFrame) -> (Se2, f64) {
        match self {
            Extrinsics::WorldFromSensor(x) => super::world_from_floor(x, floor),
            Extrinsics::WorldFromFloor(x) => (*x, 0.0),
        }
    }
}

/// One sensor of a fusion file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FusionSensorSpec {
    /// The name `--input NAME=PATH` refers to.
    pub name: String,
    /// The sensor preset.
    pub preset: Sensor,
    /// A TOML file whose keys override the preset (relative to the fusion file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<PathBuf>,
    /// The recording (relative to the fusion file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input: Option<PathBuf>,
    /// The point-cloud topic of a bag.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub topic: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_from_sensor: Option<Pose6>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_from_floor: Option<FloorPose>,
}

impl FusionSensorSpec {
    /// The sensor's extrinsics; `key` names the sensor in errors.
    pub fn extrinsics(&self, key: &str) -> Result<Extrinsics, FusionError> {
        let bad = |k: &str, message: String| FusionError::Invalid {
            key: format!("{key}.{k}"),
            message,
        };
        match (&self.world_from_sensor, &self.world_from_floor) {
            (Some(p), None) => {
                if !p
                    .translation_m
                    .iter()
                    .chain(&p.rpy_deg)
                    .all(|v| v.is_finite())
                {
                    return Err(bad(
                        "world_from_sensor",
                        format!(
                            "translation_m and rpy_deg must be finite, got {:?} and {:?}",
                            p.translation_m, p.rpy_deg
                        ),
                    ));
                }
                Ok(Extrinsics::WorldFromSensor(p.isometry()))
            }
            (None, Some(f)) => {
                if ![f.x_m, f.y_m, f.yaw_deg].iter().all(|v| v.is_finite()) {
                    return Err(bad(
                        "world_from_floor",
                        format!(
                            "x_m, y_m and yaw_deg must be finite, got {}, {}, {}",
                            f.x_m, f.y_m, f.yaw_deg
                        ),
                    ));
                }
                Ok(Extrinsics::WorldFromFloor(f.se2()))
            }
            (Some(_), Some(_)) => Err(bad(
                "world_from_sensor",
                "give world_from_sensor or world_from_floor, not both".into(),
            )),
            (None, None) => Err(bad(
                "world_from_sensor",
                "missing: every sensor needs its extrinsics, world_from_sensor = { translation_m, \
                 rpy_deg } or world_from_floor = { x_m, y_m, yaw_deg }"
                    .into(),
            )),
        }
    }
}

/// A fusion file: the sensors of one fused run, the first one's tracker settings for the fused track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FusionFile {
    pub sensor: Vec<FusionSensorSpec>,
}

impl FusionFile {
    /// Parses and validates fusion TOML; `path` names it in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, FusionError> {
        let file: FusionFile = toml::from_str(text).map_err(|e| FusionError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        file.validate().map_err(|e| FusionError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(file)
    }

    /// Reads a fusion file; relative `config` and `input` paths are taken from its folder.
    pub fn load(path: &Path) -> Result<Self, FusionError> {
        let text = std::fs::read_to_string(path).map_err(|source| FusionError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut file = Self::from_toml(&text, path)?;
        for s in &mut file.sensor {
            for p in [&mut s.config, &mut s.input].into_iter().flatten() {
                *p = crate::config::relative_to_file(p, path);
            }
        }
        Ok(file)
    }

    /// At least one sensor, unique non-empty names, each with valid extrinsics.
    pub fn validate(&self) -> Result<(), FusionError> {
        if self.sensor.is_empty() {
            return Err(FusionError::Invalid {
                key: "sensor".into(),
                message: "no [[sensor]] table: a fused run needs at least one".into(),
            });
        }
        for (i, s) in self.sensor.iter().enumerate() {
            let key = format!("sensor[{i}]");
            if s.name.is_empty() || s.name.contains('=') {
                return Err(FusionError::Invalid {
                    key: format!("{key}.name"),
                    message: format!("must be non-empty and without '=', got {:?}", s.name),
                });
            }
            if self.sensor[..i].iter().any(|o| o.name == s.name) {
                return Err(FusionError::Invalid {
                    key: format!("{key}.name"),
                    message: format!("{:?} names two sensors", s.name),
                });
            }
            s.extrinsics(&key)?;
        }
        Ok(())
    }

    /// The file as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a fusion file always serialises to TOML")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_file_round_trips_and_bad_extrinsics_are_named() {
        let text = "[[sensor]]\nname = \"cube1\"\npreset = \"cube1\"\n\
                    world_from_sensor = { translation_m = [0.0, 0.2, 1.0], rpy_deg = [-110.0, 0.0, -90.0] }\n\
                    [[sensor]]\nname = \"cam\"\npreset = \"d435i\"\n\
                    world_from_floor = { x_m = 0.0, y_m = -0.2, yaw_deg = 1.5 }\n";
        let f = FusionFile::from_toml(text, Path::new("f.toml")).unwrap();
        assert_eq!(f.sensor.len(), 2);
        let back = FusionFile::from_toml(&f.to_toml(), Path::new("f.toml")).unwrap();
        assert_eq!(back, f);
        match f.sensor[1].extrinsics("s").unwrap() {
            Extrinsics::WorldFromFloor(x) => {
                assert!((x.yaw_rad - 1.5_f64.to_radians()).abs() < 1e-15)
            }
            e => panic!("{e:?}"),
        }
        for (edit, expect) in [
            (
                "world_from_floor = { x_m = 0.0, y_m = -0.2, yaw_deg = 1.5 }\n",
                "sensor[1].world_from_sensor: missing",
            ),
            ("yaw_deg = 1.5 }", "yaw_deg = nan }"),
            ("name = \"cam\"", "name = \"cube1\""),
            ("y_m = -0.2,", "y_m = -0.2, z_m = 0.0,"),
        ] {
            let bad = text.replace(edit, if expect.contains(':') { "" } else { expect });
            let e = FusionFile::from_toml(&bad, Path::new("f.toml"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("f.toml"), "{e}");
            let want = match expect {
                "yaw_deg = nan }" => "must be finite",
                "name = \"cube1\"" => "names two sensors",
                "y_m = -0.2, z_m = 0.0," => "z_m",
                _ => expect,
            };
            assert!(e.contains(want), "{e} lacks {want}");
        }
        let e = FusionFile::from_toml("sensor = []\n", Path::new("f.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least one"), "{e}");
    }

    #[test]
    fn a_pose_round_trips_through_rpy() {
        let pose = crate::sim::SensorPose::preset(Sensor::Cube1).world_from_sensor(Sensor::Cube1);
        let back = Pose6::from_isometry(&pose).isometry();
        assert!((back.to_homogeneous() - pose.to_homogeneous()).abs().max() < 1e-12);
    }
}
