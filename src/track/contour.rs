//! Contour measurements from a detected 3D cluster (`docs/tracker.md`, "Contour
//! measurements"; the paper: "we first remove all measurements that do not originate from the contour").
//!
//! Takes a cluster's points (sensor frame, as a `Detection` holds the robot's) and the [`FloorFrame`];
//! gives 2D floor points on the contour facing the sensor, each with its own sensor covariance:
//! - project to the floor frame and keep the robot's outermost height band
//!   ([`RobotModel::outer_band_m`], or the configured band), narrowed at both ends by twice the
//!   vertical part of the ray noise (at the mean of the band's points, one margin per frame), so
//!   that the surfaces just above and below (the TurtleBot 4's narrower shell, the floor) do not
//!   leak in;
//! - bin by sensor azimuth (the sensor is at the floor-frame origin, so the azimuth is about (0, 0));
//! - per bin, one point: with the `surface` estimator the centroid of the bin's first-surface points
//!   within 3 σ of their median range (an unbiased estimate of the surface under symmetric range
//!   noise, with variance σ²/n along the ray), with `nearest` the nearest point (biased towards the
//!   sensor by about 2 σ with tens of points per bin);
//! - leave out the outermost bin at each end of the arc (the silhouette: flying pixels and pulses half
//!   on the robot lie behind the edge);
//! - gate each point on its radial residual against the current estimate when one is given, and cap
//!   the count by even subsampling in azimuth order.
//!
//! The sensor covariance of a point comes from `tracker.noise` ([`SensorNoise`]): the range error
//! along the ray (D435i: σ_z = z² s / (f B), Cube 1: its range σ) projected onto the floor, and the
//! sensor's footprint across it (a pixel, a pulse step: width² / 12), each divided by the number of
//! points the bin averages. Points are treated as independent, as the simulator draws them.

use nalgebra::{Matrix2, Vector2, Vector3};

use super::model::{Estimate, Model};
use crate::config::{BandSource, ContourConfig, ContourEstimator, SensorNoise, TrackerConfig};
use crate::geometry::FloorFrame;
use crate::robot::RobotModel;

/// One frame's contour points and what was dropped on the way.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Contour {
    /// Floor-frame (x, y) points, sorted by sensor azimuth.
    pub points: Vec<Vector2<f64>>,
    /// Each point's sensor covariance in the floor frame, in m² (zero with `tracker.noise = none`);
    /// the tracker adds σ_m² I and the extent term.
    pub noise: Vec<Matrix2<f64>>,
    /// Points of the detection inside the height band.
    pub in_band: usize,
    /// Occupied azimuth bins (one point each).
    pub bins: usize,
    /// Bin points rejected by the radial gate.
    pub gated_out: usize,
}

/// Extracts contours: the contour configuration, the height band and the sensor's noise model,
/// fixed for a tracker's life.
#[derive(Debug, Clone, PartialEq)]
pub struct ContourExtractor {
    config: ContourConfig,
    band_m: (f64, f64),
    noise: SensorNoise,
}

/// A point in the band, with what its bin needs.
#[derive(Debug, Clone, Copy)]
struct Binned {
    bin: i64,
    /// Floor range from the origin, in metres.
    range_m: f64,
    x: f64,
    y: f64,
    /// Variance of the floor range from the sensor model, in m².
    range_var_m2: f64,
    /// Variance across the ray from the sensor's footprint, in m².
    across_var_m2: f64,
}

impl ContourExtractor {
    /// The extractor of a tracker configuration for `robot` (its outer band when
    /// `contour.band = "robot"`; the configured band when the robot has none).
    pub fn new(config: &TrackerConfig, robot: &RobotModel) -> Self {
        let c = &config.contour;
        let band_m = match c.band {
            BandSource::Robot => robot
                .outer_band_m()
                .unwrap_or((c.min_height_m, c.max_height_m)),
            BandSource::Config => (c.min_height_m, c.max_height_m),
        };
        let noise = match config.noise {
            SensorNoise::Stereo {
                focal_px,
                baseline_m,
                subpixel_px,
                depth_axis,
            } => {
                let a = Vector3::from(depth_axis);
                let a = a / a.norm();
                SensorNoise::Stereo {
                    focal_px,
                    baseline_m,
                    subpixel_px,
                    depth_axis: [a.x, a.y, a.z],
                }
            }
            ref other => other.clone(),
        };
        Self {
            config: c.clone(),
            band_m,
            noise,
        }
    }

    /// The height band `(low, high)` above the floor, in metres, before the per-point margins.
    pub fn band_m(&self) -> (f64, f64) {
        self.band_m
    }

