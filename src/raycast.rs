//! Exact ray–primitive intersection: planes, oriented boxes, capped cylinders, spheres, and the
//! capped prism of an as-built outline (a cylinder whose radius varies smoothly with the angle).
//!
//! Takes a ray `origin + t · dir` (the direction need not be unit: `t` is then measured in units of
//! `|dir|`, which lets the stereo camera cast rays with a unit z component so that `t` is the depth) and
//! gives the smallest `t > T_MIN` at which it meets a primitive's surface, from outside or from inside.
//! Closed-form solutions (slabs for boxes, quadratics for cylinders and spheres); hand-written because
//! the four shapes need ~150 lines and a parry3d-f64 dependency would cost compile time for no gain in
//! exactness.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

use crate::robot::OutlineDeviation;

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
    /// A capped prism along the local z axis, from `-half_length_m` to `+half_length_m`, whose
    /// cross-section is the star-convex outline r(θ) = `radius_m` + δ(θ) (θ about local z from local
    /// x): an as-built robot's bumper. `bound_m` bounds |δ|.
    Outline {
        local_from_world: Rotation,
        centre: Vector3<f64>,
        radius_m: f64,
        half_length_m: f64,
        deviation: OutlineDeviation,
        bound_m: f64,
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

    /// The outline prism of a cylinder of `radius_m` and `length_m` along the local z axis of
    /// `world_from_part`, its radius deviating by `deviation`.
    pub fn outline(
        world_from_part: &Isometry3<f64>,
        radius_m: f64,
        length_m: f64,
        deviation: OutlineDeviation,
    ) -> Self {
        let r = world_from_part.rotation.to_rotation_matrix();
        Primitive::Outline {
            local_from_world: r.matrix().transpose(),
            centre: world_from_part.translation.vector,
            radius_m,
            half_length_m: length_m / 2.0,
            bound_m: deviation.bound_m(),
            deviation,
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
            Primitive::Outline {
                local_from_world,
                centre,
                radius_m,
                half_length_m,
                ref deviation,
                bound_m,
            } => {
                let o = local_from_world * (ray.origin - centre);
                let dir = local_from_world * ray.dir;
                intersect_outline(&o, &dir, radius_m, half_length_m, deviation, bound_m)
            }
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

/// The first `t > T_MIN` at which the ray `o + t·dir` (in the prism's frame) meets the outline
/// prism. The outline lies in the annulus r₀ ± `bound`: outside it no point is inside, inside its
/// inner circle every point is. Along the ray's stretch within the outer circle and the caps' slab,
/// g(t) = ρ(t) − r(θ(t)) is sampled every 2 mm (horizontally) up to the inner circle, and the first
/// sign change is refined by the Illinois method to 10⁻¹¹ m. A smooth outline whose radius varies by
/// millimetres cannot be entered and left between two samples except by a ray grazing it within
/// micrometres.
fn intersect_outline(
    o: &Vector3<f64>,
    dir: &Vector3<f64>,
    r0: f64,
    h: f64,
    deviation: &OutlineDeviation,
    bound: f64,
) -> Option<f64> {
    let (mut ta, mut tb) = (f64::NEG_INFINITY, f64::INFINITY);
    if dir.z.abs() < 1e-15 {
        if o.z.abs() > h {
            return None;
        }
    } else {
        let (a, b) = ((-h - o.z) / dir.z, (h - o.z) / dir.z);
        (ta, tb) = (a.min(b), a.max(b));
    }
    // g ≤ 0: inside the outline's column.
    let g = |t: f64| {
        let (x, y) = (o.x + t * dir.x, o.y + t * dir.y);
        let rho = x.hypot(y);
        if rho < 1e-12 {
            return -r0;
        }
        rho - r0 - deviation.at_unit(x / rho, y / rho)
    };
    let a = dir.x * dir.x + dir.y * dir.y;
    if a < 1e-18 {
        // Along the axis: the column at the ray's (x, y), entered through a cap.
        if g(0.0) > 0.0 {
            return None;
        }
        return [ta, tb].into_iter().find(|&t| t > T_MIN);
    }
    let b = o.x * dir.x + o.y * dir.y;
    let circle = |r: f64| {
        let disc = b * b - a * (o.x * o.x + o.y * o.y - r * r);
        (disc >= 0.0).then(|| {
            let s = disc.sqrt();
            ((-b - s) / a, (-b + s) / a)
        })
    };
    let (p1, p2) = circle(r0 + bound)?;
    let lo = ta.max(p1).max(T_MIN);
    let hi = tb.min(p2);
    if lo > hi {
        return None;
    }
    let step = 0.002 / a.sqrt();
    if g(lo) <= 0.0 {
        if lo > T_MIN {
            // Entered through a cap.
            return Some(lo);
        }
        // From inside: the first exit through the side, else the cap.
        let mut t0 = lo;
        while t0 < hi {
            let t1 = (t0 + step).min(hi);
            if g(t1) > 0.0 {
                return Some(refine(&g, t0, t1));
            }
            t0 = t1;
        }
        return Some(hi);
    }
    // From outside: the side, before the inner circle (where g ≤ 0 for sure).
    let end = match circle(r0 - bound) {
        Some((q1, _)) if q1 > lo && q1 <= hi => q1,
        _ => hi,
    };
    let mut t0 = lo;
    while t0 < end {
        let t1 = (t0 + step).min(end);
        if g(t1) <= 0.0 {
            return Some(refine(&g, t0, t1));
        }
        t0 = t1;
    }
    None
}

/// The root of `g` in `[t0, t1]` (g(t0) > 0 ≥ g(t1) or the reverse), by the Illinois method.
fn refine(g: &impl Fn(f64) -> f64, mut t0: f64, mut t1: f64) -> f64 {
    let (mut g0, mut g1) = (g(t0), g(t1));
    let mut side = 0;
    for _ in 0..60 {
        if (t1 - t0).abs() < 1e-11 {
            break;
        }
        let t = if g1 != g0 {
            (t0 * g1 - t1 * g0) / (g1 - g0)
        } else {
            0.5 * (t0 + t1)
        };
        let gt = g(t);
        if gt == 0.0 {
            return t;
        }
        if (gt > 0.0) == (g0 > 0.0) {
            (t0, g0) = (t, gt);
            if side == -1 {
                g1 *= 0.5;
            }
            side = -1;
        } else {
            (t1, g1) = (t, gt);
            if side == 1 {
                g0 *= 0.5;
            }
            side = 1;
        }
    }
    // The end on the inside: the hit never lies outside the surface.
    if g0 <= 0.0 { t0 } else { t1 }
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

    /// With no deviation the outline prism is the cylinder; with one, every hit lies on the surface
    /// r(θ) (or on a cap inside it), and rays that do not hit pass outside it at every sample.
    #[test]
    fn outline_prism_is_the_cylinder_plus_its_deviation() {
        let pose = Isometry3::from_parts(
            Translation3::new(2.0, 1.0, 0.05),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.7),
        );
        let mut k = 0u32;
        let deviation = OutlineDeviation::draw(0.002, 0.001, 0.5, || {
            k += 1;
            ((k * 7919) % 17) as f64 / 8.0 - 1.0
        })
        .unwrap();
        let cylinder = Primitive::cylinder(&pose, 0.171, 0.09);
        let flat = Primitive::outline(&pose, 0.171, 0.09, OutlineDeviation::default());
        let built = Primitive::outline(&pose, 0.171, 0.09, deviation);
        let local = pose.inverse();
        let mut hits = 0;
        for i in 0..2000 {
            // Rays from a sensor 0.5 m up and one level with the bumper, across the robot.
            let u = i as f64 / 2000.0;
            let origin = if i % 2 == 0 {
                Vector3::new(0.0, 0.0, 0.5)
            } else {
                Vector3::new(0.0, 0.3, 0.04)
            };
            let target = Vector3::new(
                2.0 + 0.4 * (u - 0.5),
                1.0 + 0.4 * ((7.0 * u) % 1.0 - 0.5),
                0.02 + 0.08 * ((13.0 * u) % 1.0),
            );
            let r = Ray {
                origin,
                dir: target - origin,
            };
            let (c, f) = (cylinder.intersect(&r), flat.intersect(&r));
            assert_eq!(c.is_some(), f.is_some(), "ray {i}: {c:?} vs {f:?}");
            if let (Some(c), Some(f)) = (c, f) {
                assert!((c - f).abs() < 1e-9, "ray {i}: {c} vs {f}");
            }
            let radius_at = |t: f64| {
                let p = local * Point3::from(r.at(t));
                (p.x.hypot(p.y), 0.171 + deviation.at(p.y.atan2(p.x)), p.z)
            };
            match built.intersect(&r) {
                Some(t) => {
                    hits += 1;
                    let (rho, rad, z) = radius_at(t);
                    let on_side = (rho - rad).abs() < 1e-9;
                    let on_cap = (z.abs() - 0.045).abs() < 1e-9 && rho <= rad + 1e-9;
                    assert!(on_side || on_cap, "ray {i}: ρ {rho} r {rad} z {z}");
                    // Just before the hit the ray is outside.
                    let (rho, rad, z) = radius_at(t - 1e-4);
                    assert!(rho > rad || z.abs() > 0.045, "ray {i}");
                }
                None => {
                    for j in 0..400 {
                        let (rho, rad, z) = radius_at(j as f64 / 200.0);
                        assert!(rho > rad || z.abs() > 0.045, "ray {i} sample {j}");
                    }
                }
            }
        }
        assert!(hits > 300, "{hits}");
        // From inside, the exit; along the axis, the cap.
        let inside = Ray {
            origin: Vector3::new(2.0, 1.0, 0.05),
            dir: Vector3::x(),
        };
        let t = built.intersect(&inside).unwrap();
        let (rho, rad, _) = radius_at_world(&local, &deviation, &inside, t);
        assert!((rho - rad).abs() < 1e-9);
        let down = Ray {
            origin: Vector3::new(2.05, 1.0, 1.0),
            dir: -Vector3::z(),
        };
        assert!(close(built.intersect(&down), 1.0 - 0.095));
    }

    fn radius_at_world(
        local: &Isometry3<f64>,
        deviation: &OutlineDeviation,
        r: &Ray,
        t: f64,
    ) -> (f64, f64, f64) {
        let p = local * Point3::from(r.at(t));
        (p.x.hypot(p.y), 0.171 + deviation.at(p.y.atan2(p.x)), p.z)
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
