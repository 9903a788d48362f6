//! Several sensors, one track (docs/fusion.md): every sensor's contour points, brought into one
//! world frame by the sensor's extrinsics, update one tracker in stamp order.
//!
//! Takes, frame by frame and from any of the sensors, the robot's contour points in that sensor's
//! floor frame with their per-point covariances (what each sensor's [`crate::Pipeline`] gives in
//! [`crate::FrameOutput::contour`]); gives the one track in the world frame after each frame
//! ([`FusedTracker::step`]). A frame's points go to the world frame by the SE(2) transform
//! `world_from_floor` of its sensor ([`world_from_floor`], from the sensor's 6-DoF pose and its
//! fitted floor plane, or given directly), their covariances as R_w = C R Cᵀ (C the transform's
//! rotation), and update the track by the iterated EKF in information form
//! ([`crate::track::update_with_noise`]): sequential updates, one per frame, in stamp order, each
//! with its own sensor's noise. Each sensor's σ_m enters through the per-point covariance: the fused
//! model keeps the smallest σ_m of the sensors, and a sensor's points get the rest, (σ_m,s² − σ_m²) I,
//! added to their own covariance, so R_j = N_j + σ_m,s² I + R_f u uᵀ exactly as in the sensor's own
//! tracker.
//!
//! **Late frames.** A frame stamped before the last frame taken is dropped and counted
//! ([`FusedStep::Late`], [`FusedTracker::late_frames`]); a frame with the same stamp is taken (a
//! zero-length prediction). The estimate is never rolled back, so a slow sensor's frame that
//! arrives after a faster one's later frame is lost: a recording merged by stamp
//! ([`FusionPipeline`]) never has one.
//!
//! [`calibrate()`] estimates one sensor's floor frame in another's from their tracks of the same run
//! (the closed-form SE(2) fit and clock-offset search of [`crate::eval::odometry::align_truth`]);
//! [`config`] reads the sensors and their extrinsics from a TOML file.

pub mod calibrate;
pub mod config;
mod pipeline;
pub mod simulated;

pub use calibrate::{Calibration, calibrate};
pub use config::{Extrinsics, FusionError, FusionFile, FusionSensorSpec};
pub use pipeline::{FusedFrame, FusionPipeline, FusionStepError};

use nalgebra::{Isometry3, Matrix2, Point3, Vector2, Vector3};

use crate::config::TrackerConfig;
use crate::eval::align::Se2;
use crate::geometry::FloorFrame;
use crate::robot::RobotModel;
use crate::track::{TrackError, TrackOutput, Tracker};

/// The rotation of an SE(2) transform as a matrix.
pub fn rotation(x: &Se2) -> Matrix2<f64> {
    let (s, c) = x.yaw_rad.sin_cos();
    Matrix2::new(c, -s, s, c)
}

/// `a ∘ b`: first `b`, then `a`.
pub fn compose(a: &Se2, b: &Se2) -> Se2 {
    let t = a.apply(b.t_m);
    Se2 {
        yaw_rad: crate::geometry::wrap_angle(a.yaw_rad + b.yaw_rad),
        t_m: t,
    }
}

/// The inverse transform.
pub fn inverse(x: &Se2) -> Se2 {
    let r = rotation(x).transpose();
    let t = -(r * Vector2::new(x.t_m[0], x.t_m[1]));
    Se2 {
        yaw_rad: crate::geometry::wrap_angle(-x.yaw_rad),
        t_m: [t.x, t.y],
    }
}

/// A sensor's floor frame in the world: the planar part of `world_from_sensor * sensor_from_floor`
/// (yaw of the floor frame's x axis and the floor origin's (x, y) in the world), and the tilt between
/// the fitted floor's normal and the world's z axis (radians; 0 when the fitted plane agrees with the
/// pose).
pub fn world_from_floor(world_from_sensor: &Isometry3<f64>, floor: &FloorFrame) -> (Se2, f64) {
    let world_from_floor = world_from_sensor * floor.floor_from_sensor.inverse();
    let x = world_from_floor.rotation * Vector3::x();
    let z = world_from_floor.rotation * Vector3::z();
    let o = world_from_floor * Point3::origin();
    let tilt = z.z.clamp(-1.0, 1.0).acos();
    (
        Se2 {
            yaw_rad: x.y.atan2(x.x),
            t_m: [o.x, o.y],
        },
        tilt,
    )
}

