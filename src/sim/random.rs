//! Random scenes: a room, its clutter, a sensor mount and a robot path drawn from a seed, so that
//! quality is measured on scenes nobody tuned on.
//!
//! Takes a sensor kind and a seed and gives a [`RandomScene`]: a [`Scenario`] (room 5–10 m a side,
//! 3–12 pieces of clutter, a mount, a path) and the [`Config`] a user would write for that room and
//! mount (the sensor's preset with the operation area around the path and the initial ground plane
//! of the mount). The same `(sensor, seed)` always gives the same scene (a ChaCha8 stream seeded from
//! both), and the scenario's TOML reruns it exactly. docs/simulator.md, "Random scenes", lists the
//! ranges below and why.
//!
//! - **Room**: x 0…W, y 0…D, W and D in 5–10 m, walls 2.5–3.5 m.
//! - **Mount**: against the x = 0 wall (x 0.1–0.6 m, y in the middle half), facing into the room
//!   ±30°; D435i 0.3–1.2 m high pitched down 0–25°, Cube 1 0.8–2.2 m pitched 10–35°. A mount is
//!   redrawn until at least [`MIN_VISIBLE_AREA_M2`] of floor can hold the whole robot in view.
//! - **Range**: the robot stays where the detector's preset can still cluster it ([`RangeLimits`]).
//! - **Path**: 8–16 s at one speed in 0.1–0.3 m/s: straight runs (0.3–1.5 m), arcs (radius
//!   0.35–1.0 m, 30–180°), stops (0.5–2 s) and reversals (0.2–0.6 m backwards between two stops),
//!   every point of it with the whole robot inside the field of view and range and 0.15 m from the
//!   walls.
//! - **Clutter**: boxes, tables, chairs, pillars, shelves, robot-sized boxes and robot-shaped bins
//!   (static look-alikes); about a third placed 2–10 cm from the robot's swept path, the rest at
//!   least 10 cm from it, none on the path, none within 0.5 m of the sensor, none hiding the
//!   robot's centre from the sensor along more than a tenth of the path.
//!
//! A walking person (`sim::with_person`) and several robots (`sim::with_crossing_robots`) are drawn
//! on top of a scene, each from its own stream, so the scene stays the one of its seed.

use nalgebra::{Isometry3, Point3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::pose::SensorPose;
use super::scenario::{RobotSpec, Scenario, SensorSetup};
use super::scene::{Object, Room, Scene};
use super::trajectory::{Segment, Trajectory};
use super::{LidarModel, SimError, StereoModel};
use crate::config::{AreaConfig, Config, Sensor};
use crate::robot::RobotModel;

/// The least floor area (m²) a mount must show with the whole robot in view.
pub const MIN_VISIBLE_AREA_M2: f64 = 2.0;

/// Clearance between the robot's swept footprint and a "near" piece of clutter.
const NEAR_CLEARANCE_M: (f64, f64) = (0.02, 0.10);

/// A drawn scene and the configuration for it.
#[derive(Debug, Clone)]
pub struct RandomScene {
    pub scenario: Scenario,
    /// The sensor's preset with `area` and `ground.initial_plane` for this room and mount.
    pub config: Config,
}

/// Where the robot can be while the preset can still cluster it, from the sensor model and the
/// preset's DBSCAN parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeLimits {
    pub min_m: f64,
    pub max_m: f64,
}