    /// The std of a sensor-frame point's range error along its ray and the width of its footprint
    /// across the ray, in metres (both 0 with no sensor model).
    pub fn ray_noise_m(&self, p: &Vector3<f64>) -> (f64, f64) {
        let distance = p.norm();
        match self.noise {
            SensorNoise::None => (0.0, 0.0),
            SensorNoise::Stereo {
                focal_px,
                baseline_m,
                subpixel_px,
                depth_axis,
            } => {
                let z = p.dot(&Vector3::from(depth_axis));
                if z.is_nan() || z <= 0.0 {
                    return (0.0, 0.0);
                }
                // σ_z = z² s / (f B) on the depth; a point moves along its ray, so its distance
                // varies by σ_z · distance / z.
                let sigma_z = z * z * subpixel_px / (focal_px * baseline_m);
                (sigma_z * distance / z, distance / focal_px)
            }
            SensorNoise::Lidar {
                range_sigma_m,
                angular_step_rad,
            } => (range_sigma_m, distance * angular_step_rad),
        }
    }

    /// Extracts the contour points of a cluster's `points` (sensor frame, as
    /// [`crate::detect::Detection`] holds them); `gate` = the current estimate (predicted to this
    /// frame) and the model, or `None` for no gating (a new track). With `times` (each point's time
    /// from the frame's stamp, [`crate::PointCloud::times`]) and a gate, each point is first moved
    /// to where the robot was at the stamp by the estimate's motion (`contour.deskew`).
    ///
    /// Returns at most `contour.max_points` points, sorted by azimuth about the floor-frame origin.
    pub fn extract(
        &self,
        points: &[[f32; 3]],
        times: Option<&[f32]>,
        floor: &FloorFrame,
        gate: Option<(&Estimate, &Model)>,
    ) -> Contour {
        let config = &self.config;
        let bin_w = config.azimuth_bin_rad;
        let (lo, hi) = self.band_m;
        let quarter = (hi - lo) / 4.0;
        let h = floor.sensor_height_m;
        // A tracked cloud's points with times are first moved to where they were at the stamp.
        let motion =
            gate.filter(|_| config.deskew)
                .zip(times.filter(|t| {
                    t.len() == points.len() && t.iter().all(|dt| dt.abs() <= MAX_SCAN_S)
                }))
                .map(|((estimate, _), times)| (Motion::of(estimate), times));
        // One margin for the frame, from the mean of the band's points: a margin from each point's
        // own (noisy) distance would cut far-pushed points more often than near-pushed ones, a
        // bias towards the sensor (1.8 mm at 5 m for the D435i).
        let mut floor_points: Vec<(usize, Vector3<f64>)> = Vec::with_capacity(points.len());
        let mut sum = Vector3::zeros();
        for (i, p) in points.iter().enumerate() {
            let mut q = floor.point_to_floor(p);
            if let Some((motion, times)) = &motion {
                motion.carry_back(&mut q, f64::from(times[i]));
            }
            if q.x.is_finite() && q.y.is_finite() && q.z >= lo && q.z <= hi {
                floor_points.push((i, q));
                sum += Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            }
        }
        let margin = if floor_points.is_empty() {
            0.0
        } else {
            let mean = sum / floor_points.len() as f64;
            let q = floor.to_floor(&mean);
            let distance = (q.x * q.x + q.y * q.y + (q.z - h) * (q.z - h)).sqrt();
            let sin_el = if distance > 0.0 {
                (q.z - h).abs() / distance
            } else {
                0.0
            };
            // Twice the vertical part of the ray noise, at most a quarter of the band.
            (2.0 * self.ray_noise_m(&mean).0 * sin_el).min(quarter)
        };
        let mut binned: Vec<Binned> = Vec::with_capacity(floor_points.len());
        for &(i, q) in &floor_points {
            if q.z < lo + margin || q.z > hi - margin {
                continue;
            }
            let p = points[i];
            let range2 = q.x * q.x + q.y * q.y;
            let range_m = range2.sqrt();
            let distance = (range2 + (q.z - h) * (q.z - h)).sqrt();
            let ps = Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let (sigma_ray, footprint) = self.ray_noise_m(&ps);
            let cos_el = if distance > 0.0 {
                range_m / distance
            } else {
                0.0
            };
            let az = q.y.atan2(q.x);
            binned.push(Binned {
                bin: ((az + std::f64::consts::PI) / bin_w).floor() as i64,
                range_m,
                x: q.x,
                y: q.y,
                range_var_m2: (sigma_ray * cos_el).powi(2),
                across_var_m2: footprint * footprint / 12.0,
            });
        }
        let in_band = binned.len();
        binned.sort_unstable_by(|a, b| a.bin.cmp(&b.bin).then(a.range_m.total_cmp(&b.range_m)));
        let mut out_points = Vec::with_capacity(binned.len().min(1024));
        let mut out_noise = Vec::with_capacity(binned.len().min(1024));
        for group in binned.chunk_by(|a, b| a.bin == b.bin) {
            let (p, n) = match config.estimator {
                ContourEstimator::Nearest => bin_point(&group[..1]),
                ContourEstimator::Surface => bin_point(first_surface(group)),
            };
            out_points.push(p);
            out_noise.push(n);
        }
        let bins = out_points.len();
        // The silhouette bins mix the robot's edge with what lies behind it (flying pixels, pulses
        // half on the robot); leave them out while enough bins remain. The first and last bins are
        // the arc's ends because bins run from azimuth −π: a robot in front of the sensor (the
        // floor frame's +x) never straddles ±π.
        let trim = config.silhouette_bins;
        if trim > 0 && out_points.len() >= 2 * trim + 3 {
            out_points.truncate(out_points.len() - trim);
            out_points.drain(..trim);
            out_noise.truncate(out_noise.len() - trim);
            out_noise.drain(..trim);
        }

        let mut gated_out = 0;
        if let Some((estimate, model)) = gate {
            let keep = gate_mask(&out_points, estimate, model, config);
            gated_out = keep.iter().filter(|k| !**k).count();
            let mut it = keep.iter();
            out_points.retain(|_| *it.next().unwrap_or(&true));
            let mut it = keep.iter();
            out_noise.retain(|_| *it.next().unwrap_or(&true));
        }
        Contour {
            points: cap_evenly(out_points, config.max_points),
            noise: cap_evenly(out_noise, config.max_points),
            in_band,
            bins,
            gated_out,
        }
    }
}

