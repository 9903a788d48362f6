//! The PCA bounding box of a cluster (paper section 3.1, `get_bounding_box`, after Dimitrov et al.).
//!
//! Takes a cluster's points; gives an [`OrientedBox`]: axes are the eigenvectors of the points'
//! covariance (f64, nalgebra's `SymmetricEigen`), edges the extents of the points along them, the
//! centre the middle of those extents (not the centroid). Edges are sorted l1 ≥ l2 ≥ l3 with the axes
//! in the same order; the axes form a right-handed frame.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::OrientedBox;

/// The PCA box of `points`; `None` for an empty slice.
///
/// One point gives a box of zero edges at that point.
pub fn fit_box(points: &[[f32; 3]]) -> Option<OrientedBox> {
    if points.is_empty() {
        return None;
    }
    let v = |p: &[f32; 3]| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
    let n = points.len() as f64;
    let mean = points.iter().map(v).sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let q = v(p) - mean;
        cov += q * q.transpose();
    }
    cov /= n;
    let eig = SymmetricEigen::new(cov);
    let axes = eig.eigenvectors;
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in points {
        let local = axes.tr_mul(&(v(p) - mean));
        lo = lo.inf(&local);
        hi = hi.sup(&local);
    }
    let extent = hi - lo;
    let centre = mean + axes * ((lo + hi) / 2.0);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| extent[b].total_cmp(&extent[a]));
    let mut sorted = Matrix3::from_columns(&[
        axes.column(order[0]).into_owned(),
        axes.column(order[1]).into_owned(),
        axes.column(order[2]).into_owned(),
    ]);
    if sorted.determinant() < 0.0 {
        let flipped = -sorted.column(2);
        sorted.set_column(2, &flipped);
    }
    if !centre.iter().all(|c| c.is_finite()) {
        return None;
    }
    Some(OrientedBox {
        center: centre,
        axes: sorted,
        edges_m: [extent[order[0]], extent[order[1]], extent[order[2]]],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::features::box_features;
    use nalgebra::{Rotation3, Vector3};
    use proptest::prelude::*;

    /// Points on the surface of an axis-aligned box centred at `c`.
    fn box_surface(size: [f64; 3], c: Vector3<f64>, per_edge: usize) -> Vec<Vector3<f64>> {
        let mut out = Vec::new();
        let t = |k: usize| k as f64 / (per_edge - 1) as f64 - 0.5;
        for axis in 0..3 {
            let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
            for side in [-0.5, 0.5] {
                for i in 0..per_edge {
                    for j in 0..per_edge {
                        let mut p = Vector3::zeros();
                        p[axis] = side * size[axis];
                        p[u] = t(i) * size[u];
                        p[w] = t(j) * size[w];
                        out.push(c + p);
                    }
                }
            }
        }
        out
    }

    fn to_f32(points: &[Vector3<f64>]) -> Vec<[f32; 3]> {
        points
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect()
    }

    #[test]
    fn empty_and_single_point() {
        assert!(fit_box(&[]).is_none());
        let b = fit_box(&[[1.0, 2.0, 3.0]]).unwrap();
        assert_eq!(b.edges_m, [0.0; 3]);
        assert!((b.center - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-12);
    }

    #[test]
    fn collinear_points_give_one_edge() {
        let pts: Vec<[f32; 3]> = (0..11).map(|i| [i as f32 * 0.1, 0.0, 0.0]).collect();
        let b = fit_box(&pts).unwrap();
        assert!(
            (b.edges_m[0] - 1.0).abs() < 1e-6 && b.edges_m[1] < 1e-9,
            "{b:?}"
        );
        assert!((b.center - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-6);
        assert!(b.axes.column(0).x.abs() > 0.999_999);
    }

    #[test]
    fn paper_box_gives_the_paper_features() {
        // Rotated and shifted; the centre is the box centre even with uneven point density.
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let c = Vector3::new(0.4, 0.3, 1.5);
        let mut pts = box_surface([0.39, 0.33, 0.21], Vector3::zeros(), 25);
        pts.extend(
            box_surface([0.39, 0.33, 0.21], Vector3::zeros(), 25)
                .iter()
                .filter(|p| p.x > 0.1),
        );
        let pts: Vec<_> = pts.iter().map(|p| r * p + c).collect();
        let b = fit_box(&to_f32(&pts)).unwrap();
        let f = box_features(b.edges_m);
        let paper = [0.39, 0.33, 0.21, 0.005, 0.13, 0.08, 0.07];
        for (a, p) in f.iter().zip(paper) {
            assert!((a - p).abs() <= 0.002, "{f:?}");
        }
        assert!((b.center - c).norm() < 1e-4, "{}", b.center);
        // Axes orthonormal, right-handed, l1 along the rotated x.
        assert!((b.axes.transpose() * b.axes - Matrix3::identity()).norm() < 1e-9);
        assert!((b.axes.determinant() - 1.0).abs() < 1e-9);
        assert!(b.axes.column(0).dot(&(r * Vector3::x())).abs() > 0.999);
    }

    fn extents_close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-4 * (1.0 + y.abs()))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Box extents do not change under a rigid motion or a shuffle, for clouds whose covariance
        /// eigenvalues differ by at least 10 % (else the axes are undefined).
        #[test]
        fn extents_invariant_under_rigid_motion_and_order(
            sx in 0.2f64..2.0, ry in 0.3f64..0.8, rz in 0.3f64..0.8,
            roll in -3.1f64..3.1, pitch in -1.5f64..1.5, yaw in -3.1f64..3.1,
            t in proptest::array::uniform3(-5.0f64..5.0),
            seed in 0u64..1000,
        ) {
            let size = [sx, sx * ry, sx * ry * rz];
            let pts = box_surface(size, Vector3::zeros(), 9);
            // Eigenvalue gaps: a box surface's covariance along each axis grows with its edge; the
            // ratios above keep consecutive edges ≥ 20 % apart, so eigenvalues differ by > 10 %.
            let cov_eig = {
                let n = pts.len() as f64;
                let m = pts.iter().sum::<Vector3<f64>>() / n;
                let c = pts.iter().fold(Matrix3::zeros(), |c, p| c + (p - m) * (p - m).transpose()) / n;
                let mut e: Vec<f64> = SymmetricEigen::new(c).eigenvalues.iter().copied().collect();
                e.sort_by(f64::total_cmp);
                e
            };
            prop_assume!(cov_eig[1] >= 1.1 * cov_eig[0] && cov_eig[2] >= 1.1 * cov_eig[1]);
            let base = fit_box(&to_f32(&pts)).unwrap();
            let r = Rotation3::from_euler_angles(roll, pitch, yaw);
            let tv = Vector3::from(t);
            let mut moved: Vec<_> = pts.iter().map(|p| r * p + tv).collect();
            // A deterministic shuffle from the seed.
            let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
            for i in (1..moved.len()).rev() {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                moved.swap(i, (s >> 33) as usize % (i + 1));
            }
            let b = fit_box(&to_f32(&moved)).unwrap();
            prop_assert!(extents_close(b.edges_m, base.edges_m), "{:?} vs {:?}", b.edges_m, base.edges_m);
            prop_assert!(extents_close(base.edges_m, size), "{:?} vs {:?}", base.edges_m, size);
            prop_assert!((b.center - tv).norm() < 1e-4);
        }
    }
}
