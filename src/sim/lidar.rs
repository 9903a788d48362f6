//! The Blickfeld Cube 1 MEMS LiDAR: an eye-shaped scan, one pulse at a time.
//!
//! Takes the static scene (cast once per run, the pattern being the same every frame) and the robot's
//! trajectory, gives an unorganized cloud in the Cube frame (x right, y forward, z up:
//! `x = r cos(el) sin(az)`, `y = r cos(el) cos(az)`, `z = r sin(el)`), label 1 on robot points.
//! Per docs/sensors.md:
//! - lines per frame = line rate / frame rate (295 lines/s measured on a real unit, 4.4 Hz: 67 lines),
//!   half ramping the vertical mirror up and half down, the down lines interleaved between the up ones;
//!   each line a horizontal sweep (alternating direction) of pulses 0.21° apart over 72° (343 pulses,
//!   ≈ 23 k per frame);
//! - the eye shape: a pulse's elevation is its line's vertical phase (−1…1) times the envelope
//!   max |elevation|(|az|), interpolated linearly in the real recording's measurements (14.8° at 0°,
//!   13.4° at 21°, 10.5° at 33°, 7.9° at 36°);
//! - each pulse at its own time, `line + fraction of the sweep` / line rate after the frame start, so a
//!   moving robot is smeared; the frame is stamped at the middle of its scan, and each point carries
//!   its time from the stamp ([`PointCloud::times`]);
//! - range noise N(0, 1.5 cm), 5 % of pulses without return, no return below 1.5 m or beyond 75 m.

use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::noise::{Channel, NoiseKey};
use super::person::Person;
use super::robot::{FloorPose, RobotShape, ray_meets_box, robot_label};
use super::trajectory::Trajectory;
use crate::cloud::PointCloud;
use crate::raycast::{Primitive, Ray, nearest_hit};

/// The scanner model; every field has a documented default ([`LidarModel::default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarModel {
    /// Frame rate (the paper's 4.4 Hz).
    pub rate_hz: f64,
    /// Scan lines per second (295, measured on a real unit).
    pub line_rate_hz: f64,
    pub hfov_deg: f64,
    /// Horizontal angle between pulses.
    pub spacing_deg: f64,
    /// The eye envelope: `[|azimuth|, max |elevation|]` pairs in degrees, increasing azimuth.
    pub max_elevation_deg: Vec<[f64; 2]>,
    pub range_sigma_m: f64,
    /// Fraction of pulses without a return.
    pub dropout: f64,
    pub min_range_m: f64,
    pub max_range_m: f64,
}

impl Default for LidarModel {
    fn default() -> Self {
        Self {
            rate_hz: 4.4,
            line_rate_hz: 295.0,
            hfov_deg: 72.0,
            spacing_deg: 0.21,
            max_elevation_deg: vec![[0.0, 14.8], [21.0, 13.4], [33.0, 10.5], [36.0, 7.9]],
            range_sigma_m: 0.015,
            dropout: 0.05,
            min_range_m: 1.5,
            max_range_m: 75.0,
        }
    }
}

impl LidarModel {
    /// Scan lines per frame.
    pub fn lines_per_frame(&self) -> usize {
        ((self.line_rate_hz / self.rate_hz).round() as usize).max(2)
    }

    /// Pulses per scan line.
    pub fn pulses_per_line(&self) -> usize {
        (self.hfov_deg / self.spacing_deg + 1e-9).floor() as usize + 1
    }

    /// Time from the first to the last line's end.
    pub fn scan_s(&self) -> f64 {
        self.lines_per_frame() as f64 / self.line_rate_hz
    }

    /// The envelope max |elevation| at azimuth `az_deg`, in degrees.
    pub fn max_elevation_at_deg(&self, az_deg: f64) -> f64 {
        let a = az_deg.abs();
        let t = &self.max_elevation_deg;
        match t.iter().position(|p| p[0] >= a) {
            None => t.last().map_or(0.0, |p| p[1]),
            Some(0) => t[0][1],
            Some(i) => {
                let (p, q) = (t[i - 1], t[i]);
                p[1] + (q[1] - p[1]) * (a - p[0]) / (q[0] - p[0])
            }
        }
    }