impl RangeLimits {
    /// - D435i: out to where the depth noise along the ray, σ_z = z²·s/(f·B), reaches the DBSCAN
    ///   eps (z = √(eps·f·B/s): 2.8 m for eps 0.03 m at 848×480); in from 0.3 m.
    /// - Cube 1: out to where a surface facing the sensor has 2 × min_points returns within eps
    ///   (the pulses are Δaz = spacing apart, the lines Δel = 2·max elevation / lines per frame:
    ///   r = eps·√(π / (2·min_points·Δaz·Δel)), 5.0 m for 0.06 m / 8); in from the sensor's minimum
    ///   range plus the robot's radius and 0.2 m.
    pub fn for_sensor(
        kind: Sensor,
        config: &Config,
        stereo: &StereoModel,
        lidar: &LidarModel,
        robot: &RobotModel,
    ) -> Self {
        let eps = config.cluster.eps_m;
        match kind {
            Sensor::D435i => Self {
                min_m: 0.3,
                max_m: (eps * stereo.fx_px * stereo.baseline_m / stereo.subpixel_px).sqrt(),
            },
            Sensor::Cube1 => {
                let d_az = lidar.spacing_deg.to_radians();
                let el0 = lidar.max_elevation_at_deg(0.0).to_radians();
                let d_el = 2.0 * el0 / lidar.lines_per_frame() as f64;
                let n = 2.0 * config.cluster.min_points as f64;
                Self {
                    min_m: lidar.min_range_m + robot.footprint_radius_m() + 0.2,
                    max_m: eps * (std::f64::consts::PI / (n * d_az * d_el)).sqrt(),
                }
            }
        }
    }
}

/// Draws the scene for `(sensor, seed)`.
pub fn random_scene(sensor: Sensor, seed: u64) -> Result<RandomScene, SimError> {
    let robot = RobotModel::turtlebot4();
    let config = Config::preset(sensor);
    let stereo = StereoModel::default();
    let lidar = LidarModel::default();
    let limits = RangeLimits::for_sensor(sensor, &config, &stereo, &lidar, &robot);
    let salt = match sensor {
        Sensor::Cube1 => 0x43_75_62_65,
        Sensor::D435i => 0x44_34_33_35,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (salt << 32));
    let room = Room {
        min_m: [0.0, 0.0],
        max_m: [rng.random_range(5.0..=10.0), rng.random_range(5.0..=10.0)],
        wall_height_m: rng.random_range(2.5..=3.5),
    };
    let r = robot.footprint_radius_m();
    let h = robot.height_m();
    for _ in 0..200 {
        let pose = draw_mount(sensor, &room, &mut rng);
        let view = View {
            kind: sensor,
            sensor_from_world: pose.world_from_sensor(sensor).inverse(),
            stereo: &stereo,
            lidar: &lidar,
            limits,
            room: &room,
            radius_m: r,
            height_m: h,
        };
        let cells = view.visible_cells(0.05);
        if cells.len() as f64 * 0.05 * 0.05 < MIN_VISIBLE_AREA_M2 {
            continue;
        }
        let Some(trajectory) = draw_path(&view, &cells, &mut rng) else {
            continue;
        };
        let path = sample_path(&trajectory, 0.05);
        let objects = draw_clutter(&room, &pose, &path, &robot, &mut rng);
        let scenario = Scenario {
            seed,
            duration_s: trajectory.duration_s(),
            sensor: SensorSetup { kind: sensor, pose },
            robot: RobotSpec::default(),
            trajectory,
            stereo: stereo.clone(),
            lidar: lidar.clone(),
            scene: Scene { room, objects },
            other_robots: Vec::new(),
            people: Vec::new(),
        };
        scenario.validate()?;
        let config = scene_config(&scenario, &robot);
        return Ok(RandomScene { scenario, config });
    }
    Err(SimError::Invalid {
        key: "scene".into(),
        message: format!(
            "no mount in 200 draws showed {MIN_VISIBLE_AREA_M2} m² of floor with a path through it (seed {seed})"
        ),
    })
}

