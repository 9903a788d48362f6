//! A simulation scenario: everything a run depends on, as one TOML document (`scenario.toml`).
//!
//! Takes a sensor preset and a trajectory (or a saved `scenario.toml`), gives a validated
//! [`Scenario`]: sensor kind and pose, the sensor model (all its parameters), the robot, the
//! trajectory, the duration, the seed and the scene. Saving and loading round-trip exactly, so a
//! saved scenario reruns to byte-identical frames.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::SimError;
use super::as_built::AsBuilt;
use super::lidar::LidarModel;
use super::person::Person;
use super::pose::SensorPose;
use super::scene::Scene;
use super::stereo::StereoModel;
use super::trajectory::Trajectory;
use crate::config::Sensor;
use crate::robot::RobotModel;

/// One simulated run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Seed of the noise stream.
    pub seed: u64,
    /// Simulated time span from 0; frames are taken while their stamp is ≤ this.
    pub duration_s: f64,
    pub sensor: SensorSetup,
    pub robot: RobotSpec,
    pub trajectory: Trajectory,
    /// Camera model (used when `sensor.kind = "d435i"`).
    #[serde(default)]
    pub stereo: StereoModel,
    /// LiDAR model (used when `sensor.kind = "cube1"`).
    #[serde(default)]
    pub lidar: LidarModel,
    #[serde(default)]
    pub scene: Scene,
    /// Robots 1 … N − 1 of a run with several (robot 0 drives `trajectory`): the same model, each
    /// driving its own path (`sim::crossing_paths` draws crossing ones). Empty: one robot.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub other_robots: Vec<Trajectory>,
    /// People walking through the room (`[[people]]`; `sim::with_person` draws one crossing near
    /// robot 0): moving clutter both sensors see, not in the truth. Empty: nobody.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub people: Vec<Person>,
}

/// The sensor: which preset, and where it stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSetup {
    pub kind: Sensor,
    pub pose: SensorPose,
}

/// The robot: the shipped TurtleBot 4, or a URDF file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    pub name: String,
    /// A URDF; `None` is the shipped TurtleBot 4 (`assets/turtlebot4.urdf`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf: Option<PathBuf>,
    /// The robot as built: its outline deviates from the URDF by a draw from this prior, seeded by
    /// the scenario's seed (`sim::AsBuilt`). Absent: exactly the URDF.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub as_built: Option<AsBuilt>,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            name: "turtlebot4".into(),
            urdf: None,
            as_built: None,
        }
    }
}

impl RobotSpec {
    /// The robot model this names.
    pub fn model(&self) -> Result<RobotModel, SimError> {
        match &self.urdf {
            None => Ok(RobotModel::turtlebot4()),
            Some(p) => Ok(RobotModel::from_urdf_file(p)?),
        }
    }

    /// The robot as the simulator renders it in run `seed`: the description, as built when
    /// `as_built` is set.
    pub fn built(&self, seed: u64) -> Result<RobotModel, SimError> {
        let model = self.model()?;
        match &self.as_built {
            None => Ok(model),
            Some(prior) => prior
                .build(&model, seed)
                .map_err(|message| SimError::Invalid {
                    key: "robot.as_built".into(),
                    message,
                }),
        }
    }
}

impl Scenario {
    /// The default scenario for `sensor` driving `trajectory`: the default pose, model and scene, the
    /// trajectory's own duration, seed 0, and the robot as built to the presets' extent prior (a
    /// real robot is never exactly its URDF; each seed builds another).
    pub fn preset(sensor: Sensor, trajectory: Trajectory) -> Self {
        Self {
            seed: 0,
            duration_s: trajectory.duration_s(),
            sensor: SensorSetup {
                kind: sensor,
                pose: SensorPose::preset(sensor),
            },
            robot: RobotSpec {
                as_built: Some(AsBuilt::default()),
                ..RobotSpec::default()
            },
            trajectory,
            stereo: StereoModel::default(),
            lidar: LidarModel::default(),
            scene: Scene::default(),
            other_robots: Vec::new(),
            people: Vec::new(),
        }
    }

    /// Every robot's trajectory, robot 0 (`trajectory`) first.
    pub fn robots(&self) -> Vec<&Trajectory> {
        std::iter::once(&self.trajectory)
            .chain(&self.other_robots)
            .collect()
    }

    /// Checks every part once; the error names the key.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |key: &str, message: String| SimError::Invalid {
            key: key.into(),
            message,
        };
        if !(self.duration_s.is_finite() && self.duration_s >= 0.0 && self.duration_s <= 1e5) {
            return Err(bad(
                "duration_s",
                format!("must be in [0, 1e5], got {}", self.duration_s),
            ));
        }
        if !self.sensor.pose.is_valid() {
            return Err(bad(
                "sensor",
                "position and yaw must be finite, height > 0, |pitch| < 89°".into(),
            ));
        }
        match self.sensor.kind {
            Sensor::D435i => self.stereo.check().map_err(|m| bad("stereo", m))?,
            Sensor::Cube1 => self.lidar.check().map_err(|m| bad("lidar", m))?,
        }
        if let Some(prior) = &self.robot.as_built {
            prior.check().map_err(|m| bad("robot.as_built", m))?;
        }
        self.trajectory.validate()?;
        for (i, t) in self.other_robots.iter().enumerate() {
            t.validate()
                .map_err(|e| bad(&format!("other_robots[{i}]"), e.to_string()))?;
        }
        if self.other_robots.len() >= usize::from(u8::MAX) {
            return Err(bad(
                "other_robots",
                format!("at most {} robots, got {}", u8::MAX, self.robots().len()),
            ));
        }
        for (i, p) in self.people.iter().enumerate() {
            let key = format!("people[{i}]");
            p.check(&key).map_err(|m| bad(&key, m))?;
        }
        self.scene.validate()?;
        Ok(())
    }

    /// The scenario as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises to TOML")
    }

    /// Parses and validates scenario TOML; `path` names it in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, SimError> {
        let s: Scenario = toml::from_str(text).map_err(|e| SimError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        s.validate()?;
        Ok(s)
    }

    /// Reads a `scenario.toml`; a relative `robot.urdf` is taken from the file's folder (made
    /// absolute, so that the scenario keeps its meaning when written elsewhere).
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut scenario = Self::from_toml(&text, path)?;
        if let Some(urdf) = &mut scenario.robot.urdf {
            *urdf = crate::config::relative_to_file(urdf, path);
        }
        Ok(scenario)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_round_trips_and_rejects_unknown_keys() {
        for sensor in Sensor::ALL {
            let s = Scenario {
                seed: 42,
                ..Scenario::preset(sensor, Trajectory::turn())
            };
            let text = s.to_toml();
            let back = Scenario::from_toml(&text, Path::new("scenario.toml")).unwrap();
            assert_eq!(back, s);
            assert!(text.contains("pitch_down_deg") && text.contains("height_m"));
        }
        let s = Scenario::preset(Sensor::Cube1, Trajectory::straight());
        let text = s.to_toml().replace("seed = 0", "seed = 0\nsede = 1");
        let e = Scenario::from_toml(&text, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("sede") && e.contains("x.toml"), "{e}");
    }
}
