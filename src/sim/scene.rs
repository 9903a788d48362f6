//! The static scene: a room (floor and walls) and clutter, read from TOML, with a built-in default.
//!
//! Takes a TOML description (world frame: x, y on the floor, z up, floor at z = 0; lengths in metres,
//! yaws in degrees for people writing the file) and gives the world-frame [`Primitive`]s the sensors
//! see. The default ([`Scene::default`]) is the default scenario's factory corner (docs/sensors.md,
//! "The scene"): a room x −1…7 m, y −3…3 m with 2.5 m walls, two boxes, a table on four legs, a pillar
//! and a chair-like object near the robot's paths.
//!
//! ```toml
//! [room]
//! min_m = [-1.0, -3.0]
//! max_m = [7.0, 3.0]
//! wall_height_m = 2.5
//!
//! [[objects]]
//! kind = "box"          # also "table", "pillar", "chair", "sphere"
//! centre_m = [2.6, 1.0] # on the floor
//! size_m = [0.4, 0.3, 0.25]
//! yaw_deg = 20.0
//! ```

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::raycast::Primitive;

/// Wall thickness, outside the room's interior bounds.
const WALL_THICKNESS_M: f64 = 0.1;

/// A room with clutter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub room: Room,
    #[serde(default)]
    pub objects: Vec<Object>,
}

/// The room: an infinite floor at z = 0 and four walls around the interior `[min_m, max_m]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Room {
    /// Interior lower corner (x, y).
    pub min_m: [f64; 2],
    /// Interior upper corner (x, y).
    pub max_m: [f64; 2],
    pub wall_height_m: f64,
}

/// A piece of static clutter standing on the floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Object {
    /// A box of `size_m` (x, y, z before the yaw) standing on the floor.
    Box {
        centre_m: [f64; 2],
        size_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    /// A table: a top of `size_m` (length, width, height to the top surface) on four square legs.
    Table {
        centre_m: [f64; 2],
        size_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    /// A vertical cylinder from the floor; its height defaults to the wall height.
    Pillar {
        centre_m: [f64; 2],
        radius_m: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        height_m: Option<f64>,
    },
    /// A chair-like object: a 0.45 m square seat at 0.45 m on four round legs, a backrest to 0.85 m on
    /// its −x side (before the yaw).
    Chair {
        centre_m: [f64; 2],
        #[serde(default)]
        yaw_deg: f64,
    },
    /// A sphere with its centre at `centre_m` (x, y, z).
    Sphere { centre_m: [f64; 3], radius_m: f64 },
}

/// A scene file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("reading scene {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("scene {path}: {source}")]
    Parse {
        path: PathBuf,
        source: Box<toml::de::Error>,
    },
    #[error("scene key `{key}`: {message}")]
    Invalid { key: String, message: String },
}

impl Default for Scene {
    /// The default scenario's scene (world frame, floor z = 0).
    fn default() -> Self {
        Self {
            room: Room {
                min_m: [-1.0, -3.0],
                max_m: [7.0, 3.0],
                wall_height_m: 2.5,
            },
            objects: vec![
                Object::Box {
                    centre_m: [2.6, 1.0],
                    size_m: [0.4, 0.3, 0.25],
                    yaw_deg: 20.0,
                },
                Object::Box {
                    centre_m: [2.9, -1.3],
                    size_m: [0.6, 0.6, 0.6],
                    yaw_deg: 0.0,
                },
                Object::Table {
                    centre_m: [2.9, 0.6],
                    size_m: [1.2, 0.6, 0.75],
                    yaw_deg: 0.0,
                },
                Object::Pillar {
                    centre_m: [1.6, 1.1],
                    radius_m: 0.15,
                    height_m: None,
                },
                Object::Chair {
                    centre_m: [1.4, -1.1],
                    yaw_deg: 0.0,
                },
            ],
        }
    }
}

fn invalid(key: String, message: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        key,
        message: message.into(),
    }
}

fn check_positive(key: String, values: &[f64]) -> Result<(), SceneError> {
    if values.iter().all(|v| v.is_finite() && *v > 0.0) {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be positive numbers, got {values:?}"),
        ))
    }
}

