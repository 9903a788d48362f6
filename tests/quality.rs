//! The detection and end-to-end quality bars on the simulated default scene (seed 0): both sensors ×
//! both trajectories, simulated in memory and run through the library's `Pipeline` as `startrack
//! track` does (`startrack::experiment::run_simulated`: the sensor's preset, the detector hinted by
//! the track's prediction), written through the real `detections.csv` / `tracks.csv` writers into
//! memory, read back and scored by `startrack::eval`.
//!
//! The four runs are simulated once (in parallel) and shared by the tests. Bars are asserted with a
//! margin where the measurement allows (the measured figures are in each test's comment).

use std::sync::OnceLock;

use rayon::prelude::*;
use startrack::config::{Config, Selection};
use startrack::detect::{DetectHint, Detector};
use startrack::eval::Metrics;
use startrack::experiment::run_simulated;
use startrack::sim::{Scenario, Trajectory};
use startrack::{RobotModel, Sensor};

/// One run's evaluation.
struct Run {
    sensor: Sensor,
    trajectory: String,
    metrics: Metrics,
}

/// Simulates, detects, tracks and evaluates one run with `config` (the library pipeline, rows
/// through the real writers, read back and scored).
fn run(sensor: Sensor, trajectory: Trajectory, config: &Config) -> Run {
    let scenario = Scenario::preset(sensor, trajectory.clone());
    let run = run_simulated(&scenario, config, &RobotModel::turtlebot4(), |_, _| {})
        .expect("a preset scenario runs");
    Run {
        sensor,
        trajectory: trajectory.name.clone(),
        metrics: run.metrics,
    }
}

/// The four preset runs, simulated once.
fn runs() -> &'static [Run] {
    static RUNS: OnceLock<Vec<Run>> = OnceLock::new();
    RUNS.get_or_init(|| {
        let cases: Vec<(Sensor, Trajectory)> = Sensor::ALL
            .iter()
            .flat_map(|&s| [(s, Trajectory::straight()), (s, Trajectory::turn())])
            .collect();
        let runs: Vec<Run> = cases
            .into_par_iter()
            .map(|(s, t)| run(s, t, &Config::preset(s)))
            .collect();
        for r in &runs {
            let m = &r.metrics;
            eprintln!(
                "{} {}: detection {:.3} ({}/{}), rmse {:?} m, iou {:?}, nees {:?}",
                r.sensor,
                r.trajectory,
                m.detection_rate.unwrap_or(0.0),
                m.detected_visible_frames.unwrap_or(0),
                m.visible_frames,
                m.position_rmse_m,
                m.mean_iou,
                m.mean_nees
            );
        }
        runs
    })
}

fn get(sensor: Sensor, trajectory: &str) -> &'static Metrics {
    &runs()
        .iter()
        .find(|r| r.sensor == sensor && r.trajectory == trajectory)
        .expect("every run is simulated")
        .metrics
}

/// The detection bar: the robot is found within 0.25 m (horizontally, floor frame) in ≥ 95 % of the
/// frames with ≥ 50 visible robot points, on both sensors and both trajectories (measured, seed 0: Cube
/// 100 % / 98.3 %, D435i 96.4 % / 96.8 %, straight / turn).
#[test]
fn detector_finds_the_robot_in_the_simulated_runs() {
    for sensor in Sensor::ALL {
        for trajectory in ["straight", "turn"] {
            let m = get(sensor, trajectory);
            assert!(m.visible_frames >= 40, "{sensor} {trajectory}: {m:?}");
            let rate = m.detection_rate.expect("detections were evaluated");
            assert!(rate >= 0.95, "{sensor} {trajectory}: detection rate {rate}");
            // No clutter is reported as the robot.
            assert_eq!(m.false_detections, Some(0), "{sensor} {trajectory}: {m:?}");
        }
    }
}

/// The end-to-end quality bar: detection ≥ 98 % (Cube) / ≥ 95 % (D435i), position RMSE ≤ 3 cm (Cube) /
/// ≤ 4 cm (D435i), mean IoU ≥ 0.7, mean position NEES in [0.5, 5]. Measured (seed 0, straight / turn):
/// Cube 100 / 98.3 %, 1.2 / 1.6 cm, IoU 0.91 / 0.89, NEES 0.78 / 1.49; D435i 96.4 / 96.8 %,
/// 2.9 / 3.0 cm, IoU 0.81 / 0.81, NEES 2.6 / 2.7.
#[test]
fn end_to_end_quality_bar() {
    for (sensor, min_rate, max_rmse_m) in
        [(Sensor::Cube1, 0.98, 0.025), (Sensor::D435i, 0.95, 0.035)]
    {
        for trajectory in ["straight", "turn"] {
            let m = get(sensor, trajectory);
            let what = format!("{sensor} {trajectory}: {m:?}");
            // A seeded run: the Cube's 98 % allows one missed frame of 59, so no margin is left.
            assert!(m.detection_rate.unwrap() >= min_rate, "{what}");
            assert!(m.position_rmse_m.unwrap() <= max_rmse_m, "{what}");
            assert!(m.mean_iou.unwrap() >= 0.75, "{what}");
            let nees = m.mean_nees.unwrap();
            assert!((0.55..=4.0).contains(&nees), "{what}");
            assert!(m.track_frames as f64 >= 0.95 * m.frames as f64, "{what}");
        }
    }
}

