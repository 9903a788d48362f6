//! Several robots of one model on paths that cross (docs/simulator.md, "Several robots").
//!
//! Takes a scenario (its room, clutter, sensor and models), optionally the operation area the
//! detector will crop to, a robot count and a seed; gives one straight path per robot
//! ([`crossing_paths`], [`with_crossing_robots`]) such that every pair of paths crosses at
//! [`MIN_CROSSING_ANGLE_DEG`] or more, and every pair of robots comes no nearer than
//! [`MIN_APPROACH_M`] centre to centre, and no farther at its closest than [`MAX_APPROACH_M`] (a
//! crossing that is an encounter, not two robots passing the same spot seconds apart). Each path
//! keeps the whole robot in view, within the sensor's range limits ([`super::RangeLimits`], and
//! [`whole_robot_range_m`], where the detector still sees the robot as one cluster), 0.15 m
//! from the walls and from every object's footprint, inside the operation area when one is given,
//! and its centre hidden from the sensor by the scene along at most a tenth of the path. [`crossings`] finds the crossings of any scenario's robots, for the evaluation.
//!
//! How a set of paths is drawn (a ChaCha8 stream from the seed, so the same inputs give the same
//! paths; the scenario's TOML then reruns them exactly):
//! 1. robot 0: from a floor cell where the whole robot is in view towards another 1.0–2.0 m away,
//!    at 0.15–0.3 m/s;
//! 2. robot 1: a line through a point 30–70 % along robot 0's path, at 45–135° either way to it;
//!    robot 2: a line through a point within 0.25 m of where the first two paths cross, at 45° or
//!    more to both. Each path reaches 0.4–0.8 m beyond that point, at 0.15–0.3 m/s;
//! 3. the timing: against every earlier robot j it crosses, a robot's start of driving must make
//!    the two robots' closest approach (as straight lines) 0.5–1.0 m: |Δ| = D·|v_j u_j − v u| /
//!    (v_j v sin θ) between their times at the crossing gives approach D (u the headings, θ the
//!    crossing angle), two intervals of start times per j; the start is drawn uniformly from their
//!    intersection over j. Each robot waits at its start (a stop) until its time comes;
//! 4. the set is kept when, sampled every 2 cm along each path and every 10 ms in time, every
//!    constraint above holds for every pair (with three robots, robots 1 and 2 must also cross);
//!    else it is drawn again, up to [`MAX_DRAWS`] times.

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::SimError;
use super::random::{Footprint, RangeLimits, View, sample_path};
use super::scenario::Scenario;
use super::trajectory::{Segment, Trajectory, wrap};
use crate::config::{AreaConfig, Config};
use crate::raycast::{Primitive, Ray, nearest_hit};

/// The least angle between two crossing paths.
pub const MIN_CROSSING_ANGLE_DEG: f64 = 45.0;
/// The least distance between two robots' centres, at any time.
pub const MIN_APPROACH_M: f64 = 0.5;
/// The most a pair's closest approach may be (the crossing is an encounter).
pub const MAX_APPROACH_M: f64 = 1.0;
/// The robots [`crossing_paths`] draws paths for.
pub const ROBOTS: std::ops::RangeInclusive<usize> = 2..=3;
/// Sets of paths drawn before [`crossing_paths`] gives up.
pub const MAX_DRAWS: usize = 1_000_000;
/// The time step of the pairwise distance check (s). With both robots at most at
/// [`super::trajectory::MAX_SPEED_MPS`], the distance changes by at most 2 × 0.3 × 0.01 = 6 mm
/// between samples; the check keeps that margin.
const TIME_STEP_S: f64 = 0.01;

/// Where two robots' paths cross.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Crossing {
    /// The two robots (robot ids, the lower first).
    pub robots: [u32; 2],
    /// When they are closest (s).
    pub time_s: f64,
    /// Their closest approach, centre to centre (m).
    pub closest_m: f64,
    /// The acute angle between the paths where they cross (degrees, 0–90).
    pub angle_deg: f64,
    /// Where the paths cross, world frame (m).
    pub point_m: [f64; 2],
}