fn check_finite(key: String, values: &[f64]) -> Result<(), SceneError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(invalid(key, format!("must be finite, got {values:?}")))
    }
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let scene: Scene = toml::from_str(&text).map_err(|e| SceneError::Parse {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
        scene.validate()?;
        Ok(scene)
    }

    /// Checks every size and position; the error names the key.
    pub fn validate(&self) -> Result<(), SceneError> {
        let r = &self.room;
        check_finite("room.min_m".into(), &r.min_m)?;
        check_finite("room.max_m".into(), &r.max_m)?;
        if r.max_m[0] <= r.min_m[0] || r.max_m[1] <= r.min_m[1] {
            return Err(invalid(
                "room.max_m".into(),
                "must exceed room.min_m on both axes",
            ));
        }
        check_positive("room.wall_height_m".into(), &[r.wall_height_m])?;
        for (i, o) in self.objects.iter().enumerate() {
            let key = |k: &str| format!("objects[{i}].{k}");
            match o {
                Object::Box {
                    centre_m,
                    size_m,
                    yaw_deg,
                }
                | Object::Table {
                    centre_m,
                    size_m,
                    yaw_deg,
                } => {
                    check_finite(key("centre_m"), centre_m)?;
                    check_positive(key("size_m"), size_m)?;
                    check_finite(key("yaw_deg"), &[*yaw_deg])?;
                }
                Object::Pillar {
                    centre_m,
                    radius_m,
                    height_m,
                } => {
                    check_finite(key("centre_m"), centre_m)?;
                    check_positive(key("radius_m"), &[*radius_m])?;
                    if let Some(h) = height_m {
                        check_positive(key("height_m"), &[*h])?;
                    }
                }
                Object::Chair { centre_m, yaw_deg } => {
                    check_finite(key("centre_m"), centre_m)?;
                    check_finite(key("yaw_deg"), &[*yaw_deg])?;
                }
                Object::Sphere { centre_m, radius_m } => {
                    check_finite(key("centre_m"), centre_m)?;
                    check_positive(key("radius_m"), &[*radius_m])?;
                }
            }
        }
        Ok(())
    }

    /// The scene as world-frame primitives: the floor plane first, then the walls, then the clutter.
    pub fn primitives(&self) -> Vec<Primitive> {
        let mut out = vec![Primitive::Plane {
            normal: Vector3::z(),
            d: 0.0,
        }];
        let r = &self.room;
        let (x0, x1, y0, y1) = (r.min_m[0], r.max_m[0], r.min_m[1], r.max_m[1]);
        let (h, w) = (r.wall_height_m, WALL_THICKNESS_M);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let (lx, ly) = (x1 - x0 + 2.0 * w, y1 - y0 + 2.0 * w);
        for (centre, size) in [
            ([x0 - w / 2.0, cy], [w, ly, h]),
            ([x1 + w / 2.0, cy], [w, ly, h]),
            ([cx, y0 - w / 2.0], [lx, w, h]),
            ([cx, y1 + w / 2.0], [lx, w, h]),
        ] {
            out.push(floor_box(centre, 0.0, [0.0, 0.0], size, 0.0));
        }
        for o in &self.objects {
            match *o {
                Object::Box {
                    centre_m,
                    size_m,
                    yaw_deg,
                } => out.push(floor_box(centre_m, yaw_deg, [0.0, 0.0], size_m, 0.0)),
                Object::Table {
                    centre_m,
                    size_m,
                    yaw_deg,
                } => {
                    let [l, wd, ht] = size_m;
                    let top = 0.03_f64.min(ht);
                    let leg = 0.04_f64.min(l / 2.0).min(wd / 2.0);
                    out.push(floor_box(
                        centre_m,
                        yaw_deg,
                        [0.0, 0.0],
                        [l, wd, top],
                        ht - top,
                    ));
                    for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
                        let off = [sx * (l / 2.0 - leg), sy * (wd / 2.0 - leg)];
                        out.push(floor_box(centre_m, yaw_deg, off, [leg, leg, ht - top], 0.0));
                    }
                }
                Object::Pillar {
                    centre_m,
                    radius_m,
                    height_m,
                } => {
                    let hh = height_m.unwrap_or(r.wall_height_m);
                    let pose = Isometry3::translation(centre_m[0], centre_m[1], hh / 2.0);
                    out.push(Primitive::cylinder(&pose, radius_m, hh));
                }
                Object::Chair { centre_m, yaw_deg } => {
                    let (seat, seat_z, thick) = (0.45, 0.45, 0.03);
                    out.push(floor_box(
                        centre_m,
                        yaw_deg,
                        [0.0, 0.0],
                        [seat, seat, thick],
                        seat_z - thick,
                    ));
                    out.push(floor_box(
                        centre_m,
                        yaw_deg,
                        [-seat / 2.0 + 0.015, 0.0],
                        [0.03, seat, 0.40],
                        seat_z,
                    ));
                    let yaw = yaw_deg.to_radians();
                    for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
                        let off = rotate([sx * 0.2, sy * 0.2], yaw);
                        let len = seat_z - thick;
                        let pose = Isometry3::translation(
                            centre_m[0] + off[0],
                            centre_m[1] + off[1],
                            len / 2.0,
                        );
                        out.push(Primitive::cylinder(&pose, 0.015, len));
                    }
                }
                Object::Sphere { centre_m, radius_m } => {
                    let pose = Isometry3::translation(centre_m[0], centre_m[1], centre_m[2]);
                    out.push(Primitive::sphere(&pose, radius_m));
                }
            }
        }
        out
    }
}

