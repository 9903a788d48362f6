//! A person drawn to walk past robot 0: the random scenes' optional passer-by.
//!
//! Takes a scenario and a seed, gives the scenario with one [`Person`] added (`people`), drawn from
//! its own stream (the seed with a salt of its own, so the scene, the mount and the robots' paths are
//! those of the scenario without the person). docs/simulator.md, "A walking person", lists the ranges:
//!
//! - **Body**: height 1.6–1.9 m; legs 0.48 of it (0.77–0.91 m), 6–7 cm in radius; torso 0.32–0.38
//!   wide, 0.20–0.24 deep and 0.33 of the height tall (0.53–0.63 m); head 0.058 of the height in
//!   radius (9–11 cm); a walking gait of 1.2–1.4 m/s with 0.6–0.8 m steps.
//! - **Walk**: a straight line through a point 0.5–1.5 m beside robot 0 at a time t* when the whole
//!   robot is in view and the person's legs are too, in any direction; it runs both ways from that
//!   point until it comes within 0.3 m of a wall or 0.25 m of a piece of clutter, or 0.6 m of the
//!   sensor (at least 2 m in all), and the person is in the room only while walking it. Over the
//!   walk the person passes robot 0 at 0.5–1.5 m (centre to centre) at a time the robot is wholly
//!   in view, and never comes nearer than 0.5 m to any robot.

use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::SimError;
use super::person::Person;
use super::random::{Footprint, RangeLimits, View};
use super::scenario::Scenario;
use super::trajectory::Trajectory;
use crate::config::Config;

/// Closest approach of the person to robot 0, centre to centre.
pub const PERSON_APPROACH_M: (f64, f64) = (0.5, 1.5);

/// Draws tried before giving up.
const MAX_DRAWS: usize = 20_000;

/// `scenario` with a person walking past robot 0 (module docs), drawn from `seed`.
///
/// Errors: no walk found in the draws (the view is too small or the room too cluttered for a
/// 2 m walk), naming the key `people`.
pub fn with_person(scenario: Scenario, seed: u64) -> Result<Scenario, SimError> {
    let kind = scenario.sensor.kind;
    let model = scenario.robot.model()?;
    let preset = Config::preset(kind);
    let view = View {
        kind,
        sensor_from_world: scenario.sensor.pose.world_from_sensor(kind).inverse(),
        stereo: &scenario.stereo,
        lidar: &scenario.lidar,
        limits: RangeLimits::for_sensor(kind, &preset, &scenario.stereo, &scenario.lidar, &model),
        room: &scenario.scene.room,
        radius_m: model.footprint_radius_m(),
        height_m: model.height_m(),
    };
    let objects: Vec<Footprint> = scenario.scene.objects.iter().map(Footprint::of).collect();
    let sensor = scenario.sensor.pose.position_m;
    let clear = |p: [f64; 2]| {
        let room = &scenario.scene.room;
        p[0] >= room.min_m[0] + 0.3
            && p[0] <= room.max_m[0] - 0.3
            && p[1] >= room.min_m[1] + 0.3
            && p[1] <= room.max_m[1] - 0.3
            && objects.iter().all(|o| o.distance(p) >= 0.25)
            && (p[0] - sensor[0]).hypot(p[1] - sensor[1]) >= 0.6
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (0x50_65_72_73_6f_6e << 16));
    let robots = scenario.robots();
    for _ in 0..MAX_DRAWS {
        let Some(person) = draw(&scenario, &view, &clear, &mut rng) else {
            continue;
        };
        if passes(&person, &robots, scenario.duration_s, &view) {
            let mut s = scenario.clone();
            s.people.push(person);
            s.validate()?;
            return Ok(s);
        }
    }
    Err(SimError::Invalid {
        key: "people".into(),
        message: format!(
            "no walk past robot 0 in {MAX_DRAWS} draws (seed {seed}): the view is too small or the room too cluttered for a 2 m walk"
        ),
    })
}

