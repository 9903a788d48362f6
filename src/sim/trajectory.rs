//! Robot trajectories: a start pose and a chain of straight lines and circular arcs driven at constant
//! speed by a differential-drive (unicycle) robot, sampled at any time.
//!
//! Takes a [`Trajectory`] (the presets [`Trajectory::straight`] and [`Trajectory::turn`] of the default
//! scenario, or a TOML file) and gives the robot's [`RobotState`] at time `t`: ẋ = v cos θ, ẏ = v sin θ,
//! θ̇ = v κ with κ = 0 on lines and ±1/r on arcs, integrated in closed form. Position and heading
//! are continuous (C¹ paths); the yaw rate steps at segment joins, as a differential drive's wheel
//! speeds do. After the last segment the robot stands still at the end pose.
//!
//! Trajectory file (TOML), either segments:
//! ```toml
//! speed_mps = 0.2
//! start_m = [1.65, -0.8]
//! heading_deg = 90.0
//! segments = [
//!   { kind = "straight", length_m = 0.8 },
//!   { kind = "arc", radius_m = 0.35, angle_deg = -180.0 },   # positive = left (counter-clockwise)
//!   { kind = "straight", length_m = 0.8 },
//!   { kind = "stop", duration_s = 1.0 },
//!   { kind = "reverse", length_m = 0.3 },   # backwards, facing the same way
//! ]
//! ```
//! or waypoints, joined by straight lines whose corners are rounded by arcs of `turn_radius_m` (the
//! radius shrinks where two corners are too close for it):
//! ```toml
//! speed_mps = 0.2
//! turn_radius_m = 0.3
//! waypoints_m = [[1.5, -1.0], [2.5, -1.0], [2.5, 1.0]]
//! ```

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::robot::FloorPose;

/// The robot's top speed (TurtleBot 4, docs/sensors.md).
pub const MAX_SPEED_MPS: f64 = 0.3;

/// A trajectory: start pose, speed, segments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    /// A name for reports (`straight`, `turn`, or the file's stem).
    #[serde(default)]
    pub name: String,
    pub speed_mps: f64,
    /// Start of the body centre (x, y) on the floor, world frame.
    pub start_m: [f64; 2],
    /// Start heading from world +x, counter-clockwise.
    pub heading_deg: f64,
    pub segments: Vec<Segment>,
}

/// One piece of path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Segment {
    Straight {
        length_m: f64,
    },
    /// A circular arc; `angle_deg > 0` turns left (counter-clockwise).
    Arc {
        radius_m: f64,
        angle_deg: f64,
    },
    /// Backwards along the current heading (the heading is kept, the velocity points behind).
    Reverse {
        length_m: f64,
    },
    /// Standing still.
    Stop {
        duration_s: f64,
    },
}

/// A waypoint file: points joined by lines with rounded corners.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointPath {
    pub speed_mps: f64,
    pub turn_radius_m: f64,
    pub waypoints_m: Vec<[f64; 2]>,
}

/// The robot's state at one time, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    pub pose: FloorPose,
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub yaw_rate_rps: f64,
}

/// A trajectory that cannot be driven.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    #[error("reading trajectory {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("trajectory {path}: not a segment or waypoint trajectory: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("trajectory key `{key}`: {message}")]
    Invalid { key: String, message: String },
}

fn invalid(key: impl Into<String>, message: impl Into<String>) -> TrajectoryError {
    TrajectoryError::Invalid {
        key: key.into(),
        message: message.into(),
    }
}

impl Trajectory {
    /// The default scenario's `straight`: from (2.0, −1.0) to (2.0, 1.2), heading +y, 0.2 m/s (11 s).
    pub fn straight() -> Self {
        Self {
            name: "straight".into(),
            speed_mps: 0.2,
            start_m: [2.0, -1.0],
            heading_deg: 90.0,
            segments: vec![Segment::Straight { length_m: 2.2 }],
        }
    }

