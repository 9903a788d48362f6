//! Voxel downsampling (paper Algorithm 1, initialisation: `voxel_down_sample(P, α)`).
//!
//! Takes points and a voxel size α in metres; gives one point per occupied voxel, the centroid of the
//! points in it (as Open3D's `voxel_down_sample` does), sorted by voxel index so the result does not
//! depend on the input order beyond the summation order inside a voxel.

use nalgebra::Vector3;

/// The centroids of the occupied voxels of side `voxel_m`, sorted by voxel index (x, then y, then z).
///
/// Returns an empty list for an empty input or a voxel size that is not a positive finite number.
pub fn voxel_downsample(points: &[Vector3<f64>], voxel_m: f64) -> Vec<Vector3<f64>> {
    if points.is_empty() || !(voxel_m.is_finite() && voxel_m > 0.0) {
        return Vec::new();
    }
    // Voxel indices relative to the lower corner; `as i64` saturates, so far-out points cannot
    // overflow (they share the outermost voxel only beyond 9e18 voxels).
    let lo = points
        .iter()
        .fold(Vector3::repeat(f64::INFINITY), |m, p| m.inf(p));
    let mut keyed: Vec<([i64; 3], usize)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let k = (p - lo) / voxel_m;
            (
                [k.x.floor() as i64, k.y.floor() as i64, k.z.floor() as i64],
                i,
            )
        })
        .collect();
    keyed.sort_unstable();
    let mut out = Vec::new();
    let mut start = 0;
    while start < keyed.len() {
        let key = keyed[start].0;
        let mut end = start;
        let mut sum = Vector3::zeros();
        while end < keyed.len() && keyed[end].0 == key {
            sum += points[keyed[end].1];
            end += 1;
        }
        out.push(sum / (end - start) as f64);
        start = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_and_bad_sizes_give_nothing() {
        assert!(voxel_downsample(&[], 0.1).is_empty());
        let p = [Vector3::new(1.0, 2.0, 3.0)];
        assert!(voxel_downsample(&p, 0.0).is_empty());
        assert!(voxel_downsample(&p, f64::NAN).is_empty());
    }

    #[test]
    fn one_point_is_its_own_centroid() {
        let p = [Vector3::new(1.0, -2.0, 3.0)];
        assert_eq!(voxel_downsample(&p, 0.1), vec![p[0]]);
    }

    #[test]
    fn one_voxel_gives_the_centroid() {
        let p = [
            Vector3::new(0.01, 0.01, 0.01),
            Vector3::new(0.05, 0.03, 0.09),
            Vector3::new(0.03, 0.08, 0.02),
        ];
        let out = voxel_downsample(&p, 0.1);
        assert_eq!(out.len(), 1);
        assert!((out[0] - Vector3::new(0.03, 0.04, 0.04)).norm() < 1e-12);
    }

    #[test]
    fn separate_voxels_stay_separate_and_sorted() {
        let p = [
            Vector3::new(0.25, 0.0, 0.0),
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.02, 0.0, 0.0),
        ];
        let out = voxel_downsample(&p, 0.1);
        assert_eq!(out.len(), 2);
        assert!((out[0] - Vector3::new(0.01, 0.0, 0.0)).norm() < 1e-12);
        assert!((out[1] - Vector3::new(0.25, 0.0, 0.0)).norm() < 1e-12);
    }
}