    /// A description of the first bad field, if any.
    pub fn check(&self) -> Result<(), String> {
        for (k, v) in [
            ("rate_hz", self.rate_hz),
            ("line_rate_hz", self.line_rate_hz),
            ("hfov_deg", self.hfov_deg),
            ("spacing_deg", self.spacing_deg),
            ("max_range_m", self.max_range_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("lidar.{k} must be positive, got {v}"));
            }
        }
        if !(self.range_sigma_m >= 0.0
            && self.min_range_m >= 0.0
            && (0.0..=1.0).contains(&self.dropout))
        {
            return Err(
                "lidar.range_sigma_m, min_range_m must be ≥ 0 and dropout in [0, 1]".into(),
            );
        }
        let (lines, per_line) = (
            self.line_rate_hz / self.rate_hz,
            self.hfov_deg / self.spacing_deg,
        );
        if !(2.0..=1e5).contains(&lines) || per_line > 1e5 || lines * per_line > 1e7 {
            return Err(
                "lidar: 2 to 1e5 lines per frame, at most 1e5 pulses per line and 1e7 per frame"
                    .into(),
            );
        }
        let t = &self.max_elevation_deg;
        let ok = !t.is_empty()
            && t.iter()
                .all(|p| p[0].is_finite() && p[1].is_finite() && p[1] >= 0.0 && p[1] < 90.0)
            && t.windows(2).all(|w| w[1][0] > w[0][0]);
        if !ok {
            return Err(
                "lidar.max_elevation_deg must be [az, el] pairs with increasing az, 0 ≤ el < 90"
                    .into(),
            );
        }
        Ok(())
    }
}

/// A world-frame box `(min, max)`.
type Bounds = (Vector3<f64>, Vector3<f64>);

/// One pulse of the scan pattern.
#[derive(Debug, Clone, Copy)]
struct Pulse {
    /// Unit direction in the Cube frame.
    dir_sensor: Vector3<f64>,
    dir_world: Vector3<f64>,
    /// Time after the frame start.
    offset_s: f64,
    /// Static scene range, +∞ when nothing is hit.
    static_range_m: f64,
}

/// A Cube 1 at a fixed pose, its pattern and static ranges precomputed.
#[derive(Debug, Clone)]
pub struct LidarSim {
    model: LidarModel,
    origin_world: Vector3<f64>,
    pulses: Vec<Pulse>,
}

impl LidarSim {
    /// Builds the pattern and casts the static scene once.
    pub fn new(model: LidarModel, world_from_sensor: Isometry3<f64>, scene: &[Primitive]) -> Self {
        let origin = world_from_sensor.translation.vector;
        let rot = world_from_sensor.rotation;
        let mut pulses = pattern(&model);
        pulses.par_iter_mut().for_each(|p| {
            p.dir_world = rot * p.dir_sensor;
            let ray = Ray {
                origin,
                dir: p.dir_world,
            };
            p.static_range_m = nearest_hit(&ray, scene).map_or(f64::INFINITY, |(t, _)| t);
        });
        Self {
            model,
            origin_world: origin,
            pulses,
        }
    }

    pub fn model(&self) -> &LidarModel {
        &self.model
    }

    /// Pulses per frame.
    pub fn pulses_per_frame(&self) -> usize {
        self.pulses.len()
    }

    /// The Cube frame `frame` starting at `start_s`, robot k (of `shape`) driving `robots[k]`, the
    /// `people` walking. Robot k's points carry label 1 + k (each pulse sees the nearest robot or
    /// person, so they hide one another), a person's 0; the simulator counts the robots' points per
    /// robot and then labels every robot point 1.
    pub fn frame(
        &self,
        frame: u64,
        start_s: f64,
        shape: &RobotShape,
        robots: &[&Trajectory],
        people: &[Person],
        key: &NoiseKey,
    ) -> PointCloud {
        let m = &self.model;
        // The box each robot and person sweeps during the scan, to skip pulses that cannot reach it.
        let swept: Vec<Bounds> = robots
            .iter()
            .map(|traj| swept_box(m, shape, traj, start_s))
            .collect();
        let walking: Vec<(&Person, Bounds)> = people
            .iter()
            .filter_map(|p| Some((p, p.swept_bounds(start_s, start_s + m.scan_s())?)))
            .collect();
        let mut prims: Vec<Primitive> = Vec::new();
        let noise = key.frame(frame);
        let mut cloud = PointCloud {
            points: Vec::with_capacity(self.pulses.len()),
            labels: Some(Vec::with_capacity(self.pulses.len())),
            organized: None,
            times: Some(Vec::with_capacity(self.pulses.len())),
        };
        // The frame is stamped at the middle of its scan.
        let stamp_offset_s = m.scan_s() / 2.0;
        for (i, p) in self.pulses.iter().enumerate() {
            let ray = Ray {
                origin: self.origin_world,
                dir: p.dir_world,
            };
            let mut range = p.static_range_m;
            let mut label = 0u8;
            for (k, (traj, (lo, hi))) in robots.iter().zip(&swept).enumerate() {
                if !ray_meets_box(&ray, lo, hi) {
                    continue;
                }
                let pose: FloorPose = traj.state_at(start_s + p.offset_s).pose;
                shape.pose_into(&pose, &mut prims);
                if let Some((t, _)) = nearest_hit(&ray, &prims)
                    && t < range
                {
                    range = t;
                    label = robot_label(k);
                }
            }
            for (person, (lo, hi)) in &walking {
                if ray_meets_box(&ray, lo, hi)
                    && person.parts_into(start_s + p.offset_s, &mut prims)
                    && let Some((t, _)) = nearest_hit(&ray, &prims)
                    && t < range
                {
                    range = t;
                    label = 0;
                }
            }
            if !(range >= m.min_range_m && range <= m.max_range_m) {
                continue;
            }
            let draws = noise.ray(i as u64);
            if draws.uniform(Channel::Dropout) < m.dropout {
                continue;
            }
            let r = range + m.range_sigma_m * draws.normal();
            let q = p.dir_sensor * r;
            cloud.points.push([q.x as f32, q.y as f32, q.z as f32]);
            if let Some(l) = &mut cloud.labels {
                l.push(label);
            }
            if let Some(t) = &mut cloud.times {
                t.push((p.offset_s - stamp_offset_s) as f32);
            }
        }
        cloud
    }
}