/// One sensor of a [`FusedTracker`]: what its points need beyond the transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionSensor {
    /// The sensor's own σ_m (its preset's `tracker.sigma_m_m`).
    pub sigma_m_m: f64,
}

/// What [`FusedTracker::step`] made of a frame.
#[derive(Debug)]
pub enum FusedStep {
    /// The frame was taken: the track after it, and its points in the world frame.
    Taken {
        output: Box<TrackOutput>,
        points_world: Vec<Vector2<f64>>,
    },
    /// The frame was stamped before the last frame taken, and dropped.
    Late {
        /// The last frame's stamp.
        last_s: f64,
    },
}

/// One tracker in the world frame fed by several sensors (the module docs give the rule).
#[derive(Debug, Clone)]
pub struct FusedTracker {
    tracker: Tracker,
    sensors: Vec<FusionSensor>,
    /// The fused model's σ_m², the smallest of the sensors'.
    sigma_m2: f64,
    last_stamp_s: Option<f64>,
    frames: usize,
    late: Vec<usize>,
    taken: Vec<usize>,
    noise: Vec<Matrix2<f64>>,
}

impl FusedTracker {
    /// A fused tracker with `config`'s motion and extent model (its `sigma_m_m` is replaced by the
    /// smallest of the sensors'), the prior extent from `robot`, for `sensors` (at least one).
    pub fn new(
        config: &TrackerConfig,
        robot: &RobotModel,
        sensors: &[FusionSensor],
    ) -> Result<Self, FusionError> {
        if sensors.is_empty() {
            return Err(FusionError::NoSensors);
        }
        if let Some((i, s)) = sensors
            .iter()
            .enumerate()
            .find(|(_, s)| !(s.sigma_m_m.is_finite() && s.sigma_m_m > 0.0))
        {
            return Err(FusionError::Invalid {
                key: format!("sensor {i}: tracker.sigma_m_m"),
                message: format!("must be a positive number of metres, got {}", s.sigma_m_m),
            });
        }
        let sigma_m_m = sensors
            .iter()
            .map(|s| s.sigma_m_m)
            .fold(f64::INFINITY, f64::min);
        let config = TrackerConfig {
            sigma_m_m,
            ..config.clone()
        };
        Ok(Self {
            tracker: Tracker::new(&config, robot)?,
            sensors: sensors.to_vec(),
            sigma_m2: sigma_m_m * sigma_m_m,
            last_stamp_s: None,
            frames: 0,
            late: vec![0; sensors.len()],
            taken: vec![0; sensors.len()],
            noise: Vec::new(),
        })
    }

    /// The one tracker.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// Frames dropped as late, per sensor.
    pub fn late_frames(&self) -> &[usize] {
        &self.late
    }

    /// Frames taken, per sensor.
    pub fn taken_frames(&self) -> &[usize] {
        &self.taken
    }

    /// Takes sensor `sensor`'s frame at `stamp_s`: its contour points `points_floor` in its floor
    /// frame with their covariances `noise_floor` (empty: none; as [`crate::track::Contour`]),
    /// brought into the world by `world_from_floor`. No points: the track coasts.
    ///
    /// Errors: an unknown sensor, a non-finite stamp. A late frame is not an error
    /// ([`FusedStep::Late`]).
    pub fn step(
        &mut self,
        sensor: usize,
        stamp_s: f64,
        world_from_floor: &Se2,
        points_floor: &[Vector2<f64>],
        noise_floor: &[Matrix2<f64>],
    ) -> Result<FusedStep, FusionError> {
        self.step_together(
            stamp_s,
            &[SensorPoints {
                sensor,
                world_from_floor: *world_from_floor,
                points_floor,
                noise_floor,
            }],
        )
    }

