//! The detector's limits derived from the robot description and the sensor's noise, not fitted to a
//! scene: the height cap, the cut-object test (its band above the cap and its radius) and the minimum
//! candidate length.
//!
//! Takes the robot model (URDF collision primitives: height, footprint) and the configuration (the
//! sensor kind, the operation area, γ2); gives [`Limits`], resolved once when the [`Detector`] is built
//! (`target.limits = "robot"`, the presets) or taken from the configuration as given (`"config"`,
//! the paper). Each formula is on its item; the sensor figures are those of `docs/sensors.md`, the
//! same the simulator uses (`src/sim/lidar.rs`, `src/sim/stereo.rs`; `tests/robots.rs` checks they
//! agree).
//!
//! [`Detector`]: super::Detector

use nalgebra::Vector3;

use crate::config::{Config, LimitSource, Sensor};
use crate::robot::RobotModel;

/// Blickfeld Cube 1 range noise σ_r (`docs/sensors.md`: within 2 cm; simulated N(0, 1.5 cm)), in metres.
pub const CUBE1_RANGE_SIGMA_M: f64 = 0.015;
/// D435i subpixel accuracy s of the stereo matcher (`docs/sensors.md`), in pixels.
pub const D435I_SUBPIXEL_PX: f64 = 0.08;
/// D435i focal length f at 848 × 480, Intel's recommended mode and the preset's (`docs/sensors.md`),
/// in pixels.
pub const D435I_FOCAL_PX: f64 = 425.0;
/// D435i stereo baseline B (`docs/sensors.md`), in metres.
pub const D435I_BASELINE_M: f64 = 0.05;
/// k: the margins are k standard deviations of the sensor's noise (3σ: one robot point in ~700 falls
/// outside a one-sided margin).
pub const K_SIGMA: f64 = 3.0;

/// The sensor's noise at the working range, along the ray, in metres: what a measured height can be
/// off by (an upper bound, as the height error is the ray error times the sine of the ray's
/// elevation over the floor).
///
/// - Cube 1: σ = σ_r, the range noise, the same at every range.
/// - D435i: σ = RMS_z(z) = z² · s / (f · B) at depth z (`docs/sensors.md`), which grows with the
///   square of the depth.
pub fn sensor_sigma_m(sensor: Sensor, range_m: f64) -> f64 {
    match sensor {
        Sensor::Cube1 => CUBE1_RANGE_SIGMA_M,
        Sensor::D435i => {
            range_m * range_m * D435I_SUBPIXEL_PX / (D435I_FOCAL_PX * D435I_BASELINE_M)
        }
    }
}

/// The working range r_w: the farthest the operation area reaches along the sensor's forward axis
/// (the largest `corner · forward` over the area's corners), in metres. The robot is detected only
/// inside the area, so the noise there is at most the noise at r_w.
pub fn working_range_m(config: &Config) -> f64 {
    let f = Vector3::from(config.sensor.forward_axis);
    let forward = f / f.norm();
    area_corners(config)
        .iter()
        .map(|c| c.dot(&forward))
        .fold(0.0, f64::max)
}

/// The eight corners of the operation area (`area.min_m`, `area.max_m`), in the sensor frame.
pub(crate) fn area_corners(config: &Config) -> [Vector3<f64>; 8] {
    let (lo, hi) = (config.area.min_m, config.area.max_m);
    std::array::from_fn(|k| Vector3::from_fn(|i, _| if k & (1 << i) == 0 { lo[i] } else { hi[i] }))
}

/// The limits the detector applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Points higher than this above the plane are not clustered, in metres (none: no cap).
    pub max_height_m: Option<f64>,
    /// Points in (cap, cap + this] mark the objects the cap cut, in metres.
    pub cut_band_m: f64,
    /// A candidate is a cut object when a marking point lies within this of its box centre,
    /// horizontally, in metres.
    pub cut_radius_m: f64,
    /// Candidates with a longest box edge l1 below this are dropped, in metres.
    pub min_length_m: f64,
    /// A candidate is also a cut object when a marking point lies within this, horizontally, of one
    /// of its points within `cut_band_m` below the cap (the object continues above the cap), in metres.
    pub continue_radius_m: f64,
    /// Clusters stacked over one footprint are merged into one candidate when together they span
    /// at most this along the floor axes and their diagonals (`super::stack`); `None` (the paper's
    /// limits) merges none.
    pub stack_span_m: Option<f64>,
}

