//! The robot as the sensor sees it: the features of the box around the part of the robot a sensor
//! at the fitted height sees from a few ranges and headings, for the detection cost.
//!
//! The paper compares a candidate's box with the box around the whole robot. A sensor sees one side:
//! a camera at the robot's height sees its front, so for a robot much taller or longer than it is
//! wide the visible box differs from the whole one, mostly in the smallest edge, and the variance
//! term of the cost (weight 100) alone can push the robot above γ3. Here the robot description's
//! collision primitives are ray cast (`src/raycast.rs`) from a viewpoint at the sensor's height
//! above the floor, at `RANGES_M` and `HEADINGS`, on an angular grid of `STEP_RAD`; the hits that
//! survive ground removal (γ2) and the height cap are boxed as the detector boxes a cluster
//! ([`fit_box`]). With `target.views = true` the cost of a candidate is the least over these views and
//! the whole-robot prior. Occlusion between the robot's own primitives is exact (nearest hit);
//! sensor noise is left out (it widens every box by about its σ, the same for the candidate).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::features::box_features;
use super::obb::fit_box;
use crate::raycast::{Primitive, Ray, nearest_hit};
use crate::robot::{RobotModel, Shape};

/// Ranges of the viewpoint from the robot's centre, in metres (the operation areas' span).
pub const RANGES_M: [f64; 2] = [1.5, 2.5];
/// Robot headings relative to the line of sight: 0°, 30°, …, 150° (a robot's views repeat, up to
/// mirror images the box cannot tell apart, after 180°).
pub const HEADINGS: usize = 6;
/// Angular step of the ray grid, in radians (about 1 cm at 2 m: denser than either sensor).
pub const STEP_RAD: f64 = 0.005;

/// The features of the robot's visible part from each view, for a sensor `sensor_height_m` above the
/// floor; points at most `remove_m` above the floor or above `max_height_m` are dropped as the
/// detector drops them. Views where fewer than 10 points survive are left out.
pub fn view_features(
    robot: &RobotModel,
    sensor_height_m: f64,
    remove_m: f64,
    max_height_m: f64,
) -> Vec<[f64; 7]> {
    let mut out = Vec::new();
    let mut primitives = Vec::new();
    let mut points: Vec<[f32; 3]> = Vec::new();
    for k in 0..HEADINGS {
        let yaw = std::f64::consts::PI * k as f64 / HEADINGS as f64;
        let floor_from_base = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        );
        primitives.clear();
        primitives.extend(robot.collisions.iter().map(|c| {
            let pose = floor_from_base * c.pose;
            match c.shape {
                Shape::Box { size_m } => Primitive::oriented_box(&pose, size_m),
                Shape::Cylinder { radius_m, length_m } => {
                    Primitive::cylinder(&pose, radius_m, length_m)
                }
                Shape::Sphere { radius_m } => Primitive::sphere(&pose, radius_m),
            }
        }));
        for &range_m in &RANGES_M {
            points.clear();
            let eye = Vector3::new(-range_m, 0.0, sensor_height_m);
            // The robot fits in a sphere of its box diagonal about its centre.
            let reach_m = robot.box_edges().iter().map(|e| e * e).sum::<f64>().sqrt();
            let half_angle = (reach_m / range_m).atan().min(1.4);
            let steps = (half_angle / STEP_RAD).ceil() as i64;
            // Rays fan out about the line from the eye to the robot's mid-height.
            let toward = Vector3::new(0.0, 0.0, robot.height_m() / 2.0) - eye;
            let base_el = toward.z.atan2(toward.x.hypot(toward.y));
            for i in -steps..=steps {
                for j in -steps..=steps {
                    let (az, el) = (i as f64 * STEP_RAD, j as f64 * STEP_RAD);
                    let dir = Vector3::new(
                        (base_el + el).cos() * az.cos(),
                        (base_el + el).cos() * az.sin(),
                        (base_el + el).sin(),
                    );
                    let ray = Ray { origin: eye, dir };
                    let Some((t, _)) = nearest_hit(&ray, &primitives) else {
                        continue;
                    };
                    let p = ray.at(t);
                    if p.z > remove_m && p.z <= max_height_m {
                        points.push([p.x as f32, p.y as f32, p.z as f32]);
                    }
                }
            }
            if points.len() >= 10
                && let Some(obb) = fit_box(&points)
            {
                out.push(box_features(obb.edges_m));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_camera_at_bumper_height_sees_the_front_of_the_turtlebot() {
        let robot = RobotModel::turtlebot4();
        let views = view_features(&robot, 0.5, 0.02, 0.42);
        assert_eq!(views.len(), HEADINGS * RANGES_M.len());
        let edges = robot.box_edges();
        // The far side is hidden: every box is shallower than the whole robot's (its axes follow
        // the visible points, as a cluster's do, so l1 may run diagonally), some by far.
        for f in &views {
            assert!(f[2] < edges[2] && f.iter().all(|v| v.is_finite()), "{f:?}");
        }
        assert!(views.iter().any(|f| f[2] < 0.85 * edges[2]), "{views:?}");
    }

    #[test]
    fn a_robot_above_the_cap_or_out_of_sight_has_no_view() {
        let robot = RobotModel::turtlebot4();
        assert!(view_features(&robot, 0.5, 0.02, 0.01).is_empty());
    }
}
