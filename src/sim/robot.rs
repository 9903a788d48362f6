//! The robot posed on the floor: its collision primitives in the world frame at (x, y, yaw).
//!
//! Takes the shared [`RobotModel`] (base frame: x forward, z up, floor at z = 0, body centre at the
//! origin) and a floor pose, gives world-frame [`Primitive`]s for the ray caster and the world-frame
//! bounding box used to cull rays that cannot reach the robot.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::raycast::{Primitive, Ray, intersect_aabb, slab_interval};
use crate::robot::{OutlineDeviation, RobotModel, Shape};

/// A floor pose: position of the body centre and yaw (heading) about world z.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FloorPose {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

impl FloorPose {
    /// `world_from_base`.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.x_m, self.y_m, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, self.yaw_rad),
        )
    }
}

/// The robot's primitives, ready to be posed many times.
#[derive(Debug, Clone)]
pub struct RobotShape {
    /// Each part, with the deviation of its radius when it is an as-built outline part.
    parts: Vec<(Shape, Isometry3<f64>, Option<OutlineDeviation>)>,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    /// Largest horizontal distance of any part from the body centre.
    radius_m: f64,
}

/// The robot at one pose, in the world frame.
#[derive(Debug, Clone)]
pub struct PosedRobot {
    pub primitives: Vec<Primitive>,
    /// World-frame axis-aligned bounds `(min, max)` of all primitives.
    pub bounds: (Vector3<f64>, Vector3<f64>),
}

impl RobotShape {
    /// The shape of a robot model.
    pub fn new(model: &RobotModel) -> Self {
        let (lo, hi) = model.bounds();
        let radius_m = corners(&lo, &hi)
            .iter()
            .map(|c| c.x.hypot(c.y))
            .fold(0.0, f64::max);
        Self {
            parts: model
                .collisions
                .iter()
                .zip(model.outline_parts())
                .map(|(c, outline)| {
                    let deviation = model.outline_deviation.filter(|_| outline);
                    (c.shape, c.pose, deviation)
                })
                .collect(),
            lo,
            hi,
            radius_m,
        }
    }

    /// A horizontal radius (about the body centre) that contains the whole robot.
    pub fn bounding_radius_m(&self) -> f64 {
        self.radius_m
    }

    /// The base-frame bounds `(min, max)`.
    pub fn base_bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.lo, self.hi)
    }

    /// World-frame bounds of the robot at `pose`: a vertical cylinder's box, valid for any yaw.
    pub fn world_bounds(&self, pose: &FloorPose) -> (Vector3<f64>, Vector3<f64>) {
        let r = self.radius_m;
        (
            Vector3::new(pose.x_m - r, pose.y_m - r, self.lo.z),
            Vector3::new(pose.x_m + r, pose.y_m + r, self.hi.z),
        )
    }

    /// The robot's primitives at `pose`, written into `out` (cleared first; no allocation once
    /// `out` has grown to the number of parts).
    pub fn pose_into(&self, pose: &FloorPose, out: &mut Vec<Primitive>) {
        out.clear();
        let world_from_base = pose.isometry();
        for (shape, base_from_part, deviation) in &self.parts {
            let world_from_part = world_from_base * base_from_part;
            out.push(match (*shape, *deviation) {
                (Shape::Cylinder { radius_m, length_m }, Some(d)) => {
                    Primitive::outline(&world_from_part, radius_m, length_m, d)
                }
                (Shape::Box { size_m }, _) => Primitive::oriented_box(&world_from_part, size_m),
                (Shape::Cylinder { radius_m, length_m }, None) => {
                    Primitive::cylinder(&world_from_part, radius_m, length_m)
                }
                (Shape::Sphere { radius_m }, _) => Primitive::sphere(&world_from_part, radius_m),
            });
        }
    }

    /// The robot at `pose`.
    pub fn pose(&self, pose: &FloorPose) -> PosedRobot {
        let mut primitives = Vec::with_capacity(self.parts.len());
        self.pose_into(pose, &mut primitives);
        PosedRobot {
            primitives,
            bounds: self.world_bounds(pose),
        }
    }
}