/// The configuration a user would write for this room and mount: the preset, the operation area
/// around the path (every robot's path, with several; their bounding box grown by the robot's radius and 0.3 m, from 0.1 m
/// below the floor to 0.3 m above the robot, as a box in the sensor frame) and the initial ground
/// plane of the mount.
pub fn scene_config(scenario: &Scenario, robot: &RobotModel) -> Config {
    let path: Vec<[f64; 2]> = scenario
        .robots()
        .into_iter()
        .flat_map(|t| sample_path(t, 0.05))
        .collect();
    let kind = scenario.sensor.kind;
    let mut config = Config::preset(kind);
    let pose = &scenario.sensor.pose;
    let plane = pose.floor_in_sensor(kind);
    config.ground.initial_plane = [plane.normal.x, plane.normal.y, plane.normal.z, plane.d];
    let grow = robot.footprint_radius_m() + 0.3;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &path {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k] - grow);
            hi[k] = hi[k].max(p[k] + grow);
        }
    }
    let sensor_from_world = pose.world_from_sensor(kind).inverse();
    let (mut amin, mut amax) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for x in [lo[0], hi[0]] {
        for y in [lo[1], hi[1]] {
            for z in [-0.1, robot.height_m() + 0.3] {
                let q = sensor_from_world * Point3::new(x, y, z);
                for k in 0..3 {
                    amin[k] = amin[k].min(q[k]);
                    amax[k] = amax[k].max(q[k]);
                }
            }
        }
    }
    config.area = AreaConfig {
        min_m: amin,
        max_m: amax,
    };
    config
}

fn draw_mount(kind: Sensor, room: &Room, rng: &mut ChaCha8Rng) -> SensorPose {
    let d = room.max_m[1];
    let (height, pitch) = match kind {
        Sensor::D435i => (rng.random_range(0.3..=1.2), rng.random_range(0.0..=25.0)),
        Sensor::Cube1 => (rng.random_range(0.8..=2.2), rng.random_range(10.0..=35.0)),
    };
    SensorPose {
        position_m: [
            rng.random_range(0.1..=0.6),
            rng.random_range(0.25 * d..=0.75 * d),
        ],
        height_m: height,
        yaw_deg: rng.random_range(-30.0..=30.0),
        pitch_down_deg: pitch,
    }
}

/// What one mount sees of the floor.
pub(super) struct View<'a> {
    pub(super) kind: Sensor,
    pub(super) sensor_from_world: Isometry3<f64>,
    pub(super) stereo: &'a StereoModel,
    pub(super) lidar: &'a LidarModel,
    pub(super) limits: RangeLimits,
    pub(super) room: &'a Room,
    pub(super) radius_m: f64,
    pub(super) height_m: f64,
}

impl View<'_> {
    /// True when the robot standing at `p` is 0.15 m or more from the walls and wholly in view:
    /// its outline at the floor and at its top (eight points each) and its centre inside the field of
    /// view with a margin, its centre within the range limits.
    pub(super) fn holds(&self, p: [f64; 2]) -> bool {
        let (r, room) = (self.radius_m, self.room);
        let wall = r + 0.15;
        if p[0] < room.min_m[0] + wall
            || p[0] > room.max_m[0] - wall
            || p[1] < room.min_m[1] + wall
            || p[1] > room.max_m[1] - wall
        {
            return false;
        }
        let centre = self.sensor_from_world * Point3::new(p[0], p[1], self.height_m / 2.0);
        let range = centre.coords.norm();
        if !(range >= self.limits.min_m && range <= self.limits.max_m) {
            return false;
        }
        (0..8).all(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_4;
            let (x, y) = (p[0] + r * a.cos(), p[1] + r * a.sin());
            [0.02, self.height_m]
                .iter()
                .all(|&z| self.in_view(&(self.sensor_from_world * Point3::new(x, y, z))))
        }) && self.in_view(&centre)
    }

    /// A sensor-frame point inside the field of view: the D435i's image 16 px in from its edges
    /// (and right of the left imager's invalid band), the Cube 1's scan 2° in from its azimuth edges
    /// and 1° in from its elevation envelope.
    pub(super) fn in_view(&self, q: &Point3<f64>) -> bool {
        match self.kind {
            Sensor::D435i => {
                let m = self.stereo;
                if q.z < 0.1 {
                    return false;
                }
                let u = m.fx_px * q.x / q.z + m.cx_px;
                let v = m.fy_px * q.y / q.z + m.cy_px;
                let band = m.fx_px * m.baseline_m / q.z;
                u >= 16.0 + band
                    && u <= m.width_px as f64 - 16.0
                    && v >= 16.0
                    && v <= m.height_px as f64 - 16.0
            }
            Sensor::Cube1 => {
                let m = self.lidar;
                let az = q.x.atan2(q.y).to_degrees();
                let el = q.z.atan2(q.x.hypot(q.y)).to_degrees();
                q.y > 0.0
                    && az.abs() <= m.hfov_deg / 2.0 - 2.0
                    && el.abs() <= m.max_elevation_at_deg(az.abs()) - 1.0
            }
        }
    }

    /// The centres of the `cell`-sized floor cells where the robot is wholly in view.
    pub(super) fn visible_cells(&self, cell: f64) -> Vec<[f64; 2]> {
        let (nx, ny) = (
            ((self.room.max_m[0] - self.room.min_m[0]) / cell) as usize,
            ((self.room.max_m[1] - self.room.min_m[1]) / cell) as usize,
        );
        let mut out = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                let p = [
                    self.room.min_m[0] + (i as f64 + 0.5) * cell,
                    self.room.min_m[1] + (j as f64 + 0.5) * cell,
                ];
                if self.holds(p) {
                    out.push(p);
                }
            }
        }
        out
    }
}

