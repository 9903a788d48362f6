//! Shapes for evaluation and plots: the estimated star-convex contour from a track's radii, the true
//! footprint posed in the floor frame, their IoU and the footprint's radius along a ray.
//!
//! The tracker estimates radii `r_i` at N body angles `θ_i = 2πi/N` (docs/tracker.md, "State"). Between
//! them the contour is interpolated periodically, by one of:
//! - [`ContourInterpolation::Gp`] (default): the GP posterior mean with the paper's kernel
//!   (σ_f = 0.01 m, l = π/6, σ_r = 0.005 m, nugget σ_n = 0.001 m), `r(θ) = m + k(θ,Θ) K⁻¹ (r − m)`,
//!   with the constant mean m the radii's average, computed by the tracker's own [`Gp`]. This is the
//!   tracker's extent model when its prior mean is (near) constant, as it is for the round TurtleBot;
//!   the tracker's exact prior mean is not in tracks.csv, hence the average.
//! - [`ContourInterpolation::PeriodicCubic`]: a periodic cubic spline through the radii, kernel-free.
//!
//! Negative interpolated radii are clamped to 0. Polygon clipping is geo's `BooleanOps` (i_overlay).

use std::f64::consts::TAU;

use geo::{Area, BooleanOps, Coord, LineString, Polygon};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::config::KernelDerivative;
use crate::track::gp::{Gp, MeanShape};

/// How the contour is interpolated between the tracker's test angles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContourInterpolation {
    /// GP posterior mean with this kernel (see the module docs).
    Gp {
        sigma_f_m: f64,
        length_rad: f64,
        sigma_r_m: f64,
        sigma_n_m: f64,
    },
    /// Periodic cubic spline.
    PeriodicCubic,
}

impl Default for ContourInterpolation {
    /// The GP with the paper's kernel (section 3.2).
    fn default() -> Self {
        ContourInterpolation::Gp {
            sigma_f_m: 0.01,
            length_rad: std::f64::consts::PI / 6.0,
            sigma_r_m: 0.005,
            sigma_n_m: 0.001,
        }
    }
}

/// The radii at `samples` body angles `2πj/samples`, interpolated from `radii_m` at `2πi/N`; `None`
/// when there are no radii, `samples` is 0, a radius is not finite or the GP system is singular.
/// To interpolate many frames, build a [`ContourInterpolator`] once.
pub fn interpolate_radii(
    radii_m: &[f64],
    method: ContourInterpolation,
    samples: usize,
) -> Option<Vec<f64>> {
    ContourInterpolator::new(method, radii_m.len(), samples)?.radii(radii_m)
}

/// The estimated contour in the floor frame: `samples` vertices at directions `ψ + 2πj/samples`
/// around `(x, y)`, counter-clockwise.
pub fn contour_polygon(
    center_m: [f64; 2],
    psi_rad: f64,
    radii_m: &[f64],
    method: ContourInterpolation,
    samples: usize,
) -> Option<Vec<[f64; 2]>> {
    ContourInterpolator::new(method, radii_m.len(), samples)?.polygon(center_m, psi_rad, radii_m)
}

/// Both interpolations are linear in the radii, so one `samples × N` matrix, built once, maps a
/// frame's N radii to the dense contour.
#[derive(Debug, Clone)]
pub struct ContourInterpolator {
    weights: DMatrix<f64>,
    /// `(cos, sin)` of the body angles `2πj/samples`.
    directions: Vec<(f64, f64)>,
}

impl ContourInterpolator {
    /// The map for N radii and `samples` dense angles; `None` when either is 0 or the GP system is
    /// singular.
    pub fn new(method: ContourInterpolation, n: usize, samples: usize) -> Option<Self> {
        if n == 0 || samples == 0 {
            return None;
        }
        let mut weights = DMatrix::zeros(samples, n);
        let mut unit = vec![0.0; n];
        for k in 0..n {
            unit.fill(0.0);
            unit[k] = 1.0;
            let column = interpolate_linear(&unit, method, samples)?;
            weights.set_column(k, &DVector::from_vec(column));
        }
        let directions = (0..samples)
            .map(|j| {
                let (s, c) = (TAU * j as f64 / samples as f64).sin_cos();
                (c, s)
            })
            .collect();
        Some(Self {
            weights,
            directions,
        })
    }

    /// The dense radii, clamped at 0; `None` when `radii_m` has the wrong length or a non-finite value.
    pub fn radii(&self, radii_m: &[f64]) -> Option<Vec<f64>> {
        if radii_m.len() != self.weights.ncols() || !radii_m.iter().all(|r| r.is_finite()) {
            return None;
        }
        let f = DVector::from_column_slice(radii_m);
        Some((&self.weights * f).iter().map(|r| r.max(0.0)).collect())
    }

