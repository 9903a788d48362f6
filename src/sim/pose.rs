//! Where a sensor stands: floor position, height, facing yaw and downward pitch, and the rigid
//! transform to its own frame (D435i optical: x right, y down, z forward; Cube 1: x right, y forward,
//! z up — docs/sensors.md).
//!
//! Takes a [`SensorPose`] and the sensor kind, gives `world_from_sensor` and the floor plane in the
//! sensor frame, from which `geometry::FloorFrame` builds the truth frame exactly as the detector
//! builds it from its fitted plane.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::Sensor;
use crate::geometry::Plane;

/// A sensor's pose in the world (floor z = 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorPose {
    /// (x, y) on the floor, world frame.
    pub position_m: [f64; 2],
    /// Height of the sensor origin above the floor.
    pub height_m: f64,
    /// Facing direction from world +x, counter-clockwise.
    pub yaw_deg: f64,
    /// Downward pitch of the forward axis (positive looks down).
    pub pitch_down_deg: f64,
}

impl SensorPose {
    /// The default scenario's pose for `sensor`: D435i at (0, −0.2, 0.5) level, Cube 1 at (0, 0.2, 1.0)
    /// pitched down 20°, both facing +x.
    pub fn preset(sensor: Sensor) -> Self {
        match sensor {
            Sensor::D435i => Self {
                position_m: [0.0, -0.2],
                height_m: 0.5,
                yaw_deg: 0.0,
                pitch_down_deg: 0.0,
            },
            Sensor::Cube1 => Self {
                position_m: [0.0, 0.2],
                height_m: 1.0,
                yaw_deg: 0.0,
                pitch_down_deg: 20.0,
            },
        }
    }

    /// True when every number is finite and the height positive.
    pub fn is_valid(&self) -> bool {
        self.position_m.iter().all(|v| v.is_finite())
            && self.height_m.is_finite()
            && self.height_m > 0.0
            && self.yaw_deg.is_finite()
            && self.pitch_down_deg.is_finite()
            && self.pitch_down_deg.abs() < 89.0
    }

    /// `p_world = world_from_sensor * p_sensor` for a sensor of `kind`.
    pub fn world_from_sensor(&self, kind: Sensor) -> Isometry3<f64> {
        let (sy, cy) = self.yaw_deg.to_radians().sin_cos();
        let (sp, cp) = self.pitch_down_deg.to_radians().sin_cos();
        let forward = Vector3::new(cy * cp, sy * cp, -sp);
        let right = Vector3::new(sy, -cy, 0.0);
        let up = right.cross(&forward);
        let m = match kind {
            Sensor::D435i => Matrix3::from_columns(&[right, -up, forward]),
            Sensor::Cube1 => Matrix3::from_columns(&[right, forward, up]),
        };
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
        Isometry3::from_parts(
            Translation3::new(self.position_m[0], self.position_m[1], self.height_m),
            rotation,
        )
    }

    /// The floor plane (world z = 0) in the sensor frame.
    pub fn floor_in_sensor(&self, kind: Sensor) -> Plane {
        let w = self.world_from_sensor(kind);
        // p_w = R p_s + t, floor z_w = 0: (Rᵀ e_z) · p_s + t_z = 0.
        let normal = w.rotation.inverse() * Vector3::z();
        Plane {
            normal,
            d: w.translation.vector.z,
        }
    }
}

/// The sensor's forward axis in its own frame (the presets' `sensor.forward_axis`).
pub fn forward_axis(kind: Sensor) -> Vector3<f64> {
    match kind {
        Sensor::D435i => Vector3::z(),
        Sensor::Cube1 => Vector3::y(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::geometry::FloorFrame;

    #[test]
    fn level_camera_plane_matches_the_paper_and_axes_follow_the_convention() {
        let pose = SensorPose::preset(Sensor::D435i);
        let plane = pose.floor_in_sensor(Sensor::D435i);
        // The paper's camera plane [0, 1, 0, -0.5]: floor at y = 0.5 (y down); ours faces the sensor.
        let c = plane.coefficients();
        assert!((c[1].abs() - 1.0).abs() < 1e-12 && (c[3].abs() - 0.5).abs() < 1e-12);
        let w = pose.world_from_sensor(Sensor::D435i);
        // Optical z forward = world +x; optical y down = world −z; optical x right = world −y.
        assert!((w.rotation * Vector3::z() - Vector3::x()).norm() < 1e-12);
        assert!((w.rotation * Vector3::y() + Vector3::z()).norm() < 1e-12);
        assert!((w.rotation * Vector3::x() + Vector3::y()).norm() < 1e-12);
        // Config's forward axis agrees.
        let f = Config::preset(Sensor::D435i).sensor.forward_axis;
        assert_eq!(Vector3::from(f), forward_axis(Sensor::D435i));
    }

    #[test]
    fn pitched_cube_floor_frame_is_the_world_shifted() {
        let pose = SensorPose::preset(Sensor::Cube1);
        let plane = pose.floor_in_sensor(Sensor::Cube1);
        let ff = FloorFrame::new(&plane, &forward_axis(Sensor::Cube1)).unwrap();
        assert!((ff.sensor_height_m - 1.0).abs() < 1e-12);
        // A world floor point (2, 0.2 + 0.5, 0) is 2 m ahead, 0.5 m left in the floor frame.
        let w = pose.world_from_sensor(Sensor::Cube1);
        let p_sensor = w.inverse() * nalgebra::Point3::new(2.0, 0.7, 0.0);
        let p_floor = ff.to_floor(&p_sensor.coords);
        assert!(
            (p_floor - Vector3::new(2.0, 0.5, 0.0)).norm() < 1e-12,
            "{p_floor}"
        );
        // Pitched down: the forward axis points below the horizon.
        assert!((w.rotation * Vector3::y()).z < -0.3);
    }
}
