//! The Intel RealSense D435i depth camera: a pinhole depth image with the artefacts of active stereo.
//!
//! Takes the static scene (cast once per run) and the robot at the frame's time, gives a cloud in the
//! optical frame (x right, y down, z forward), label 1 on robot surface points. Per docs/sensors.md:
//! - pinhole intrinsics of one unit (848×480: fx = fy = 425, cx = 422, cy = 239; 640×480: 384.2,
//!   319.5, 236.4); pixel (u, v) looks along ((u − cx)/fx, (v − cy)/fy, 1);
//! - depth noise along the ray, RMS_z = z²·s/(f·B) with s = 0.08 px and B = 50 mm, then quantised to
//!   the 1 mm depth unit;
//! - min depth f·B / disparity search range (126 px: 0.17 m at 848×480), max depth 10 m;
//! - the right imager sits B to the right of the depth origin (the left imager): a point at pixel u
//!   with disparity d = f·B/z appears at u − d on the right. It has no depth when u − d < 0 (the
//!   invalid band at the left edge, ≈ B·f/z px wide) or when a nearer surface to its right covers
//!   u − d on the right image (the occlusion shadow left of foreground objects), found exactly per row
//!   by one right-to-left pass;
//! - flying pixels: a pixel beside a depth jump takes, with probability `flying_probability`, a depth
//!   interpolated between the two surfaces (labelled 0: it lies on no surface);
//! - random holes: single pixels and 16 × 16 blocks, redrawn every frame.
//!
//! Invalid pixels are dropped (the ROS 2 wrapper's default) or, with `organized`, kept as NaN points
//! (PointCloud::organized = (width, height)) so the cloud stays a width × height grid.

use nalgebra::{Isometry3, Matrix3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::noise::{Channel, FrameNoise, NoiseKey};
use super::robot::{PosedRobot, corners, robot_label, transform_point};
use crate::cloud::PointCloud;
use crate::raycast::{Primitive, Ray, nearest_hit};

/// The camera model; every field has a documented default (848×480, [`StereoModel::default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StereoModel {
    pub width_px: u32,
    pub height_px: u32,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    /// Stereo baseline B.
    pub baseline_m: f64,
    /// Sub-pixel disparity accuracy s.
    pub subpixel_px: f64,
    /// Disparity search range; min depth = fx·B / this.
    pub disparity_range_px: f64,
    pub max_depth_m: f64,
    /// Depth unit (Z16 quantisation).
    pub depth_unit_m: f64,
    pub rate_hz: f64,
    /// Probability that a pixel beside a depth jump is a flying pixel.
    pub flying_probability: f64,
    /// A jump is a neighbour farther by more than max(this, 5 % of the depth).
    pub edge_jump_m: f64,
    /// Probability of a single-pixel hole.
    pub hole_probability: f64,
    /// Probability that a 16 × 16 block is a hole.
    pub block_hole_probability: f64,
    /// Keep invalid pixels as NaN points (an organized width × height cloud).
    pub organized: bool,
}

impl Default for StereoModel {
    fn default() -> Self {
        Self {
            width_px: 848,
            height_px: 480,
            fx_px: 425.0,
            fy_px: 425.0,
            cx_px: 422.0,
            cy_px: 239.0,
            baseline_m: 0.05,
            subpixel_px: 0.08,
            disparity_range_px: 126.0,
            max_depth_m: 10.0,
            depth_unit_m: 0.001,
            rate_hz: 30.0,
            flying_probability: 0.5,
            edge_jump_m: 0.1,
            hole_probability: 0.005,
            block_hole_probability: 0.01,
            organized: false,
        }
    }
}

/// Depth resolutions with intrinsics in docs/sensors.md.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resolution {
    W848H480,
    W640H480,
}

impl std::str::FromStr for Resolution {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "848x480" => Ok(Self::W848H480),
            "640x480" => Ok(Self::W640H480),
            other => Err(format!(
                "unknown resolution `{other}`: expected 848x480 or 640x480"
            )),
        }
    }
}