/// The robots' closest approach, centre to centre, over `0..=duration_s`, and when (sampled every
/// 10 ms).
pub fn closest_approach(a: &Trajectory, b: &Trajectory, duration_s: f64) -> (f64, f64) {
    let n = (duration_s / TIME_STEP_S).ceil() as usize;
    (0..=n)
        .map(|k| {
            let t = (k as f64 * TIME_STEP_S).min(duration_s);
            let (p, q) = (a.state_at(t).pose, b.state_at(t).pose);
            ((p.x_m - q.x_m).hypot(p.y_m - q.y_m), t)
        })
        .fold((f64::INFINITY, 0.0), |m, d| if d.0 < m.0 { d } else { m })
}

/// Every pair of the scenario's robots whose paths cross, by robot ids.
pub fn crossings(scenario: &Scenario) -> Vec<Crossing> {
    let robots = scenario.robots();
    let mut out = Vec::new();
    for i in 0..robots.len() {
        for j in i + 1..robots.len() {
            let Some((point_m, angle_deg)) = paths_cross(robots[i], robots[j]) else {
                continue;
            };
            let (closest_m, time_s) = closest_approach(robots[i], robots[j], scenario.duration_s);
            out.push(Crossing {
                robots: [i as u32, j as u32],
                time_s,
                closest_m,
                angle_deg,
                point_m,
            });
        }
    }
    out
}

/// Where the two paths (sampled every 2 cm) first cross, and the acute angle between them there.
fn paths_cross(a: &Trajectory, b: &Trajectory) -> Option<([f64; 2], f64)> {
    let (pa, pb) = (sample_path(a, 0.02), sample_path(b, 0.02));
    for sa in pa.windows(2) {
        for sb in pb.windows(2) {
            if let Some(p) = segments_meet(sa[0], sa[1], sb[0], sb[1]) {
                let ha = (sa[1][1] - sa[0][1]).atan2(sa[1][0] - sa[0][0]);
                let hb = (sb[1][1] - sb[0][1]).atan2(sb[1][0] - sb[0][0]);
                let d = wrap(ha - hb).abs();
                return Some((p, d.min(std::f64::consts::PI - d).to_degrees()));
            }
        }
    }
    None
}

/// The point where segments p0–p1 and q0–q1 meet, if they do (parallel ones never do).
fn segments_meet(p0: [f64; 2], p1: [f64; 2], q0: [f64; 2], q1: [f64; 2]) -> Option<[f64; 2]> {
    let r = [p1[0] - p0[0], p1[1] - p0[1]];
    let s = [q1[0] - q0[0], q1[1] - q0[1]];
    let den = r[0] * s[1] - r[1] * s[0];
    if den.abs() < 1e-15 {
        return None;
    }
    let w = [q0[0] - p0[0], q0[1] - p0[1]];
    let t = (w[0] * s[1] - w[1] * s[0]) / den;
    let u = (w[0] * r[1] - w[1] * r[0]) / den;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u))
        .then(|| [p0[0] + t * r[0], p0[1] + t * r[1]])
}

/// `scenario` with `robots` robots on crossing paths ([`crossing_paths`]): robot 0 drives
/// `trajectory`, the others `other_robots`, and the duration covers every path.
pub fn with_crossing_robots(
    scenario: Scenario,
    area: Option<&AreaConfig>,
    robots: usize,
    seed: u64,
) -> Result<Scenario, SimError> {
    let mut paths = crossing_paths(&scenario, area, robots, seed)?;
    let duration_s = paths.iter().map(Trajectory::duration_s).fold(0.0, f64::max);
    let first = paths.remove(0);
    let s = Scenario {
        duration_s,
        trajectory: first,
        other_robots: paths,
        ..scenario
    };
    s.validate()?;
    Ok(s)
}