/// A path of 8–16 s inside the view, or `None` when this mount gives none in 20 starts.
fn draw_path(view: &View, cells: &[[f64; 2]], rng: &mut ChaCha8Rng) -> Option<Trajectory> {
    let speed = rng.random_range(0.1..=0.3);
    let target_s = rng.random_range(10.0..=16.0);
    for _ in 0..20 {
        let start = cells[rng.random_range(0..cells.len())];
        let mut traj = Trajectory {
            name: "random".into(),
            speed_mps: speed,
            start_m: start,
            heading_deg: rng.random_range(-180.0..180.0),
            segments: Vec::new(),
        };
        let mut failures = 0;
        while traj.duration_s() < target_s && failures < 40 {
            let candidate: Vec<Segment> = match rng.random_range(0..10) {
                0..=3 => vec![Segment::Straight {
                    length_m: rng.random_range(0.3..=1.5),
                }],
                4..=7 => {
                    let angle: f64 = rng.random_range(30.0..=180.0);
                    vec![Segment::Arc {
                        radius_m: rng.random_range(0.35..=1.0),
                        angle_deg: if rng.random_bool(0.5) { angle } else { -angle },
                    }]
                }
                8 => vec![Segment::Stop {
                    duration_s: rng.random_range(0.5..=2.0),
                }],
                _ => vec![
                    Segment::Stop {
                        duration_s: rng.random_range(0.3..=1.0),
                    },
                    Segment::Reverse {
                        length_m: rng.random_range(0.2..=0.6),
                    },
                    Segment::Stop {
                        duration_s: rng.random_range(0.3..=1.0),
                    },
                ],
            };
            let t0 = traj.duration_s();
            let mut longer = traj.clone();
            longer.segments.extend(candidate);
            let t1 = longer.duration_s();
            let dt = 0.02 / speed;
            let steps = ((t1 - t0) / dt).ceil() as usize;
            let fits = (0..=steps).all(|k| {
                let s = longer.state_at((t0 + k as f64 * dt).min(t1)).pose;
                view.holds([s.x_m, s.y_m])
            });
            if fits {
                traj = longer;
            } else {
                failures += 1;
            }
        }
        if traj.duration_s() >= 8.0 {
            return Some(traj);
        }
    }
    None
}

/// The robot's centre every `step_m` of path (and at each end).
pub(super) fn sample_path(traj: &Trajectory, step_m: f64) -> Vec<[f64; 2]> {
    let dt = step_m / traj.speed_mps;
    let n = (traj.duration_s() / dt).ceil() as usize;
    (0..=n)
        .map(|k| {
            let s = traj.state_at((k as f64 * dt).min(traj.duration_s())).pose;
            [s.x_m, s.y_m]
        })
        .collect()
}

