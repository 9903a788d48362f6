//! The ground plane (paper Algorithm 1, initialisation) and per-frame ground removal.
//!
//! Initialisation takes the first cloud and the [`GroundConfig`]: keep the points with
//! `|a x + b y + c z + d| ≤ γ0` of the normalised initial plane (d included: the paper's Algorithm 1
//! writes `|[a, b, c]·p|`, which would put the Cube's floor at z = −1 on the edge of the band), voxel
//! downsample them (size α), then RANSAC: MAX_ITER hypotheses, each the least-squares plane through n
//! random points, scored by the points within γ1; the best is refitted on all its inliers
//! (`ground.refit_iterations` times, each on the previous fit's inliers; once in the paper). The sampler
//! is a ChaCha8 generator seeded from the config, so a fit is exactly reproducible. Per frame, points
//! within γ2 of the fitted plane are ground.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::voxel::voxel_downsample;
use crate::config::GroundConfig;
use crate::geometry::Plane;

/// Why no ground plane could be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GroundError {
    /// Too few points for a plane hypothesis.
    #[error(
        "ground plane: {available} point(s) after the initial band (γ0) and voxel downsampling (α), \
         need at least {needed} (ground.sample_size); check ground.initial_plane and ground.init_band_m"
    )]
    TooFewPoints { available: usize, needed: usize },
    /// The candidate ground points all lie on one line (or one point): no plane is defined.
    #[error(
        "ground plane: the {points} candidate ground points are collinear, no plane is defined"
    )]
    Collinear { points: usize },
}

/// The result of the initialisation.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundFit {
    /// The fitted plane, its normal turned towards the sensor (origin on the positive side).
    pub plane: Plane,
    /// Points of the cloud within γ0 of the initial plane.
    pub band_points: usize,
    /// Voxel centroids fed to RANSAC.
    pub voxels: usize,
    /// Voxel centroids within γ1 of the fitted plane.
    pub inliers: usize,
}

/// Fits the ground plane of one cloud (paper Algorithm 1, initialisation).
pub fn fit_ground_plane(
    points: &[[f32; 3]],
    config: &GroundConfig,
) -> Result<GroundFit, GroundError> {
    let initial =
        Plane::from_coefficients(config.initial_plane).ok_or(GroundError::TooFewPoints {
            available: 0,
            needed: config.sample_size.max(3),
        })?;
    let band = select_band(points, &initial, config.init_band_m);
    let voxels = voxel_downsample(&band, config.voxel_m);
    let (plane, _) = ransac_plane(
        &voxels,
        config.sample_size,
        config.max_iterations,
        config.inlier_m,
        config.seed,
    )?;
    // `ransac_plane` refitted once (the paper); refit the rest of `ground.refit_iterations`.
    let (plane, inliers) = refine_plane(
        &voxels,
        plane,
        config.inlier_m,
        config.refit_iterations.saturating_sub(1),
    );
    Ok(GroundFit {
        plane: plane.facing_origin(),
        band_points: band.len(),
        voxels: voxels.len(),
        inliers,
    })
}

/// The points within `band_m` of `plane` (signed distance with the offset d), as f64.
pub fn select_band(points: &[[f32; 3]], plane: &Plane, band_m: f64) -> Vec<Vector3<f64>> {
    points
        .iter()
        .map(|p| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
        .filter(|p| plane.signed_distance(p).abs() <= band_m)
        .collect()
}

/// The least-squares plane through `points` (normal: the covariance eigenvector of the smallest
/// eigenvalue); `None` for fewer than 3 points or collinear points.
pub fn fit_plane_lsq(points: &[Vector3<f64>]) -> Option<Plane> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let q = p - mean;
        cov += q * q.transpose();
    }
    let eig = SymmetricEigen::new(cov / n);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let (smallest, middle, largest) = (
        eig.eigenvalues[order[0]],
        eig.eigenvalues[order[1]],
        eig.eigenvalues[order[2]],
    );
    // Collinear (or coincident) points: the second spread vanishes next to the first.
    if !(largest > 0.0 && middle > 1e-12 * largest && smallest.is_finite()) {
        return None;
    }
    let normal = eig.eigenvectors.column(order[0]).into_owned();
    Plane::from_coefficients([normal.x, normal.y, normal.z, -normal.dot(&mean)])
}