/// Straight, crossing paths for `robots` robots (2 or 3) in `scenario`'s room, seen by its sensor
/// (module docs for the constraints and how they are drawn).
///
/// Errors: a robot count outside 2–3, or no set of paths found in a million draws (the view is
/// too small or too cluttered), naming the key `robots`.
pub fn crossing_paths(
    scenario: &Scenario,
    area: Option<&AreaConfig>,
    robots: usize,
    seed: u64,
) -> Result<Vec<Trajectory>, SimError> {
    if !ROBOTS.contains(&robots) {
        return Err(SimError::Invalid {
            key: "robots".into(),
            message: format!("crossing paths are drawn for 2 or 3 robots, got {robots}"),
        });
    }
    let kind = scenario.sensor.kind;
    let model = scenario.robot.model()?;
    let preset = Config::preset(kind);
    let limits = RangeLimits::for_sensor(kind, &preset, &scenario.stereo, &scenario.lidar, &model);
    let limits = RangeLimits {
        max_m: limits
            .max_m
            .min(whole_robot_range_m(scenario, &model, preset.cluster.eps_m)),
        ..limits
    };
    let view = View {
        kind,
        sensor_from_world: scenario.sensor.pose.world_from_sensor(kind).inverse(),
        stereo: &scenario.stereo,
        lidar: &scenario.lidar,
        limits,
        room: &scenario.scene.room,
        radius_m: model.footprint_radius_m(),
        height_m: model.height_m(),
    };
    let objects: Vec<Footprint> = scenario.scene.objects.iter().map(Footprint::of).collect();
    let place = Place {
        view: &view,
        objects: &objects,
        area,
        scene: scenario.scene.primitives(),
        origin: scenario
            .sensor
            .pose
            .world_from_sensor(kind)
            .translation
            .vector,
    };
    let cells: Vec<[f64; 2]> = view
        .visible_cells(0.05)
        .into_iter()
        .filter(|&p| place.holds(p))
        .collect();
    if cells.is_empty() {
        return Err(no_paths(
            robots,
            seed,
            "no floor holds the whole robot in view",
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (0x43_72_6f_73_73 << 24));
    for _ in 0..MAX_DRAWS {
        if let Some(paths) = draw(&place, &cells, robots, &mut rng) {
            return Ok(paths);
        }
    }
    Err(no_paths(
        robots,
        seed,
        &format!("none of {MAX_DRAWS} draws kept every robot in view and the pairs apart"),
    ))
}

/// The range out to which the sensor sees the robot as one cluster: its parts that are taller than
/// DBSCAN's eps but thin (the TurtleBot 4's standoffs, 12 mm across, the only link between its base
/// and its top plate across a 0.2 m gap) must be hit by every scan line, so the angular spacing of
/// the returns times the range must stay within the thinnest such part: r = d / Δ. The Cube 1's
/// pulses are 0.21° apart in azimuth: 12 mm / 3.7 mrad = 3.3 m, below the clustering limit of
/// [`RangeLimits`] (5.0 m); farther, the top plate falls apart from the base and the robot's
/// candidate is its lower body (docs/simulator.md, "Where the bank stands"). The D435i's pixels are
/// 1/f apart (12 mm · 424 px = 5.1 m at 848 × 480): its depth noise binds first (2.8 m). Crossing
/// paths test the tracker's identities, so they keep to where the detector sees each robot whole.
pub fn whole_robot_range_m(
    scenario: &Scenario,
    robot: &crate::robot::RobotModel,
    eps_m: f64,
) -> f64 {
    let thinnest = robot
        .collisions
        .iter()
        .filter_map(|c| match c.shape {
            crate::robot::Shape::Cylinder { radius_m, length_m } if length_m > eps_m => {
                Some(2.0 * radius_m)
            }
            crate::robot::Shape::Box { size_m } if size_m[2] > eps_m => {
                Some(size_m[0].min(size_m[1]))
            }
            _ => None,
        })
        .fold(f64::INFINITY, f64::min);
    let spacing_rad = match scenario.sensor.kind {
        crate::config::Sensor::Cube1 => scenario.lidar.spacing_deg.to_radians(),
        crate::config::Sensor::D435i => 1.0 / scenario.stereo.fx_px,
    };
    thinnest / spacing_rad
}

fn no_paths(robots: usize, seed: u64, why: &str) -> SimError {
    SimError::Invalid {
        key: "robots".into(),
        message: format!("no crossing paths for {robots} robots (seed {seed}): {why}"),
    }
}

/// Where a robot may stand: in view and range, clear of walls and objects, in the area; and what
/// may hide it (the scene's primitives, seen from the sensor's origin).
struct Place<'a> {
    view: &'a View<'a>,
    objects: &'a [Footprint],
    area: Option<&'a AreaConfig>,
    scene: Vec<Primitive>,
    origin: Vector3<f64>,
}

impl Place<'_> {
    /// The robot at `p` is wholly in view and in range, 0.15 m from walls and objects, and (with an
    /// area) its outline at the floor and at its top inside the area.
    fn holds(&self, p: [f64; 2]) -> bool {
        let v = self.view;
        let clear = v.radius_m + 0.15;
        if !v.holds(p) || self.objects.iter().any(|o| o.distance(p) < clear) {
            return false;
        }
        let Some(area) = self.area else { return true };
        (0..8).all(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_4;
            let (x, y) = (p[0] + v.radius_m * a.cos(), p[1] + v.radius_m * a.sin());
            [0.0, v.height_m].iter().all(|&z| {
                let q = v.sensor_from_world * Point3::new(x, y, z);
                (0..3).all(|i| q[i] >= area.min_m[i] && q[i] <= area.max_m[i])
            })
        })
    }

    /// Every point of the straight path from `start` along `heading` for `length_m` holds, and
    /// the scene hides the robot's centre (at half its height) from the sensor along at most a
    /// tenth of it (the random scenes' rule for clutter, docs/simulator.md).
    fn holds_path(&self, start: [f64; 2], heading: f64, length_m: f64) -> bool {
        let n = (length_m / 0.02).ceil() as usize;
        let points: Vec<[f64; 2]> = (0..=n)
            .map(|k| {
                let s = (k as f64 * 0.02).min(length_m);
                [start[0] + s * heading.cos(), start[1] + s * heading.sin()]
            })
            .collect();
        if !points.iter().all(|&p| self.holds(p)) {
            return false;
        }
        let hidden = points.iter().filter(|&&p| self.hidden(p)).count();
        10 * hidden <= points.len()
    }

    /// The scene hides the centre of the robot standing at `p` from the sensor.
    fn hidden(&self, p: [f64; 2]) -> bool {
        let centre = Vector3::new(p[0], p[1], self.view.height_m / 2.0);
        let to = centre - self.origin;
        let ray = Ray {
            origin: self.origin,
            dir: to.normalize(),
        };
        nearest_hit(&ray, &self.scene).is_some_and(|(t, _)| t < to.norm())
    }
}