/// An object's footprint: a rotated rectangle or a circle.
#[derive(Debug, Clone, Copy)]
pub(super) enum Footprint {
    Rect {
        centre: [f64; 2],
        half: [f64; 2],
        yaw_rad: f64,
    },
    Circle {
        centre: [f64; 2],
        radius: f64,
    },
}

impl Footprint {
    pub(super) fn of(o: &Object) -> Self {
        match *o {
            Object::Box {
                centre_m,
                size_m,
                yaw_deg,
            }
            | Object::Table {
                centre_m,
                size_m,
                yaw_deg,
            } => Self::Rect {
                centre: centre_m,
                half: [size_m[0] / 2.0, size_m[1] / 2.0],
                yaw_rad: yaw_deg.to_radians(),
            },
            Object::Chair { centre_m, yaw_deg } => Self::Rect {
                centre: centre_m,
                half: [0.25, 0.25],
                yaw_rad: yaw_deg.to_radians(),
            },
            Object::Pillar {
                centre_m, radius_m, ..
            } => Self::Circle {
                centre: centre_m,
                radius: radius_m,
            },
            Object::Sphere { centre_m, radius_m } => Self::Circle {
                centre: [centre_m[0], centre_m[1]],
                radius: radius_m,
            },
        }
    }

    /// Distance from `p` to the footprint (0 inside).
    pub(super) fn distance(&self, p: [f64; 2]) -> f64 {
        match *self {
            Self::Rect {
                centre,
                half,
                yaw_rad,
            } => {
                let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
                let (s, c) = yaw_rad.sin_cos();
                let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
                (lx.abs() - half[0])
                    .max(0.0)
                    .hypot((ly.abs() - half[1]).max(0.0))
            }
            Self::Circle { centre, radius } => {
                ((p[0] - centre[0]).hypot(p[1] - centre[1]) - radius).max(0.0)
            }
        }
    }

    fn bounding_radius(&self) -> f64 {
        match *self {
            Self::Rect { half, .. } => half[0].hypot(half[1]),
            Self::Circle { radius, .. } => radius,
        }
    }

    fn centre(&self) -> [f64; 2] {
        match *self {
            Self::Rect { centre, .. } | Self::Circle { centre, .. } => centre,
        }
    }
}

/// One piece of clutter at `centre` of a kind drawn with the weights below.
fn draw_object(centre: [f64; 2], robot: &RobotModel, rng: &mut ChaCha8Rng) -> Object {
    let (r, h) = (robot.footprint_radius_m(), robot.height_m());
    let yaw_deg = rng.random_range(0.0..180.0);
    match rng.random_range(0..20) {
        0..=4 => Object::Box {
            centre_m: centre,
            size_m: [
                rng.random_range(0.2..=0.8),
                rng.random_range(0.2..=0.8),
                rng.random_range(0.2..=1.0),
            ],
            yaw_deg,
        },
        5..=7 => Object::Table {
            centre_m: centre,
            size_m: [
                rng.random_range(0.6..=1.6),
                rng.random_range(0.5..=0.9),
                rng.random_range(0.65..=0.8),
            ],
            yaw_deg,
        },
        8..=10 => Object::Chair {
            centre_m: centre,
            yaw_deg,
        },
        11..=12 => Object::Pillar {
            centre_m: centre,
            radius_m: rng.random_range(0.1..=0.3),
            height_m: None,
        },
        13..=14 => Object::Box {
            centre_m: centre,
            size_m: [
                rng.random_range(0.3..=0.5),
                rng.random_range(0.8..=1.6),
                rng.random_range(1.2..=2.0),
            ],
            yaw_deg,
        },
        // Look-alikes: a robot-sized box, a robot-shaped bin.
        15..=16 => Object::Box {
            centre_m: centre,
            size_m: [
                2.0 * r * rng.random_range(0.85..=1.2),
                2.0 * r * rng.random_range(0.85..=1.2),
                h * rng.random_range(0.8..=1.2),
            ],
            yaw_deg,
        },
        _ => Object::Pillar {
            centre_m: centre,
            radius_m: r * rng.random_range(0.85..=1.15),
            height_m: Some(h * rng.random_range(0.8..=1.2)),
        },
    }
}

