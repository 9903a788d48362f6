//! DBSCAN's eps as a function of range, from the sensor model (`cluster.eps = "range"`): the paper's
//! future work ("noise distribution is strongly correlated with depth … adaptive DBSCAN").
//!
//! Takes the configuration (sensor kind, forward axis, operation area, `cluster.eps_m` and
//! `min_points`); gives the [`RangeEps`] table the detector clusters with.
//!
//! A surface facing the sensor at range r is sampled at a density ρ(r) = 1 / (Δa · Δe · r²) points
//! per m², Δa and Δe the angular steps between neighbouring rays ([`SensorSampling`]: the Cube 1's
//! 0.21° pulses × its 0.44° line spacing; the D435i's pixel, 1/f, so ρ is the pixel footprint z/f
//! squared, with r the depth z), and each point lies off the surface along its ray by the sensor's
//! noise σ(r) ([`sensor_sigma_m`]: the Cube's 1.5 cm; the D435i's σ_z = z²·s/(f·B)). Two points' offsets
//! differ by Δ ~ N(0, 2σ²), so the expected number of points within eps of a point, itself included,
//! is
//!
//! ```text
//! N(eps, r) = ρ(r) · π · E[(eps² − Δ²)⁺]
//!           = ρ(r) · π · (eps² P − s² (P − 2 t φ(t))),   s² = 2σ², t = eps / s, P = erf(t / √2)
//! ```
//!
//! (the area of the disc the eps-ball cuts from a sheet at offset Δ, averaged over Δ; φ the standard
//! normal density). eps(r) is the eps with N = [`NEIGHBOUR_FACTOR`] · min_points, the margin the
//! simulator's range limits use (`sim::RangeLimits`: a surface is clustered out to where it has
//! twice min_points returns within eps), and never below `cluster.eps_m`: that floor keeps what the
//! fixed eps joins near the sensor, where the spacing alone would allow a smaller eps that splits a
//! robot along its own gaps. min_points stays: a clump of fewer stray returns is never a cluster, at
//! any range. The table has [`TABLE_STEP_M`] steps out to the operation area's farthest range.

use nalgebra::Vector3;

use super::dbscan::{DbscanError, RangeEps};
use super::limits::{area_corners, sensor_sigma_m};
use super::views::SensorSampling;
use crate::config::{Config, EpsMode, Sensor};

/// A facing surface has this many times min_points expected returns within eps at every range.
pub const NEIGHBOUR_FACTOR: f64 = 2.0;
/// The spacing of the eps table's ranges, in metres.
pub const TABLE_STEP_M: f64 = 0.01;
/// The farthest range the table covers, in metres (far beyond both sensors' working ranges; a bound
/// on the table's size for a huge area). Beyond it eps stays the last entry's.
const MAX_TABLE_RANGE_M: f64 = 100.0;

/// How the sensor's range is measured for eps: the distance from the Cube 1, the depth along the
/// D435i's forward axis.
pub fn depth_axis(config: &Config) -> Option<[f64; 3]> {
    match config.sensor.kind {
        Sensor::Cube1 => None,
        Sensor::D435i => Some(config.sensor.forward_axis),
    }
}