    /// The contour polygon at `(x, y)` with body angle 0 along `ψ` (see [`contour_polygon`]).
    pub fn polygon(
        &self,
        center_m: [f64; 2],
        psi_rad: f64,
        radii_m: &[f64],
    ) -> Option<Vec<[f64; 2]>> {
        let r = self.radii(radii_m)?;
        let (s, c) = psi_rad.sin_cos();
        Some(
            r.iter()
                .zip(&self.directions)
                .map(|(r, (dc, ds))| {
                    let (ux, uy) = (c * dc - s * ds, s * dc + c * ds);
                    [center_m[0] + r * ux, center_m[1] + r * uy]
                })
                .collect(),
        )
    }
}

/// The interpolation itself, unclamped (linear in `radii_m`).
fn interpolate_linear(
    radii_m: &[f64],
    method: ContourInterpolation,
    samples: usize,
) -> Option<Vec<f64>> {
    let n = radii_m.len();
    let angle = |j: usize| TAU * j as f64 / samples as f64;
    match method {
        ContourInterpolation::Gp {
            sigma_f_m,
            length_rad,
            sigma_r_m,
            sigma_n_m,
        } => {
            // The tracker's own GP, with the radii's average as its constant prior mean.
            let mean = MeanShape::Circle {
                radius_m: radii_m.iter().sum::<f64>() / n as f64,
            };
            // The derivative option only matters for the filter's Jacobian, not for r(θ).
            let gp = Gp::new(
                n,
                sigma_f_m,
                sigma_r_m,
                sigma_n_m,
                length_rad,
                KernelDerivative::Exact,
                mean,
            )
            .ok()?;
            Some((0..samples).map(|j| gp.radius(angle(j), radii_m)).collect())
        }
        ContourInterpolation::PeriodicCubic => {
            let m = periodic_spline_moments(radii_m)?;
            let h = TAU / n as f64;
            Some(
                (0..samples)
                    .map(|j| {
                        let x = angle(j) / h;
                        let i = (x.floor() as usize).min(n - 1);
                        let t = x - i as f64;
                        let (f0, f1) = (radii_m[i], radii_m[(i + 1) % n]);
                        let (m0, m1) = (m[i], m[(i + 1) % n]);
                        let u = 1.0 - t;
                        u * f0
                            + t * f1
                            + h * h / 6.0 * ((u * u * u - u) * m0 + (t * t * t - t) * m1)
                    })
                    .collect(),
            )
        }
    }
}

/// Second derivatives of the periodic cubic spline through equally spaced `f`:
/// `M_{i−1} + 4 M_i + M_{i+1} = 6/h² (f_{i+1} − 2 f_i + f_{i−1})`, cyclic.
fn periodic_spline_moments(f: &[f64]) -> Option<Vec<f64>> {
    let n = f.len();
    if n < 3 {
        return Some(vec![0.0; n]);
    }
    let h = TAU / n as f64;
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut b = DVector::<f64>::zeros(n);
    for i in 0..n {
        let (prev, next) = ((i + n - 1) % n, (i + 1) % n);
        a[(i, prev)] += 1.0;
        a[(i, i)] += 4.0;
        a[(i, next)] += 1.0;
        b[i] = 6.0 / (h * h) * (f[next] - 2.0 * f[i] + f[prev]);
    }
    let m = a.lu().solve(&b)?;
    Some(m.iter().copied().collect())
}

/// A body-frame polygon (e.g. `RobotModel::footprint`) posed at `(x, y, heading)` in the floor frame.
pub fn posed_polygon(body: &[[f64; 2]], center_m: [f64; 2], heading_rad: f64) -> Vec<[f64; 2]> {
    let (s, c) = heading_rad.sin_cos();
    body.iter()
        .map(|p| {
            [
                center_m[0] + c * p[0] - s * p[1],
                center_m[1] + s * p[0] + c * p[1],
            ]
        })
        .collect()
}

