//! Synthetic frames for the detector's tests and benches: ray casting a D435i-like pinhole camera or a
//! Cube-like scanning LiDAR against a floor, walls, boxes and a cylinder, with Gaussian range noise.
//!
//! The scene is given in the floor frame (x forward, y left, z up, floor at z = 0); points come out in
//! the sensor frame (D435i optical: x right, y down, z forward; Cube: x right, y forward, z up), with
//! label 1 on robot points. Shared by `tests/detect.rs` and `benches/detect.rs` through `#[path]`.
#![allow(dead_code)]

use nalgebra::{Matrix3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use startrack::PointCloud;

/// A solid in the floor frame.
#[derive(Debug, Clone, Copy)]
pub enum Solid {
    /// A box standing on the floor: footprint centre (x, y), yaw, size (length along the yawed x,
    /// width, height).
    Box {
        center: [f64; 2],
        yaw_rad: f64,
        size_m: [f64; 3],
    },
    /// A vertical cylinder standing on the floor.
    Cylinder {
        center: [f64; 2],
        radius_m: f64,
        height_m: f64,
    },
    /// A vertical wall `x = x_m` (facing the sensor), infinitely wide and tall.
    WallX { x_m: f64 },
}

/// A scene: the floor plus solids; solid `robot` (an index) is labelled 1.
#[derive(Debug, Clone)]
pub struct Scene {
    pub solids: Vec<Solid>,
    pub robot: Option<usize>,
}

/// A sensor pose: height above the floor, pitch down, and its axes.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    pub height_m: f64,
    /// Rotation whose columns are the sensor axes in the floor frame.
    pub floor_from_sensor: Matrix3<f64>,
}

impl Pose {
    /// A D435i optical frame at `height_m`, pitched down by `pitch_rad`.
    pub fn camera(height_m: f64, pitch_rad: f64) -> Self {
        let (s, c) = pitch_rad.sin_cos();
        let forward = Vector3::new(c, 0.0, -s);
        let right = Vector3::new(0.0, -1.0, 0.0);
        let down = forward.cross(&right).scale(-1.0);
        // Optical: x right, y down, z forward; y = z × x.
        let down = if down.z > 0.0 { -down } else { down };
        Self {
            height_m,
            floor_from_sensor: Matrix3::from_columns(&[right, down, forward]),
        }
    }

    /// A Cube 1 frame (x right, y forward, z up) at `height_m`, pitched down by `pitch_rad`.
    pub fn cube(height_m: f64, pitch_rad: f64) -> Self {
        let (s, c) = pitch_rad.sin_cos();
        let forward = Vector3::new(c, 0.0, -s);
        let up = Vector3::new(s, 0.0, c);
        let right = forward.cross(&up);
        Self {
            height_m,
            floor_from_sensor: Matrix3::from_columns(&[right, forward, up]),
        }
    }

    /// The sensor origin in the floor frame.
    pub fn origin(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, self.height_m)
    }

    /// A floor-frame point in the sensor frame.
    pub fn sensor_point(&self, p_floor: &Vector3<f64>) -> Vector3<f64> {
        self.floor_from_sensor.tr_mul(&(p_floor - self.origin()))
    }
}