const BLOCK_PX: usize = 16;

impl StereoModel {
    /// The model at a resolution (other fields default).
    pub fn at(resolution: Resolution) -> Self {
        match resolution {
            Resolution::W848H480 => Self::default(),
            Resolution::W640H480 => Self {
                width_px: 640,
                height_px: 480,
                fx_px: 384.2,
                fy_px: 384.2,
                cx_px: 319.5,
                cy_px: 236.4,
                ..Self::default()
            },
        }
    }

    /// RMS depth error at depth `z`: z²·s/(f·B).
    pub fn depth_rms_m(&self, z_m: f64) -> f64 {
        z_m * z_m * self.subpixel_px / (self.fx_px * self.baseline_m)
    }

    /// The nearest measurable depth.
    pub fn min_depth_m(&self) -> f64 {
        self.fx_px * self.baseline_m / self.disparity_range_px
    }

    /// A description of the first bad field, if any.
    pub fn check(&self) -> Result<(), String> {
        let pos = [
            ("width_px", self.width_px as f64),
            ("height_px", self.height_px as f64),
            ("fx_px", self.fx_px),
            ("fy_px", self.fy_px),
            ("baseline_m", self.baseline_m),
            ("subpixel_px", self.subpixel_px),
            ("disparity_range_px", self.disparity_range_px),
            ("max_depth_m", self.max_depth_m),
            ("depth_unit_m", self.depth_unit_m),
            ("rate_hz", self.rate_hz),
            ("edge_jump_m", self.edge_jump_m),
        ];
        for (k, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("stereo.{k} must be positive, got {v}"));
            }
        }
        for (k, v) in [
            ("flying_probability", self.flying_probability),
            ("hole_probability", self.hole_probability),
            ("block_hole_probability", self.block_hole_probability),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("stereo.{k} must be in [0, 1], got {v}"));
            }
        }
        if self.width_px > 8192 || self.height_px > 8192 {
            return Err("stereo.width_px / height_px must be at most 8192".into());
        }
        if !self.cx_px.is_finite() || !self.cy_px.is_finite() {
            return Err("stereo.cx_px / cy_px must be finite".into());
        }
        Ok(())
    }
}

/// A D435i at a fixed pose, with its static depth image cast.
#[derive(Debug, Clone)]
pub struct StereoSim {
    model: StereoModel,
    origin_world: Vector3<f64>,
    world_from_sensor_rot: Matrix3<f64>,
    sensor_from_world: Isometry3<f64>,
    /// Static depth per pixel (row-major), +∞ where no surface.
    static_depth_m: Vec<f32>,
    /// [`analyse_row`] of the static image.
    static_valid: Vec<bool>,
    static_far_m: Vec<f32>,
}

