//! A walking person: moving clutter both sensors see, never the robot.
//!
//! Takes a [`Person`] (a straight walk from `from_m` to `to_m` at `speed_mps`, and the body's
//! dimensions, world frame, lengths in metres) and a time, gives the person's world-frame
//! [`Primitive`]s then: two leg cylinders swinging about the hips, a torso box and a head sphere.
//! Outside the walk (before `start_s`, after reaching `to_m`) the person is not in the room: they
//! come in and leave through a door, a gap in the clutter, a corridor.
//!
//! The gait is the textbook pendulum (Inman, Ralston & Todd, *Human Walking*, 1981): each leg swings
//! sinusoidally about its hip, θ(s) = ±A sin(π s / step), s the distance walked, the two legs in
//! antiphase, so one leg is forward while the other is back and both pass the vertical every step.
//! The amplitude makes the feet one step apart at the extremes, 2 L sin A = step (A = 24° for a
//! 0.7 m step on 0.85 m legs), and the hip stays at L cos A, the height at which the extreme legs
//! reach the floor (the vertical leg ends L (1 − cos A) below it, hidden by the floor).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::robot::PosedRobot;
use crate::raycast::Primitive;

/// A person walking a straight line, with their body's dimensions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Person {
    /// Where the walk starts (world frame, on the floor).
    pub from_m: [f64; 2],
    /// Where it ends.
    pub to_m: [f64; 2],
    /// When the person is at `from_m` (may be before 0: already walking when the run starts).
    pub start_s: f64,
    pub speed_mps: f64,
    /// Distance per step (from one foot's contact to the other's; half a gait cycle).
    pub step_m: f64,
    /// From the floor to the top of the head.
    pub height_m: f64,
    /// Hip joint to sole.
    pub leg_length_m: f64,
    pub leg_radius_m: f64,
    /// Width (across the walk), depth (along it) and height of the torso box, which stands on the
    /// hips.
    pub torso_m: [f64; 3],
    pub head_radius_m: f64,
}

/// The parts of a person at one instant (world frame), for tests and figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PersonPose {
    /// Body centre on the floor.
    pub centre_m: [f64; 2],
    /// Walking direction (rad from world x).
    pub heading_rad: f64,
    /// Leg angles from the vertical, left then right, positive forward.
    pub leg_rad: [f64; 2],
    /// Foot (bottom end of the leg axis) of the left and right leg, world frame.
    pub feet_m: [Vector3<f64>; 2],
}

impl Person {
    /// Length of the walk.
    pub fn walk_m(&self) -> f64 {
        (self.to_m[0] - self.from_m[0]).hypot(self.to_m[1] - self.from_m[1])
    }

    /// When the person reaches `to_m` and leaves.
    pub fn end_s(&self) -> f64 {
        self.start_s + self.walk_m() / self.speed_mps
    }

    /// Amplitude A of the leg swing: 2 L sin A = step.
    pub fn swing_rad(&self) -> f64 {
        (self.step_m / (2.0 * self.leg_length_m)).asin()
    }

    /// Height of the hip joints above the floor.
    pub fn hip_height_m(&self) -> f64 {
        self.leg_length_m * self.swing_rad().cos()
    }