    /// Takes several sensors' frames of one stamp in one update, their points stacked (sensors
    /// triggered together); [`FusedTracker::step`] is this with one frame. A new track's centre is
    /// moved away from the first frame's sensor. The late-frame rule counts a late group against
    /// each of its frames' sensors.
    pub fn step_together(
        &mut self,
        stamp_s: f64,
        frames: &[SensorPoints],
    ) -> Result<FusedStep, FusionError> {
        if let Some(f) = frames.iter().find(|f| f.sensor >= self.sensors.len()) {
            return Err(FusionError::UnknownSensor {
                sensor: f.sensor,
                sensors: self.sensors.len(),
            });
        }
        if let Some(last_s) = self.last_stamp_s
            && stamp_s < last_s
        {
            for f in frames {
                self.late[f.sensor] += 1;
            }
            return Ok(FusedStep::Late { last_s });
        }
        let prediction = self.tracker.predict(self.frames, stamp_s)?;
        let mut points_world = Vec::new();
        self.noise.clear();
        for f in frames {
            let c = rotation(&f.world_from_floor);
            let t = Vector2::new(f.world_from_floor.t_m[0], f.world_from_floor.t_m[1]);
            points_world.extend(f.points_floor.iter().map(|p| c * p + t));
            // R_w = C R Cᵀ, plus the sensor's σ_m² beyond the fused model's (module docs).
            let sigma = self.sensors[f.sensor].sigma_m_m;
            let extra = Matrix2::identity() * (sigma * sigma - self.sigma_m2).max(0.0);
            self.noise.extend((0..f.points_floor.len()).map(|j| {
                f.noise_floor
                    .get(j)
                    .map_or(extra, |n| c * n * c.transpose() + extra)
            }));
        }
        let origin = frames.first().map_or_else(Vector2::zeros, |f| {
            Vector2::new(f.world_from_floor.t_m[0], f.world_from_floor.t_m[1])
        });
        let output =
            self.tracker
                .update_points_from(prediction, &points_world, &self.noise, origin);
        self.last_stamp_s = Some(stamp_s);
        self.frames += 1;
        for f in frames {
            self.taken[f.sensor] += 1;
        }
        Ok(FusedStep::Taken {
            output: Box::new(output),
            points_world,
        })
    }
}

/// One sensor's frame for [`FusedTracker::step_together`].
#[derive(Debug, Clone, Copy)]
pub struct SensorPoints<'a> {
    pub sensor: usize,
    /// The sensor's floor frame in the world.
    pub world_from_floor: Se2,
    /// The contour points, in the sensor's floor frame.
    pub points_floor: &'a [Vector2<f64>],
    /// Their covariances (empty: none), floor frame, m².
    pub noise_floor: &'a [Matrix2<f64>],
}