fn rotate(v: [f64; 2], yaw: f64) -> [f64; 2] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// A box of `size` whose bottom is at `z0`, centred at `centre + R(yaw) offset` on the floor.
fn floor_box(
    centre: [f64; 2],
    yaw_deg: f64,
    offset: [f64; 2],
    size: [f64; 3],
    z0: f64,
) -> Primitive {
    let yaw = yaw_deg.to_radians();
    let off = rotate(offset, yaw);
    let pose = Isometry3::from_parts(
        Translation3::new(centre[0] + off[0], centre[1] + off[1], z0 + size[2] / 2.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
    );
    Primitive::oriented_box(&pose, Vector3::from(size))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raycast::{Ray, nearest_hit};

    #[test]
    fn default_scene_round_trips_through_toml() {
        let s = Scene::default();
        let text = toml::to_string(&s).unwrap();
        let back: Scene = toml::from_str(&text).unwrap();
        assert_eq!(back, s);
        // floor + 4 walls + 2 boxes + table (1 + 4) + pillar + chair (2 + 4)
        assert_eq!(s.primitives().len(), 1 + 4 + 2 + 5 + 1 + 6);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let bad = "[room]\nmin_m = [0.0, 0.0]\nmax_m = [1.0, 1.0]\nwall_height_m = 2.0\n[[objects]]\nkind = \"box\"\ncentre_m = [0.0, 0.0]\nsize_m = [1.0, 1.0, 1.0]\ncolour = \"red\"\n";
        let e = toml::from_str::<Scene>(bad).unwrap_err().to_string();
        assert!(e.contains("colour"), "{e}");
        let neg = bad
            .replace("colour = \"red\"\n", "")
            .replace("[1.0, 1.0, 1.0]", "[1.0, -1.0, 1.0]");
        let s: Scene = toml::from_str(&neg).unwrap();
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("objects[0].size_m"), "{e}");
    }

    #[test]
    fn rays_hit_walls_table_and_pillar_where_expected() {
        let prims = Scene::default().primitives();
        let hit = |o: [f64; 3], d: [f64; 3]| {
            nearest_hit(
                &Ray {
                    origin: Vector3::from(o),
                    dir: Vector3::from(d),
                },
                &prims,
            )
            .map(|(t, _)| t)
        };
        // Along +x at 2 m height: the far wall at x = 7.
        assert!((hit([0.0, 0.0, 2.0], [1.0, 0.0, 0.0]).unwrap() - 7.0).abs() < 1e-9);
        // Above the walls: nothing.
        assert!(hit([0.0, 0.0, 3.0], [1.0, 0.0, 0.0]).is_none());
        // Straight down onto the table top (0.75 m) at its centre.
        assert!((hit([2.9, 0.6, 2.0], [0.0, 0.0, -1.0]).unwrap() - 1.25).abs() < 1e-9);
        // Towards the pillar's axis at 1 m height from (0, 1.1): its surface at x = 1.45.
        assert!((hit([0.0, 1.1, 1.0], [1.0, 0.0, 0.0]).unwrap() - 1.45).abs() < 1e-9);
    }
}
