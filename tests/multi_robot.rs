//! Several robots: two and three TurtleBots on crossing paths (`sim::with_crossing_robots`: straight
//! paths crossing at 45° or more, never nearer than 0.5 m centre to centre) in the demo's room (two
//! robots with both sensors, three with the D435i), tracked with `target.max_robots` = the number of robots and scored by the per-frame
//! CLEAR MOT matching (`eval::mot_matches`).
//!
//! The bars (docs/tracker.md, "Several robots"): at least 20 crossings in all, no ID switch in at
//! least 90 % of them, IDF1 ≥ 0.9 over all runs (IDTP, IDFP and IDFN pooled). Every ID switch of a
//! run is charged to the crossing of that robot nearest in time, so a switch away from a crossing
//! counts too. Release mode: `cargo test --release --test integration multi_robot::`.

use rayon::prelude::*;
use startrack::eval::{self, EvalOptions, MotMetrics};
use startrack::experiment::run_simulated;
use startrack::sim::{self, Crossing, Scenario, Trajectory};
use startrack::{RobotModel, Sensor};

/// The D435i's frame rate in these runs: a third of its 30 Hz, so that the test keeps to its time
/// budget on 2 cores (the tracker's gates grow with the time between frames, so a lower rate is the
/// harder case for association).
const D435I_RATE_HZ: f64 = 10.0;

/// The runs: (sensor, robots, seeds). Each seed draws its own paths. The Cube 1's view of the demo's
/// room within the range where it sees a robot whole (1.9–3.3 m, `sim::whole_robot_range_m`) holds
/// crossing paths for two robots but, for most seeds, not for three (docs/simulator.md, "Several
/// robots"): three robots run with the D435i only.
const RUNS: [(Sensor, usize, std::ops::Range<u64>); 3] = [
    (Sensor::Cube1, 2, 0..5),
    (Sensor::D435i, 2, 0..4),
    (Sensor::D435i, 3, 0..4),
];

/// One run: its crossings, and per crossing the ID switches charged to it.
#[derive(Debug)]
struct Run {
    sensor: Sensor,
    robots: usize,
    seed: u64,
    crossings: Vec<(Crossing, usize)>,
    mot: MotMetrics,
}

fn run(sensor: Sensor, robots: usize, seed: u64) -> Run {
    let base = Scenario {
        seed,
        ..Scenario::preset(sensor, Trajectory::straight())
    };
    let mut scenario = sim::with_crossing_robots(base, None, robots, seed).unwrap();
    scenario.stereo.rate_hz = D435I_RATE_HZ;
    let robot = RobotModel::turtlebot4();
    // What a user would write for the room: the preset with the area around the paths.
    let mut config = sim::scene_config(&scenario, &robot);
    config.target.max_robots = robots;
    let run = run_simulated(&scenario, &config, &robot, |_, _| {}).unwrap();
    let frames = eval::mot_frames(&run.truth, &run.tracks).unwrap();
    let (mot, matches) = eval::mot_matches(&frames, &EvalOptions::default()).unwrap();
    assert_eq!(run.metrics.mot.as_ref(), Some(&mot));
    let stamp = |frame: usize| {
        run.truth
            .iter()
            .find(|t| t.frame == frame)
            .map(|t| t.stamp_s)
            .unwrap()
    };
    // Each ID switch: (time, robot), from the per-frame pairs.
    let mut last: std::collections::HashMap<u32, u64> = Default::default();
    let mut switches = Vec::new();
    for m in &matches {
        for &(r, t) in &m.pairs {
            if last.insert(r, t).is_some_and(|old| old != t) {
                switches.push((stamp(m.frame), r));
            }
        }
    }
    assert_eq!(switches.len(), mot.id_switches);
    let crossings = sim::crossings(&scenario);
    let mut charged = vec![0usize; crossings.len()];
    for &(t, r) in &switches {
        let nearest = crossings
            .iter()
            .enumerate()
            .filter(|(_, c)| c.robots.contains(&r))
            .min_by(|a, b| (a.1.time_s - t).abs().total_cmp(&(b.1.time_s - t).abs()))
            .map(|(i, _)| i)
            .expect("every robot of a crossing scenario crosses another");
        charged[nearest] += 1;
    }
    Run {
        sensor,
        robots,
        seed,
        crossings: crossings.into_iter().zip(charged).collect(),
        mot,
    }
}

#[test]
fn crossing_robots_keep_their_ids() {
    // The camera's runs are the long ones: first, so that both cores stay busy to the end.
    let jobs: Vec<(Sensor, usize, u64)> = RUNS
        .iter()
        .rev()
        .flat_map(|(s, n, seeds)| seeds.clone().map(move |k| (*s, *n, k)))
        .collect();
    let runs: Vec<Run> = jobs.into_par_iter().map(|(s, n, k)| run(s, n, k)).collect();
    let mut report = String::new();
    for r in &runs {
        let m = &r.mot;
        report += &format!(
            "{} {} robots seed {}: MOTA {:.3} IDF1 {:.3} IDSW {} FM {} misses {} FP {}; crossings {:?}\n",
            r.sensor,
            r.robots,
            r.seed,
            m.mota.unwrap_or(f64::NAN),
            m.idf1.unwrap_or(f64::NAN),
            m.id_switches,
            m.fragmentations,
            m.misses,
            m.false_positives,
            r.crossings
                .iter()
                .map(|(c, n)| (
                    c.robots,
                    (c.angle_deg.round(), (100.0 * c.closest_m).round()),
                    *n
                ))
                .collect::<Vec<_>>()
        );
    }
    eprintln!("{report}");
    let crossings: Vec<usize> = runs
        .iter()
        .flat_map(|r| r.crossings.iter().map(|(_, n)| *n))
        .collect();
    assert!(
        crossings.len() >= 20,
        "{} crossings\n{report}",
        crossings.len()
    );
    let clean = crossings.iter().filter(|&&n| n == 0).count();
    assert!(
        clean as f64 >= 0.9 * crossings.len() as f64,
        "{clean} of {} crossings without an ID switch\n{report}",
        crossings.len()
    );
    let (tp, fp, fn_) = runs.iter().fold((0, 0, 0), |(a, b, c), r| {
        (a + r.mot.idtp, b + r.mot.idfp, c + r.mot.idfn)
    });
    let idf1 = 2.0 * tp as f64 / (2 * tp + fp + fn_) as f64;
    assert!(idf1 >= 0.9, "IDF1 {idf1:.3} over all runs\n{report}");
}