/// Times farther than this from the stamp are not a scan's (no LiDAR takes a second per frame): a
/// file holding absolute times in its `time` field, say. Such a cloud's points are not moved.
const MAX_SCAN_S: f32 = 1.0;

/// The robot's motion about the frame's stamp, to move a point taken `dt` after the stamp to where
/// it was on the robot at the stamp (docs/tracker.md, "Points taken over a scan").
#[derive(Debug, Clone, Copy)]
struct Motion {
    centre: Vector2<f64>,
    velocity: Vector2<f64>,
    yaw_rate: f64,
}

impl Motion {
    fn of(estimate: &Estimate) -> Self {
        Self {
            centre: estimate.position(),
            velocity: estimate.velocity(),
            yaw_rate: estimate.yaw_rate(),
        }
    }

    /// At `dt` the robot stood at c + v dt, turned by ω dt: the point's place on the body, carried
    /// back to the stamp, is c + R(−ω dt) (q − c − v dt). Heights are kept.
    fn carry_back(&self, q: &mut Vector3<f64>, dt: f64) {
        if !dt.is_finite() {
            return;
        }
        let rel = Vector2::new(q.x, q.y) - self.centre - self.velocity * dt;
        let (sin, cos) = (-self.yaw_rate * dt).sin_cos();
        let back = self.centre + Vector2::new(cos * rel.x - sin * rel.y, sin * rel.x + cos * rel.y);
        if back.x.is_finite() && back.y.is_finite() {
            q.x = back.x;
            q.y = back.y;
        }
    }
}

/// The first-surface points of one bin (sorted by range): split where consecutive ranges are more
/// than 3 σ apart, take the nearest run that holds at least a quarter of the bin's points, and keep
/// its points within 3 σ of its median range. σ is the sensor model's (the bin's RMS); with no
/// model, the bin's own robust spread (1.4826 × the median absolute deviation) from 5 points on,
/// and all points below that.
fn first_surface(group: &[Binned]) -> &[Binned] {
    let n = group.len();
    let model_var = group.iter().map(|b| b.range_var_m2).sum::<f64>() / n as f64;
    let sigma = if model_var > 0.0 {
        model_var.sqrt()
    } else if n >= 5 {
        let med = median_sorted(group);
        let mut dev: Vec<f64> = group.iter().map(|b| (b.range_m - med).abs()).collect();
        dev.sort_unstable_by(f64::total_cmp);
        1.4826 * dev[n / 2]
    } else {
        return group;
    };
    if sigma.is_nan() || sigma <= 0.0 {
        return group;
    }
    let need = n.div_ceil(4);
    let mut start = 0;
    let mut run = group;
    for i in 1..=n {
        if i == n || group[i].range_m - group[i - 1].range_m > 3.0 * sigma {
            if i - start >= need {
                run = &group[start..i];
                break;
            }
            start = i;
        }
    }
    let med = median_sorted(run);
    let first = run.partition_point(|b| b.range_m < med - 3.0 * sigma);
    let last = run.partition_point(|b| b.range_m <= med + 3.0 * sigma);
    &run[first..last.max(first + 1)]
}