impl StereoSim {
    /// Casts the static scene once (rows in parallel).
    pub fn new(model: StereoModel, world_from_sensor: Isometry3<f64>, scene: &[Primitive]) -> Self {
        let (w, h) = (model.width_px as usize, model.height_px as usize);
        let rot = *world_from_sensor.rotation.to_rotation_matrix().matrix();
        let origin = world_from_sensor.translation.vector;
        let mut depth = vec![f32::INFINITY; w * h];
        depth.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            for (u, d) in row.iter_mut().enumerate() {
                let ray = Ray {
                    origin,
                    dir: rot * pixel_dir(&model, u, v),
                };
                if let Some((t, _)) = nearest_hit(&ray, scene) {
                    *d = t as f32;
                }
            }
        });
        // Validity and flying-pixel partners of the static image: rows the robot does not touch
        // (nor their neighbours) reuse them every frame.
        let mut static_valid = vec![false; w * h];
        let mut static_far_m = vec![0.0f32; w * h];
        static_valid
            .par_chunks_mut(w)
            .zip(static_far_m.par_chunks_mut(w))
            .enumerate()
            .for_each(|(v, (valid, far))| {
                let row = |v: usize| &depth[v * w..(v + 1) * w];
                let above = (v > 0).then(|| row(v - 1));
                let below = (v + 1 < h).then(|| row(v + 1));
                analyse_row(&model, row(v), above, below, valid, far);
            });
        Self {
            model,
            origin_world: origin,
            world_from_sensor_rot: rot,
            sensor_from_world: world_from_sensor.inverse(),
            static_depth_m: depth,
            static_valid,
            static_far_m,
        }
    }

    pub fn model(&self) -> &StereoModel {
        &self.model
    }

    /// The frame with index `frame` with the robots (none, one or several) and the walking
    /// `people` posed as given. Robot k's points carry label 1 + k (each ray sees the nearest robot
    /// or person, so they hide one another), a person's 0; the simulator counts the robots' points
    /// per robot and then labels every robot point 1.
    pub fn frame(
        &self,
        frame: u64,
        robots: &[PosedRobot],
        people: &[PosedRobot],
        key: &NoiseKey,
    ) -> PointCloud {
        let m = &self.model;
        let (w, h) = (m.width_px as usize, m.height_px as usize);
        // Rows/columns the robots and people can cover: their world boxes projected into the image.
        let rect = robots
            .iter()
            .chain(people)
            .filter_map(|r| self.robot_rect(r))
            .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1), a.2.min(b.2), a.3.max(b.3)));
        let (v0, v1) = rect.map_or((0, 0), |r| (r.2, r.3));
        let mut depth: Vec<f32> = Vec::new();
        let mut label: Vec<u8> = Vec::new();
        if let Some(rect) = rect {
            self.cast_robots(robots, people, rect, &mut depth, &mut label);
        }
        let row = |v: usize| -> (&[f32], Option<&[u8]>) {
            if v >= v0 && v < v1 {
                let s = (v - v0) * w;
                (&depth[s..s + w], Some(&label[s..s + w]))
            } else {
                (&self.static_depth_m[v * w..(v + 1) * w], None)
            }
        };

        let capacity = if m.organized { w * h } else { w * h * 9 / 10 };
        let mut cloud = PointCloud {
            points: Vec::with_capacity(capacity),
            labels: Some(Vec::with_capacity(capacity)),
            organized: m.organized.then_some((m.width_px, m.height_px)),
            times: None,
        };
        let noise = key.frame(frame);
        let block_hole = self.block_holes(&noise);
        let blocks_x = w.div_ceil(BLOCK_PX);
        let mut valid_buf = vec![false; w];
        let mut far_buf = vec![0.0f32; w];
        let optics = RowOptics::new(m);
        for v in 0..h {
            let (z_row, l_row) = row(v);
            // Rows whose depth or neighbours the robot changed are analysed afresh.
            let (valid, far): (&[bool], &[f32]) = if rect.is_some() && v + 1 >= v0 && v <= v1 {
                let above = (v > 0).then(|| row(v - 1).0);
                let below = (v + 1 < h).then(|| row(v + 1).0);
                analyse_row(m, z_row, above, below, &mut valid_buf, &mut far_buf);
                (&valid_buf, &far_buf)
            } else {
                (
                    &self.static_valid[v * w..(v + 1) * w],
                    &self.static_far_m[v * w..(v + 1) * w],
                )
            };
            let pixels = RowPixels {
                v,
                z_m: z_row,
                labels: l_row,
                valid,
                far_m: far,
                block_hole: &block_hole[(v / BLOCK_PX) * blocks_x..(v / BLOCK_PX + 1) * blocks_x],
            };
            self.push_row(&pixels, &optics, &noise, &mut cloud);
        }
        cloud
    }

    /// Casts the robots and people over the rows and columns of `rect`: `depth` and `label` become
    /// the static rows `v0..v1` with the nearer hits written in (label 1 + the robot's index, 0 for
    /// a person).
    fn cast_robots(
        &self,
        robots: &[PosedRobot],
        people: &[PosedRobot],
        (u0, u1, v0, v1): (usize, usize, usize, usize),
        depth: &mut Vec<f32>,
        label: &mut Vec<u8>,
    ) {
        let (m, w) = (&self.model, self.model.width_px as usize);
        depth.extend_from_slice(&self.static_depth_m[v0 * w..v1 * w]);
        label.resize(depth.len(), 0);
        for v in v0..v1 {
            for u in u0..u1 {
                let ray = Ray {
                    origin: self.origin_world,
                    dir: self.world_from_sensor_rot * pixel_dir(m, u, v),
                };
                let i = (v - v0) * w + u;
                for (k, robot) in robots.iter().enumerate() {
                    if let Some(t) = robot.intersect(&ray)
                        && (t as f32) < depth[i]
                    {
                        depth[i] = t as f32;
                        label[i] = robot_label(k);
                    }
                }
                for person in people {
                    if let Some(t) = person.intersect(&ray)
                        && (t as f32) < depth[i]
                    {
                        depth[i] = t as f32;
                        label[i] = 0;
                    }
                }
            }
        }
    }

    /// This frame's block holes, one draw per 16 × 16 block, row-major by block.
    fn block_holes(&self, noise: &FrameNoise) -> Vec<bool> {
        let m = &self.model;
        let (w, h) = (m.width_px as usize, m.height_px as usize);
        (0..w.div_ceil(BLOCK_PX) * h.div_ceil(BLOCK_PX))
            .map(|b| {
                noise.ray((w * h + b) as u64).uniform(Channel::Block) < m.block_hole_probability
            })
            .collect()
    }

    /// Appends one image row's points: holes, flying pixels, depth noise and quantisation, the range
    /// limits, then back-projection (NaN points for dropped pixels when organized).
    #[inline]
    fn push_row(
        &self,
        row: &RowPixels,
        optics: &RowOptics,
        noise: &FrameNoise,
        cloud: &mut PointCloud,
    ) {
        let m = &self.model;
        let w = row.z_m.len();
        let dy = (row.v as f64 - m.cy_px) * optics.inv_fy;
        for u in 0..w {
            let draws = noise.ray((row.v * w + u) as u64);
            let keep = row.valid[u]
                && !row.block_hole[u / BLOCK_PX]
                && draws.uniform(Channel::Hole) >= m.hole_probability;
            if !keep {
                if m.organized {
                    cloud.points.push([f32::NAN; 3]);
                    push_label(cloud, 0);
                }
                continue;
            }
            let mut z = row.z_m[u] as f64;
            let mut lab = row.labels.map_or(0, |l| l[u]);
            if row.far_m[u] > 0.0 && draws.uniform(Channel::Flying) < m.flying_probability {
                let mix = 0.05 + 0.9 * draws.uniform(Channel::FlyingMix);
                z += mix * (row.far_m[u] as f64 - z);
                lab = 0;
            }
            let noisy = z + m.depth_rms_m(z) * draws.normal();
            // Round to the depth unit (a cast, not libm's round: depths are positive).
            let zq = ((noisy / m.depth_unit_m).max(0.0) + 0.5) as u64 as f64 * m.depth_unit_m;
            if !(zq >= optics.z_min_m && zq <= optics.z_max_m) {
                if m.organized {
                    cloud.points.push([f32::NAN; 3]);
                    push_label(cloud, 0);
                }
                continue;
            }
            let dx = (u as f64 - m.cx_px) * optics.inv_fx;
            cloud
                .points
                .push([(dx * zq) as f32, (dy * zq) as f32, zq as f32]);
            push_label(cloud, lab);
        }
    }

    /// Pixel bounds `(u0, u1, v0, v1)` (half-open) that can see the robot; `None` when it is out of
    /// view.
    fn robot_rect(&self, robot: &PosedRobot) -> Option<(usize, usize, usize, usize)> {
        let m = &self.model;
        let (w, h) = (m.width_px as usize, m.height_px as usize);
        let (lo, hi) = robot.bounds;
        let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for c in corners(&lo, &hi) {
            let p = transform_point(&self.sensor_from_world, &c);
            if p.z < 0.05 {
                // Behind or at the camera plane: no tight bound, take the whole image.
                return Some((0, w, 0, h));
            }
            let (u, v) = (m.cx_px + m.fx_px * p.x / p.z, m.cy_px + m.fy_px * p.y / p.z);
            umin = umin.min(u);
            umax = umax.max(u);
            vmin = vmin.min(v);
            vmax = vmax.max(v);
        }
        let clamp = |x: f64, n: usize| x.clamp(0.0, n as f64) as usize;
        let (u0, u1) = (clamp(umin.floor() - 1.0, w), clamp(umax.ceil() + 2.0, w));
        let (v0, v1) = (clamp(vmin.floor() - 1.0, h), clamp(vmax.ceil() + 2.0, h));
        (u0 < u1 && v0 < v1).then_some((u0, u1, v0, v1))
    }
}

