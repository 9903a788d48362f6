//! What the tracker knows of a shape it learns, and the body axis of a footprint that is not
//! round (`docs/tracker.md`, "Known and learnt shape").
//!
//! Takes the tracker configuration and the robot description; gives the learnt shape's extent prior
//! ([`LearntShape`]: r̄, σ_f, σ_r from the footprint), the points' principal axis that ψ starts on,
//! and the one relabelling of the body angles by quarter turns on a track's first motion
//! ([`fix_axis_to_motion`], called from [`super::model::predict`]).

use nalgebra::{DMatrix, DVector, Vector2};

use super::model::{Estimate, F0, Model, PSI, VX};
use crate::config::{ShapeKnowledge, TrackerConfig};
use crate::geometry::wrap_angle;
use crate::robot::RobotModel;

/// The extent prior of a shape learnt from the points (`shape = "learn"`), from the robot
/// description's footprint alone: its mean radius r̄, its outer radius R (the farthest point from
/// the body centre) and its inner radius ρ (the nearest edge). Any footprint between those circles
/// has r(θ) ∈ [ρ, R], so the prior's total std √(σ_f² + σ_r²) is the half-width (R − ρ)/2 of that
/// band, shared alike between the shape (σ_f) and the size (σ_r); never below the configured
/// (known-shape) values. A known shape keeps the configured σ_f, σ_r.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LearntShape {
    pub(super) radius_m: f64,
    pub(super) sigma_f_m: f64,
    pub(super) sigma_r_m: f64,
    /// R exceeds ρ by more than 5 %: the footprint has a long axis.
    pub(super) elongated: bool,
}

impl LearntShape {
    pub(super) fn of(config: &TrackerConfig, robot: &RobotModel) -> Self {
        let (outer, inner) = (robot.footprint_radius_m(), robot.footprint_inner_radius_m());
        let elongated = outer > 1.05 * inner;
        if config.shape == ShapeKnowledge::Known {
            return Self {
                radius_m: outer,
                sigma_f_m: config.sigma_f_m,
                sigma_r_m: config.sigma_r_m,
                elongated,
            };
        }
        let each = 0.5 * (outer - inner).max(0.0) / std::f64::consts::SQRT_2;
        Self {
            radius_m: robot.footprint_mean_radius_m(),
            sigma_f_m: each.max(config.sigma_f_m),
            sigma_r_m: each.max(config.sigma_r_m),
            elongated,
        }
    }
}