/// One candidate: a body and a walk through a point beside robot 0 at a time it is in view.
fn draw(
    scenario: &Scenario,
    view: &View,
    clear: &impl Fn([f64; 2]) -> bool,
    rng: &mut ChaCha8Rng,
) -> Option<Person> {
    let height_m: f64 = rng.random_range(1.6..=1.9);
    let speed_mps = rng.random_range(1.2..=1.4);
    let step_m = rng.random_range(0.6..=0.8);
    let leg_radius_m = rng.random_range(0.06..=0.07);
    let torso_m = [
        rng.random_range(0.32..=0.38),
        rng.random_range(0.20..=0.24),
        0.33 * height_m,
    ];
    let t_star = rng.random_range(0.0..=scenario.duration_s.max(1e-3));
    let heading = rng.random_range(0.0..std::f64::consts::TAU);
    let offset = rng.random_range(PERSON_APPROACH_M.0..=PERSON_APPROACH_M.1);
    let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let r = scenario.trajectory.state_at(t_star).pose;
    if !view.holds([r.x_m, r.y_m]) {
        return None;
    }
    let u = [heading.cos(), heading.sin()];
    let p = [r.x_m - side * offset * u[1], r.y_m + side * offset * u[0]];
    let legs = view.sensor_from_world * Point3::new(p[0], p[1], 0.4);
    if !clear(p) || !view.in_view(&legs) {
        return None;
    }
    // Out from p both ways until blocked.
    let step = 0.05;
    let reach = |dir: f64| {
        let mut s = 0.0;
        while s < 30.0
            && clear([
                p[0] + dir * (s + step) * u[0],
                p[1] + dir * (s + step) * u[1],
            ])
        {
            s += step;
        }
        s
    };
    let (back, ahead) = (reach(-1.0), reach(1.0));
    if back + ahead < 2.0 {
        return None;
    }
    Some(Person {
        from_m: [p[0] - back * u[0], p[1] - back * u[1]],
        to_m: [p[0] + ahead * u[0], p[1] + ahead * u[1]],
        start_s: t_star - back / speed_mps,
        speed_mps,
        step_m,
        height_m,
        leg_length_m: 0.48 * height_m,
        leg_radius_m,
        torso_m,
        head_radius_m: 0.058 * height_m,
    })
}

/// The walk passes robot 0 at 0.5–1.5 m while it is wholly in view, and keeps 0.5 m from every
/// robot (sampled every 10 ms of the run).
fn passes(person: &Person, robots: &[&Trajectory], duration_s: f64, view: &View) -> bool {
    let n = (duration_s / 0.01).ceil() as usize;
    let mut closest: Option<(f64, f64)> = None;
    for k in 0..=n {
        let t = (k as f64 * 0.01).min(duration_s);
        let Some(c) = person.centre_at(t) else {
            continue;
        };
        for (i, traj) in robots.iter().enumerate() {
            let r = traj.state_at(t).pose;
            let d = (c[0] - r.x_m).hypot(c[1] - r.y_m);
            if d < PERSON_APPROACH_M.0 {
                return false;
            }
            if i == 0 && closest.is_none_or(|(best, _)| d < best) {
                closest = Some((d, t));
            }
        }
    }
    closest.is_some_and(|(d, t)| {
        let r = robots[0].state_at(t).pose;
        d <= PERSON_APPROACH_M.1 && view.holds([r.x_m, r.y_m])
    })
}

/// The person's closest approach to robot `k` of `scenario` over the run: (distance, time), sampled
/// every 10 ms; `None` when the person is never in the room during the run.
pub fn person_approach(scenario: &Scenario, person: &Person, k: usize) -> Option<(f64, f64)> {
    let traj = scenario.robots()[k];
    let n = (scenario.duration_s / 0.01).ceil() as usize;
    (0..=n)
        .filter_map(|i| {
            let t = (i as f64 * 0.01).min(scenario.duration_s);
            let c = person.centre_at(t)?;
            let r = traj.state_at(t).pose;
            Some(((c[0] - r.x_m).hypot(c[1] - r.y_m), t))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
}