/// Intersection over union of two simple polygons (vertex lists, either orientation); 0 when the
/// union has no area.
pub fn iou(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let (pa, pb) = (to_geo(a), to_geo(b));
    let inter = pa.intersection(&pb).unsigned_area();
    // Inclusion–exclusion: one clipping operation instead of two.
    let union = pa.unsigned_area() + pb.unsigned_area() - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// The area of a simple polygon.
pub fn polygon_area_m2(p: &[[f64; 2]]) -> f64 {
    to_geo(p).unsigned_area()
}

fn to_geo(p: &[[f64; 2]]) -> Polygon<f64> {
    Polygon::new(
        LineString::from(
            p.iter()
                .map(|q| Coord { x: q[0], y: q[1] })
                .collect::<Vec<_>>(),
        ),
        vec![],
    )
}

/// The distance from the origin to a polygon's boundary along the direction `angle_rad`: the farthest
/// crossing, which is the radius for a star-convex polygon about the origin; `None` when the ray misses.
pub fn radius_along(polygon: &[[f64; 2]], angle_rad: f64) -> Option<f64> {
    let d = [angle_rad.cos(), angle_rad.sin()];
    let n = polygon.len();
    let mut best: Option<f64> = None;
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        let e = [b[0] - a[0], b[1] - a[1]];
        // Solve t d = a + s e: cross products give t and s.
        let denom = d[0] * e[1] - d[1] * e[0];
        if denom.abs() < 1e-15 {
            continue;
        }
        let t = (a[0] * e[1] - a[1] * e[0]) / denom;
        let s = (a[0] * d[1] - a[1] * d[0]) / denom;
        if t >= 0.0 && (-1e-12..=1.0 + 1e-12).contains(&s) {
            best = Some(best.map_or(t, |b: f64| b.max(t)));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(center: [f64; 2], r: f64, n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|k| {
                let a = TAU * k as f64 / n as f64;
                [center[0] + r * a.cos(), center[1] + r * a.sin()]
            })
            .collect()
    }

    #[test]
    fn edge_cases() {
        assert!(interpolate_radii(&[], ContourInterpolation::default(), 10).is_none());
        assert!(interpolate_radii(&[0.1], ContourInterpolation::default(), 0).is_none());
        assert!(interpolate_radii(&[f64::NAN], ContourInterpolation::PeriodicCubic, 4).is_none());
        let one = interpolate_radii(&[0.2], ContourInterpolation::PeriodicCubic, 5).unwrap();
        assert!(one.iter().all(|r| (r - 0.2).abs() < 1e-12));
        assert_eq!(iou(&[], &circle([0.0, 0.0], 1.0, 16)), 0.0);
        assert!(radius_along(&[], 0.0).is_none());
    }

    #[test]
    fn constant_radii_interpolate_to_a_circle() {
        for method in [
            ContourInterpolation::default(),
            ContourInterpolation::PeriodicCubic,
        ] {
            let r = interpolate_radii(&[0.17; 10], method, 360).unwrap();
            assert!(r.iter().all(|x| (x - 0.17).abs() < 1e-9), "{method:?}");
        }
    }

    #[test]
    fn spline_passes_through_the_radii_and_follows_a_smooth_shape() {
        let truth = |t: f64| 0.2 + 0.02 * t.cos() + 0.01 * (2.0 * t).sin();
        let radii: Vec<f64> = (0..10).map(|i| truth(TAU * i as f64 / 10.0)).collect();
        let dense = interpolate_radii(&radii, ContourInterpolation::PeriodicCubic, 40).unwrap();
        for (i, r) in radii.iter().enumerate() {
            assert!((dense[4 * i] - r).abs() < 1e-12);
        }
        for (j, r) in dense.iter().enumerate() {
            assert!((r - truth(TAU * j as f64 / 40.0)).abs() < 5e-4, "{j}");
        }
        // The GP's nugget shrinks the deviations by about σ_n²/σ_f² ≈ 1 %.
        let gp = interpolate_radii(&radii, ContourInterpolation::default(), 40).unwrap();
        for (j, r) in gp.iter().enumerate() {
            assert!((r - truth(TAU * j as f64 / 40.0)).abs() < 2e-3, "{j} {r}");
        }
    }

    #[test]
    fn iou_of_offset_circles_matches_the_lens_area() {
        let (r, d) = (0.17_f64, 0.1_f64);
        let lens = 2.0 * r * r * (d / (2.0 * r)).acos() - d / 2.0 * (4.0 * r * r - d * d).sqrt();
        let expected = lens / (2.0 * std::f64::consts::PI * r * r - lens);
        let got = iou(&circle([0.0, 0.0], r, 720), &circle([d, 0.0], r, 720));
        assert!((got - expected).abs() < 1e-4, "{got} vs {expected}");
        assert!((iou(&circle([0.0, 0.0], r, 64), &circle([0.0, 0.0], r, 64)) - 1.0).abs() < 1e-9);
        assert_eq!(
            iou(&circle([0.0, 0.0], r, 64), &circle([1.0, 0.0], r, 64)),
            0.0
        );
    }

    #[test]
    fn radius_along_a_square_and_a_posed_polygon() {
        let sq = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
        assert!((radius_along(&sq, 0.0).unwrap() - 1.0).abs() < 1e-12);
        assert!((radius_along(&sq, TAU / 8.0).unwrap() - 2f64.sqrt()).abs() < 1e-12);
        let posed = posed_polygon(&[[1.0, 0.0]], [2.0, 3.0], std::f64::consts::FRAC_PI_2);
        assert!((posed[0][0] - 2.0).abs() < 1e-12 && (posed[0][1] - 4.0).abs() < 1e-12);
        assert!((polygon_area_m2(&sq) - 4.0).abs() < 1e-12);
    }
}
