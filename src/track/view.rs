//! Where a one-sided view's box centre lies from the robot's centre (`docs/tracker.md`, "Track
//! management", step 2).
//!
//! A sensor sees the side of the robot that faces it, so the box of a candidate's points is centred
//! on that side, not on the body: about half the radius towards the sensor for a round robot
//! (8.5 cm for the TurtleBot 4), up to the half length for a box seen end on (0.30 m for a 0.60 m
//! robot). The track manager compares a candidate's box centre with the track's centre plus this
//! offset.
//!
//! Each track measures its offset ([`ViewOffset`]) at every update by a whole candidate's contour,
//! since the box the detector fits depends on how the points fall (a face at a grazing angle gets
//! few), which a model of the outline alone does not give. Only the part along the sensor's ray is
//! kept, and only towards the sensor, up to the largest offset the robot's footprint allows
//! ([`max_view_offset_m`]): across the ray the silhouette of a centrally symmetric footprint is
//! centred on the body, and no view puts the box beyond the body. So a track whose centre slides
//! under a poor contour (a few contour points on a static look-alike) cannot carry an offset with it
//! that no view of the robot has, and the candidate's box keeps anchoring it.

use std::f64::consts::TAU;

use nalgebra::Vector2;

/// Bearings of the sensor around the body for [`max_view_offset_m`].
const BEARINGS: usize = 360;

/// Where a candidate's box centre lies from the robot's centre along the sensor's ray to that
/// centre, in metres (−`max_m`…0: nearer the sensor). Kept along the ray, the offset follows the
/// robot as its bearing changes; it changes otherwise only as the robot turns against the ray.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ViewOffset {
    along_m: f64,
}

impl ViewOffset {
    /// The offset of `box_centre` from `centre` seen from `sensor` (all floor x, y): its part along
    /// the ray, within −`max_m`…0.
    pub fn of(
        sensor: &Vector2<f64>,
        box_centre: &Vector2<f64>,
        centre: &Vector2<f64>,
        max_m: f64,
    ) -> Self {
        let along = (box_centre - centre).dot(&ray(sensor, centre));
        Self {
            along_m: along.clamp(-max_m, 0.0),
        }
    }

    /// The offset in the floor frame for a robot centred at `centre`, seen from `sensor`.
    pub fn at(&self, sensor: &Vector2<f64>, centre: &Vector2<f64>) -> Vector2<f64> {
        ray(sensor, centre) * self.along_m
    }
}

/// The unit vector along the sensor's ray to `centre` (the floor's x when the centre lies under the
/// sensor).
fn ray(sensor: &Vector2<f64>, centre: &Vector2<f64>) -> Vector2<f64> {
    let ray = centre - sensor;
    let range = ray.norm();
    if range > 1e-6 {
        ray / range
    } else {
        Vector2::x()
    }
}