/// The per-frame constants of [`StereoSim::push_row`], computed once rather than per row.
struct RowOptics {
    z_min_m: f64,
    z_max_m: f64,
    inv_fx: f64,
    inv_fy: f64,
}

impl RowOptics {
    /// The range limits and inverse focal lengths of `m`.
    fn new(m: &StereoModel) -> Self {
        Self {
            z_min_m: m.min_depth_m(),
            z_max_m: m.max_depth_m,
            inv_fx: 1.0 / m.fx_px,
            inv_fy: 1.0 / m.fy_px,
        }
    }
}

/// One image row as [`StereoSim::push_row`] reads it, all slices `width` long but `block_hole`
/// (one entry per 16-pixel block).
struct RowPixels<'a> {
    v: usize,
    /// Depth, static or with the robot cast in.
    z_m: &'a [f32],
    /// 1 on robot pixels; `None` for a row the robot does not cover.
    labels: Option<&'a [u8]>,
    /// From [`analyse_row`].
    valid: &'a [bool],
    far_m: &'a [f32],
    block_hole: &'a [bool],
}

/// Per pixel of one row: whether both imagers see it (`valid`) and the depth of the farthest
/// neighbour beyond a depth jump, the other end of a flying pixel (`far_m`, 0 when none).
///
/// Right-to-left pass: the right imager sees pixel u at u − d, d = f·B/z; the pixel is outside the
/// right image when u − d < 0 (the left band) and hidden when a pixel further right lands at or left
/// of u − d (the occlusion shadow).
fn analyse_row(
    m: &StereoModel,
    z_row: &[f32],
    above: Option<&[f32]>,
    below: Option<&[f32]>,
    valid: &mut [bool],
    far_m: &mut [f32],
) {
    let w = z_row.len();
    let fb = m.fx_px * m.baseline_m;
    let (z_min, z_max) = (m.min_depth_m(), m.max_depth_m);
    let mut min_right = f64::INFINITY;
    for u in (0..w).rev() {
        let z = z_row[u] as f64;
        valid[u] = false;
        far_m[u] = 0.0;
        if !(z >= z_min && z <= z_max) {
            continue;
        }
        let ur = u as f64 - fb / z;
        valid[u] = ur >= 0.0 && ur <= min_right + 0.25;
        min_right = min_right.min(ur);
        let jump = m.edge_jump_m.max(0.05 * z);
        let mut far = z;
        let mut consider = |zn: f32| {
            let zn = zn as f64;
            if zn.is_finite() && zn - z > jump && zn > far {
                far = zn;
            }
        };
        if u > 0 {
            consider(z_row[u - 1]);
        }
        if u + 1 < w {
            consider(z_row[u + 1]);
        }
        if let Some(a) = above {
            consider(a[u]);
        }
        if let Some(b) = below {
            consider(b[u]);
        }
        if far > z {
            far_m[u] = far as f32;
        }
    }
}