fn hit_solid(solid: &Solid, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<f64> {
    const EPS: f64 = 1e-9;
    match *solid {
        Solid::WallX { x_m } => (d.x > EPS).then(|| (x_m - o.x) / d.x).filter(|t| *t > 0.0),
        Solid::Cylinder {
            center,
            radius_m,
            height_m,
        } => {
            let (ox, oy) = (o.x - center[0], o.y - center[1]);
            let a = d.x * d.x + d.y * d.y;
            let mut best: Option<f64> = None;
            if a > EPS {
                let b = 2.0 * (ox * d.x + oy * d.y);
                let c = ox * ox + oy * oy - radius_m * radius_m;
                let disc = b * b - 4.0 * a * c;
                if disc >= 0.0 {
                    let t = (-b - disc.sqrt()) / (2.0 * a);
                    let z = o.z + t * d.z;
                    if t > 0.0 && (0.0..=height_m).contains(&z) {
                        best = Some(t);
                    }
                }
            }
            if d.z.abs() > EPS {
                let t = (height_m - o.z) / d.z;
                let (x, y) = (ox + t * d.x, oy + t * d.y);
                if t > 0.0 && x * x + y * y <= radius_m * radius_m && best.is_none_or(|b| t < b) {
                    best = Some(t);
                }
            }
            best
        }
        Solid::Box {
            center,
            yaw_rad,
            size_m,
        } => {
            let (s, c) = yaw_rad.sin_cos();
            let rel = Vector3::new(o.x - center[0], o.y - center[1], o.z - size_m[2] / 2.0);
            let lo = Vector3::new(c * rel.x + s * rel.y, -s * rel.x + c * rel.y, rel.z);
            let ld = Vector3::new(c * d.x + s * d.y, -s * d.x + c * d.y, d.z);
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            for i in 0..3 {
                let h = size_m[i] / 2.0;
                if ld[i].abs() < EPS {
                    if lo[i].abs() > h {
                        return None;
                    }
                } else {
                    let (a, b) = ((-h - lo[i]) / ld[i], (h - lo[i]) / ld[i]);
                    t0 = t0.max(a.min(b));
                    t1 = t1.min(a.max(b));
                }
            }
            (t0 <= t1 && t0 > 0.0).then_some(t0)
        }
    }
}

impl Scene {
    /// The nearest hit of the ray `o + t d` (t > 0): (t, is robot).
    pub fn cast(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, bool)> {
        let mut best: Option<(f64, bool)> = None;
        if d.z < -1e-9 {
            best = Some((-o.z / d.z, false));
        }
        for (i, s) in self.solids.iter().enumerate() {
            if let Some(t) = hit_solid(s, o, d)
                && best.is_none_or(|(b, _)| t < b)
            {
                best = Some((t, self.robot == Some(i)));
            }
        }
        best
    }
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(1e-12..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Pinhole intrinsics.
#[derive(Debug, Clone, Copy)]
pub struct Pinhole {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// The D435i at 848×480.
pub const D435I_848: Pinhole = Pinhole {
    width: 848,
    height: 480,
    fx: 425.0,
    fy: 425.0,
    cx: 422.0,
    cy: 239.0,
};

/// A depth-camera frame: one point per pixel whose ray hits within `max_depth_m`, depth noise
/// N(0, `noise_m`) along z. Labels: 1 on the robot.
pub fn camera_frame(
    scene: &Scene,
    pose: &Pose,
    k: &Pinhole,
    noise_m: f64,
    max_depth_m: f64,
    seed: u64,
) -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let o = pose.origin();
    let mut points = Vec::with_capacity((k.width * k.height) as usize);
    let mut labels = Vec::with_capacity(points.capacity());
    for v in 0..k.height {
        for u in 0..k.width {
            let d_s = Vector3::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
            let d = pose.floor_from_sensor * d_s;
            if let Some((t, robot)) = scene.cast(&o, &d) {
                if t > max_depth_m {
                    continue;
                }
                let p = d_s * (t + noise_m * gauss(&mut rng));
                points.push([p.x as f32, p.y as f32, p.z as f32]);
                labels.push(u8::from(robot));
            }
        }
    }
    PointCloud {
        points,
        labels: Some(labels),
        organized: None,
        times: None,
    }
}

/// A Cube-like LiDAR frame: `lines` scan lines over ±`half_el_rad`, azimuth ±`half_az_rad` at
/// `az_step_rad`; returns between `min_range_m` and 75 m; range noise N(0, `noise_m`).
#[allow(clippy::too_many_arguments)]
pub fn lidar_frame(
    scene: &Scene,
    pose: &Pose,
    half_az_rad: f64,
    az_step_rad: f64,
    half_el_rad: f64,
    lines: usize,
    min_range_m: f64,
    noise_m: f64,
    seed: u64,
) -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let o = pose.origin();
    let mut points = Vec::new();
    let mut labels = Vec::new();
    let columns = (2.0 * half_az_rad / az_step_rad).round() as usize + 1;
    for l in 0..lines {
        let el = -half_el_rad + 2.0 * half_el_rad * l as f64 / (lines - 1) as f64;
        for c in 0..columns {
            let az = -half_az_rad + c as f64 * az_step_rad;
            let d_s = Vector3::new(el.cos() * az.sin(), el.cos() * az.cos(), el.sin());
            let d = pose.floor_from_sensor * d_s;
            if let Some((t, robot)) = scene.cast(&o, &d) {
                if !(min_range_m..=75.0).contains(&t) {
                    continue;
                }
                let p = d_s * (t + noise_m * gauss(&mut rng));
                points.push([p.x as f32, p.y as f32, p.z as f32]);
                labels.push(u8::from(robot));
            }
        }
    }
    PointCloud {
        points,
        labels: Some(labels),
        organized: None,
        times: None,
    }
}

/// A frame of sampled surfaces (no occlusion): the floor over `floor_x` × `floor_y` and any wall on a
/// `coarse_m` grid, the solids' visible faces (sides and top, not the bottom) on a `fine_m` grid, each
/// point moved by N(0, `noise_m`) per axis, then put in the sensor frame of `pose`.
#[allow(clippy::too_many_arguments)]
pub fn sampled_frame(
    scene: &Scene,
    pose: &Pose,
    floor_x: [f64; 2],
    floor_y: [f64; 2],
    coarse_m: f64,
    fine_m: f64,
    noise_m: f64,
    seed: u64,
) -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut raw: Vec<(Vector3<f64>, bool)> = Vec::new();
    let grid = |a: f64, b: f64, step: f64| {
        let n = ((b - a) / step).floor() as usize;
        (0..=n).map(move |i| a + i as f64 * step)
    };
    for x in grid(floor_x[0], floor_x[1], coarse_m) {
        for y in grid(floor_y[0], floor_y[1], coarse_m) {
            raw.push((Vector3::new(x, y, 0.0), false));
        }
    }
    for (k, solid) in scene.solids.iter().enumerate() {
        let robot = scene.robot == Some(k);
        match *solid {
            Solid::WallX { x_m } => {
                for y in grid(floor_y[0], floor_y[1], coarse_m) {
                    for z in grid(0.0, 2.5, coarse_m) {
                        raw.push((Vector3::new(x_m, y, z), false));
                    }
                }
            }
            Solid::Box {
                center,
                yaw_rad,
                size_m,
            } => {
                let (s, c) = yaw_rad.sin_cos();
                let place = |u: f64, v: f64, z: f64| {
                    Vector3::new(center[0] + c * u - s * v, center[1] + s * u + c * v, z)
                };
                let [l, w, h] = size_m;
                for u in grid(-l / 2.0, l / 2.0, fine_m) {
                    for v in grid(-w / 2.0, w / 2.0, fine_m) {
                        raw.push((place(u, v, h), robot));
                    }
                    for z in grid(0.0, h, fine_m) {
                        raw.push((place(u, -w / 2.0, z), robot));
                        raw.push((place(u, w / 2.0, z), robot));
                    }
                }
                for v in grid(-w / 2.0, w / 2.0, fine_m) {
                    for z in grid(0.0, h, fine_m) {
                        raw.push((place(-l / 2.0, v, z), robot));
                        raw.push((place(l / 2.0, v, z), robot));
                    }
                }
            }
            Solid::Cylinder {
                center,
                radius_m,
                height_m,
            } => {
                let ring = ((std::f64::consts::TAU * radius_m / fine_m).ceil() as usize).max(8);
                for i in 0..ring {
                    let a = std::f64::consts::TAU * i as f64 / ring as f64;
                    for z in grid(0.0, height_m, fine_m) {
                        raw.push((
                            Vector3::new(
                                center[0] + radius_m * a.cos(),
                                center[1] + radius_m * a.sin(),
                                z,
                            ),
                            robot,
                        ));
                    }
                }
                for x in grid(-radius_m, radius_m, fine_m) {
                    for y in grid(-radius_m, radius_m, fine_m) {
                        if x * x + y * y <= radius_m * radius_m {
                            raw.push((Vector3::new(center[0] + x, center[1] + y, height_m), robot));
                        }
                    }
                }
            }
        }
    }
    let mut points = Vec::with_capacity(raw.len());
    let mut labels = Vec::with_capacity(raw.len());
    for (p, robot) in raw {
        let q = p + Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)) * noise_m;
        let s = pose.sensor_point(&q);
        points.push([s.x as f32, s.y as f32, s.z as f32]);
        labels.push(u8::from(robot));
    }
    PointCloud {
        points,
        labels: Some(labels),
        organized: None,
        times: None,
    }
}

