//! The random-scene bank as a test: the random scenes of seeds 0–19 (`startrack::sim::random_scene`:
//! room, clutter with static look-alikes, mount and path drawn from the seed), each sensor with the
//! configuration drawn for its room, run through the library pipeline and scored as `startrack
//! bench-scenes --scenes 20` scores them (`startrack::experiment::run_random_scene`,
//! `BankAggregate`). The 40 runs are simulated once, in parallel, and shared by the tests.
//!
//! What is asserted: the bars of the bank that are met (median position RMSE, false detections over
//! all runs, a track in every run), and the detection rate over all runs against a floor below its
//! bar (98 % Cube 1, 97 % D435i), which is not met yet. The floor is a regression guard, set 1.5
//! points under the rate measured when the test was written; docs/simulator.md, "Where the bank
//! stands", says what the misses are (mostly a robot that has not yet moved beside a robot-shaped
//! bin, which the tracker does not guess between). Every run's figures and per-run failures are
//! printed (`--nocapture`).

use std::sync::OnceLock;

use rayon::prelude::*;
use startrack::Sensor;
use startrack::experiment::{BankAggregate, SceneRun, run_random_scene};

/// The scenes of the bank, as `bench-scenes --scenes 20 --seed 0` runs them.
const SCENES: std::ops::Range<u64> = 0..20;

fn bank() -> &'static [SceneRun] {
    static RUNS: OnceLock<Vec<SceneRun>> = OnceLock::new();
    RUNS.get_or_init(|| {
        // The D435i's runs first: they are ten times longer, so both cores stay busy to the end.
        let cases: Vec<(Sensor, u64)> = [Sensor::D435i, Sensor::Cube1]
            .iter()
            .flat_map(|&s| SCENES.map(move |seed| (s, seed)))
            .collect();
        let runs: Vec<SceneRun> = cases
            .into_par_iter()
            .map(|(sensor, seed)| {
                run_random_scene(sensor, seed, |_, _| {})
                    .unwrap_or_else(|e| panic!("{sensor} scene {seed}: {e}"))
                    .1
            })
            .collect();
        for r in &runs {
            let m = &r.metrics;
            eprintln!(
                "{} scene {}: detection {:.3} ({}/{}), false {:?} of {}, rmse {:?} m, confirmed after {:?} s, fails {:?}",
                r.sensor,
                r.seed,
                m.detection_rate.unwrap_or(0.0),
                m.detected_visible_frames.unwrap_or(0),
                m.visible_frames,
                m.false_detections,
                m.frames,
                m.position_rmse_m,
                r.confirmed_after_s,
                r.fails,
            );
        }
        runs
    })
}

fn aggregate(sensor: Sensor) -> BankAggregate {
    let a = BankAggregate::of(sensor, bank()).expect("the bank has runs of both sensors");
    eprintln!("{a:?}");
    a
}

#[test]
fn every_scene_has_a_track_and_the_median_rmse_meets_its_bar() {
    for sensor in Sensor::ALL {
        let a = aggregate(sensor);
        assert_eq!(a.runs, SCENES.count());
        assert_eq!(a.untracked_runs, 0, "{sensor}: runs without a track");
        // Measured: Cube 1 1.46 cm, D435i 0.36 cm.
        let median = a.median_rmse_m.expect("runs with a track");
        assert!(
            median <= a.median_rmse_bar_m,
            "{sensor}: median position RMSE {median} m, bar {} m",
            a.median_rmse_bar_m
        );
    }
}

#[test]
fn false_detections_stay_under_one_percent_of_the_frames() {
    // Measured: Cube 1 3 of 1401 frames (0.21 %: 2 in scene 0, 1 in scene 11), D435i 3 of 8925
    // (0.03 %, scene 1). The bar is per run; over all runs it holds with room, and the runs that
    // break it are printed.
    for sensor in Sensor::ALL {
        let a = aggregate(sensor);
        let fraction = a.false_detections as f64 / a.frames as f64;
        assert!(
            fraction <= 0.01,
            "{sensor}: {} false detections in {} frames",
            a.false_detections,
            a.frames
        );
    }
}

#[test]
fn the_detection_rate_does_not_fall_below_where_it_stands() {
    // Measured: Cube 1 92.5 % (1290 of 1394 visible frames), D435i 95.1 % (8487 of 8925); the bars
    // are 98 % and 97 % (`BankAggregate::detection_bar`), not met. The floor is 1.5 points under
    // the measured rate: a change that loses more has broken something the bank sees.
    for (sensor, measured) in [(Sensor::Cube1, 0.925), (Sensor::D435i, 0.951)] {
        let a = aggregate(sensor);
        let rate = a.detection_rate.expect("visible frames");
        assert!(
            rate >= measured - 0.015,
            "{sensor}: detection rate {rate} over the bank, measured {measured} when written (bar {})",
            a.detection_bar
        );
    }
}