/// RANSAC: `max_iterations` hypotheses, each the least-squares plane through `sample_size` distinct
/// random points, scored by the number of points within `inlier_m`; the best (the first on ties) is
/// refitted on all its inliers. Returns the plane and the refitted plane's inlier count.
///
/// Hypotheses from collinear samples are skipped. Errors when there are fewer than `sample_size`
/// (at least 3) points, or when all points are collinear.
pub fn ransac_plane(
    points: &[Vector3<f64>],
    sample_size: usize,
    max_iterations: usize,
    inlier_m: f64,
    seed: u64,
) -> Result<(Plane, usize), GroundError> {
    let needed = sample_size.max(3);
    if points.len() < needed {
        return Err(GroundError::TooFewPoints {
            available: points.len(),
            needed,
        });
    }
    if fit_plane_lsq(points).is_none() {
        return Err(GroundError::Collinear {
            points: points.len(),
        });
    }
    let count_inliers = |plane: &Plane| {
        points
            .iter()
            .filter(|p| plane.signed_distance(p).abs() <= inlier_m)
            .count()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut indices: Vec<usize> = Vec::with_capacity(needed);
    let mut sample: Vec<Vector3<f64>> = Vec::with_capacity(needed);
    let mut best: Option<(Plane, usize)> = None;
    for _ in 0..max_iterations {
        // Distinct indices by rejection: n ≪ the number of points in practice; when they are close,
        // rejection still ends because at least `needed` distinct indices exist.
        indices.clear();
        while indices.len() < needed {
            let i = rng.random_range(0..points.len());
            if !indices.contains(&i) {
                indices.push(i);
            }
        }
        sample.clear();
        sample.extend(indices.iter().map(|&i| points[i]));
        let Some(plane) = fit_plane_lsq(&sample) else {
            continue;
        };
        let score = count_inliers(&plane);
        if best.is_none_or(|(_, s)| score > s) {
            best = Some((plane, score));
        }
    }
    // Every sample collinear while the whole set is not: fall back to the least-squares plane of all.
    let hypothesis = match best {
        Some((plane, _)) => plane,
        None => fit_plane_lsq(points).ok_or(GroundError::Collinear {
            points: points.len(),
        })?,
    };
    let inliers: Vec<Vector3<f64>> = points
        .iter()
        .filter(|p| hypothesis.signed_distance(p).abs() <= inlier_m)
        .copied()
        .collect();
    let plane = fit_plane_lsq(&inliers).unwrap_or(hypothesis);
    Ok((plane, count_inliers(&plane)))
}

/// Refits `plane` on its inliers (within `inlier_m`) up to `iterations` times, stopping early when the
/// inlier set no longer grows; a refit with fewer than 3 (or collinear) inliers keeps the previous
/// plane. Returns the plane and its inlier count.
pub fn refine_plane(
    points: &[Vector3<f64>],
    mut plane: Plane,
    inlier_m: f64,
    iterations: usize,
) -> (Plane, usize) {
    let inliers_of = |plane: &Plane| -> Vec<Vector3<f64>> {
        points
            .iter()
            .filter(|p| plane.signed_distance(p).abs() <= inlier_m)
            .copied()
            .collect()
    };
    let mut inliers = inliers_of(&plane);
    for _ in 0..iterations {
        let Some(next) = fit_plane_lsq(&inliers) else {
            break;
        };
        let next_inliers = inliers_of(&next);
        if next_inliers.len() < inliers.len() {
            break;
        }
        let grew = next_inliers.len() > inliers.len();
        plane = next;
        inliers = next_inliers;
        if !grew {
            break;
        }
    }
    (plane, inliers.len())
}

/// True when `p` is ground: within `remove_m` of the plane (paper Algorithm 1, γ2).
#[inline]
pub fn is_ground(plane: &Plane, remove_m: f64, p: &[f32; 3]) -> bool {
    height_above(plane, p).abs() <= remove_m
}

/// The signed distance of `p` from the plane: its height above the floor for a plane whose normal
/// faces the sensor.
#[inline]
pub fn height_above(plane: &Plane, p: &[f32; 3]) -> f64 {
    plane.normal.x * f64::from(p[0])
        + plane.normal.y * f64::from(p[1])
        + plane.normal.z * f64::from(p[2])
        + plane.d
}

/// Appends to `out` the points of `points` that are not ground, in their order.
pub fn remove_ground(points: &[[f32; 3]], plane: &Plane, remove_m: f64, out: &mut Vec<[f32; 3]>) {
    out.extend(points.iter().filter(|p| !is_ground(plane, remove_m, p)));
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    fn plane_points(
        plane: &Plane,
        n: usize,
        outlier_fraction: f64,
        noise_m: f64,
        seed: u64,
    ) -> Vec<Vector3<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Two directions in the plane.
        let a = plane.normal.cross(&Vector3::new(0.3, 0.5, 0.8)).normalize();
        let b = plane.normal.cross(&a);
        let origin = -plane.normal * plane.d;
        (0..n)
            .map(|_| {
                if rng.random::<f64>() < outlier_fraction {
                    Vector3::new(
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                    )
                } else {
                    origin
                        + a * rng.random_range(-3.0..3.0)
                        + b * rng.random_range(-3.0..3.0)
                        + plane.normal * rng.random_range(-noise_m..=noise_m)
                }
            })
            .collect()
    }

    fn assert_same_plane(got: &Plane, want: &Plane) {
        let (g, w) = (got.facing_origin(), want.facing_origin());
        let angle = g.normal.dot(&w.normal).clamp(-1.0, 1.0).acos();
        assert!(
            angle < 0.01,
            "normal off by {angle} rad: {got:?} vs {want:?}"
        );
        assert!((g.d - w.d).abs() < 0.005, "{got:?} vs {want:?}");
    }

    #[test]
    fn too_few_points_is_an_error() {
        let pts = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0)];
        assert_eq!(
            ransac_plane(&pts, 3, 10, 0.02, 0),
            Err(GroundError::TooFewPoints {
                available: 2,
                needed: 3
            })
        );
        assert!(ransac_plane(&[], 3, 10, 0.02, 0).is_err());
        let four: Vec<_> = (0..4)
            .map(|i| Vector3::new(i as f64, (i * i) as f64, 0.0))
            .collect();
        assert!(matches!(
            ransac_plane(&four, 10, 10, 0.02, 0),
            Err(GroundError::TooFewPoints {
                available: 4,
                needed: 10
            })
        ));
    }

    #[test]
    fn collinear_points_are_an_error() {
        let line: Vec<_> = (0..50)
            .map(|i| Vector3::new(1.0, 2.0, 3.0) + Vector3::new(0.2, -0.1, 0.4) * i as f64)
            .collect();
        assert_eq!(
            ransac_plane(&line, 3, 100, 0.02, 0),
            Err(GroundError::Collinear { points: 50 })
        );
        let same = vec![Vector3::new(1.0, 1.0, 1.0); 20];
        assert!(matches!(
            ransac_plane(&same, 3, 100, 0.02, 0),
            Err(GroundError::Collinear { .. })
        ));
        assert!(fit_plane_lsq(&line).is_none());
    }

    #[test]
    fn lsq_plane_through_three_points() {
        let pts = [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(1.0, 0.0, 1.0),
            Vector3::new(0.0, 1.0, 1.0),
        ];
        let p = fit_plane_lsq(&pts).unwrap();
        assert_same_plane(
            &p,
            &Plane::from_coefficients([0.0, 0.0, 1.0, -1.0]).unwrap(),
        );
    }

    #[test]
    fn ransac_recovers_a_plane_with_half_outliers_at_n3() {
        let truth = Plane::from_coefficients([0.1, 0.95, -0.2, -0.6]).unwrap();
        for seed in 0..5 {
            let pts = plane_points(&truth, 2000, 0.5, 0.005, seed);
            let (plane, inliers) = ransac_plane(&pts, 3, 100, 0.02, seed).unwrap();
            assert_same_plane(&plane, &truth);
            assert!(inliers >= 900, "{inliers}");
        }
    }

    #[test]
    fn ransac_recovers_a_plane_with_a_fifth_outliers_at_n10() {
        let truth = Plane::from_coefficients([0.0, 0.05, 1.0, 1.0]).unwrap();
        for seed in 0..5 {
            let pts = plane_points(&truth, 2000, 0.2, 0.005, 100 + seed);
            let (plane, _) = ransac_plane(&pts, 10, 100, 0.02, seed).unwrap();
            assert_same_plane(&plane, &truth);
        }
    }

    #[test]
    fn ransac_is_reproducible() {
        let truth = Plane::from_coefficients([0.0, 1.0, 0.0, -0.5]).unwrap();
        let pts = plane_points(&truth, 500, 0.4, 0.01, 7);
        let a = ransac_plane(&pts, 3, 50, 0.02, 42).unwrap();
        let b = ransac_plane(&pts, 3, 50, 0.02, 42).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn band_includes_the_offset() {
        // Cube: floor at z = -1; the initial plane [0, 0, 1, 1] with γ0 = 0.5 keeps it, not z = 0.
        let plane = Plane::from_coefficients([0.0, 0.0, 2.0, 2.0]).unwrap();
        let pts = [[0.0, 1.0, -1.0], [0.0, 1.0, 0.0], [3.0, 2.0, -1.4]];
        let band = select_band(&pts, &plane, 0.5);
        assert_eq!(band.len(), 2);
        assert_eq!(band[1], Vector3::new(3.0, 2.0, f64::from(-1.4f32)));
    }

    #[test]
    fn ground_removal_uses_gamma2() {
        let plane = Plane::from_coefficients([0.0, 1.0, 0.0, -0.5]).unwrap();
        let pts = [
            [0.0, 0.5, 1.0],
            [0.0, 0.485, 1.0],
            [0.0, 0.47, 1.0],
            [0.0, 0.3, 1.0],
        ];
        let mut out = Vec::new();
        remove_ground(&pts, &plane, 0.02, &mut out);
        assert_eq!(out, vec![pts[2], pts[3]]);
        out.clear();
        remove_ground(&[], &plane, 0.02, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn fit_ground_plane_on_a_camera_floor() {
        let config = crate::config::Config::preset(crate::config::Sensor::D435i).ground;
        let truth = Plane::from_coefficients([0.0, 1.0, 0.03, -0.48]).unwrap();
        let pts: Vec<[f32; 3]> = plane_points(&truth, 5000, 0.2, 0.005, 3)
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect();
        let fit = fit_ground_plane(&pts, &config).unwrap();
        assert_same_plane(&fit.plane, &truth);
        assert!(fit.plane.d > 0.0);
        assert!(fit.voxels > 100 && fit.voxels <= fit.band_points);
        assert!(matches!(
            fit_ground_plane(&[], &config),
            Err(GroundError::TooFewPoints { .. })
        ));
    }

    #[test]
    fn refine_pulls_a_tilted_plane_onto_the_dominant_one() {
        let truth = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap();
        let points = plane_points(&truth, 2000, 0.3, 0.005, 11);
        // A hypothesis tilted by ~0.4° and offset 5 mm: it holds only part of the inliers.
        let tilted = Plane::from_coefficients([0.007, 0.0, 1.0, 1.005]).unwrap();
        let (once, n_once) = refine_plane(&points, tilted, 0.01, 1);
        let (more, n_more) = refine_plane(&points, tilted, 0.01, 10);
        assert!(n_more >= n_once, "{n_once} {n_more}");
        let err = |p: &Plane| {
            let p = p.facing_origin();
            p.normal.x.abs() + (p.d - 1.0).abs()
        };
        assert!(err(&more) <= err(&once) + 1e-12, "{once:?} {more:?}");
        assert!(err(&more) < 0.002, "{more:?}");
        // Zero refits return the hypothesis and its inlier count.
        let (same, n) = refine_plane(&points, tilted, 0.01, 0);
        assert_eq!(same, tilted);
        assert_eq!(
            n,
            points
                .iter()
                .filter(|p| tilted.signed_distance(p).abs() <= 0.01)
                .count()
        );
    }

    #[test]
    fn height_above_is_the_signed_distance() {
        let plane = Plane::from_coefficients([0.0, -1.0, 0.0, 0.5]).unwrap();
        assert!((height_above(&plane, &[0.0, 0.1, 2.0]) - 0.4).abs() < 1e-6);
        assert!((height_above(&plane, &[0.0, 0.6, 2.0]) + 0.1).abs() < 1e-6);
        assert!(is_ground(&plane, 0.02, &[1.0, 0.49, 3.0]));
    }
}
