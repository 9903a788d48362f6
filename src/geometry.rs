//! Planes, the floor frame and angle wrapping.
//!
//! The floor frame (docs/design.md, "Frames and units") is where every output lives: origin at the
//! orthogonal projection of the sensor origin onto the floor plane, z along the floor normal towards the
//! sensor, x along the sensor's forward axis projected onto the floor, y = z × x.

use std::f64::consts::{PI, TAU};

use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3,
};

/// Wraps an angle to (−π, π].
///
/// Written with `floor` rather than `rem_euclid`: an angle already inside (−π, π) comes back
/// unchanged to the bit, which keeps the filter's repeated wraps of ψ exact.
#[inline]
pub fn wrap_angle(a_rad: f64) -> f64 {
    let w = a_rad - TAU * ((a_rad + PI) / TAU).floor();
    // floor puts π at −π; keep (−π, π].
    if w <= -PI { w + TAU } else { w }
}

/// A plane `normal · p + d = 0` with a unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Offset: the signed distance of the origin from the plane.
    pub d: f64,
}

impl Plane {
    /// The plane `a x + b y + c z + d = 0`, normalised; `None` when `(a, b, c)` is (nearly) zero or
    /// any coefficient is not finite.
    pub fn from_coefficients(abcd: [f64; 4]) -> Option<Self> {
        let n = Vector3::new(abcd[0], abcd[1], abcd[2]);
        let norm = n.norm();
        if !norm.is_finite() || norm <= 1e-12 || !abcd[3].is_finite() {
            return None;
        }
        Some(Self {
            normal: n / norm,
            d: abcd[3] / norm,
        })
    }

    /// The coefficients `[a, b, c, d]` with a unit normal.
    pub fn coefficients(&self) -> [f64; 4] {
        [self.normal.x, self.normal.y, self.normal.z, self.d]
    }

    /// Signed distance of `p` from the plane (positive on the normal's side).
    #[inline]
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) + self.d
    }

    /// The same plane with its normal flipped, if needed, so that the origin (the sensor) lies on
    /// the positive side.
    pub fn facing_origin(self) -> Self {
        if self.d < 0.0 {
            Self {
                normal: -self.normal,
                d: -self.d,
            }
        } else {
            self
        }
    }
}

/// The floor frame of one sensor: a rigid transform from the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorFrame {
    /// `p_floor = floor_from_sensor * p_sensor`.
    pub floor_from_sensor: Isometry3<f64>,
    /// Height of the sensor origin above the floor, in metres.
    pub sensor_height_m: f64,
}

impl FloorFrame {
    /// The floor frame of a floor plane given in the sensor frame and the sensor's forward axis.
    ///
    /// Returns `None` when the forward axis is (nearly) perpendicular to the floor, or when the
    /// sensor lies (nearly) on the plane.
    pub fn new(floor_sensor: &Plane, forward_sensor: &Vector3<f64>) -> Option<Self> {
        let plane = floor_sensor.facing_origin();
        if plane.d.is_nan() || plane.d <= 1e-9 {
            return None;
        }
        let z = plane.normal;
        let f = forward_sensor.normalize();
        let x_raw = f - z * f.dot(&z);
        if x_raw.norm().is_nan() || x_raw.norm() <= 1e-6 {
            return None;
        }
        let x = x_raw.normalize();
        let y = z.cross(&x);
        // Rows of floor_from_sensor's rotation are the floor axes expressed in the sensor frame.
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        let origin_sensor = -z * plane.d;
        let translation = -(rotation * origin_sensor);
        Some(Self {
            floor_from_sensor: Isometry3::from_parts(Translation3::from(translation), rotation),
            sensor_height_m: plane.d,
        })
    }

    /// The sensor's origin in floor (x, y): where its rays to the floor start.
    pub fn sensor_xy(&self) -> Vector2<f64> {
        self.floor_from_sensor.translation.vector.xy()
    }

    /// A sensor point in the floor frame.
    #[inline]
    pub fn to_floor(&self, p_sensor: &Vector3<f64>) -> Vector3<f64> {
        (self.floor_from_sensor * Point3::from(*p_sensor)).coords
    }

    /// A stored (f32) sensor point in the floor frame, in f64.
    #[inline]
    pub fn point_to_floor(&self, p_sensor: &[f32; 3]) -> Vector3<f64> {
        self.to_floor(&Vector3::new(
            f64::from(p_sensor[0]),
            f64::from(p_sensor[1]),
            f64::from(p_sensor[2]),
        ))
    }

    /// A stored (f32) sensor point in the floor frame, stored as f32 again (for clouds to draw or
    /// record).
    #[inline]
    pub fn point_to_floor_f32(&self, p_sensor: &[f32; 3]) -> [f32; 3] {
        let q = self.point_to_floor(p_sensor);
        [q.x as f32, q.y as f32, q.z as f32]
    }

    /// A floor point in the sensor frame.
    #[inline]
    pub fn to_sensor(&self, p_floor: &Vector3<f64>) -> Vector3<f64> {
        (self.floor_from_sensor.inverse() * Point3::from(*p_floor)).coords
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(1.5 * PI) + 0.5 * PI).abs() < 1e-12);
        assert!((wrap_angle(-0.1) + 0.1).abs() < 1e-12);
        assert!((wrap_angle(4.0 * PI + 0.25) - 0.25).abs() < 1e-9);
    }

    #[test]
    fn degenerate_planes_are_rejected() {
        assert!(Plane::from_coefficients([0.0, 0.0, 0.0, 1.0]).is_none());
        assert!(Plane::from_coefficients([0.0, 0.0, 1.0, f64::NAN]).is_none());
        let floor = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap();
        assert!(FloorFrame::new(&floor, &Vector3::z()).is_none());
        let through_sensor = Plane::from_coefficients([0.0, 0.0, 1.0, 0.0]).unwrap();
        assert!(FloorFrame::new(&through_sensor, &Vector3::y()).is_none());
    }

    #[test]
    fn camera_floor_frame_matches_the_convention() {
        // D435i optical frame: floor at y = 0.5 (y down), forward +z.
        let floor = Plane::from_coefficients([0.0, 1.0, 0.0, -0.5]).unwrap();
        let ff = FloorFrame::new(&floor, &Vector3::z()).unwrap();
        assert!((ff.sensor_height_m - 0.5).abs() < 1e-12);
        // The sensor sits 0.5 m above the floor origin.
        let o = ff.to_floor(&Vector3::zeros());
        assert!((o - Vector3::new(0.0, 0.0, 0.5)).norm() < 1e-12);
        // 2 m ahead on the floor: floor x = 2; 1 m to the right (optical +x): floor y = -1.
        let p = ff.to_floor(&Vector3::new(1.0, 0.5, 2.0));
        assert!((p - Vector3::new(2.0, -1.0, 0.0)).norm() < 1e-12, "{p}");
        let back = ff.to_sensor(&p);
        assert!((back - Vector3::new(1.0, 0.5, 2.0)).norm() < 1e-12);
    }

    #[test]
    fn cube_floor_frame_matches_the_convention() {
        // Cube 1: x right, y forward, z up; floor at z = -1.
        let floor = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap();
        let ff = FloorFrame::new(&floor, &Vector3::y()).unwrap();
        let p = ff.to_floor(&Vector3::new(0.5, 2.0, -1.0));
        assert!((p - Vector3::new(2.0, -0.5, 0.0)).norm() < 1e-12, "{p}");
    }
}