    /// A description of the first bad field (named under `key`), if any.
    pub fn check(&self, key: &str) -> Result<(), String> {
        let finite =
            self.from_m.iter().chain(&self.to_m).all(|v| v.is_finite()) && self.start_s.is_finite();
        if !finite {
            return Err(format!("{key}: from_m, to_m and start_s must be finite"));
        }
        for (k, v) in [
            ("speed_mps", self.speed_mps),
            ("step_m", self.step_m),
            ("height_m", self.height_m),
            ("leg_length_m", self.leg_length_m),
            ("leg_radius_m", self.leg_radius_m),
            ("torso_m[0]", self.torso_m[0]),
            ("torso_m[1]", self.torso_m[1]),
            ("torso_m[2]", self.torso_m[2]),
            ("head_radius_m", self.head_radius_m),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 100.0) {
                return Err(format!("{key}.{k} must be in (0, 100), got {v}"));
            }
        }
        if self.walk_m() < 1e-3 {
            return Err(format!("{key}: from_m and to_m must differ"));
        }
        if self.step_m >= 2.0 * self.leg_length_m {
            return Err(format!(
                "{key}.step_m must be below twice leg_length_m ({}), got {}",
                2.0 * self.leg_length_m,
                self.step_m
            ));
        }
        if 2.0 * self.leg_radius_m >= self.torso_m[0] / 2.0 {
            return Err(format!(
                "{key}.leg_radius_m must be below a quarter of the torso width ({}), got {}",
                self.torso_m[0] / 4.0,
                self.leg_radius_m
            ));
        }
        let stack = self.hip_height_m() + self.torso_m[2] + 2.0 * self.head_radius_m;
        if stack > self.height_m {
            return Err(format!(
                "{key}.height_m ({}) is below hips + torso + head ({stack:.3} m)",
                self.height_m
            ));
        }
        Ok(())
    }

    /// Distance walked at `t_s`, when the person is in the room then.
    fn walked_m(&self, t_s: f64) -> Option<f64> {
        let s = self.speed_mps * (t_s - self.start_s);
        (0.0..=self.walk_m()).contains(&s).then_some(s)
    }

    /// Unit walking direction.
    fn direction(&self) -> [f64; 2] {
        let l = self.walk_m();
        [
            (self.to_m[0] - self.from_m[0]) / l,
            (self.to_m[1] - self.from_m[1]) / l,
        ]
    }

    /// The body centre on the floor at `t_s`, when the person is in the room.
    pub fn centre_at(&self, t_s: f64) -> Option<[f64; 2]> {
        let s = self.walked_m(t_s)?;
        let u = self.direction();
        Some([self.from_m[0] + s * u[0], self.from_m[1] + s * u[1]])
    }

    /// Where the body is at `t_s` and how the legs stand, when the person is in the room.
    pub fn pose_at(&self, t_s: f64) -> Option<PersonPose> {
        let s = self.walked_m(t_s)?;
        let c = self.centre_at(t_s)?;
        let u = self.direction();
        let n = [-u[1], u[0]];
        let theta = self.swing_rad() * (std::f64::consts::PI * s / self.step_m).sin();
        let leg_rad = [theta, -theta];
        let half_hips = self.torso_m[0] / 2.0 - self.leg_radius_m;
        let hip_z = self.hip_height_m();
        let feet_m = [1.0, -1.0].map(|side: f64| {
            let a = if side > 0.0 { leg_rad[0] } else { leg_rad[1] };
            let hip = Vector3::new(
                c[0] + side * half_hips * n[0],
                c[1] + side * half_hips * n[1],
                hip_z,
            );
            hip + self.leg_length_m * Vector3::new(a.sin() * u[0], a.sin() * u[1], -a.cos())
        });
        Some(PersonPose {
            centre_m: c,
            heading_rad: u[1].atan2(u[0]),
            leg_rad,
            feet_m,
        })
    }

    /// The person's primitives at `t_s` (left leg, right leg, torso, head) written into `out`
    /// (cleared first); false, with `out` empty, when the person is not in the room.
    pub fn parts_into(&self, t_s: f64, out: &mut Vec<Primitive>) -> bool {
        out.clear();
        let Some(p) = self.pose_at(t_s) else {
            return false;
        };
        let (c, hip_z, l) = (p.centre_m, self.hip_height_m(), self.leg_length_m);
        let u = Vector3::new(p.heading_rad.cos(), p.heading_rad.sin(), 0.0);
        let n = Vector3::new(-u.y, u.x, 0.0);
        let half_hips = self.torso_m[0] / 2.0 - self.leg_radius_m;
        for (side, a) in [(1.0, p.leg_rad[0]), (-1.0, p.leg_rad[1])] {
            let hip = Vector3::new(c[0], c[1], hip_z) + side * half_hips * n;
            let axis = u * a.sin() - Vector3::z() * a.cos();
            out.push(Primitive::Cylinder {
                centre: hip + axis * (l / 2.0),
                axis,
                radius_m: self.leg_radius_m,
                half_length_m: l / 2.0,
            });
        }
        let [w, d, h] = self.torso_m;
        let torso = Isometry3::from_parts(
            Translation3::new(c[0], c[1], hip_z + h / 2.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, p.heading_rad),
        );
        out.push(Primitive::oriented_box(&torso, Vector3::new(d, w, h)));
        let r = self.head_radius_m;
        let head = Isometry3::translation(c[0], c[1], self.height_m - r);
        out.push(Primitive::sphere(&head, r));
        true
    }

    /// Horizontal distance from the body centre that contains every part, for any leg angle.
    fn reach_m(&self) -> f64 {
        let half_hips = self.torso_m[0] / 2.0 - self.leg_radius_m;
        let legs = half_hips.hypot(self.step_m / 2.0) + self.leg_radius_m;
        let torso = (self.torso_m[0] / 2.0).hypot(self.torso_m[1] / 2.0);
        legs.max(torso).max(self.head_radius_m)
    }

    /// World-frame bounds `(min, max)` of every place the person is during `[t0_s, t1_s]`; `None`
    /// when they are not in the room at any time in it.
    pub fn swept_bounds(&self, t0_s: f64, t1_s: f64) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let (a, b) = (t0_s.max(self.start_s), t1_s.min(self.end_s()));
        if a > b {
            return None;
        }
        // A straight walk: the centres at the two ends bound every centre between.
        let (p, q) = (self.centre_at(a)?, self.centre_at(b)?);
        let r = self.reach_m() + 1e-6;
        // The vertical leg reaches L (1 − cos A) below the floor, plus its cap's rim.
        let z_lo = self.hip_height_m() - self.leg_length_m - self.leg_radius_m;
        Some((
            Vector3::new(p[0].min(q[0]) - r, p[1].min(q[1]) - r, z_lo),
            Vector3::new(p[0].max(q[0]) + r, p[1].max(q[1]) + r, self.height_m + 1e-6),
        ))
    }

    /// The person at `t_s` as the stereo camera casts it (primitives and bounds), when in the room.
    pub fn posed(&self, t_s: f64) -> Option<PosedRobot> {
        let mut primitives = Vec::with_capacity(4);
        if !self.parts_into(t_s, &mut primitives) {
            return None;
        }
        Some(PosedRobot {
            primitives,
            bounds: self.swept_bounds(t_s, t_s)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raycast::{Ray, nearest_hit};

    /// A 1.75 m person walking +x from (0, 0) at 1.3 m/s from t = 0, 0.7 m steps on 0.84 m legs.
    fn walker() -> Person {
        Person {
            from_m: [0.0, 0.0],
            to_m: [5.0, 0.0],
            start_s: 0.0,
            speed_mps: 1.3,
            step_m: 0.7,
            height_m: 1.75,
            leg_length_m: 0.84,
            leg_radius_m: 0.065,
            torso_m: [0.35, 0.22, 0.58],
            head_radius_m: 0.1,
        }
    }

    #[test]
    fn outside_the_walk_nobody_is_there() {
        let p = walker();
        let mut out = vec![Primitive::sphere(&Isometry3::identity(), 1.0)];
        assert!(!p.parts_into(-0.01, &mut out) && out.is_empty());
        assert!(p.pose_at(p.end_s() + 0.01).is_none());
        assert!(p.swept_bounds(-2.0, -0.5).is_none());
        assert!(p.posed(p.end_s() + 1.0).is_none());
        assert!(p.parts_into(p.end_s() - 0.01, &mut out) && out.len() == 4);
        // Half in the walk: the bounds are those of the part inside it.
        let (lo, hi) = p.swept_bounds(-1.0, 1.0).unwrap();
        assert!(lo.x < 0.0 && hi.x > 1.3 && hi.x < 1.3 + 0.5);
    }

    /// The legs alternate: the left foot ahead of the hips while the right is behind, one step
    /// (0.7 m) apart at the extremes, both under the hips at every step's middle, swapped a step
    /// later; the extreme feet touch the floor.
    #[test]
    fn legs_swing_in_antiphase_one_step_apart() {
        let p = walker();
        let step_s = p.step_m / p.speed_mps;
        let a = p.swing_rad();
        assert!((2.0 * p.leg_length_m * a.sin() - p.step_m).abs() < 1e-12);
        assert!((a.to_degrees() - 24.6).abs() < 0.1, "{}", a.to_degrees());
        // Half a step in: the left leg fully forward, the right fully back.
        let q = p.pose_at(step_s / 2.0).unwrap();
        assert!((q.leg_rad[0] - a).abs() < 1e-9 && (q.leg_rad[1] + a).abs() < 1e-9);
        let [left, right] = q.feet_m;
        let hips_x = q.centre_m[0];
        assert!(left.x > hips_x + 0.3 && right.x < hips_x - 0.3);
        assert!((left.x - right.x - p.step_m).abs() < 1e-9);
        assert!(left.z.abs() < 1e-9 && right.z.abs() < 1e-9);
        // The feet stand apart across the walk by the hip width.
        assert!((left.y - right.y - 2.0 * (0.35 / 2.0 - 0.065)).abs() < 1e-9);
        // A step later the legs have swapped; at a whole step both are vertical.
        let r = p.pose_at(1.5 * step_s).unwrap();
        assert!((r.leg_rad[0] + a).abs() < 1e-9 && (r.leg_rad[1] - a).abs() < 1e-9);
        assert!(r.feet_m[0].x < r.feet_m[1].x);
        let v = p.pose_at(step_s).unwrap();
        assert!(v.leg_rad[0].abs() < 1e-9 && (v.feet_m[0].x - v.centre_m[0]).abs() < 1e-9);
        assert!((v.centre_m[0] - p.step_m).abs() < 1e-9);
    }

    /// Rays find each part where the geometry puts it: the head's top at the height, the torso's
    /// front at depth / 2, the forward leg's shin ahead of the hips; a ray between the legs at
    /// ankle height in mid-swing passes; nothing is hit outside the bounds.
    #[test]
    fn rays_hit_head_torso_and_legs_where_they_are() {
        let p = walker();
        let t = p.step_m / p.speed_mps / 2.0;
        let c = p.centre_at(t).unwrap();
        let mut prims = Vec::new();
        assert!(p.parts_into(t, &mut prims));
        let hit = |o: [f64; 3], d: [f64; 3]| {
            nearest_hit(
                &Ray {
                    origin: Vector3::from(o),
                    dir: Vector3::from(d),
                },
                &prims,
            )
        };
        // From above: the head's top at 1.75 m.
        let (d, i) = hit([c[0], c[1], 3.0], [0.0, 0.0, -1.0]).unwrap();
        assert_eq!(i, 3);
        assert!((3.0 - d - 1.75).abs() < 1e-9);
        // From ahead at chest height: the torso's front face at c + depth / 2.
        let chest = p.hip_height_m() + 0.3;
        let (d, i) = hit([c[0] + 3.0, c[1], chest], [-1.0, 0.0, 0.0]).unwrap();
        assert_eq!(i, 2);
        assert!((c[0] + 3.0 - d - (c[0] + 0.11)).abs() < 1e-9);
        // From the side at shin height in the left leg's line: the forward left leg ahead of c.
        let feet = p.pose_at(t).unwrap().feet_m;
        let shin = Vector3::new(feet[0].x, feet[0].y, 0.0) * 0.8
            + Vector3::new(c[0], feet[0].y, p.hip_height_m()) * 0.2;
        let (_, i) = hit([shin.x, shin.y + 2.0, shin.z], [0.0, -1.0, 0.0]).unwrap();
        assert_eq!(i, 0);
        // At ankle height, midway between the feet: no leg there.
        assert!(hit([c[0], c[1] + 2.0, 0.05], [0.0, -1.0, 0.0]).is_none());
        // Every hit of rays across the person lies inside the bounds.
        let (lo, hi) = p.swept_bounds(t, t).unwrap();
        for k in 0..200 {
            let z = k as f64 * 0.01;
            for dir in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.7, 0.7, -0.1]] {
                let o = [c[0] - 2.0 * dir[0], c[1] - 2.0 * dir[1], z - 2.0 * dir[2]];
                if let Some((d, _)) = hit(o, dir) {
                    let q = Vector3::from(o) + Vector3::from(dir) * d;
                    assert!((0..3).all(|a| q[a] >= lo[a] - 1e-9 && q[a] <= hi[a] + 1e-9));
                }
            }
        }
    }

    #[test]
    fn bad_bodies_are_named() {
        let ok = walker();
        assert!(ok.check("people[0]").is_ok());
        let short = Person {
            height_m: 1.2,
            ..walker()
        };
        let e = short.check("people[0]").unwrap_err();
        assert!(e.contains("people[0].height_m"), "{e}");
        let long_step = Person {
            step_m: 1.8,
            ..walker()
        };
        assert!(long_step.check("p").unwrap_err().contains("step_m"));
        let nan = Person {
            speed_mps: f64::NAN,
            ..walker()
        };
        assert!(nan.check("p").unwrap_err().contains("speed_mps"));
        let still = Person {
            to_m: [0.0, 0.0],
            ..walker()
        };
        assert!(still.check("p").unwrap_err().contains("differ"));
    }
}
