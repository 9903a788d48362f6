//! Contour measurements from a detected 3D cluster (`docs/tracker.md`, "Contour
//! measurements"; the paper: "we first remove all measurements that do not originate from the contour").
//!
//! Takes a cluster's points (sensor frame, as a `Detection` holds the robot's) and the [`FloorFrame`]; gives 2D floor
//! points on the contour facing the sensor: project to the floor frame, keep the height band that
//! holds the bumper, keep the nearest point per sensor-azimuth bin (the sensor is at the floor-frame
//! origin, so the azimuth is about (0, 0): the first surface each ray hits), gate each point on its
//! radial residual against the current estimate when one is given, and cap the count by even
//! subsampling in azimuth order (the filter treats points as independent; dense points make it
//! overconfident).

use nalgebra::Vector2;

use super::model::{Estimate, Model};
use crate::config::ContourConfig;
use crate::geometry::FloorFrame;

/// One frame's contour points and what was dropped on the way.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Contour {
    /// Floor-frame (x, y) points, sorted by sensor azimuth.
    pub points: Vec<Vector2<f64>>,
    /// Points of the detection inside the height band.
    pub in_band: usize,
    /// Occupied azimuth bins (one point each).
    pub bins: usize,
    /// Bin points rejected by the radial gate.
    pub gated_out: usize,
}

/// Extracts the contour points of a cluster's `points` (sensor frame, as
/// [`crate::detect::Detection`] holds them); `gate` = the current estimate (predicted to this frame) and the model, or `None` for no
/// gating (a new track).
///
/// Returns at most `config.max_points` points, sorted by azimuth about the floor-frame origin.
pub fn extract_contour(
    points: &[[f32; 3]],
    floor: &FloorFrame,
    config: &ContourConfig,
    gate: Option<(&Estimate, &Model)>,
) -> Contour {
    let bin_w = config.azimuth_bin_rad;
    // (bin, range², x, y) of every point in the band.
    let mut binned: Vec<(i64, f64, f64, f64)> = points
        .iter()
        .filter_map(|p| {
            let q = floor.point_to_floor(p);
            let keep = q.z >= config.min_height_m && q.z <= config.max_height_m;
            let finite = q.x.is_finite() && q.y.is_finite();
            (keep && finite).then(|| {
                let az = q.y.atan2(q.x);
                let bin = ((az + std::f64::consts::PI) / bin_w).floor() as i64;
                (bin, q.x * q.x + q.y * q.y, q.x, q.y)
            })
        })
        .collect();
    let in_band = binned.len();
    binned.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    binned.dedup_by_key(|e| e.0);
    let bins = binned.len();
    let mut points: Vec<Vector2<f64>> = binned.iter().map(|e| Vector2::new(e.2, e.3)).collect();

    let mut gated_out = 0;
    if let Some((estimate, model)) = gate {
        let before = points.len();
        points = gate_points(points, estimate, model, config);
        gated_out = before - points.len();
    }
    Contour {
        points: cap_evenly(points, config.max_points),
        in_band,
        bins,
        gated_out,
    }
}

/// Keeps the points whose radial residual |‖z − c‖ − r(θ)| is within the gate.
fn gate_points(
    points: Vec<Vector2<f64>>,
    estimate: &Estimate,
    model: &Model,
    config: &ContourConfig,
) -> Vec<Vector2<f64>> {
    if estimate.x.len() != model.state_dim() {
        return points;
    }
    let limit = config.gate_m + config.gate_std_factor * estimate.pos_std_m();
    let n = model.gp().len();
    let (mut k, mut dk, mut hf) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let at = model.linearization_point(&estimate.x);
    let c = estimate.position();
    points
        .into_iter()
        .filter(|z| {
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
fn cap_evenly(points: Vec<Vector2<f64>>, max: usize) -> Vec<Vector2<f64>> {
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

    #[test]
    fn empty_detection_gives_no_points() {
        let c = extract_contour(&[], &cube_floor(), &ContourConfig::default(), None);
        assert!(c.points.is_empty());
        assert_eq!((c.in_band, c.bins, c.gated_out), (0, 0, 0));
    }

    #[test]
    fn height_band_and_nearest_per_bin() {
        let config = ContourConfig {
            azimuth_bin_rad: 0.01,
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
        let c = extract_contour(&pts, &cube_floor(), &config, None);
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
        let c = extract_contour(&pts, &cube_floor(), &config, None);
        assert!(c.bins > 30);
        assert_eq!(c.points.len(), 30);
        // Even: the first and last points span most of the visible arc.
        let span = c.points[29].y - c.points[0].y;
        assert!(span.abs() > 0.25, "{span}");
    }

    #[test]
    fn the_gate_drops_far_points() {
        use crate::config::TrackerConfig;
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
        let config = ContourConfig {
            azimuth_bin_rad: 0.002,
            ..Default::default()
        };
        let c = extract_contour(&pts, &cube_floor(), &config, Some((&est, &model)));
        assert_eq!(c.gated_out, 2);
        assert_eq!(c.points.len(), 20);
    }
}