/// The median range of points sorted by range.
fn median_sorted(points: &[Binned]) -> f64 {
    let n = points.len();
    if n % 2 == 1 {
        points[n / 2].range_m
    } else {
        0.5 * (points[n / 2 - 1].range_m + points[n / 2].range_m)
    }
}

/// The centroid of a bin's chosen points and its covariance: the mean range variance / n along the
/// ray, the mean footprint variance / n across it.
fn bin_point(points: &[Binned]) -> (Vector2<f64>, Matrix2<f64>) {
    let n = points.len() as f64;
    let (mut x, mut y, mut along, mut across) = (0.0, 0.0, 0.0, 0.0);
    for b in points {
        x += b.x;
        y += b.y;
        along += b.range_var_m2;
        across += b.across_var_m2;
    }
    let c = Vector2::new(x / n, y / n);
    let (along, across) = (along / (n * n), across / (n * n));
    let norm = c.norm();
    let u = if norm > 0.0 { c / norm } else { Vector2::x() };
    let v = Vector2::new(-u.y, u.x);
    (c, u * u.transpose() * along + v * v.transpose() * across)
}

/// Which points have a radial residual |‖z − c‖ − r(θ)| within the gate (all with an estimate of
/// another model's size).
fn gate_mask(
    points: &[Vector2<f64>],
    estimate: &Estimate,
    model: &Model,
    config: &ContourConfig,
) -> Vec<bool> {
    if estimate.x.len() != model.state_dim() {
        return vec![true; points.len()];
    }
    let limit = config.gate_m + config.gate_std_factor * estimate.pos_std_m();
    let n = model.gp().len();
    let (mut k, mut dk, mut hf) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let at = model.linearization_point(&estimate.x);
    let c = estimate.position();
    points
        .iter()
        .map(|z| {
            let rho = (z - c).norm();
            match model.linearize_point(&at, z, &mut k, &mut dk, &mut hf) {
                Some(lin) => (rho - lin.r).abs() <= limit,
                // At the centre: the residual is the whole radius.
                None => false,
            }
        })
        .collect()
}