impl From<TrackError> for FusionError {
    fn from(e: TrackError) -> Self {
        FusionError::Track(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::config::Sensor;
    use crate::track::TrackStatus;
    use nalgebra::{DMatrix, DVector};

    /// A sensor's view: contour points and their covariances, its floor frame.
    type View = (Vec<Vector2<f64>>, Vec<Matrix2<f64>>);

    /// The robot's outline (a circle of 0.17 m about `c`, world frame) as seen from `sensor`: points
    /// within ±70° of the direction to the sensor, jittered by `jitter_m` (deterministic), in the
    /// sensor's floor frame `world_from_floor`, each with an anisotropic covariance (floor frame).
    fn view(c: Vector2<f64>, sensor: &Se2, jitter_m: f64, seed: u64) -> View {
        let s = Vector2::new(sensor.t_m[0], sensor.t_m[1]);
        let toward = (s - c).y.atan2((s - c).x);
        let floor_from_world = inverse(sensor);
        let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut noise = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut pts, mut cov) = (Vec::new(), Vec::new());
        for i in 0..15 {
            let a = toward + (-70.0 + 10.0 * i as f64).to_radians();
            let p = c + 0.17 * Vector2::new(a.cos(), a.sin());
            let q = floor_from_world.apply([p.x, p.y]);
            pts.push(Vector2::new(
                q[0] + jitter_m * noise(),
                q[1] + jitter_m * noise(),
            ));
            cov.push(Matrix2::new(4e-4, 1e-4, 1e-4, 1e-4));
        }
        (pts, cov)
    }

    fn sensors() -> [Se2; 2] {
        [
            Se2 {
                yaw_rad: 0.0,
                t_m: [0.0, 0.2],
            },
            Se2 {
                yaw_rad: 1.2,
                t_m: [2.5, -1.5],
            },
        ]
    }

    fn fused(max_iterations: usize) -> FusedTracker {
        let mut config = Config::preset(Sensor::Cube1).tracker;
        config.max_iterations = max_iterations;
        let specs = [
            FusionSensor { sigma_m_m: 0.015 },
            FusionSensor { sigma_m_m: 0.005 },
        ];
        FusedTracker::new(&config, &RobotModel::turtlebot4(), &specs).unwrap()
    }

    fn taken(step: FusedStep) -> TrackOutput {
        match step {
            FusedStep::Taken { output, .. } => *output,
            FusedStep::Late { last_s } => panic!("late after {last_s}"),
        }
    }

    #[test]
    fn transforms_invert_and_compose() {
        let [a, b] = sensors();
        let ab = compose(&a, &b);
        let p = [0.3, -0.7];
        let q = ab.apply(p);
        let r = a.apply(b.apply(p));
        assert!((q[0] - r[0]).abs() < 1e-12 && (q[1] - r[1]).abs() < 1e-12);
        let back = inverse(&b).apply(b.apply(p));
        assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
        assert!(
            FusedTracker::new(
                &Config::preset(Sensor::Cube1).tracker,
                &RobotModel::turtlebot4(),
                &[]
            )
            .is_err()
        );
        let bad = FusedTracker::new(
            &Config::preset(Sensor::Cube1).tracker,
            &RobotModel::turtlebot4(),
            &[FusionSensor {
                sigma_m_m: f64::NAN,
            }],
        );
        assert!(bad.unwrap_err().to_string().contains("sigma_m_m"));
    }

    /// Two sensors' frames of one stamp, in their own floor frames, fused in information form equal
    /// the dense EKF update (S = H P Hᵀ + R, 2m × 2m) on the same points brought into the world, each
    /// with its sensor's R rotated into the world and its own σ_m.
    #[test]
    fn two_sensors_fused_equal_the_dense_batch_update() {
        let frames = sensors();
        let mut f = fused(1);
        let c0 = Vector2::new(2.0, -0.3);
        let views: Vec<_> = frames
            .iter()
            .enumerate()
            .map(|(k, s)| view(c0, s, 0.004, k as u64))
            .collect();
        fn together<'a>(views: &'a [View], frames: &[Se2; 2]) -> Vec<SensorPoints<'a>> {
            views
                .iter()
                .zip(frames)
                .enumerate()
                .map(|(k, ((p, n), s))| SensorPoints {
                    sensor: k,
                    world_from_floor: *s,
                    points_floor: p,
                    noise_floor: n,
                })
                .collect()
        }
        assert!(taken(f.step_together(0.0, &together(&views, &frames)).unwrap()).started);
        let c1 = Vector2::new(2.02, -0.29);
        let views: Vec<_> = frames
            .iter()
            .enumerate()
            .map(|(k, s)| view(c1, s, 0.004, 10 + k as u64))
            .collect();
        let mut shadow = f.tracker().clone();
        let prior = shadow.predict(1, 0.1).unwrap().estimate().unwrap().clone();
        let out = taken(f.step_together(0.1, &together(&views, &frames)).unwrap());
        assert_eq!(out.status, TrackStatus::Tracking);
        assert_eq!(out.points_used, 30);
        let post = out.estimate.unwrap();