/// The paper's settings (`Config::paper`) do not find the robot on these runs: DBSCAN 0.03 m / 30
/// finds no core point on Cube data, and RANSAC n = 10 fits a wrong D435i plane (d = 0.667 for 0.5).
#[test]
fn paper_settings_fail_where_the_presets_differ() {
    let cube = run(
        Sensor::Cube1,
        Trajectory::straight(),
        &Config::paper(Sensor::Cube1),
    )
    .metrics;
    assert!(cube.detection_rate.unwrap() < 0.1, "{cube:?}");
    let mut config = Config::preset(Sensor::D435i);
    config.ground.sample_size = 10;
    let d435i = run(Sensor::D435i, Trajectory::straight(), &config).metrics;
    assert!(d435i.detection_rate.unwrap() < 0.5, "{d435i:?}");
}

/// Without the preset's minimum candidate length (`target.min_length_m = 0`, the paper's) the D435i
/// `turn` track follows clutter fragments (measured: 93.6 % found, RMSE 0.83 m, 26 false).
#[test]
fn small_clusters_mislead_the_d435i_without_the_length_filter() {
    let mut config = Config::preset(Sensor::D435i);
    config.target.min_length_m = 0.0;
    let paper = run(Sensor::D435i, Trajectory::turn(), &config).metrics;
    let preset = get(Sensor::D435i, "turn");
    assert!(
        paper.false_detections.unwrap() >= 10,
        "min_length_m = 0: {paper:?}"
    );
    assert!(
        paper.position_rmse_m.unwrap() > 0.3,
        "min_length_m = 0: {paper:?}"
    );
    assert_eq!(preset.false_detections, Some(0), "preset: {preset:?}");
}

/// `detect_near` with `near_track`: a hint restricts the robot to the clusters within the gate, the
/// candidate list is unchanged, and with `lowest_cost` the hint is ignored.
#[test]
fn near_track_gate_restricts_the_choice_to_the_hint() {
    let scenario = Scenario::preset(Sensor::D435i, Trajectory::turn());
    let sim = startrack::sim::Simulator::new(&scenario).unwrap();
    let (frame, truth) = sim.frame(260);
    let mut config = Config::preset(Sensor::D435i);
    config.target.selection = Selection::NearTrack;
    let mut detector = Detector::new(&config, &sim.frame(0).0.cloud).unwrap();
    let off = |d: &startrack::detect::FrameDetection| {
        d.detection
            .as_ref()
            .map(|x| (x.robot.center_floor.x - truth.x_m).hypot(x.robot.center_floor.y - truth.y_m))
    };
    let free = detector.detect(&frame.cloud);
    assert!(off(&free).unwrap() < 0.1, "{:?}", free.detection);
    let hint = |x: f64, y: f64| DetectHint {
        center_floor_m: [x, y],
        pos_std_m: 0.0,
    };
    let near = detector.detect_near(&frame.cloud, Some(&hint(truth.x_m, truth.y_m)));
    assert_eq!(near, free);
    // A hint at the clutter box (2.6, 1.0), 0.7 m from the robot: the robot is outside the gate.
    let far = detector.detect_near(&frame.cloud, Some(&hint(2.6, 1.0)));
    assert!(off(&far).is_none_or(|d| d > 0.4), "{:?}", far.detection);
    assert_eq!(far.candidates, free.candidates);
    // The gate widens with the hint's position std.
    let wide = DetectHint {
        pos_std_m: 0.3,
        ..hint(2.6, 1.0)
    };
    let widened = detector.detect_near(&frame.cloud, Some(&wide));
    assert_eq!(widened.detection, free.detection);
    // `lowest_cost` ignores the hint.
    config.target.selection = Selection::LowestCost;
    let mut paper = Detector::new(&config, &sim.frame(0).0.cloud).unwrap();
    assert_eq!(paper.detect_near(&frame.cloud, Some(&hint(2.6, 1.0))), free);
}

/// The height cap cuts the pillar at (1.6, 1.1) into a robot-like stub (0.38 × 0.30 × 0.19 m,
/// J ≈ 0.85 ≤ γ3): it stays a candidate but is never the robot, as points just above the cap lie over
/// its centre — even when a track hint points at it.
#[test]
fn objects_cut_by_the_height_cap_are_not_the_robot() {
    let scenario = Scenario::preset(Sensor::D435i, Trajectory::straight());
    let sim = startrack::sim::Simulator::new(&scenario).unwrap();
    let (frame, _) = sim.frame(20);
    let mut config = Config::preset(Sensor::D435i);
    assert_eq!(config.ground.max_height_m, Some(0.40));
    config.target.selection = Selection::NearTrack;
    let mut detector = Detector::new(&config, &sim.frame(0).0.cloud).unwrap();
    let at_pillar = DetectHint {
        center_floor_m: [1.52, 1.24],
        pos_std_m: 0.0,
    };
    let found = detector.detect_near(&frame.cloud, Some(&at_pillar));
    let stub = found
        .candidates
        .iter()
        .find(|c| (c.center_floor.x - 1.52).hypot(c.center_floor.y - 1.24) < 0.15)
        .expect("the pillar's stub is a candidate");
    assert!(stub.cost <= config.target.max_cost, "{stub:?}");
    assert!(found.detection.is_none(), "{:?}", found.detection);
}
