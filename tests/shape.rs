//! A robot that is not round: the box AMR (`assets/box_amr.urdf`, 0.60 × 0.40 m) on its `corner`
//! path (a 90° turn to face the sensors, then standing), seeds 0–2, both sensors, through the
//! library pipeline and scored against the simulator's truth (`docs/presets.md`, "A robot that is
//! not round").
//!
//! - Known shape (the default `shape = "known"`, whose prior is now the description's footprint, a
//!   rectangle here) and only `target.urdf` set: found in ≥ 97 % of the frames and tracked to 2 cm
//!   with an IoU ≥ 0.85. The box centre of a one-sided view lies 0.2–0.3 m from the body centre (the
//!   half width or length); the track manager compares it with the track's centre plus the view
//!   offset it measured (`src/track/view.rs`). Before it did, the D435i found the box AMR in 63–68 %
//!   of the frames.
//! - Learnt shape (`shape = "learn"`): the D435i's contour over the body angles it has seen is within
//!   1.5 cm after the turn and its IoU beats the prior circle's at the same pose; it stays far from
//!   the IoU bar of 0.85, and the unseen side does not stay at the prior (see the docs).
//!
//! The D435i runs at 6 Hz (a fifth of the demo's rate) to keep the test's time small: the same path,
//! fewer frames. Release mode: `cargo test --release --test integration shape::`.

use std::path::PathBuf;

use rayon::prelude::*;
use startrack::eval::{EvalOptions, LearntShape, learnt_shape};
use startrack::experiment::{SimulatedRun, run_simulated};
use startrack::internals::track::Model;
use startrack::sim::{Scenario, Trajectory};
use startrack::{Config, RobotModel, Sensor, ShapeKnowledge};

/// Three seeds each (the docs' tables have 0–3), to keep the test's time small.
const SEEDS: [u64; 3] = [0, 1, 2];
const D435I_RATE_HZ: f64 = 6.0;

fn urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/box_amr.urdf")
}

/// One run of the box AMR on `corner` with the preset whose changes are `target.urdf` and
/// `shape`; with the learnt-shape figures after the turn.
fn run(sensor: Sensor, seed: u64, shape: ShapeKnowledge) -> (SimulatedRun, LearntShape) {
    let robot = RobotModel::from_urdf_file(&urdf()).unwrap();
    let mut scenario = Scenario {
        seed,
        ..Scenario::preset(sensor, Trajectory::corner())
    };
    scenario.stereo.rate_hz = D435I_RATE_HZ;
    scenario.robot.name = robot.name.clone();
    scenario.robot.urdf = Some(urdf());
    // No upright cylinder to deviate: the simulated robot is exactly its URDF.
    scenario.robot.as_built = None;
    let mut config = Config::preset(sensor);
    config.target.urdf = Some(urdf());
    config.tracker.shape = shape;
    let run = run_simulated(&scenario, &config, &robot, |_, _| {}).unwrap();
    let model = Model::new(&config.tracker, &robot).unwrap();
    let prior = model.prior_shape().mean_radius(model.gp().len());
    let turned_s = scenario.trajectory.turn_end_s().unwrap();
    let learnt = learnt_shape(
        &run.truth,
        &run.tracks,
        &robot,
        prior,
        turned_s,
        &EvalOptions::default(),
    );
    (run, learnt)
}

fn runs(shape: ShapeKnowledge) -> Vec<(Sensor, u64, SimulatedRun, LearntShape)> {
    let cases: Vec<(Sensor, u64)> = Sensor::ALL
        .iter()
        .flat_map(|&s| SEEDS.iter().map(move |&seed| (s, seed)))
        .collect();
    cases
        .par_iter()
        .map(|&(s, seed)| {
            let (run, learnt) = run(s, seed, shape);
            (s, seed, run, learnt)
        })
        .collect()
}

#[test]
fn the_box_amr_with_its_footprint_known_is_found_and_tracked() {
    let all = runs(ShapeKnowledge::Known);
    for sensor in Sensor::ALL {
        let mine: Vec<_> = all.iter().filter(|r| r.0 == sensor).collect();
        let detected: usize = mine
            .iter()
            .map(|r| r.2.metrics.detected_visible_frames.unwrap())
            .sum();
        let visible: usize = mine.iter().map(|r| r.2.metrics.visible_frames).sum();
        let rate = detected as f64 / visible as f64;
        assert!(rate >= 0.97, "{sensor}: found in {detected}/{visible}");
        for (_, seed, run, _) in &mine {
            let m = &run.metrics;
            assert_eq!(m.false_detections, Some(0), "{sensor} seed {seed}");
            let rmse = m.position_rmse_m.unwrap();
            assert!(rmse <= 0.02, "{sensor} seed {seed}: rmse {rmse}");
            let iou = m.mean_iou.unwrap();
            assert!(iou >= 0.85, "{sensor} seed {seed}: iou {iou}");
        }
    }
}

#[test]
fn a_learnt_box_shape_fits_the_sides_the_camera_saw() {
    let all = runs(ShapeKnowledge::Learn);
    for (sensor, seed, run, learnt) in &all {
        let m = &run.metrics;
        let (detected, visible) = (m.detected_visible_frames.unwrap(), m.visible_frames);
        assert!(
            detected as f64 >= 0.9 * visible as f64,
            "{sensor} seed {seed}: found in {detected}/{visible}"
        );
        // Two sides: the left one, then the front; about half the body angles.
        assert!(learnt.frames > 0, "{sensor} seed {seed}: {learnt:?}");
        assert!(
            (0.4..0.6).contains(&learnt.seen_fraction),
            "{sensor} seed {seed}: {learnt:?}"
        );
        if *sensor == Sensor::D435i {
            let seen = learnt.seen_rmse_m.unwrap();
            assert!(seen <= 0.015, "seed {seed}: seen radial RMSE {seen}");
            let (iou, base) = (learnt.mean_iou.unwrap(), learnt.baseline_iou.unwrap());
            assert!(
                iou >= base + 0.03,
                "seed {seed}: iou {iou} vs the circle's {base}"
            );
        }
    }
}