/// The detect bench's scene (`benches/detect.rs`, and `examples/detect_instructions.rs`, which
/// counts the same frames' instructions): the robot-sized cylinder at 1.5 m, a box, and a wall at
/// `wall_x_m` (3.5 m behind the operation area, 2.45 m inside it).
pub fn bench_scene(wall_x_m: f64) -> Scene {
    Scene {
        solids: vec![
            Solid::Cylinder {
                center: [1.5, 0.0],
                radius_m: 0.17,
                height_m: 0.35,
            },
            Solid::Box {
                center: [2.0, 0.8],
                yaw_rad: 0.4,
                size_m: [0.39, 0.33, 0.21],
            },
            Solid::WallX { x_m: wall_x_m },
        ],
        robot: Some(0),
    }
}

/// The bench's 848×480 D435i-like frame of [`bench_scene`] (1 cm noise, seed `seed`): the wall at
/// 3.5 m with seed 1 is the detect frame, at 2.45 m with seed 2 the ~400k-point frame with the wall
/// inside the area.
pub fn bench_camera_frame(wall_x_m: f64, seed: u64) -> PointCloud {
    camera_frame(
        &bench_scene(wall_x_m),
        &Pose::camera(0.5, 0.0),
        &D435I_848,
        0.01,
        10.0,
        seed,
    )
}

/// The bench's Cube-like frame: 0.21° × 60 lines over ±36° × ±15° of [`bench_scene`] (the robot
/// and the box moved 0.2 m right), ~20k returns.
pub fn bench_cube_frame() -> PointCloud {
    let mut scene = bench_scene(3.5);
    scene.solids[0] = Solid::Cylinder {
        center: [1.5, -0.2],
        radius_m: 0.17,
        height_m: 0.35,
    };
    scene.solids[1] = Solid::Box {
        center: [2.0, 0.6],
        yaw_rad: 0.4,
        size_m: [0.39, 0.33, 0.21],
    };
    let deg = std::f64::consts::PI / 180.0;
    lidar_frame(
        &scene,
        &Pose::cube(1.0, 28.0 * deg),
        36.0 * deg,
        0.21 * deg,
        15.0 * deg,
        60,
        1.3,
        0.005,
        7,
    )
}