/// One straight path, before its timing: start, heading, length, speed.
#[derive(Debug, Clone, Copy)]
struct Leg {
    start: [f64; 2],
    heading: f64,
    length_m: f64,
    speed_mps: f64,
}

impl Leg {
    fn at(&self, s: f64) -> [f64; 2] {
        [
            self.start[0] + s * self.heading.cos(),
            self.start[1] + s * self.heading.sin(),
        ]
    }

    /// The trajectory: wait `delay_s`, then drive the leg.
    fn trajectory(&self, k: usize, delay_s: f64) -> Trajectory {
        let mut segments = Vec::new();
        if delay_s > 0.0 {
            segments.push(Segment::Stop {
                duration_s: delay_s,
            });
        }
        segments.push(Segment::Straight {
            length_m: self.length_m,
        });
        Trajectory {
            name: format!("crossing-{k}"),
            speed_mps: self.speed_mps,
            start_m: self.start,
            heading_deg: self.heading.to_degrees(),
            segments,
        }
    }
}

/// One draw of a set of paths (module docs, steps 1–4); `None` when it breaks a constraint.
fn draw(
    place: &Place,
    cells: &[[f64; 2]],
    robots: usize,
    rng: &mut ChaCha8Rng,
) -> Option<Vec<Trajectory>> {
    // Robot 0 drives from one cell where the robot is in view towards another 1.0–2.0 m away.
    let (a, b) = (
        cells[rng.random_range(0..cells.len())],
        cells[rng.random_range(0..cells.len())],
    );
    let length_m = (b[0] - a[0]).hypot(b[1] - a[1]);
    if !(1.0..=2.0).contains(&length_m) {
        return None;
    }
    let first = Leg {
        start: a,
        heading: (b[1] - a[1]).atan2(b[0] - a[0]),
        length_m,
        speed_mps: rng.random_range(0.15..=0.3),
    };
    if !place.holds_path(first.start, first.heading, first.length_m) {
        return None;
    }
    let mut legs = vec![first];
    // Each robot's time at the start of its drive (after its wait), robot 0's at 0.
    let mut go_s = vec![0.0];
    for _ in 1..robots {
        let leg = draw_leg(&legs, rng)?;
        if !place.holds_path(leg.start, leg.heading, leg.length_m) {
            return None;
        }
        go_s.push(draw_timing(&leg, &legs, &go_s, rng)?);
        legs.push(leg);
    }
    let earliest = go_s.iter().copied().fold(f64::INFINITY, f64::min);
    let paths: Vec<Trajectory> = legs
        .iter()
        .zip(&go_s)
        .enumerate()
        .map(|(k, (leg, go))| leg.trajectory(k, go - earliest))
        .collect();
    let duration_s = paths.iter().map(Trajectory::duration_s).fold(0.0, f64::max);
    let margin = 2.0 * super::trajectory::MAX_SPEED_MPS * TIME_STEP_S;
    for i in 0..paths.len() {
        for j in i + 1..paths.len() {
            let (_, angle) = paths_cross(&paths[i], &paths[j])?;
            let (closest, _) = closest_approach(&paths[i], &paths[j], duration_s);
            if angle < MIN_CROSSING_ANGLE_DEG
                || closest < MIN_APPROACH_M + margin
                || closest > MAX_APPROACH_M
            {
                return None;
            }
        }
    }
    Some(paths)
}

