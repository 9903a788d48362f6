//! The operation area (paper Algorithm 1: `remove_out_of_range_points(P, m_area)`).
//!
//! Takes the area's axis-aligned bounds in the sensor frame (inclusive on both ends); gives the test a
//! point passes and a filter that keeps the points inside.

use crate::config::AreaConfig;

/// An axis-aligned box in the sensor frame, bounds included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Area {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
    /// The smallest f32 ≥ `min_m` and the largest f32 ≤ `max_m`: comparing an f32 coordinate with
    /// these gives exactly the f64 comparison, at f32 speed.
    lo_f32: [f32; 3],
    hi_f32: [f32; 3],
}

/// The smallest f32 not below `v` (`up`) or the largest not above it.
fn f32_bound(v: f64, up: bool) -> f32 {
    let r = v as f32;
    let r64 = f64::from(r);
    if up && r64 < v {
        r.next_up()
    } else if !up && r64 > v {
        r.next_down()
    } else {
        r
    }
}

impl Area {
    /// The box between two corners (inclusive).
    pub fn new(min_m: [f64; 3], max_m: [f64; 3]) -> Self {
        Self {
            min_m,
            max_m,
            lo_f32: min_m.map(|v| f32_bound(v, true)),
            hi_f32: max_m.map(|v| f32_bound(v, false)),
        }
    }

    /// The area of a configuration.
    pub fn from_config(config: &AreaConfig) -> Self {
        Self::new(config.min_m, config.max_m)
    }

    /// True when `p` lies inside the box or on its boundary.
    #[inline]
    pub fn contains(&self, p: &[f32; 3]) -> bool {
        (p[0] >= self.lo_f32[0])
            & (p[0] <= self.hi_f32[0])
            & (p[1] >= self.lo_f32[1])
            & (p[1] <= self.hi_f32[1])
            & (p[2] >= self.lo_f32[2])
            & (p[2] <= self.hi_f32[2])
    }
}

/// Appends to `out` the points of `points` that lie in the area, in their order.
pub fn crop(points: &[[f32; 3]], area: &Area, out: &mut Vec<[f32; 3]>) {
    out.extend(points.iter().filter(|p| area.contains(p)));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Area {
        Area::new([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    }

    #[test]
    fn f32_bounds_match_the_f64_comparison() {
        // 0.1 is not an f32: the f32 nearest 0.1 lies above it, so it is inside [0.1, ..].
        let a = Area::new([0.1, -0.1, 0.3], [0.7, 0.2, 0.9]);
        for v in [
            0.1f32,
            0.1f32.next_down(),
            0.7f32,
            0.7f32.next_up(),
            0.3,
            0.9,
            0.2,
            -0.1,
        ] {
            for axis in 0..3 {
                let mut p = [0.5f32, 0.0, 0.5];
                p[axis] = v;
                let want =
                    (0..3).all(|i| f64::from(p[i]) >= a.min_m[i] && f64::from(p[i]) <= a.max_m[i]);
                assert_eq!(a.contains(&p), want, "{p:?}");
            }
        }
    }

    #[test]
    fn empty_cloud_stays_empty() {
        let mut out = Vec::new();
        crop(&[], &unit(), &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn bounds_are_inclusive() {
        let pts = [
            [0.0, 0.0, 0.0],
            [1.0, 1.0, 1.0],
            [0.5, 0.5, 1.0001],
            [-0.0001, 0.5, 0.5],
            [0.5, 0.5, 0.5],
        ];
        let mut out = Vec::new();
        crop(&pts, &unit(), &mut out);
        assert_eq!(out, vec![pts[0], pts[1], pts[4]]);
    }

    #[test]
    fn paper_camera_area() {
        let config = crate::config::Config::preset(crate::config::Sensor::D435i);
        let area = Area::from_config(&config.area);
        assert!(area.contains(&[3.9, 0.9, 2.4]));
        assert!(!area.contains(&[0.0, 0.0, 2.6]));
        assert!(!area.contains(&[0.0, 1.1, 1.0]));
    }
}
