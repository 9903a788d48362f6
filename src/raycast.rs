//! Exact ray–primitive intersection: planes, oriented boxes, capped cylinders and spheres.
//!
//! Takes a ray `origin + t · dir` (the direction need not be unit: `t` is then measured in units of
//! `|dir|`, which lets the stereo camera cast rays with a unit z component so that `t` is the depth) and
//! gives the smallest `t > T_MIN` at which it meets a primitive's surface, from outside or from inside.
//! Closed-form solutions (slabs for boxes, quadratics for cylinders and spheres); hand-written because
//! the four shapes need ~150 lines and a parry3d-f64 dependency would cost compile time for no gain in
//! exactness.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

/// Hits closer than this (in ray units) are ignored, so a ray leaving a surface does not hit it again.
pub const T_MIN: f64 = 1e-9;

/// A ray `origin + t · dir`, `t ≥ 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: Vector3<f64>,
    /// Direction; any non-zero length.
    pub dir: Vector3<f64>,
}

impl Ray {
    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f64) -> Vector3<f64> {
        self.origin + self.dir * t
    }
}

/// A surface a ray can hit, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    /// The infinite plane `normal · p + d = 0`.
    Plane {
        normal: Vector3<f64>,
        d: f64,
    },
    /// A box with half edges `half_m` along the local axes; `local_from_world` maps world points into
    /// the box frame (centre at the origin).
    Box {
        local_from_world: Rotation,
        centre: Vector3<f64>,
        half_m: Vector3<f64>,
    },
    /// A cylinder of `radius_m` along a unit `axis` through `centre`, from `-half_length_m` to
    /// `+half_length_m`, with flat caps.
    Cylinder {
        centre: Vector3<f64>,
        axis: Vector3<f64>,
        radius_m: f64,
        half_length_m: f64,
    },
    Sphere {
        centre: Vector3<f64>,
        radius_m: f64,
    },
}

/// A rotation stored as its matrix (cheaper to apply per ray than a quaternion).
pub type Rotation = Matrix3<f64>;

impl Primitive {
    /// A box of edge lengths `size_m` placed by `world_from_box`.
    pub fn oriented_box(world_from_box: &Isometry3<f64>, size_m: Vector3<f64>) -> Self {
        let r = world_from_box.rotation.to_rotation_matrix();
        Primitive::Box {
            local_from_world: r.matrix().transpose(),
            centre: world_from_box.translation.vector,
            half_m: size_m / 2.0,
        }
    }

    /// A cylinder along the local z axis of `world_from_cyl`, centred there.
    pub fn cylinder(world_from_cyl: &Isometry3<f64>, radius_m: f64, length_m: f64) -> Self {
        Primitive::Cylinder {
            centre: world_from_cyl.translation.vector,
            axis: world_from_cyl * Vector3::z(),
            radius_m,
            half_length_m: length_m / 2.0,
        }
    }

    /// A sphere centred at `world_from_sphere`'s origin.
    pub fn sphere(world_from_sphere: &Isometry3<f64>, radius_m: f64) -> Self {
        Primitive::Sphere {
            centre: (world_from_sphere * Point3::origin()).coords,
            radius_m,
        }
    }

    /// The smallest `t > T_MIN` at which `ray` meets the surface, if any.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<f64> {
        match *self {
            Primitive::Plane { normal, d } => intersect_plane(ray, &normal, d),
            Primitive::Box {
                local_from_world,
                centre,
                half_m,
            } => {
                let o = local_from_world * (ray.origin - centre);
                let dir = local_from_world * ray.dir;
                intersect_aabb(&o, &dir, &(-half_m), &half_m)
            }
            Primitive::Cylinder {
                centre,
                axis,
                radius_m,
                half_length_m,
            } => intersect_cylinder(ray, &centre, &axis, radius_m, half_length_m),
            Primitive::Sphere { centre, radius_m } => intersect_sphere(ray, &centre, radius_m),
        }
    }
}

/// The nearest hit of `ray` among `primitives`: `(t, index)`.
pub fn nearest_hit(ray: &Ray, primitives: &[Primitive]) -> Option<(f64, usize)> {
    let mut best: Option<(f64, usize)> = None;
    for (i, p) in primitives.iter().enumerate() {
        if let Some(t) = p.intersect(ray)
            && best.is_none_or(|(bt, _)| t < bt)
        {
            best = Some((t, i));
        }
    }
    best
}