impl PosedRobot {
    /// The nearest hit of `ray` on the robot, if any (bounds test first).
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<f64> {
        intersect_aabb(&ray.origin, &ray.dir, &self.bounds.0, &self.bounds.1)?;
        crate::raycast::nearest_hit(ray, &self.primitives).map(|(t, _)| t)
    }
}

/// The label of robot `k`'s points while a frame is made: 1 + k (saturating at 255). The simulator
/// counts each robot's points by it, then labels every robot point 1.
pub fn robot_label(k: usize) -> u8 {
    u8::try_from(k + 1).unwrap_or(u8::MAX)
}

/// Whether `ray` passes through the box `[lo, hi]` at some `t > 0`.
#[inline]
pub fn ray_meets_box(ray: &Ray, lo: &Vector3<f64>, hi: &Vector3<f64>) -> bool {
    slab_interval(&ray.origin, &ray.dir, lo, hi).is_some_and(|(_, t_out)| t_out > 0.0)
}

/// The eight corners of the box `[lo, hi]`.
pub fn corners(lo: &Vector3<f64>, hi: &Vector3<f64>) -> [Vector3<f64>; 8] {
    let mut out = [Vector3::zeros(); 8];
    for (i, c) in out.iter_mut().enumerate() {
        *c = Vector3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
    }
    out
}

/// `p` transformed by `iso` (a convenience for vectors standing for points).
#[inline]
pub fn transform_point(iso: &Isometry3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    (iso * Point3::from(*p)).coords
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn posed_turtlebot_is_hit_at_its_body_radius() {
        let shape = RobotShape::new(&RobotModel::turtlebot4());
        let pose = FloorPose {
            x_m: 2.0,
            y_m: 1.0,
            yaw_rad: 0.7,
        };
        let robot = shape.pose(&pose);
        // A horizontal ray at 5 cm height towards the centre meets the body cylinder (r 0.171).
        let ray = Ray {
            origin: Vector3::new(0.0, 1.0, 0.05),
            dir: Vector3::x(),
        };
        let t = robot.intersect(&ray).unwrap();
        assert!((t - (2.0 - 0.171)).abs() < 1e-9, "{t}");
        // Above the plate (0.349 m): miss.
        let over = Ray {
            origin: Vector3::new(0.0, 1.0, 0.36),
            dir: Vector3::x(),
        };
        assert!(robot.intersect(&over).is_none());
        // At 0.2 m height the ray passes between the standoffs or hits one; a 0.3 m offset misses.
        let side = Ray {
            origin: Vector3::new(0.0, 1.3, 0.05),
            dir: Vector3::x(),
        };
        assert!(robot.intersect(&side).is_none());
        let (lo, hi) = robot.bounds;
        assert!(
            (hi.z - 0.349).abs() < 1e-9 && (lo.x - (2.0 - shape.bounding_radius_m())).abs() < 1e-12
        );
    }

    /// An as-built robot is hit at its own radius 0.171 + δ(θ) on the bumper, θ the body angle of
    /// the ray's approach, and its bounds contain the deviation.
    #[test]
    fn an_as_built_robot_is_hit_at_its_deviated_radius() {
        let built = crate::sim::AsBuilt::default()
            .build(&RobotModel::turtlebot4(), 5)
            .unwrap();
        let d = built.outline_deviation.unwrap();
        let shape = RobotShape::new(&built);
        let pose = FloorPose {
            x_m: 2.0,
            y_m: 1.0,
            yaw_rad: 0.7,
        };
        let robot = shape.pose(&pose);
        let mut largest = 0.0f64;
        for k in 0..36 {
            let a = std::f64::consts::TAU * k as f64 / 36.0;
            let dir = Vector3::new(-a.cos(), -a.sin(), 0.0);
            let ray = Ray {
                origin: Vector3::new(2.0, 1.0, 0.05) - 3.0 * dir,
                dir,
            };
            let t = robot.intersect(&ray).unwrap();
            let expected = 3.0 - (0.171 + d.at(a - pose.yaw_rad));
            assert!((t - expected).abs() < 1e-9, "angle {a}: {t} vs {expected}");
            largest = largest.max(d.at(a - pose.yaw_rad).abs());
        }
        assert!(largest > 1e-4, "a deviation of {largest} m");
        assert!(shape.bounding_radius_m() >= 0.171 + d.bound_m());
    }
}