/// The expected number of points within `eps_m` of a point of a surface facing `sensor` at
/// `range_m`, itself included (the module docs' N).
pub fn expected_neighbours(sensor: Sensor, range_m: f64, eps_m: f64) -> f64 {
    let sampling = SensorSampling::of(sensor);
    let r = range_m.max(0.01);
    let density = 1.0 / (sampling.azimuth_step_rad * sampling.elevation_step_rad * r * r);
    let s = std::f64::consts::SQRT_2 * sensor_sigma_m(sensor, r);
    let t = eps_m / s;
    let p = erf(t / std::f64::consts::SQRT_2);
    let phi = (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let disc = eps_m * eps_m * p - s * s * (p - 2.0 * t * phi);
    density * std::f64::consts::PI * disc.max(0.0)
}

/// The eps at which a facing surface at `range_m` has `NEIGHBOUR_FACTOR · min_points` expected
/// neighbours (bisection on eps, N growing with it), before the `cluster.eps_m` floor.
pub fn spacing_eps_m(sensor: Sensor, range_m: f64, min_points: usize) -> f64 {
    let want = NEIGHBOUR_FACTOR * min_points as f64;
    let (mut lo, mut hi) = (1e-5, 10.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if expected_neighbours(sensor, range_m, mid) >= want {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// The eps table of `config` with `cluster.eps = "range"`, `None` with `"fixed"`.
pub fn range_eps(config: &Config) -> Result<Option<RangeEps>, DbscanError> {
    if config.cluster.eps != EpsMode::Range {
        return Ok(None);
    }
    let axis = depth_axis(config);
    let far_m = area_corners(config)
        .iter()
        .map(|c| match axis {
            None => c.norm(),
            Some(a) => c.dot(&Vector3::from(a).normalize()),
        })
        .fold(0.0, f64::max)
        .min(MAX_TABLE_RANGE_M);
    let count = (far_m / TABLE_STEP_M).ceil() as usize + 2;
    let (sensor, floor, m) = (
        config.sensor.kind,
        config.cluster.eps_m,
        config.cluster.min_points,
    );
    let mut eps = Vec::with_capacity(count);
    let mut last = floor;
    for i in 0..count {
        // Non-decreasing by construction: N falls with range at any eps.
        last = last.max(spacing_eps_m(sensor, i as f64 * TABLE_STEP_M, m));
        eps.push(last);
    }
    RangeEps::new(axis, 0.0, TABLE_STEP_M, eps).map(Some)
}

/// The error function, Abramowitz & Stegun 7.1.26 (absolute error below 1.5e-7).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let y = 1.0 - poly * (-x * x).exp();
    if x >= 0.0 { y } else { -y }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_known_values() {
        for (x, want) in [
            (0.0, 0.0),
            (0.5, 0.520_499_9),
            (1.0, 0.842_700_8),
            (2.0, 0.995_322_3),
        ] {
            assert!((erf(x) - want).abs() < 2e-7, "{x}");
            assert!((erf(-x) + want).abs() < 2e-7, "{x}");
        }
    }

    #[test]
    fn neighbours_without_noise_are_the_disc_count() {
        // Far above the noise, N → ρ π eps²: the Cube at 2 m, eps 0.5 m.
        let s = SensorSampling::of(Sensor::Cube1);
        let disc = std::f64::consts::PI * 0.25 / (s.azimuth_step_rad * s.elevation_step_rad * 4.0);
        let n = expected_neighbours(Sensor::Cube1, 2.0, 0.5);
        assert!((n / disc - 1.0).abs() < 0.01, "{n} {disc}");
    }

    #[test]
    fn the_presets_eps_grows_where_the_spacing_needs_it() {
        // The Cube preset (0.06 m / 8) keeps 0.06 m to about 4.7 m, then grows with the spacing.
        let mut c = Config::preset(Sensor::Cube1);
        c.cluster.eps = EpsMode::Range;
        c.area.max_m = [4.0, 8.0, 2.0];
        let t = range_eps(&c).unwrap().unwrap();
        assert_eq!(t.eps_at(2.0), 0.06);
        let start = (0..800)
            .map(|i| i as f64 * 0.01)
            .find(|&r| t.eps_at(r) > 0.06)
            .unwrap();
        assert!((4.5..4.9).contains(&start), "{start}");
        assert!(t.eps_at(6.0) > 0.07 && t.eps_at(8.0) > t.eps_at(6.0));
        // At the table's eps a facing surface has twice min_points neighbours.
        let n = expected_neighbours(Sensor::Cube1, 6.0, t.eps_at(6.0));
        assert!((n - 16.0).abs() < 0.5, "{n}");
        // The D435i preset (0.03 m / 30): from about 2.2 m on, eps follows the depth noise.
        let mut c = Config::preset(Sensor::D435i);
        c.cluster.eps = EpsMode::Range;
        c.area.max_m[2] = 5.0;
        let t = range_eps(&c).unwrap().unwrap();
        assert_eq!(t.range_m(&[1.0, 0.3, 2.0]), 2.0);
        assert_eq!(t.eps_at(1.5), 0.03);
        let start = (0..500)
            .map(|i| i as f64 * 0.01)
            .find(|&r| t.eps_at(r) > 0.03)
            .unwrap();
        assert!((2.0..2.5).contains(&start), "{start}");
        let (e4, e5) = (t.eps_at(4.0), t.eps_at(5.0));
        assert!(e4 > 0.05 && e5 > e4, "{e4} {e5}");
        // Fixed mode has no table.
        assert!(range_eps(&Config::preset(Sensor::D435i)).unwrap().is_none());
    }
}