/// True when `object` stands in the sight line from the sensor to the point `z_m` above `p`
/// (sampled every 2 cm): a table only with its top, the rest from the floor to their height.
fn hides(object: &Object, fp: &Footprint, pose: &SensorPose, p: [f64; 2], z_m: f64) -> bool {
    let (top, bottom) = match *object {
        Object::Box { size_m, .. } => (size_m[2], 0.0),
        Object::Table { size_m, .. } => (size_m[2], size_m[2] - 0.03),
        Object::Chair { .. } => (0.85, 0.0),
        Object::Pillar { height_m, .. } => (height_m.unwrap_or(f64::INFINITY), 0.0),
        Object::Sphere {
            centre_m, radius_m, ..
        } => (centre_m[2] + radius_m, centre_m[2] - radius_m),
    };
    let s = pose.position_m;
    let length = (p[0] - s[0]).hypot(p[1] - s[1]);
    let n = (length / 0.02).ceil().max(1.0) as usize;
    (0..=n).any(|k| {
        let t = k as f64 / n as f64;
        let q = [s[0] + t * (p[0] - s[0]), s[1] + t * (p[1] - s[1])];
        let z = pose.height_m + t * (z_m - pose.height_m);
        (bottom..=top).contains(&z) && fp.distance(q) == 0.0
    })
}