fn push_label(cloud: &mut PointCloud, l: u8) {
    if let Some(labels) = &mut cloud.labels {
        labels.push(l);
    }
}

/// The ray of pixel (u, v) in the optical frame, scaled to z = 1.
#[inline]
fn pixel_dir(m: &StereoModel, u: usize, v: usize) -> Vector3<f64> {
    Vector3::new(
        (u as f64 - m.cx_px) / m.fx_px,
        (v as f64 - m.cy_px) / m.fy_px,
        1.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A level camera 2 m in front of a wall (world x = 2), no floor.
    fn wall_sim(model: StereoModel) -> StereoSim {
        let pose = super::super::pose::SensorPose {
            position_m: [0.0, 0.0],
            height_m: 1.0,
            yaw_deg: 0.0,
            pitch_down_deg: 0.0,
        };
        let w = pose.world_from_sensor(crate::config::Sensor::D435i);
        let wall = Primitive::Plane {
            normal: -Vector3::x(),
            d: 2.0,
        };
        StereoSim::new(model, w, &[wall])
    }

    #[test]
    fn wall_noise_matches_the_formula_and_the_left_band_is_invalid() {
        let sim = wall_sim(StereoModel {
            flying_probability: 0.0,
            hole_probability: 0.0,
            block_hole_probability: 0.0,
            ..StereoModel::default()
        });
        let cloud = sim.frame(0, &[], &[], &NoiseKey { seed: 1 });
        let n = cloud.len() as f64;
        let mean = cloud.points.iter().map(|p| p[2] as f64).sum::<f64>() / n;
        let var = cloud
            .points
            .iter()
            .map(|p| (p[2] as f64 - 2.0).powi(2))
            .sum::<f64>()
            / n;
        let expected = sim.model().depth_rms_m(2.0);
        assert!((expected - 0.01506).abs() < 1e-4);
        assert!(
            (var.sqrt() / expected - 1.0).abs() < 0.2,
            "{} vs {expected}",
            var.sqrt()
        );
        assert!((mean - 2.0).abs() < 0.002);
        // Left band: B·f/z = 10.6 px at 2 m, so columns 0..10 are empty.
        let (fx, cx) = (425.0, 422.0);
        let min_u = cloud
            .points
            .iter()
            .map(|p| cx + fx * p[0] as f64 / p[2] as f64)
            .fold(f64::MAX, f64::min);
        assert!((10.0..12.5).contains(&min_u), "{min_u}");
        assert_eq!(cloud.len(), (848 - 11) * 480);
    }

    #[test]
    fn foreground_box_casts_a_shadow_on_its_left() {
        let pose = super::super::pose::SensorPose {
            position_m: [0.0, 0.0],
            height_m: 1.0,
            yaw_deg: 0.0,
            pitch_down_deg: 0.0,
        };
        let model = StereoModel {
            flying_probability: 0.0,
            hole_probability: 0.0,
            block_hole_probability: 0.0,
            organized: true,
            ..StereoModel::default()
        };
        let wall = Primitive::Plane {
            normal: -Vector3::x(),
            d: 4.0,
        };
        // A box at 1 m depth, centred on the optical axis.
        let b = Primitive::oriented_box(
            &Isometry3::translation(1.05, 0.0, 1.0),
            Vector3::new(0.1, 0.4, 0.4),
        );
        let sim = StereoSim::new(
            model,
            pose.world_from_sensor(crate::config::Sensor::D435i),
            &[wall, b],
        );
        let cloud = sim.frame(0, &[], &[], &NoiseKey { seed: 2 });
        assert_eq!(cloud.len(), 848 * 480);
        assert_eq!(cloud.organized, Some((848, 480)));
        let row = 239 * 848;
        // Box left edge at optical x = -0.2, z = 1: u = 422 - 85 = 337. Shadow width (D - d) =
        // 425·0.05·(1/1 − 1/4) ≈ 15.9 px to its left.
        let invalid: Vec<usize> = (300..337)
            .filter(|u| cloud.points[row + u][2].is_nan())
            .collect();
        assert!(invalid.len() >= 14 && invalid.len() <= 17, "{invalid:?}");
        assert!(invalid.iter().all(|u| *u >= 320));
        // Right of the box: valid wall.
        assert!((510..530).all(|u| !cloud.points[row + u][2].is_nan()));
    }
}