    /// The default scenario's `turn`: from (1.65, −0.8) heading +y, 0.8 m straight, a 180° turn of
    /// radius 0.35 m about (2.0, 0.0), 0.8 m straight to (2.35, −0.8); 0.2 m/s (≈ 13.5 s).
    ///
    /// The scenario was first described with a "left" turn; driving north at x = 1.65 about a centre at
    /// x = 2.0 turns towards +x, which is clockwise (a right turn seen from above): the centre and end
    /// point given fix the geometry, so the arc is clockwise.
    pub fn turn() -> Self {
        Self {
            name: "turn".into(),
            speed_mps: 0.2,
            start_m: [1.65, -0.8],
            heading_deg: 90.0,
            segments: vec![
                Segment::Straight { length_m: 0.8 },
                Segment::Arc {
                    radius_m: 0.35,
                    angle_deg: -180.0,
                },
                Segment::Straight { length_m: 0.8 },
            ],
        }
    }

    /// The box AMR's `corner` (`assets/box_amr.urdf`, docs/simulator.md): from (2.1, −0.8) heading
    /// +y, 0.7 m straight, a 90° left turn of radius 0.3 m about (1.8, −0.1) to face the sensor,
    /// 0.1 m straight to (1.7, 0.2), then 3 s standing; 0.2 m/s (≈ 9.4 s). The sensor first sees
    /// the robot's left side, then its front: two sides of a footprint that is not round. The
    /// 0.60 × 0.40 m body stays clear of the default scene's objects and, its near face 1.4 m or
    /// more from the sensors, inside the Cube 1's view down to the floor.
    pub fn corner() -> Self {
        Self {
            name: "corner".into(),
            speed_mps: 0.2,
            start_m: [2.1, -0.8],
            heading_deg: 90.0,
            segments: vec![
                Segment::Straight { length_m: 0.7 },
                Segment::Arc {
                    radius_m: 0.3,
                    angle_deg: 90.0,
                },
                Segment::Straight { length_m: 0.1 },
                Segment::Stop { duration_s: 3.0 },
            ],
        }
    }

    /// When the last arc ends, in seconds from the start (`None` without an arc): from then on a
    /// turn has shown the sensor the robot's sides it shows.
    pub fn turn_end_s(&self) -> Option<f64> {
        let mut t = 0.0;
        let mut end = None;
        for s in &self.segments {
            t += segment_duration(s, self.speed_mps);
            if matches!(s, Segment::Arc { .. }) {
                end = Some(t);
            }
        }
        end
    }