fn intersect_plane(ray: &Ray, normal: &Vector3<f64>, d: f64) -> Option<f64> {
    let denom = normal.dot(&ray.dir);
    if denom.abs() < 1e-15 {
        return None; // parallel: no hit (or the ray lies in the plane, which we count as none)
    }
    let t = -(normal.dot(&ray.origin) + d) / denom;
    (t > T_MIN).then_some(t)
}

/// Slab test against the axis-aligned box `[lo, hi]`; the entry hit from outside, the exit hit from
/// inside. A ray touching an edge or a face tangentially counts as a hit.
pub fn intersect_aabb(
    o: &Vector3<f64>,
    dir: &Vector3<f64>,
    lo: &Vector3<f64>,
    hi: &Vector3<f64>,
) -> Option<f64> {
    let (t_in, t_out) = slab_interval(o, dir, lo, hi)?;
    if t_in > T_MIN {
        Some(t_in)
    } else if t_out > T_MIN {
        Some(t_out)
    } else {
        None
    }
}

/// The parameter interval `(t_in, t_out)` during which the ray's line is inside `[lo, hi]`.
#[inline]
pub fn slab_interval(
    o: &Vector3<f64>,
    dir: &Vector3<f64>,
    lo: &Vector3<f64>,
    hi: &Vector3<f64>,
) -> Option<(f64, f64)> {
    let mut t_in = f64::NEG_INFINITY;
    let mut t_out = f64::INFINITY;
    for i in 0..3 {
        if dir[i].abs() < 1e-15 {
            // Parallel to this slab: inside it or never.
            if o[i] < lo[i] || o[i] > hi[i] {
                return None;
            }
        } else {
            let inv = 1.0 / dir[i];
            let (a, b) = ((lo[i] - o[i]) * inv, (hi[i] - o[i]) * inv);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            t_in = t_in.max(a);
            t_out = t_out.min(b);
        }
    }
    (t_in <= t_out).then_some((t_in, t_out))
}

fn intersect_sphere(ray: &Ray, centre: &Vector3<f64>, r: f64) -> Option<f64> {
    // |o + t d − c|² = r²: a t² + 2 b t + c = 0.
    let oc = ray.origin - centre;
    let a = ray.dir.norm_squared();
    let b = oc.dot(&ray.dir);
    let c = oc.norm_squared() - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let (t0, t1) = ((-b - s) / a, (-b + s) / a);
    if t0 > T_MIN {
        Some(t0)
    } else if t1 > T_MIN {
        Some(t1)
    } else {
        None
    }
}