/// The next robot's leg. Robot 1: through a point 30–70 % along robot 0's path, at 45–135° either
/// way to it. Robot 2: through a point within 0.25 m of where the first two paths cross, along a line
/// at 45° or more to both (there is room: the first two lines meet at 45–90°, so the lines at 45°
/// or more to both span 90° minus that). Each path reaches 0.4–0.8 m beyond the point, at
/// 0.15–0.3 m/s.
fn draw_leg(legs: &[Leg], rng: &mut ChaCha8Rng) -> Option<Leg> {
    let (point, heading) = if legs.len() == 1 {
        let l = &legs[0];
        let turn = rng.random_range(45.0f64..=135.0).to_radians();
        (
            l.at(rng.random_range(0.3..=0.7) * l.length_m),
            l.heading + if rng.random_bool(0.5) { turn } else { -turn },
        )
    } else {
        let (a, b) = (&legs[0], &legs[1]);
        let c = segments_meet(a.start, a.at(a.length_m), b.start, b.at(b.length_m))?;
        let (r, phi) = (
            0.25 * rng.random_range(0.0f64..=1.0).sqrt(),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        let acute = |x: f64, y: f64| {
            let d = wrap(x - y).abs();
            d.min(std::f64::consts::PI - d)
        };
        let min = MIN_CROSSING_ANGLE_DEG.to_radians();
        let heading = (0..64)
            .map(|_| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI))
            .find(|&h| acute(h, a.heading) >= min && acute(h, b.heading) >= min)?;
        ([c[0] + r * phi.cos(), c[1] + r * phi.sin()], heading)
    };
    let (before, after) = (rng.random_range(0.4..=0.8), rng.random_range(0.4..=0.8));
    Some(Leg {
        start: [
            point[0] - before * heading.cos(),
            point[1] - before * heading.sin(),
        ],
        heading,
        length_m: before + after,
        speed_mps: rng.random_range(0.15..=0.3),
    })
}