        // The dense reference, at x⁻ (one EKF step).
        let model = f.tracker().model();
        let mut z = Vec::new();
        let mut n_world = Vec::new();
        for (k, (p, n)) in views.iter().enumerate() {
            let c = rotation(&frames[k]);
            let sigma = [0.015_f64, 0.005][k];
            for (pj, nj) in p.iter().zip(n) {
                let w = frames[k].apply([pj.x, pj.y]);
                z.push(Vector2::new(w[0], w[1]));
                n_world.push(
                    c * nj * c.transpose() + Matrix2::identity() * (sigma * sigma - 0.005 * 0.005),
                );
            }
        }
        let (h, jac, r_model) = model.measurement_model(&prior.x, &z);
        assert_eq!(r_model.len(), 30);
        let m = 2 * z.len();
        let mut r = DMatrix::zeros(m, m);
        let mut zz = DVector::zeros(m);
        for j in 0..z.len() {
            let rj = r_model[j] + n_world[j];
            r.view_mut((2 * j, 2 * j), (2, 2)).copy_from(&rj);
            zz[2 * j] = z[j].x;
            zz[2 * j + 1] = z[j].y;
        }
        let p = &prior.p;
        let s = &jac * p * jac.transpose() + &r;
        let k_gain = p * jac.transpose() * s.try_inverse().unwrap();
        let x = &prior.x + &k_gain * (&zz - &h);
        let i_kh = DMatrix::identity(p.nrows(), p.nrows()) - &k_gain * &jac;
        let p_post = &i_kh * p * i_kh.transpose() + &k_gain * &r * k_gain.transpose();
        let dx = (&post.x - &x).abs().max();
        let dp = (&post.p - &p_post).abs().max() / p_post.abs().max();
        assert!(dx < 1e-9, "state differs by {dx}");
        assert!(dp < 1e-8, "covariance differs by {dp} (relative)");
        // And the fused update moved the centre towards the truth.
        assert!((post.position() - c1).norm() < (prior.position() - c1).norm());
    }

    #[test]
    fn a_late_frame_is_dropped_counted_and_changes_nothing() {
        let frames = sensors();
        let mut f = fused(10);
        let c = Vector2::new(2.0, -0.3);
        let (p0, n0) = view(c, &frames[0], 0.003, 1);
        let (p1, n1) = view(c, &frames[1], 0.003, 2);
        taken(f.step(0, 0.0, &frames[0], &p0, &n0).unwrap());
        let before = taken(f.step(1, 0.2, &frames[1], &p1, &n1).unwrap())
            .estimate
            .unwrap();
        // Sensor 0's frame of 0.1 s arrives after sensor 1's of 0.2 s.
        match f.step(0, 0.1, &frames[0], &p0, &n0).unwrap() {
            FusedStep::Late { last_s } => assert_eq!(last_s, 0.2),
            FusedStep::Taken { .. } => panic!("a late frame was taken"),
        }
        assert_eq!(f.late_frames(), &[1, 0]);
        assert_eq!(f.taken_frames(), &[1, 1]);
        assert_eq!(f.tracker().estimate().unwrap(), &before);
        // The same stamp again is not late.
        let out = taken(f.step(0, 0.2, &frames[0], &p0, &n0).unwrap());
        assert_eq!(out.status, TrackStatus::Tracking);
        assert_eq!(f.late_frames(), &[1, 0]);
        assert!(matches!(
            f.step(2, 0.3, &frames[0], &p0, &n0),
            Err(FusionError::UnknownSensor {
                sensor: 2,
                sensors: 2
            })
        ));
        assert!(f.step(0, f64::NAN, &frames[0], &p0, &n0).is_err());
    }

    /// Sensor 0 at 10 Hz, sensor 1 at 30 Hz; sensor 1 falls silent for 5 s and returns. The track
    /// lives on sensor 0 alone, stays on the robot, and takes sensor 1 again.
    #[test]
    fn a_sensor_dropping_out_for_five_seconds_and_returning() {
        let frames = sensors();
        let mut f = fused(10);
        let truth = |t: f64| Vector2::new(2.0 + 0.1 * (0.4 * t).sin(), -1.0 + 0.2 * t);
        let mut stamps: Vec<(f64, usize)> = (0..=120).map(|i| (i as f64 / 10.0, 0)).collect();
        stamps.extend((0..=360).map(|i| (i as f64 / 30.0, 1)));
        stamps.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let silent = |k: usize, t: f64| k == 1 && (4.0..9.0).contains(&t);
        let (mut worst_out, mut worst_in) = (0.0_f64, 0.0_f64);
        let mut sensor1_after = 0;
        for (i, &(t, k)) in stamps.iter().enumerate() {
            if silent(k, t) {
                continue;
            }
            let (p, n) = view(truth(t), &frames[k], 0.004, i as u64);
            let out = taken(f.step(k, t, &frames[k], &p, &n).unwrap());
            assert_eq!(out.status, TrackStatus::Tracking, "frame {i} at {t} s");
            assert!(!out.started || i == 0, "the track restarted at {t} s");
            let e = (out.estimate.unwrap().position() - truth(t)).norm();
            if t > 1.0 {
                if (4.0..9.0).contains(&t) {
                    worst_in = worst_in.max(e);
                } else {
                    worst_out = worst_out.max(e);
                }
            }
            if k == 1 && t >= 9.0 {
                sensor1_after += 1;
            }
        }
        assert!(worst_in < 0.03, "{worst_in} m during the dropout");
        assert!(worst_out < 0.03, "{worst_out} m with both sensors");
        assert_eq!(sensor1_after, 91);
        assert_eq!(f.late_frames(), &[0, 0]);
        assert_eq!(f.taken_frames(), &[121, 361 - 150]);
    }
}