/// The direction of the points' principal axis (their covariance's major eigenvector), in
/// (−π/2, π/2]; `None` for fewer than two finite points or no dominant direction.
pub(super) fn principal_axis_rad(points: &[Vector2<f64>]) -> Option<f64> {
    let finite: Vec<&Vector2<f64>> = points
        .iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .collect();
    if finite.len() < 2 {
        return None;
    }
    let mean = finite.iter().fold(Vector2::zeros(), |s, p| s + *p) / finite.len() as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in &finite {
        let d = *p - mean;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    // The eigenvalues differ by √((sxx − syy)² + 4 sxy²); no axis when they (nearly) coincide.
    let spread = (sxx - syy).hypot(2.0 * sxy);
    if spread.is_nan() || spread <= 1e-9 * (sxx + syy) {
        return None;
    }
    Some(0.5 * (2.0 * sxy).atan2(sxx - syy))
}

/// The velocity's direction is known to π/8 (half the π/4 margin of a quarter-turn decision) once
/// its std across the motion is below this fraction of the speed.
const AXIS_DIRECTION_STD_RAD: f64 = std::f64::consts::PI / 8.0;

/// On the first motion of a learnt elongated shape, relabels the body angles by the quarter turn
/// k·π/2 that brings ψ nearest the direction of travel (a differential drive moves along its body
/// x axis): ψ += k·π/2 and the radii shift by k·N/4 test angles, so the contour in the floor frame
/// is unchanged; then fixes the labelling (ψ is tracked from there). Waits until the speed reaches
/// the model's `heading_min_speed_mps` and the velocity's direction is known to π/8.
pub(super) fn fix_axis_to_motion(estimate: &mut Estimate, model: &Model) {
    let v = estimate.velocity();
    let speed = v.norm();
    if !(speed >= model.min_speed_mps && speed > 0.0) {
        return;
    }
    let across = Vector2::new(-v.y, v.x) / speed;
    let p_v = estimate.p.fixed_view::<2, 2>(VX, VX);
    let across_var = (across.transpose() * p_v * across)[(0, 0)];
    let across_std = across_var.max(0.0).sqrt();
    if across_std.is_nan() || across_std >= AXIS_DIRECTION_STD_RAD * speed {
        return;
    }
    let travel = v.y.atan2(v.x);
    let quarter = std::f64::consts::FRAC_PI_2;
    let k = (wrap_angle(travel - estimate.x[PSI]) / quarter)
        .round()
        .rem_euclid(4.0) as usize;
    let n = model.gp().len();
    if k != 0 {
        // A whole number of test angles when N k / 4 is; else no relabelling maps the radii, and
        // the extent is reset to the prior below.
        let exact = (k * n).is_multiple_of(4);
        let shift = if exact { k * n / 4 } else { 0 };
        let dim = estimate.x.len();
        // New index j takes old index perm[j]: f'_j = f_{j + shift}.
        let perm: Vec<usize> = (0..dim)
            .map(|j| if j < F0 { j } else { F0 + (j - F0 + shift) % n })
            .collect();
        let mut x = DVector::from_fn(dim, |j, _| estimate.x[perm[j]]);
        let mut p = DMatrix::from_fn(dim, dim, |i, j| estimate.p[(perm[i], perm[j])]);
        x[PSI] = wrap_angle(x[PSI] + k as f64 * quarter);
        // A prior mean the turn does not map onto itself (a rectangle turned by a quarter) no
        // longer describes the relabelled radii: the known outline is seated anew on the motion's
        // axis, radii and their covariance back at the prior.
        let m = model.gp().mean_theta();
        let symmetric = exact && (0..n).all(|i| (m[(i + shift) % n] - m[i]).abs() < 1e-9);
        if !symmetric {
            for i in 0..n {
                x[F0 + i] = m[i];
            }
            for i in F0..dim {
                for j in 0..dim {
                    if j >= F0 || i != j {
                        p[(i, j)] = 0.0;
                        p[(j, i)] = 0.0;
                    }
                }
            }
            p.view_mut((F0, F0), (n, n)).copy_from(model.gp().k_prior());
        }
        estimate.x = x;
        estimate.p = p;
    }
    estimate.axis_fixed = true;
}

#[cfg(test)]
mod tests {
    use super::super::model::{VY, predict};
    use super::*;

    fn box_amr() -> RobotModel {
        RobotModel::from_urdf_str(
            include_str!("../../assets/box_amr.urdf"),
            std::path::Path::new("box_amr.urdf"),
        )
        .unwrap()
    }

    fn learn() -> TrackerConfig {
        TrackerConfig {
            shape: ShapeKnowledge::Learn,
            ..TrackerConfig::default()
        }
    }

    #[test]
    fn a_learnt_shape_derives_its_prior_from_the_footprint_and_a_known_one_keeps_the_config() {
        let robot = box_amr();
        let known = Model::new(&TrackerConfig::default(), &robot).unwrap();
        assert_eq!(known.gp().len(), 10);
        assert!(known.elongated());
        // The known box: the rectangle of its bounds.
        let r0 = known.prior_shape().radius(0.0);
        assert!((r0 - 0.3).abs() < 1e-9, "{r0}");
        let learnt = Model::new(&learn(), &robot).unwrap();
        // N ≥ 4π/l = 24 at l = π/6, a multiple of 4.
        assert_eq!(learnt.gp().len(), 24);
        let circle = learnt.prior_shape().radius(0.3);
        assert!((circle - robot.footprint_mean_radius_m()).abs() < 1e-12);
        assert!((circle - 0.2715).abs() < 1e-3, "{circle}");
        // √(σ_f² + σ_r²) = (R − ρ)/2 = (0.3606 − 0.2)/2.
        let total = learnt.gp().prior_variance().sqrt();
        assert!((total - 0.0803).abs() < 1e-3, "{total}");
        // The round TurtleBot 4 learns with the configured prior: nothing to derive.
        let tb = RobotModel::turtlebot4();
        let tb_learnt = Model::new(&learn(), &tb).unwrap();
        let tb_known = Model::new(&TrackerConfig::default(), &tb).unwrap();
        assert!(!tb_learnt.elongated() && !tb_known.elongated());
        assert!((tb_learnt.gp().prior_variance() - tb_known.gp().prior_variance()).abs() < 1e-12);
        assert!(
            (tb_known.prior_shape().radius(1.0) - tb.footprint_radius_m()).abs() < 1e-12,
            "the known TurtleBot keeps its footprint circle"
        );
    }

    #[test]
    fn psi_starts_on_the_points_long_axis_and_the_first_motion_turns_the_labels() {
        let robot = box_amr();
        let model = Model::new(&learn(), &robot).unwrap();
        let config = learn();
        // A face along the direction 0.4 rad, seen from the origin.
        let (s, c) = 0.4_f64.sin_cos();
        let face: Vec<Vector2<f64>> = (0..21)
            .map(|k| {
                let t = -0.3 + 0.03 * k as f64;
                Vector2::new(2.0 + t * c, 0.5 + t * s)
            })
            .collect();
        let mut e = model.initial_estimate(0.0, &face, &config).unwrap();
        assert!((e.psi() - 0.4).abs() < 1e-9, "{}", e.psi());
        assert!(!e.axis_fixed);
        // Mark the radii to follow them, then drive at 0.4 + π/2 + a little: a quarter turn.
        for i in 0..24 {
            e.x[F0 + i] = 0.2 + 0.001 * i as f64;
        }
        let travel = 0.4 + std::f64::consts::FRAC_PI_2 + 0.1;
        e.x[VX] = 0.2 * travel.cos();
        e.x[VY] = 0.2 * travel.sin();
        for d in [VX, VY] {
            e.p[(d, d)] = 1e-4;
        }
        let contour = |e: &Estimate, j: usize| {
            let a = e.psi() + std::f64::consts::TAU * j as f64 / 24.0;
            Vector2::new(a.cos(), a.sin()) * e.radii()[j]
        };
        let before: Vec<Vector2<f64>> = (0..24).map(|j| contour(&e, j)).collect();
        let p = predict(&e, 0.0, &model).unwrap();
        assert!(p.axis_fixed);
        assert!(
            (p.psi() - (0.4 + std::f64::consts::FRAC_PI_2)).abs() < 1e-9,
            "{}",
            p.psi()
        );
        // The contour in the floor frame is the same points, relabelled by N/4.
        for j in 0..24 {
            assert!(
                (contour(&p, j) - before[(j + 6) % 24]).norm() < 1e-12,
                "{j}"
            );
        }
        // Fixed from then on: reversing keeps the labels.
        let mut back = p.clone();
        back.x[VX] = -back.x[VX];
        back.x[VY] = -back.x[VY];
        assert_eq!(predict(&back, 0.0, &model).unwrap().psi(), back.psi());
        // A velocity known worse than π/8 in direction decides nothing.
        let mut vague = e.clone();
        for d in [VX, VY] {
            vague.p[(d, d)] = 0.01;
        }
        assert!(!predict(&vague, 0.0, &model).unwrap().axis_fixed);
    }

    #[test]
    fn a_known_rectangle_turned_by_a_quarter_is_seated_anew() {
        let robot = box_amr();
        let model = Model::new(&TrackerConfig::default(), &robot).unwrap();
        let config = TrackerConfig::default();
        let face: Vec<Vector2<f64>> = (0..11)
            .map(|k| Vector2::new(2.0, -0.2 + 0.04 * k as f64))
            .collect();
        let mut e = model.initial_estimate(0.0, &face, &config).unwrap();
        // Along y: the long axis (body x) there.
        assert!((e.psi().abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        e.x[F0] += 0.05;
        // Driving along x: a quarter turn from ψ, which N = 10 cannot relabel.
        e.x[VX] = 0.2;
        e.p[(VX, VX)] = 1e-4;
        e.p[(VY, VY)] = 1e-4;
        let p = predict(&e, 0.0, &model).unwrap();
        assert!(p.psi().abs() < 1e-9, "{}", p.psi());
        let m = model.gp().mean_theta();
        for i in 0..10 {
            assert!((p.radii()[i] - m[i]).abs() < 1e-12);
        }
    }
}