/// The largest distance from the body centre (the origin) to the centre of a one-sided view's box,
/// over every bearing of a distant sensor: the midpoint of the extents, along and across the ray,
/// of the part of `outline` (a counter-clockwise polygon, the robot's footprint) that faces the
/// sensor. Half the radius for a circle (its facing half spans −r…0 along the ray and −r…r across),
/// the half length for a rectangle (seen end on); 0 without an outline.
pub fn max_view_offset_m(outline: &[[f64; 2]]) -> f64 {
    let n = outline.len();
    if n < 3 {
        return 0.0;
    }
    (0..BEARINGS)
        .map(|k| {
            let beta = TAU * k as f64 / BEARINGS as f64;
            let (u, v) = ([beta.cos(), beta.sin()], [-beta.sin(), beta.cos()]);
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for i in 0..n {
                let (p, q) = (outline[i], outline[(i + 1) % n]);
                // The outline runs counter-clockwise: (dy, −dx) is an edge's outward normal, and
                // the edge faces the sensor when it points against the ray (an edge along the ray,
                // seen edge on, shows nothing: the tolerance keeps rounding out).
                let normal = [q[1] - p[1], -(q[0] - p[0])];
                let facing = normal[0] * u[0] + normal[1] * u[1];
                if facing >= -1e-9 * normal[0].hypot(normal[1]) {
                    continue;
                }
                for x in [p, q] {
                    for (axis, d) in [u, v].iter().enumerate() {
                        let s = x[0] * d[0] + x[1] * d[1];
                        lo[axis] = lo[axis].min(s);
                        hi[axis] = hi[axis].max(s);
                    }
                }
            }
            if lo[0] > hi[0] {
                return 0.0;
            }
            0.5 * (lo[0] + hi[0]).hypot(lo[1] + hi[1])
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bound_is_half_a_circles_radius_and_half_a_rectangles_length() {
        let circle: Vec<[f64; 2]> = (0..360)
            .map(|i| {
                let a = TAU * f64::from(i) / 360.0;
                [0.171 * a.cos(), 0.171 * a.sin()]
            })
            .collect();
        let got = max_view_offset_m(&circle);
        assert!((got - 0.0855).abs() < 1e-3, "{got}");
        let rectangle = [[0.3, -0.2], [0.3, 0.2], [-0.3, 0.2], [-0.3, -0.2]];
        let got = max_view_offset_m(&rectangle);
        assert!((got - 0.3).abs() < 1e-9, "{got}");
        assert_eq!(max_view_offset_m(&[]), 0.0);
    }

    #[test]
    fn the_robots_shipped_have_their_bounds() {
        use crate::robot::RobotModel;
        let turtlebot = max_view_offset_m(&RobotModel::turtlebot4().footprint(64));
        assert!((turtlebot - 0.0855).abs() < 2e-3, "{turtlebot}");
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/box_amr.urdf");
        let box_amr = RobotModel::from_urdf_file(std::path::Path::new(path)).unwrap();
        let got = max_view_offset_m(&box_amr.footprint(64));
        assert!((got - 0.3).abs() < 1e-6, "{got}");
    }

    #[test]
    fn an_offset_lies_along_the_ray_and_turns_with_the_bearing() {
        let sensor = Vector2::new(0.0, 0.0);
        // Seen at (2, 0), the box 0.08 m nearer the sensor and 0.01 m to the ray's left: the
        // part across the ray is not kept.
        let o = ViewOffset::of(
            &sensor,
            &Vector2::new(1.92, 0.01),
            &Vector2::new(2.0, 0.0),
            0.0855,
        );
        let there = o.at(&sensor, &Vector2::new(2.0, 0.0));
        assert!(
            (there - Vector2::new(-0.08, 0.0)).norm() < 1e-12,
            "{there:?}"
        );
        // A quarter turn around the sensor: nearer it is −y.
        let turned = o.at(&sensor, &Vector2::new(0.0, 2.0));
        assert!(
            (turned - Vector2::new(0.0, -0.08)).norm() < 1e-12,
            "{turned:?}"
        );
    }

    #[test]
    fn an_offset_no_view_of_the_robot_has_is_bounded() {
        let sensor = Vector2::new(0.0, 0.0);
        let centre = Vector2::new(3.0, 0.0);
        // Farther towards the sensor than the footprint allows: shortened to the bound.
        let o = ViewOffset::of(&sensor, &Vector2::new(2.7, 0.0), &centre, 0.0855);
        assert!((o.at(&sensor, &centre) - Vector2::new(-0.0855, 0.0)).norm() < 1e-12);
        // Beyond the centre, away from the sensor: no view puts the box there.
        let o = ViewOffset::of(&sensor, &Vector2::new(3.05, 0.0), &centre, 0.0855);
        assert_eq!(o.at(&sensor, &centre), Vector2::zeros());
    }

    #[test]
    fn the_centre_under_the_sensor_uses_the_floor_x() {
        let sensor = Vector2::new(1.0, 1.0);
        let o = ViewOffset::of(&sensor, &Vector2::new(0.95, 1.0), &sensor, 0.1);
        assert!((o.at(&sensor, &sensor) - Vector2::new(-0.05, 0.0)).norm() < 1e-12);
    }
}
