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
}

impl Area {
    /// The area of a configuration.
    pub fn from_config(config: &AreaConfig) -> Self {
        Self {
            min_m: config.min_m,
            max_m: config.max_m,
        }
    }

    /// True when `p` lies inside the box or on its boundary.
    #[inline]
    pub fn contains(&self, p: &[f32; 3]) -> bool {
        (0..3).all(|i| {
            let v = f64::from(p[i]);
            v >= self.min_m[i] && v <= self.max_m[i]
        })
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
        Area {
            min_m: [0.0, 0.0, 0.0],
            max_m: [1.0, 1.0, 1.0],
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