/// At most `max` points, picked evenly (index ⌊i·len/max⌋), order kept.
fn cap_evenly<T: Copy>(points: Vec<T>, max: usize) -> Vec<T> {
    let len = points.len();
    if len <= max {
        return points;
    }
    (0..max).map(|i| points[i * len / max]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Plane;
    use nalgebra::Vector3;

    /// Cube 1 convention: x right, y forward, z up; floor at z = −1. Floor (x, y, z) from sensor
    /// (sx, sy, sz): x = sy, y = −sx, z = sz + 1.
    fn cube_floor() -> FloorFrame {
        let plane = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap();
        FloorFrame::new(&plane, &Vector3::y()).unwrap()
    }

    fn sensor_point(x: f64, y: f64, z: f64) -> [f32; 3] {
        [(-y) as f32, x as f32, (z - 1.0) as f32]
    }

    fn tracker_config(contour: ContourConfig) -> TrackerConfig {
        TrackerConfig {
            contour: ContourConfig {
                band: BandSource::Config,
                ..contour
            },
            ..TrackerConfig::default()
        }
    }

    fn extract(points: &[[f32; 3]], contour: ContourConfig) -> Contour {
        let config = tracker_config(contour);
        ContourExtractor::new(&config, &RobotModel::turtlebot4()).extract(
            points,
            None,
            &cube_floor(),
            None,
        )
    }

    #[test]
    fn empty_detection_gives_no_points() {
        let c = extract(&[], ContourConfig::default());
        assert!(c.points.is_empty());
        assert_eq!((c.in_band, c.bins, c.gated_out), (0, 0, 0));
    }

    #[test]
    fn height_band_and_nearest_per_bin() {
        let config = ContourConfig {
            azimuth_bin_rad: 0.01,
            estimator: ContourEstimator::Nearest,
            ..Default::default()
        };
        // A 0.17 m cylinder at (2, 0): front wall points at two heights, back points behind them
        // on the same rays, and points above the band (the top shell).
        let mut pts = Vec::new();
        for i in 0..50 {
            let a = std::f64::consts::PI * (0.6 + 0.8 * i as f64 / 49.0);
            let (x, y) = (2.0 + 0.17 * a.cos(), 0.17 * a.sin());
            pts.push(sensor_point(x, y, 0.05));
            pts.push(sensor_point(x + 0.1, y, 0.05)); // farther on (nearly) the same ray
            pts.push(sensor_point(x, y, 0.2)); // above the band
        }
        let c = extract(&pts, config);
        assert_eq!(c.in_band, 100);
        assert!(c.bins <= 50 && c.bins >= 15, "{}", c.bins);
        for p in &c.points {
            // Only front points (distance from (2,0) equal to 0.17) survive.
            assert!(
                ((p - Vector2::new(2.0, 0.0)).norm() - 0.17).abs() < 1e-5,
                "{p}"
            );
        }
        // Sorted by azimuth.
        let az: Vec<f64> = c.points.iter().map(|p| p.y.atan2(p.x)).collect();
        assert!(az.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn the_count_is_capped_evenly() {
        let config = ContourConfig {
            azimuth_bin_rad: 0.001,
            max_points: 30,
            ..Default::default()
        };
        let pts: Vec<[f32; 3]> = (0..300)
            .map(|i| {
                let a = std::f64::consts::PI * (0.55 + 0.9 * i as f64 / 299.0);
                sensor_point(2.0 + 0.17 * a.cos(), 0.17 * a.sin(), 0.05)
            })
            .collect();
        let c = extract(&pts, config);
        assert!(c.bins > 30);
        assert_eq!(c.noise.len(), 30);
        assert_eq!(c.points.len(), 30);
        // Even: the first and last points span most of the visible arc.
        let span = c.points[29].y - c.points[0].y;
        assert!(span.abs() > 0.25, "{span}");
    }

    #[test]
    fn the_gate_drops_far_points() {
        let tc = TrackerConfig::default();
        let model = Model::new(&tc, &crate::robot::RobotModel::turtlebot4()).unwrap();
        let front: Vec<Vector2<f64>> = (0..20)
            .map(|i| {
                let a = std::f64::consts::PI * (0.6 + 0.8 * i as f64 / 19.0);
                Vector2::new(2.0 + 0.17 * a.cos(), 0.17 * a.sin())
            })
            .collect();
        let mut est = model.initial_estimate(0.0, &front, &tc).unwrap();
        est.x[0] = 2.0;
        est.x[1] = 0.0;
        est.p *= 1e-4;
        let mut pts: Vec<[f32; 3]> = front.iter().map(|p| sensor_point(p.x, p.y, 0.05)).collect();
        // A leg 0.5 m beside the robot, and a point at the centre.
        pts.push(sensor_point(2.0, 0.6, 0.05));
        pts.push(sensor_point(2.0, 0.0, 0.05));
        let config = tracker_config(ContourConfig {
            azimuth_bin_rad: 0.002,
            silhouette_bins: 0,
            ..Default::default()
        });
        let c = ContourExtractor::new(&config, &RobotModel::turtlebot4()).extract(
            &pts,
            None,
            &cube_floor(),
            Some((&est, &model)),
        );
        assert_eq!(c.gated_out, 2);
        assert_eq!(c.points.len(), 20);
    }
}

/// The estimator's bias on synthetic noisy views of a 0.171 m cylinder's bumper band, 1–5 m from a
/// D435i-like camera and a Cube-like LiDAR, against the exact first-surface range on each contour
/// point's own ray.
#[cfg(test)]
mod bias {
    use super::*;
    use crate::geometry::Plane;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const R_ROBOT: f64 = 0.171;

    /// Sensor frame x forward, y left, z up, `h` above a level floor.
    fn floor(h: f64) -> FloorFrame {
        FloorFrame::new(
            &Plane::from_coefficients([0.0, 0.0, 1.0, h]).unwrap(),
            &Vector3::x(),
        )
        .unwrap()
    }

    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        let (u1, u2): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// The distance s along `dir` (x component 1) to the cylinder at (range, 0), if the ray hits.
    fn hit(dir: &Vector3<f64>, range: f64) -> Option<f64> {
        // |s (1, ty) − (range, 0)|² = r² → (1 + ty²) s² − 2 range s + range² − r² = 0.
        let a = 1.0 + dir.y * dir.y;
        let disc = range * range - a * (range * range - R_ROBOT * R_ROBOT);
        (disc >= 0.0).then(|| (range - disc.sqrt()) / a)
    }

    enum Sensor {
        Stereo,
        Lidar,
    }

    impl Sensor {
        fn height_m(&self) -> f64 {
            match self {
                Sensor::Stereo => 0.5,
                Sensor::Lidar => 1.0,
            }
        }

        fn noise(&self) -> SensorNoise {
            match self {
                Sensor::Stereo => SensorNoise::Stereo {
                    focal_px: 425.0,
                    baseline_m: 0.05,
                    subpixel_px: 0.08,
                    depth_axis: [1.0, 0.0, 0.0],
                },
                Sensor::Lidar => SensorNoise::Lidar {
                    range_sigma_m: 0.015,
                    angular_step_rad: 0.21_f64.to_radians(),
                },
            }
        }

        /// One frame of the cylinder at `range`: the sensor's rays (a pixel grid; pulses 0.21°
        /// apart on lines 0.45° apart with a random phase) that hit the band 0.005–0.095 m,
        /// with the sensor's noise along each ray.
        fn frame(&self, range: f64, rng: &mut ChaCha8Rng) -> Vec<[f32; 3]> {
            let h = self.height_m();
            let half = (R_ROBOT / range).asin() * 1.05;
            let (step_h, step_v, phase) = match self {
                Sensor::Stereo => (1.0 / 425.0, 1.0 / 425.0, (0.0, 0.0)),
                Sensor::Lidar => {
                    let (sh, sv) = (0.21_f64.to_radians(), 0.45_f64.to_radians());
                    (sh, sv, (rng.random::<f64>() * sh, rng.random::<f64>() * sv))
                }
            };
            let el_lo = ((0.0 - h) / (range - R_ROBOT)).atan() - 0.02;
            let el_hi = ((0.1 - h) / (range + R_ROBOT)).atan() + 0.02;
            let mut out = Vec::new();
            let mut az = -half + phase.0;
            while az < half {
                let mut el = el_lo + phase.1;
                while el < el_hi {
                    // Stereo: pixel rays (1, tan, tan); the LiDAR: angles, the same to first order.
                    let dir = Vector3::new(1.0, az.tan(), el.tan());
                    if let Some(s) = hit(&dir, range) {
                        let z_floor = h + s * dir.z;
                        if (0.005..=0.095).contains(&z_floor) {
                            let s_noisy = match self {
                                Sensor::Stereo => {
                                    let sigma_z = s * s * 0.08 / (425.0 * 0.05);
                                    // Z16: depth in whole millimetres.
                                    ((s + sigma_z * normal(rng)) / 0.001).round() * 0.001
                                }
                                Sensor::Lidar => {
                                    let d = dir.norm();
                                    (s * d + 0.015 * normal(rng)) / d
                                }
                            };
                            let p = dir * s_noisy;
                            out.push([p.x as f32, p.y as f32, (p.z) as f32]);
                        }
                    }
                    el += step_v;
                }
                az += step_h;
            }
            out
        }
    }

    /// Mean of (estimated − true) floor range of the contour points, and the count.
    fn bias(
        sensor: &Sensor,
        estimator: ContourEstimator,
        range: f64,
        frames: usize,
    ) -> (f64, usize) {
        let config = TrackerConfig {
            noise: sensor.noise(),
            contour: ContourConfig {
                estimator,
                max_points: 1000,
                ..ContourConfig::default()
            },
            ..TrackerConfig::default()
        };
        let extractor = ContourExtractor::new(&config, &RobotModel::turtlebot4());
        let floor = floor(sensor.height_m());
        let mut rng = ChaCha8Rng::seed_from_u64(range.to_bits());
        let (mut sum, mut n) = (0.0, 0);
        for _ in 0..frames {
            let points = sensor.frame(range, &mut rng);
            let c = extractor.extract(&points, None, &floor, None);
            for p in &c.points {
                let phi = p.y.atan2(p.x);
                let disc = R_ROBOT * R_ROBOT - (range * phi.sin()).powi(2);
                if disc >= 0.0 {
                    sum += p.norm() - (range * phi.cos() - disc.sqrt());
                    n += 1;
                }
            }
        }
        (sum / n as f64, n)
    }

    #[test]
    fn the_surface_estimator_is_unbiased_from_1_to_5_m() {
        for sensor in [Sensor::Stereo, Sensor::Lidar] {
            for range in [1.0, 2.0, 3.0, 4.0, 5.0] {
                let frames = match sensor {
                    Sensor::Stereo => 100 + 150 * range as usize,
                    Sensor::Lidar => 400,
                };
                let (b, n) = bias(&sensor, ContourEstimator::Surface, range, frames);
                assert!(n > 1000, "{range} m: {n} points");
                assert!(
                    b.abs() < 0.001,
                    "{range} m: bias {:.2} mm over {n}",
                    b * 1e3
                );
            }
        }
    }

    #[test]
    fn the_nearest_point_is_biased_towards_the_sensor() {
        // What the first tracker notes prescribed: about −2 σ of a bin's points at 3 m (D435i
        // σ_z 3.4 cm), still −1 cm for the Cube's few points per bin.
        let (b, _) = bias(&Sensor::Stereo, ContourEstimator::Nearest, 3.0, 50);
        assert!(b < -0.03, "{b}");
        let (b, _) = bias(&Sensor::Lidar, ContourEstimator::Nearest, 3.0, 100);
        assert!(b < -0.005, "{b}");
    }

    #[test]
    fn a_points_covariance_follows_the_sensor_model() {
        let config = TrackerConfig {
            noise: Sensor::Stereo.noise(),
            ..TrackerConfig::default()
        };
        let extractor = ContourExtractor::new(&config, &RobotModel::turtlebot4());
        // On the optical axis at 2 m: σ_z = 4 · 0.08 / (425 · 0.05) = 15.06 mm; 30° off axis at
        // the same depth the ray is longer by 1 / cos 30°, and so is its error.
        let (s, w) = extractor.ray_noise_m(&Vector3::new(2.0, 0.0, 0.0));
        assert!((s - 4.0 * 0.08 / 21.25).abs() < 1e-12 && (w - 2.0 / 425.0).abs() < 1e-12);
        let off = Vector3::new(2.0, 2.0 * 30f64.to_radians().tan(), 0.0);
        let (s_off, _) = extractor.ray_noise_m(&off);
        assert!((s_off - s / 30f64.to_radians().cos()).abs() < 1e-12);
        // A bin of n noise-free points on one ray at floor range 2 m (sensor 0.5 m up): the
        // covariance along the floor ray is σ_ray² cos²(elevation) / n, across it the pixel
        // footprint's w² / 12 / n.
        let h = 0.5;
        let floor = floor(h);
        let n = 9;
        let points: Vec<[f32; 3]> = (0..n)
            .map(|k| {
                let z = 0.03 + 0.005 * k as f64; // floor heights in the band
                [2.0, 0.0, (z - h) as f32]
            })
            .collect();
        let c = extractor.extract(&points, None, &floor, None);
        assert_eq!(c.points.len(), 1);
        let cov = c.noise[0];
        let want_along: f64 = points
            .iter()
            .map(|p| {
                let p = Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                let (s, _) = extractor.ray_noise_m(&p);
                (s * 2.0 / p.norm()).powi(2)
            })
            .sum::<f64>()
            / (n * n) as f64;
        assert!(
            (cov[(0, 0)] - want_along).abs() < 1e-9 * want_along,
            "{cov}"
        );
        assert!(cov[(0, 1)].abs() < 1e-15);
        let want_across: f64 = points
            .iter()
            .map(|p| {
                (Vector3::new(f64::from(p[0]), 0.0, f64::from(p[2])).norm() / 425.0).powi(2) / 12.0
            })
            .sum::<f64>()
            / (n * n) as f64;
        assert!(
            (cov[(1, 1)] - want_across).abs() < 1e-6 * want_across,
            "{cov}"
        );
    }

    /// An estimate of the cylinder at (`range`, 0) moving at `velocity`, turning at `yaw_rate`
    /// (the state's first six entries; no extent, so the radial gate keeps every point).
    fn moving(range: f64, velocity: Vector2<f64>, yaw_rate: f64) -> Estimate {
        let mut x = nalgebra::DVector::zeros(6);
        x[0] = range;
        x[3] = velocity.x;
        x[4] = velocity.y;
        x[5] = yaw_rate;
        Estimate {
            stamp_s: 0.0,
            x,
            p: nalgebra::DMatrix::identity(6, 6) * 1e-4,
            axis_fixed: false,
        }
    }

    #[test]
    fn a_point_is_carried_back_to_the_stamp() {
        // Body point b at the stamp; taken dt later the robot stood at c + v dt, turned by ω dt.
        let (c, v, w) = (Vector2::new(2.0, -0.3), Vector2::new(0.25, -0.1), 0.8);
        let motion = Motion::of(&Estimate {
            x: {
                let mut x = moving(0.0, v, w).x;
                x[0] = c.x;
                x[1] = c.y;
                x
            },
            ..moving(0.0, v, w)
        });
        let b = Vector2::new(0.1, 0.15);
        for dt in [-0.11, -0.02, 0.0, 0.07, 0.11] {
            let (sin, cos) = (w * dt).sin_cos();
            let at = c + v * dt + Vector2::new(cos * b.x - sin * b.y, sin * b.x + cos * b.y);
            let mut q = Vector3::new(at.x, at.y, 0.05);
            motion.carry_back(&mut q, dt);
            assert!(
                (q.xy() - (c + b)).norm() < 1e-12 && q.z == 0.05,
                "{dt}: {q}"
            );
        }
    }

    /// The RMS and mean of the contour points' radial residual about the cylinder's place at the
    /// stamp, its points taken over a Cube-like scan (each at its own time in ±0.115 s, the robot
    /// moving at 0.3 m/s across the ray), with and without their times.
    fn scanned_residual_m(with_times: bool) -> (f64, f64) {
        let config = TrackerConfig {
            noise: Sensor::Lidar.noise(),
            contour: ContourConfig {
                max_points: 1000,
                ..ContourConfig::default()
            },
            ..TrackerConfig::default()
        };
        let extractor = ContourExtractor::new(&config, &RobotModel::turtlebot4());
        let model = Model::new(&config, &RobotModel::turtlebot4()).unwrap();
        let floor = floor(Sensor::Lidar.height_m());
        let range = 2.5;
        let velocity = Vector2::new(0.0, 0.3);
        let estimate = moving(range, velocity, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut sum, mut sum2, mut n) = (0.0, 0.0, 0usize);
        for _ in 0..200 {
            let mut points = sensor_frame_moving(range, velocity, &mut rng);
            let times: Vec<f32> = points.iter().map(|p| p.1).collect();
            let xyz: Vec<[f32; 3]> = points.drain(..).map(|p| p.0).collect();
            let times = with_times.then_some(&times[..]);
            let c = extractor.extract(&xyz, times, &floor, Some((&estimate, &model)));
            for p in &c.points {
                let e = (p - Vector2::new(range, 0.0)).norm() - R_ROBOT;
                sum += e;
                sum2 += e * e;
                n += 1;
            }
        }
        assert!(n > 1000, "{n} points");
        ((sum2 / n as f64).sqrt(), sum / n as f64)
    }

    /// The LiDAR frame of the cylinder, each point taken at a random time in the scan and moved
    /// with the cylinder to where it was then: the up and the down ramp see it at different times.
    fn sensor_frame_moving(
        range: f64,
        velocity: Vector2<f64>,
        rng: &mut ChaCha8Rng,
    ) -> Vec<([f32; 3], f32)> {
        Sensor::Lidar
            .frame(range, rng)
            .into_iter()
            .map(|p| {
                let dt = (rng.random::<f64>() - 0.5) * 0.23;
                let q = [
                    p[0] + (velocity.x * dt) as f32,
                    p[1] + (velocity.y * dt) as f32,
                    p[2],
                ];
                (q, dt as f32)
            })
            .collect()
    }

    #[test]
    fn times_that_are_not_a_scans_move_nothing() {
        let config = TrackerConfig::default();
        let robot = RobotModel::turtlebot4();
        let extractor = ContourExtractor::new(&config, &robot);
        let model = Model::new(&config, &robot).unwrap();
        let floor = floor(Sensor::Lidar.height_m());
        let estimate = moving(2.5, Vector2::new(0.0, 0.3), 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let points = Sensor::Lidar.frame(2.5, &mut rng);
        let gate = Some((&estimate, &model));
        let still = extractor.extract(&points, None, &floor, gate);
        // Absolute epoch seconds in a `time` field: left as they are, not moved by v × 1.7e9 s.
        let absolute = vec![1.7e9_f32; points.len()];
        assert_eq!(
            extractor.extract(&points, Some(&absolute), &floor, gate),
            still
        );
        // A scan's times do move them.
        let scan = vec![0.1_f32; points.len()];
        assert_ne!(extractor.extract(&points, Some(&scan), &floor, gate), still);
    }

    #[test]
    fn points_taken_over_a_scan_are_moved_to_the_stamp() {
        // At 0.3 m/s over ±0.115 s the robot moves ±3.5 cm across the ray: its flanks are seen
        // where it was, not where it is at the stamp.
        let (rms_smeared, _) = scanned_residual_m(false);
        let (rms, mean) = scanned_residual_m(true);
        eprintln!(
            "radial residual RMS {:.1} mm with the times (mean {:+.2} mm), {:.1} mm without",
            rms * 1e3,
            mean * 1e3,
            rms_smeared * 1e3
        );
        assert!(mean.abs() < 0.001, "mean {:.2} mm", mean * 1e3);
        assert!(
            rms < 0.7 * rms_smeared,
            "RMS {:.2} mm with the times, {:.2} mm without",
            rms * 1e3,
            rms_smeared * 1e3
        );
    }
}