fn intersect_cylinder(
    ray: &Ray,
    centre: &Vector3<f64>,
    axis: &Vector3<f64>,
    r: f64,
    h: f64,
) -> Option<f64> {
    let oc = ray.origin - centre;
    // Axial and radial parts of origin and direction.
    let o_ax = oc.dot(axis);
    let d_ax = ray.dir.dot(axis);
    let o_rad = oc - axis * o_ax;
    let d_rad = ray.dir - axis * d_ax;
    let mut best = f64::INFINITY;
    // Side: |o_rad + t d_rad|² = r².
    let a = d_rad.norm_squared();
    if a > 1e-18 {
        let b = o_rad.dot(&d_rad);
        let c = o_rad.norm_squared() - r * r;
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let s = disc.sqrt();
            for t in [(-b - s) / a, (-b + s) / a] {
                if t > T_MIN && t < best && (o_ax + t * d_ax).abs() <= h {
                    best = t;
                }
            }
        }
    }
    // Caps: axial coordinate ±h, inside the radius.
    if d_ax.abs() > 1e-15 {
        for cap in [-h, h] {
            let t = (cap - o_ax) / d_ax;
            if t > T_MIN && t < best && (o_rad + d_rad * t).norm_squared() <= r * r {
                best = t;
            }
        }
    }
    best.is_finite().then_some(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn ray(o: [f64; 3], d: [f64; 3]) -> Ray {
        Ray {
            origin: Vector3::from(o),
            dir: Vector3::from(d),
        }
    }

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-9)
    }

    #[test]
    fn plane_hits_misses_and_parallel() {
        let floor = Primitive::Plane {
            normal: Vector3::z(),
            d: 0.0,
        };
        // From 1 m up, 45° down: hits at t = 1 along (1, 0, -1).
        assert!(close(
            floor.intersect(&ray([0., 0., 1.], [1., 0., -1.])),
            1.0
        ));
        // Looking up: none. Parallel: none.
        assert!(floor.intersect(&ray([0., 0., 1.], [0., 0., 1.])).is_none());
        assert!(floor.intersect(&ray([0., 0., 1.], [1., 0., 0.])).is_none());
        // Unnormalised direction scales t.
        assert!(close(
            floor.intersect(&ray([0., 0., 2.], [0., 0., -4.])),
            0.5
        ));
    }

    #[test]
    fn box_outside_inside_grazing_and_rotated() {
        let b = Primitive::oriented_box(&Isometry3::identity(), Vector3::new(2.0, 2.0, 2.0));
        assert!(close(b.intersect(&ray([-5., 0., 0.], [1., 0., 0.])), 4.0));
        // From inside: the exit face.
        assert!(close(b.intersect(&ray([0.5, 0., 0.], [1., 0., 0.])), 0.5));
        // Grazing along a face (y = 1) counts; just outside misses.
        assert!(close(b.intersect(&ray([-5., 1., 0.], [1., 0., 0.])), 4.0));
        assert!(
            b.intersect(&ray([-5., 1.0 + 1e-9, 0.], [1., 0., 0.]))
                .is_none()
        );
        // Pointing away.
        assert!(b.intersect(&ray([-5., 0., 0.], [-1., 0., 0.])).is_none());
        // Rotated 45° about z, centred at (3, 0, 0): the corner faces -x at 3 − √2.
        let pose = Isometry3::from_parts(
            Translation3::new(3.0, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4),
        );
        let rb = Primitive::oriented_box(&pose, Vector3::new(2.0, 2.0, 2.0));
        assert!(close(
            rb.intersect(&ray([0., 0., 0.], [1., 0., 0.])),
            3.0 - 2f64.sqrt()
        ));
    }

    #[test]
    fn cylinder_side_caps_inside_grazing_parallel() {
        let c = Primitive::cylinder(&Isometry3::identity(), 1.0, 2.0);
        // Side from outside.
        assert!(close(c.intersect(&ray([-3., 0., 0.], [1., 0., 0.])), 2.0));
        // Top cap from above.
        assert!(close(c.intersect(&ray([0.5, 0., 5.], [0., 0., -1.])), 4.0));
        // Parallel to the axis outside the radius: none.
        assert!(c.intersect(&ray([1.5, 0., 5.], [0., 0., -1.])).is_none());
        // From inside: the side at radius 1.
        assert!(close(c.intersect(&ray([0., 0., 0.], [0., 1., 0.])), 1.0));
        // Tangent to the side (y = 1).
        assert!(close(c.intersect(&ray([-3., 1., 0.], [1., 0., 0.])), 3.0));
        // Above the top, passing over: none.
        assert!(c.intersect(&ray([-3., 0., 1.01], [1., 0., 0.])).is_none());
        // Oblique through the cap edge region: enters the side below the top.
        let t = c.intersect(&ray([-2., 0., 1.5], [1., 0., -0.5])).unwrap();
        // Side at x = -1 -> t = 1, z = 1.0: exactly the rim.
        assert!((t - 1.0).abs() < 1e-9);
    }

    #[test]
    fn sphere_outside_inside_tangent_miss() {
        let s = Primitive::sphere(&Isometry3::translation(0.0, 0.0, 5.0), 1.0);
        assert!(close(s.intersect(&ray([0., 0., 0.], [0., 0., 1.])), 4.0));
        assert!(close(s.intersect(&ray([0., 0., 5.], [0., 0., 1.])), 1.0));
        assert!(close(s.intersect(&ray([1., 0., 0.], [0., 0., 1.])), 5.0));
        assert!(s.intersect(&ray([1.001, 0., 0.], [0., 0., 1.])).is_none());
        assert!(s.intersect(&ray([0., 0., 0.], [0., 0., -1.])).is_none());
    }

    #[test]
    fn nearest_of_several() {
        let prims = [
            Primitive::sphere(&Isometry3::translation(0.0, 0.0, 5.0), 1.0),
            Primitive::Plane {
                normal: -Vector3::z(),
                d: 10.0,
            },
            Primitive::sphere(&Isometry3::translation(0.0, 0.0, 3.0), 0.5),
        ];
        let (t, i) = nearest_hit(&ray([0., 0., 0.], [0., 0., 1.]), &prims).unwrap();
        assert_eq!(i, 2);
        assert!((t - 2.5).abs() < 1e-12);
        assert!(nearest_hit(&ray([0., 0., 0.], [0., 0., -1.]), &prims).is_none());
    }
}