impl Limits {
    /// The limits derived from `robot` and the sensor of `config` (its kind, operation area and γ2),
    /// with σ = [`sensor_sigma_m`] at the [`working_range_m`] and k = [`K_SIGMA`]:
    ///
    /// - **height cap** = h + k·σ, h the robot's height ([`RobotModel::height_m`]): the robot's top
    ///   points lie below it, so the robot is never cut, while anything taller is.
    /// - **cut band** = k·σ above the cap: a taller object cut by the cap continues through it (the
    ///   sensors sample finer than that: the Cube's lines ≈ 0.45° apart, 2 cm at 2.7 m; the D435i's
    ///   pixels 6 mm at 2.5 m), while an overhang higher than h + 2kσ (a table top over the robot)
    ///   does not reach into it.
    /// - **cut radius** = r_in / 2, r_in the footprint's inner radius
    ///   ([`RobotModel::footprint_inner_radius_m`]): a point above the cap nearer than r_in to the
    ///   robot's centre would be inside the robot, and the box centre of a robot seen from one side
    ///   (only the half of its footprint facing the sensor) is up to r_in / 2 off its true centre; so
    ///   a neighbour touching the robot (≥ r_in from its centre, e.g. a table leg) stays outside.
    /// - **continuation radius** = ε, DBSCAN's neighbourhood (`cluster.eps_m`): a point above the cap
    ///   that close to one of the candidate's top points would have joined its cluster but for the
    ///   cap, so the candidate is a taller object's lower part wherever its centre is.
    /// - **minimum length** = min(w, h − γ2) − k·σ, w the footprint's smallest width
    ///   ([`RobotModel::footprint_min_width_m`]): a partly visible robot still shows its full height
    ///   above the ground band γ2 (when a side is cut off by the field of view or hidden) or its full
    ///   width (when its top or bottom is), so its longest box edge is at least the smaller of the
    ///   two, less the margin for the ends lost to noise and sampling.
    /// - **stack span** = D + 2k·σ, D the footprint's diameter
    ///   ([`RobotModel::footprint_diameter_m`]): the robot's points lie within its footprint, widened
    ///   by the noise on each side, along any floor axis at any heading.
    pub fn derived(config: &Config, robot: &RobotModel) -> Self {
        let sigma = sensor_sigma_m(config.sensor.kind, working_range_m(config));
        let margin = K_SIGMA * sigma;
        let h = robot.height_m();
        let visible_height = (h - config.ground.remove_m).max(0.0);
        Self {
            max_height_m: Some(h + margin),
            cut_band_m: margin,
            cut_radius_m: robot.footprint_inner_radius_m() / 2.0,
            min_length_m: (robot.footprint_min_width_m().min(visible_height) - margin).max(0.0),
            continue_radius_m: config.cluster.eps_m,
            stack_span_m: Some(robot.footprint_diameter_m() + 2.0 * margin),
        }
    }

    /// The limits of `config` for `robot`: with `target.limits = "robot"` the [derived](Self::derived)
    /// ones, overridden by a number in `ground.max_height_m` and a `target.min_length_m` above 0;
    /// with `"config"` the configured cap and length. The cut test is the derived one unless
    /// `ground.cut_band_m` / `ground.cut_radius_m` give numbers.
    pub fn from_config(config: &Config, robot: &RobotModel) -> Self {
        let mut derived = Self::derived(config, robot);
        let g = &config.ground;
        derived.cut_band_m = g.cut_band_m.unwrap_or(derived.cut_band_m);
        derived.cut_radius_m = g.cut_radius_m.unwrap_or(derived.cut_radius_m);
        match config.target.limits {
            LimitSource::Robot => Self {
                max_height_m: config.ground.max_height_m.or(derived.max_height_m),
                min_length_m: if config.target.min_length_m > 0.0 {
                    config.target.min_length_m
                } else {
                    derived.min_length_m
                },
                ..derived
            },
            LimitSource::Config => Self {
                max_height_m: config.ground.max_height_m,
                min_length_m: config.target.min_length_m,
                stack_span_m: None,
                ..derived
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turtlebot4_limits_on_both_sensors() {
        let robot = RobotModel::turtlebot4();
        let mut cube = Config::paper(Sensor::Cube1);
        cube.ground.remove_m = 0.05;
        assert!((working_range_m(&cube) - 2.7).abs() < 1e-12);
        let l = Limits::derived(&cube, &robot);
        // 0.349 + 3 · 0.015; min(0.342, 0.349 − 0.05) − 0.045.
        assert!((l.max_height_m.unwrap() - 0.394).abs() < 1e-9, "{l:?}");
        assert!((l.cut_band_m - 0.045).abs() < 1e-12);
        assert!((l.min_length_m - 0.254).abs() < 1e-9, "{l:?}");
        assert!((l.cut_radius_m - 0.0854).abs() < 1e-3, "{l:?}");
        let cam = Config::paper(Sensor::D435i);
        assert!((working_range_m(&cam) - 2.5).abs() < 1e-12);
        // 2.5² · 0.08 / (425 · 0.05) = 0.0235 m: 23 mm at 2.5 m, as docs/sensors.md gives.
        let sigma = sensor_sigma_m(Sensor::D435i, 2.5);
        assert!((sigma - 0.02353).abs() < 1e-4, "{sigma}");
        let l = Limits::derived(&cam, &robot);
        assert!((l.max_height_m.unwrap() - (0.349 + 3.0 * sigma)).abs() < 1e-9);
        assert!((l.min_length_m - (0.329 - 3.0 * sigma)).abs() < 1e-9);
    }

    #[test]
    fn configured_values_override_or_stand() {
        let robot = RobotModel::turtlebot4();
        let mut c = Config::paper(Sensor::D435i);
        let paper = Limits::from_config(&c, &robot);
        assert_eq!((paper.max_height_m, paper.min_length_m), (None, 0.0));
        c.target.limits = LimitSource::Robot;
        assert_eq!(Limits::from_config(&c, &robot), Limits::derived(&c, &robot));
        c.ground.max_height_m = Some(0.5);
        c.target.min_length_m = 0.3;
        c.ground.cut_band_m = Some(0.1);
        let l = Limits::from_config(&c, &robot);
        assert_eq!((l.max_height_m, l.min_length_m), (Some(0.5), 0.3));
        assert_eq!(l.cut_band_m, 0.1);
        assert_eq!(l.cut_radius_m, Limits::derived(&c, &robot).cut_radius_m);
    }
}