/// When `leg`'s robot starts driving so that, against every earlier robot it crosses, the two
/// robots' closest approach as straight lines is 0.5–1.0 m: per earlier robot j the start times
/// that give it are two intervals, T ± [Δ_lo, Δ_hi] with Δ = D·|v_j u_j − v u| / (v_j v sin θ);
/// the time is drawn uniformly from their intersection over j (`None` when it is empty).
fn draw_timing(leg: &Leg, legs: &[Leg], go_s: &[f64], rng: &mut ChaCha8Rng) -> Option<f64> {
    let mut allowed: Vec<(f64, f64)> = vec![(f64::NEG_INFINITY, f64::INFINITY)];
    for (other, &go) in legs.iter().zip(go_s) {
        let end = |l: &Leg| l.at(l.length_m);
        let c = segments_meet(leg.start, end(leg), other.start, end(other))?;
        let dist = |l: &Leg| (c[0] - l.start[0]).hypot(c[1] - l.start[1]);
        let sin = wrap(leg.heading - other.heading).sin().abs();
        if sin < MIN_CROSSING_ANGLE_DEG.to_radians().sin() {
            return None;
        }
        let (v0, v) = (other.speed_mps, leg.speed_mps);
        let rel = [
            v0 * other.heading.cos() - v * leg.heading.cos(),
            v0 * other.heading.sin() - v * leg.heading.sin(),
        ];
        let per_m = rel[0].hypot(rel[1]) / (v0 * v * sin);
        // The start time at which both reach C together, and the gaps that keep them D apart.
        let together = go + dist(other) / v0 - dist(leg) / v;
        let (lo, hi) = (MIN_APPROACH_M * per_m, MAX_APPROACH_M * per_m);
        let mine = [
            (together - hi, together - lo),
            (together + lo, together + hi),
        ];
        allowed = allowed
            .iter()
            .flat_map(|a| mine.iter().map(move |b| (a.0.max(b.0), a.1.min(b.1))))
            .filter(|(a, b)| b > a)
            .collect();
    }
    let total: f64 = allowed.iter().map(|(a, b)| b - a).sum();
    if allowed.is_empty() || !total.is_finite() {
        return None;
    }
    let mut pick = rng.random_range(0.0..total);
    for (a, b) in allowed {
        if pick <= b - a {
            return Some(a + pick);
        }
        pick -= b - a;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Sensor;

    #[test]
    fn drawn_paths_cross_at_45_degrees_or_more_and_keep_half_a_metre() {
        // Three robots: the D435i's view of the demo's room (the Cube 1's holds two; see
        // docs/simulator.md, "Several robots").
        let cases = [(Sensor::Cube1, 2), (Sensor::D435i, 2), (Sensor::D435i, 3)];
        for (sensor, robots) in cases {
            {
                for seed in 0..3 {
                    let base = Scenario::preset(sensor, Trajectory::straight());
                    let s = with_crossing_robots(base, None, robots, seed).unwrap();
                    assert_eq!(s.robots().len(), robots);
                    let c = crossings(&s);
                    assert_eq!(
                        c.len(),
                        robots * (robots - 1) / 2,
                        "{sensor} {robots} {seed}"
                    );
                    for x in &c {
                        assert!(x.angle_deg >= MIN_CROSSING_ANGLE_DEG, "{x:?}");
                        assert!(
                            x.closest_m >= MIN_APPROACH_M && x.closest_m <= MAX_APPROACH_M,
                            "{x:?}"
                        );
                    }
                    // The same inputs give the same paths.
                    let again = with_crossing_robots(
                        Scenario::preset(sensor, Trajectory::straight()),
                        None,
                        robots,
                        seed,
                    )
                    .unwrap();
                    assert_eq!(again, s);
                }
            }
        }
    }

    #[test]
    fn segments_meet_where_they_cross_and_parallel_ones_never() {
        let p = segments_meet([0.0, 0.0], [2.0, 0.0], [1.0, -1.0], [1.0, 1.0]).unwrap();
        assert!((p[0] - 1.0).abs() < 1e-12 && p[1].abs() < 1e-12);
        assert!(segments_meet([0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]).is_none());
        assert!(segments_meet([0.0, 0.0], [1.0, 0.0], [2.0, -1.0], [2.0, 1.0]).is_none());
    }

    #[test]
    fn one_robot_or_four_is_an_error_naming_the_key() {
        let s = Scenario::preset(Sensor::Cube1, Trajectory::straight());
        for n in [1, 4] {
            let e = crossing_paths(&s, None, n, 0).unwrap_err().to_string();
            assert!(e.contains("robots"), "{e}");
        }
    }
}