/// 3–12 objects: about a third 2–10 cm from the robot's swept path, the rest 10 cm or more.
fn draw_clutter(
    room: &Room,
    pose: &SensorPose,
    path: &[[f64; 2]],
    robot: &RobotModel,
    rng: &mut ChaCha8Rng,
) -> Vec<Object> {
    let r = robot.footprint_radius_m();
    let count = rng.random_range(3..=12);
    let mut placed: Vec<(Object, Footprint)> = Vec::new();
    for _ in 0..count {
        let near = rng.random_bool(0.35);
        for _ in 0..200 {
            let centre = if near {
                let p = path[rng.random_range(0..path.len())];
                let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                let d = r + rng.random_range(0.1..=0.9);
                [p[0] + d * a.cos(), p[1] + d * a.sin()]
            } else {
                [
                    rng.random_range(room.min_m[0]..room.max_m[0]),
                    rng.random_range(room.min_m[1]..room.max_m[1]),
                ]
            };
            let object = draw_object(centre, robot, rng);
            let fp = Footprint::of(&object);
            let b = fp.bounding_radius();
            let inside = centre[0] - b > room.min_m[0] + 0.05
                && centre[0] + b < room.max_m[0] - 0.05
                && centre[1] - b > room.min_m[1] + 0.05
                && centre[1] + b < room.max_m[1] - 0.05;
            let off_sensor = fp.distance(pose.position_m) > 0.5;
            let apart = placed.iter().all(|(_, q)| {
                let (c, e) = (q.centre(), fp.centre());
                (c[0] - e[0]).hypot(c[1] - e[1]) > q.bounding_radius() + b + 0.05
            });
            if !(inside && off_sensor && apart) {
                continue;
            }
            let clearance = path
                .iter()
                .map(|&p| fp.distance(p) - r)
                .fold(f64::INFINITY, f64::min);
            let wanted = if near {
                (NEAR_CLEARANCE_M.0..=NEAR_CLEARANCE_M.1).contains(&clearance)
            } else {
                clearance > NEAR_CLEARANCE_M.1
            };
            // Occlusion is part of a real room, but a scene where the robot is mostly hidden
            // measures nothing: an object may hide the robot's centre from at most a tenth of the
            // path.
            let hidden = path
                .iter()
                .filter(|&&p| hides(&object, &fp, pose, p, robot.height_m() / 2.0))
                .count();
            if wanted && hidden * 10 <= path.len() {
                placed.push((object, fp));
                break;
            }
        }
    }
    placed.into_iter().map(|(o, _)| o).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_limits_follow_the_sensor_model() {
        let robot = RobotModel::turtlebot4();
        let (s, l) = (StereoModel::default(), LidarModel::default());
        let cam = RangeLimits::for_sensor(
            Sensor::D435i,
            &Config::preset(Sensor::D435i),
            &s,
            &l,
            &robot,
        );
        // σ_z(z_max) = z²·s/(f·B) equals eps.
        let sigma = cam.max_m.powi(2) * s.subpixel_px / (s.fx_px * s.baseline_m);
        assert!((sigma - Config::preset(Sensor::D435i).cluster.eps_m).abs() < 1e-12);
        assert!((cam.max_m - 2.82).abs() < 0.01, "{cam:?}");
        let cube = RangeLimits::for_sensor(
            Sensor::Cube1,
            &Config::preset(Sensor::Cube1),
            &s,
            &l,
            &robot,
        );
        assert!((cube.max_m - 5.0).abs() < 0.1, "{cube:?}");
        assert!(cube.min_m > l.min_range_m);
    }

    #[test]
    fn scenes_are_reproducible_and_keep_the_robot_in_view() {
        let robot = RobotModel::turtlebot4();
        for sensor in Sensor::ALL {
            for seed in 0..6 {
                let a = random_scene(sensor, seed).unwrap();
                let b = random_scene(sensor, seed).unwrap();
                assert_eq!(a.scenario, b.scenario);
                let s = &a.scenario;
                let text = s.to_toml();
                let back =
                    Scenario::from_toml(&text, std::path::Path::new("scenario.toml")).unwrap();
                assert_eq!(&back, s);
                let room = &s.scene.room;
                let size = [room.max_m[0] - room.min_m[0], room.max_m[1] - room.min_m[1]];
                assert!(size.iter().all(|l| (5.0..=10.0).contains(l)), "{size:?}");
                assert!((3..=12).contains(&s.scene.objects.len()));
                assert!((0.1..=0.3).contains(&s.trajectory.speed_mps));
                assert!(s.duration_s >= 8.0);
                let limits =
                    RangeLimits::for_sensor(sensor, &a.config, &s.stereo, &s.lidar, &robot);
                let view = View {
                    kind: sensor,
                    sensor_from_world: s.sensor.pose.world_from_sensor(sensor).inverse(),
                    stereo: &s.stereo,
                    lidar: &s.lidar,
                    limits,
                    room,
                    radius_m: robot.footprint_radius_m(),
                    height_m: robot.height_m(),
                };
                let path = sample_path(&s.trajectory, 0.05);
                assert!(path.iter().all(|&p| view.holds(p)), "{sensor} seed {seed}");
                // No object on the path; the config's area holds the path.
                for o in &s.scene.objects {
                    let fp = Footprint::of(o);
                    let c = path
                        .iter()
                        .map(|&p| fp.distance(p))
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        c >= robot.footprint_radius_m() + NEAR_CLEARANCE_M.0 - 1e-9,
                        "{o:?}"
                    );
                }
                a.config.validate().unwrap();
            }
        }
    }

    #[test]
    fn sensors_and_seeds_give_different_scenes() {
        let a = random_scene(Sensor::D435i, 1).unwrap().scenario;
        let b = random_scene(Sensor::D435i, 2).unwrap().scenario;
        let c = random_scene(Sensor::Cube1, 1).unwrap().scenario;
        assert_ne!(a.scene, b.scene);
        assert_ne!(a.scene, c.scene);
    }
}