/// The box a robot of `shape` driving `traj` sweeps during the scan that starts at `start_s`.
fn swept_box(
    m: &LidarModel,
    shape: &RobotShape,
    traj: &Trajectory,
    start_s: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let scan = m.scan_s();
    let steps = 16;
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for k in 0..=steps {
        let pose = traj.state_at(start_s + scan * k as f64 / steps as f64).pose;
        let (l, h) = shape.world_bounds(&pose);
        lo = lo.inf(&l);
        hi = hi.sup(&h);
    }
    // Between samples the robot moves at most speed · step.
    let margin = traj.speed_mps * scan / steps as f64;
    (lo - Vector3::repeat(margin), hi + Vector3::repeat(margin))
}

/// The scan pattern of one frame, in firing order.
fn pattern(m: &LidarModel) -> Vec<Pulse> {
    let lines = m.lines_per_frame();
    let per_line = m.pulses_per_line();
    let n_up = lines.div_ceil(2);
    let half = m.hfov_deg / 2.0;
    let mut out = Vec::with_capacity(lines * per_line);
    for j in 0..lines {
        for k in 0..per_line {
            // Progress through the sweep; lines alternate direction.
            let tau = k as f64 / (per_line - 1).max(1) as f64;
            let az_deg = if j % 2 == 0 {
                -half + k as f64 * m.spacing_deg
            } else {
                half - k as f64 * m.spacing_deg
            };
            // Vertical phase ramps continuously: up over the first n_up lines (their middles from −1
            // to +1), then down, the down lines' middles halfway between the up ones'.
            let step = 2.0 / (n_up - 1).max(1) as f64;
            let phase = if j < n_up {
                -1.0 + step * (j as f64 + tau - 0.5)
            } else {
                1.0 - step * ((j - n_up) as f64 + tau)
            };
            let el = (phase.clamp(-1.0, 1.0) * m.max_elevation_at_deg(az_deg)).to_radians();
            let az = az_deg.to_radians();
            out.push(Pulse {
                dir_sensor: Vector3::new(el.cos() * az.sin(), el.cos() * az.cos(), el.sin()),
                dir_world: Vector3::zeros(),
                offset_s: (j as f64 + tau) / m.line_rate_hz,
                static_range_m: f64::INFINITY,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pattern_size_and_eye_shape() {
        let m = LidarModel::default();
        assert_eq!(m.lines_per_frame(), 67);
        assert_eq!(m.pulses_per_line(), 343);
        let p = pattern(&m);
        assert_eq!(p.len(), 67 * 343);
        let max_el = |lo: f64, hi: f64| {
            p.iter()
                .filter(|q| {
                    let az = q.dir_sensor.x.atan2(q.dir_sensor.y).to_degrees().abs();
                    az >= lo && az < hi
                })
                .map(|q| q.dir_sensor.z.asin().to_degrees().abs())
                .fold(0.0, f64::max)
        };
        let centre = max_el(0.0, 2.0);
        assert!((centre - 14.8).abs() < 0.3, "{centre}");
        let edge = max_el(30.0, 36.1);
        assert!(edge < centre - 3.0 && edge > 9.0, "{edge}");
        // The last pulse fires just before the scan ends.
        assert!((p.last().unwrap().offset_s - m.scan_s()).abs() < 1e-9);
        assert!((m.max_elevation_at_deg(27.0) - 11.95).abs() < 1e-9);
        assert!((m.max_elevation_at_deg(-40.0) - 7.9).abs() < 1e-12);
    }
}