    /// A preset by name (`straight`, `turn`, `corner`).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "straight" => Some(Self::straight()),
            "turn" => Some(Self::turn()),
            "corner" => Some(Self::corner()),
            _ => None,
        }
    }

    /// Reads a segment or waypoint trajectory file and validates it.
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        let text = std::fs::read_to_string(path).map_err(|source| TrajectoryError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let parsed = match toml::from_str::<Trajectory>(&text) {
            Ok(t) => t,
            Err(e_seg) => match toml::from_str::<WaypointPath>(&text) {
                Ok(w) => w.to_trajectory()?,
                Err(e_wp) => {
                    return Err(TrajectoryError::Parse {
                        path: path.to_path_buf(),
                        message: format!("as segments: {e_seg}; as waypoints: {e_wp}"),
                    });
                }
            },
        };
        let t = Self {
            name: if parsed.name.is_empty() {
                stem
            } else {
                parsed.name
            },
            ..parsed
        };
        t.validate()?;
        Ok(t)
    }

    /// Checks speed, start and segments; the error names the key.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        if !(self.speed_mps > 0.0 && self.speed_mps <= MAX_SPEED_MPS) {
            return Err(invalid(
                "speed_mps",
                format!("must be in (0, {MAX_SPEED_MPS}], got {}", self.speed_mps),
            ));
        }
        if !self.start_m.iter().all(|v| v.is_finite()) || !self.heading_deg.is_finite() {
            return Err(invalid("start_m", "start and heading must be finite"));
        }
        for (i, s) in self.segments.iter().enumerate() {
            let ok = match *s {
                Segment::Straight { length_m } | Segment::Reverse { length_m } => {
                    length_m.is_finite() && length_m >= 0.0
                }
                Segment::Arc {
                    radius_m,
                    angle_deg,
                } => radius_m.is_finite() && radius_m > 0.0 && angle_deg.is_finite(),
                Segment::Stop { duration_s } => duration_s.is_finite() && duration_s >= 0.0,
            };
            if !ok {
                return Err(invalid(
                    format!("segments[{i}]"),
                    format!(
                        "needs a finite length ≥ 0, a radius > 0 and a finite angle, or a finite duration ≥ 0: {s:?}"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Path length in metres (driven forwards and backwards).
    pub fn length_m(&self) -> f64 {
        self.segments.iter().map(segment_length).sum()
    }

    /// Time to drive the whole path, stops included.
    pub fn duration_s(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| segment_duration(s, self.speed_mps))
            .sum()
    }

    /// The state at time `t` (clamped to the start before 0; at rest at the end after the last
    /// segment).
    pub fn state_at(&self, t_s: f64) -> RobotState {
        let v = self.speed_mps;
        let mut x = self.start_m[0];
        let mut y = self.start_m[1];
        let mut th = self.heading_deg.to_radians();
        let mut t_left = t_s.max(0.0);
        for seg in &self.segments {
            let duration = segment_duration(seg, v);
            let tau = t_left.min(duration);
            let kappa = segment_curvature(seg);
            // Signed speed along the heading: backwards on a reverse, none on a stop.
            let speed = match seg {
                Segment::Reverse { .. } => -v,
                Segment::Stop { .. } => 0.0,
                _ => v,
            };
            let (nx, ny, nth) = advance(x, y, th, kappa, speed * tau);
            if t_left < duration {
                return RobotState {
                    pose: FloorPose {
                        x_m: nx,
                        y_m: ny,
                        yaw_rad: wrap(nth),
                    },
                    vx_mps: speed * nth.cos(),
                    vy_mps: speed * nth.sin(),
                    yaw_rate_rps: speed * kappa,
                };
            }
            (x, y, th) = (nx, ny, nth);
            t_left -= duration;
        }
        RobotState {
            pose: FloorPose {
                x_m: x,
                y_m: y,
                yaw_rad: wrap(th),
            },
            ..RobotState::default()
        }
    }
}

impl WaypointPath {
    /// Lines between the waypoints with every corner rounded by a tangent arc.
    pub fn to_trajectory(&self) -> Result<Trajectory, TrajectoryError> {
        let w = &self.waypoints_m;
        if w.len() < 2 {
            return Err(invalid("waypoints_m", "needs at least two points"));
        }
        if !(self.turn_radius_m.is_finite() && self.turn_radius_m > 0.0) {
            return Err(invalid("turn_radius_m", "must be positive"));
        }
        let dir = |a: [f64; 2], b: [f64; 2]| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let n = dx.hypot(dy);
            (n, (dy).atan2(dx))
        };
        let mut legs = Vec::with_capacity(w.len() - 1);
        for i in 0..w.len() - 1 {
            let (n, h) = dir(w[i], w[i + 1]);
            if n.is_nan() || n <= 1e-9 {
                return Err(invalid(
                    format!("waypoints_m[{}]", i + 1),
                    "repeats the previous point",
                ));
            }
            legs.push((n, h));
        }
        // Corner i sits at waypoint i + 1 between legs i and i + 1: turn angle and tangent length.
        let turns: Vec<f64> = (0..legs.len() - 1)
            .map(|i| wrap(legs[i + 1].1 - legs[i].1))
            .collect();
        let mut radius: Vec<f64> = vec![self.turn_radius_m; turns.len()];
        // Shrink radii so the tangent lengths fit in each leg (half a leg per shared corner).
        for (i, r) in radius.iter_mut().enumerate() {
            let half = (turns[i].abs() / 2.0).tan();
            if half > 1e-12 {
                let avail_in = if i == 0 { legs[i].0 } else { legs[i].0 / 2.0 };
                let avail_out = if i + 1 == legs.len() - 1 {
                    legs[i + 1].0
                } else {
                    legs[i + 1].0 / 2.0
                };
                *r = r.min(avail_in.min(avail_out) / half);
            }
        }
        let tangent = |i: usize| (turns[i].abs() / 2.0).tan() * radius[i];
        let mut segments = Vec::new();
        for (i, leg) in legs.iter().enumerate() {
            let before = if i > 0 { tangent(i - 1) } else { 0.0 };
            let after = if i < turns.len() { tangent(i) } else { 0.0 };
            segments.push(Segment::Straight {
                length_m: (leg.0 - before - after).max(0.0),
            });
            if i < turns.len() && turns[i].abs() > 1e-12 {
                segments.push(Segment::Arc {
                    radius_m: radius[i],
                    angle_deg: turns[i].to_degrees(),
                });
            }
        }
        let t = Trajectory {
            name: String::new(),
            speed_mps: self.speed_mps,
            start_m: w[0],
            heading_deg: legs[0].1.to_degrees(),
            segments,
        };
        t.validate()?;
        Ok(t)
    }
}

fn segment_length(s: &Segment) -> f64 {
    match *s {
        Segment::Straight { length_m } | Segment::Reverse { length_m } => length_m,
        Segment::Arc {
            radius_m,
            angle_deg,
        } => radius_m * angle_deg.to_radians().abs(),
        Segment::Stop { .. } => 0.0,
    }
}

fn segment_duration(s: &Segment, speed_mps: f64) -> f64 {
    match *s {
        Segment::Stop { duration_s } => duration_s,
        _ => segment_length(s) / speed_mps,
    }
}

fn segment_curvature(s: &Segment) -> f64 {
    match *s {
        Segment::Arc {
            radius_m,
            angle_deg,
        } => angle_deg.signum() / radius_m,
        _ => 0.0,
    }
}

/// Closed-form unicycle motion over arc length `ds` at curvature `kappa`.
fn advance(x: f64, y: f64, th: f64, kappa: f64, ds: f64) -> (f64, f64, f64) {
    if kappa.abs() < 1e-12 {
        (x + ds * th.cos(), y + ds * th.sin(), th)
    } else {
        let nth = th + kappa * ds;
        (
            x + (nth.sin() - th.sin()) / kappa,
            y - (nth.cos() - th.cos()) / kappa,
            nth,
        )
    }
}

/// An angle in (−π, π].
pub fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI { w + 2.0 * PI } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_the_issue_geometry_and_durations() {
        let s = Trajectory::straight();
        assert!((s.duration_s() - 11.0).abs() < 1e-9);
        let end = s.state_at(11.0).pose;
        assert!((end.x_m - 2.0).abs() < 1e-9 && (end.y_m - 1.2).abs() < 1e-9);
        let t = Trajectory::turn();
        let d = t.duration_s();
        assert!(
            (d - (1.6 + 0.35 * PI) / 0.2).abs() < 1e-9 && (d - 13.5).abs() < 0.1,
            "{d}"
        );
        let end = t.state_at(d + 1.0);
        assert!((end.pose.x_m - 2.35).abs() < 1e-9 && (end.pose.y_m + 0.8).abs() < 1e-9);
        assert!((end.pose.yaw_rad.abs() - PI / 2.0).abs() < 1e-9 && end.vx_mps == 0.0);
        // The arc's middle is at (2.0, 0.35), the top of the circle about (2.0, 0.0).
        let mid = t.state_at((0.8 + 0.35 * PI / 2.0) / 0.2).pose;
        assert!(
            (mid.x_m - 2.0).abs() < 1e-9 && (mid.y_m - 0.35).abs() < 1e-9,
            "{mid:?}"
        );
    }

    #[test]
    fn the_corner_turns_a_quarter_towards_the_sensor_and_stands() {
        let c = Trajectory::corner();
        let turned_s = (0.8 + 0.3 * PI / 2.0) / 0.2;
        assert!((c.duration_s() - (turned_s + 3.0)).abs() < 1e-9);
        let end = c.state_at(turned_s).pose;
        assert!((end.x_m - 1.7).abs() < 1e-9 && (end.y_m - 0.2).abs() < 1e-9);
        assert!((end.yaw_rad.abs() - PI).abs() < 1e-9, "{end:?}");
        assert_eq!(c.state_at(turned_s + 1.0).vx_mps, 0.0);
        let arc_end = c.turn_end_s().unwrap();
        assert!((arc_end - turned_s + 0.5).abs() < 1e-9, "{arc_end}");
        assert!(Trajectory::straight().turn_end_s().is_none());
    }

    #[test]
    fn motion_is_continuous_and_within_the_speed_limit() {
        for traj in [
            Trajectory::straight(),
            Trajectory::turn(),
            Trajectory::corner(),
        ] {
            let dt = 0.01;
            // The tightest arc's yaw rate: 0.57 rad/s on `turn`, 0.67 on `corner`.
            let max_yaw_rate = traj
                .segments
                .iter()
                .filter_map(|s| match s {
                    Segment::Arc { radius_m, .. } => Some(traj.speed_mps / radius_m),
                    _ => None,
                })
                .fold(0.0, f64::max);
            let mut prev = traj.state_at(0.0);
            let mut t = dt;
            while t < traj.duration_s() + 1.0 {
                let s = traj.state_at(t);
                let step = (s.pose.x_m - prev.pose.x_m).hypot(s.pose.y_m - prev.pose.y_m);
                assert!(step <= MAX_SPEED_MPS * dt + 1e-12, "{} at {t}", traj.name);
                assert!(s.vx_mps.hypot(s.vy_mps) <= MAX_SPEED_MPS + 1e-12);
                assert!(wrap(s.pose.yaw_rad - prev.pose.yaw_rad).abs() <= max_yaw_rate * dt + 1e-9);
                prev = s;
                t += dt;
            }
        }
    }

    #[test]
    fn waypoints_round_corners_and_end_on_the_last_point() {
        let w = WaypointPath {
            speed_mps: 0.2,
            turn_radius_m: 0.3,
            waypoints_m: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
        };
        let t = w.to_trajectory().unwrap();
        assert_eq!(t.segments.len(), 3);
        let end = t.state_at(1e6).pose;
        assert!(
            (end.x_m - 1.0).abs() < 1e-9 && (end.y_m - 1.0).abs() < 1e-9,
            "{end:?}"
        );
        assert!((t.length_m() - (2.0 - 0.6 + 0.3 * PI / 2.0)).abs() < 1e-9);
        let bad = WaypointPath {
            waypoints_m: vec![[0.0, 0.0], [0.0, 0.0]],
            ..w
        };
        assert!(
            bad.to_trajectory()
                .unwrap_err()
                .to_string()
                .contains("waypoints_m[1]")
        );
    }

    #[test]
    fn stops_and_reversals_keep_the_heading_and_take_their_time() {
        let t = Trajectory {
            name: "back".into(),
            speed_mps: 0.2,
            start_m: [0.0, 0.0],
            heading_deg: 90.0,
            segments: vec![
                Segment::Straight { length_m: 0.4 },
                Segment::Stop { duration_s: 1.5 },
                Segment::Reverse { length_m: 0.2 },
            ],
        };
        t.validate().unwrap();
        assert!((t.duration_s() - (2.0 + 1.5 + 1.0)).abs() < 1e-12);
        assert!((t.length_m() - 0.6).abs() < 1e-12);
        // Standing at (0, 0.4) through the stop.
        let stop = t.state_at(2.7);
        assert!((stop.pose.y_m - 0.4).abs() < 1e-12 && stop.vy_mps == 0.0);
        // Half-way back: y 0.3, still facing +y, moving −y at the speed.
        let back = t.state_at(4.0);
        assert!((back.pose.y_m - 0.3).abs() < 1e-12, "{back:?}");
        assert!((back.pose.yaw_rad - PI / 2.0).abs() < 1e-12);
        assert!((back.vy_mps + 0.2).abs() < 1e-12 && back.vx_mps.abs() < 1e-12);
        let end = t.state_at(10.0);
        assert!((end.pose.y_m - 0.2).abs() < 1e-12 && end.vy_mps == 0.0);
        let bad = Trajectory {
            segments: vec![Segment::Stop { duration_s: -1.0 }],
            ..t
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("segments[0]")
        );
    }

    #[test]
    fn bad_speed_is_named() {
        let t = Trajectory {
            speed_mps: 0.5,
            ..Trajectory::straight()
        };
        assert!(t.validate().unwrap_err().to_string().contains("speed_mps"));
    }
}
